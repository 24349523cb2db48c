//! `robopack train-tactile` on the committed box-pushing bags: a checkpoint (weights + JSON with
//! config and normalisation), a loss curve PNG, and a held-out reconstruction error below the
//! untrained one.

use std::process::Command;

#[test]
fn trains_on_recorded_bags_and_writes_a_loadable_checkpoint() {
    let dir = std::env::temp_dir().join(format!("robopack_train_tactile_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let stem = dir.join("ae");
    let bags = concat!(env!("CARGO_MANIFEST_DIR"), "/../bags/box_pushing");
    let out = Command::new(env!("CARGO_BIN_EXE_robopack"))
        .args(["train-tactile", "--bags", bags, "--epochs", "3", "-o"])
        .arg(&stem)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("held-out"), "{stdout}");
    for ext in ["safetensors", "json", "loss.png"] {
        assert!(stem.with_extension(ext).is_file(), "missing {ext}");
    }
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(stem.with_extension("json")).unwrap()).unwrap();
    assert_eq!(meta["config"]["latent_dim"], 5);
    assert_eq!(meta["config"]["hidden_dim"], 32);
    assert_eq!(meta["norm_mean"].as_array().unwrap().len(), 5);
    // Normalised signals lie in [-1, 1]; an untrained decoder is off by ~0.1 or more in MSE, the
    // trained one must do far better on the held-out episode.
    let held = meta["validation_mse"].as_f64().unwrap();
    assert!(held < 0.01, "held-out MSE {held}");
    // A bad option is a one-line usage error.
    let bad = Command::new(env!("CARGO_BIN_EXE_robopack")).args(["train-tactile", "--bags", bags, "-o", "/tmp/x", "--activation", "gelu"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}
