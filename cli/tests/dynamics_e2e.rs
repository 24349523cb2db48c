//! `robopack train`, `eval-dynamics` and `eval-latents` end to end on the committed box-pushing
//! bags (ground-truth particles at 5 Hz, ~37 steps per episode, every step kept: `push_band_m: null`),
//! with a tiny network so it runs in seconds: checkpoints with config and history, resuming, the
//! loss curve, the markdown table with both models and their paired differences, and the
//! latent-probe outputs (on eight short collected episodes: the probe cross-validates over
//! episodes); then the default push-phase selection on those episodes.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn robopack(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_robopack")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string())
}

#[test]
fn train_resume_evaluate_and_probe_on_recorded_bags() {
    let dir = std::env::temp_dir().join(format!("robopack_dynamics_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let bags = concat!(env!("CARGO_MANIFEST_DIR"), "/../bags/box_pushing");
    let tactile = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/checkpoints/tactile/box_pushing");
    let stem = dir.join("bp");
    let stem_s = stem.display().to_string();
    // Experiment files: a tiny network, a quarter of the episodes for validation, and every
    // recorded step (`all`) or the default push phases (`pp`), plus the diagnostics below.
    std::fs::create_dir_all(&dir).unwrap();
    let config = |name: &str, yaml: &str| {
        let path = dir.join(format!("{name}.yaml"));
        std::fs::write(&path, format!("validation_fraction: 0.25\nmodel:\n  hidden_dim: 16\n  lstm_hidden: 16\n{yaml}")).unwrap();
        path.display().to_string()
    };
    let (all, pp_config) = (config("all", "push_band_m: null\n"), config("pp", ""));
    let common = ["--task", "box_pushing", "--bags", bags, "--ground-truth", "--tactile-checkpoint", tactile, "--config", &all, "--batches-per-epoch", "2", "--threads", "1"];
    let mut args = vec!["train"];
    args.extend(common);
    args.extend(["--epochs", "2", "-o", &stem_s]);
    let (ok, stdout, stderr) = robopack(&args);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("trained 2 epochs"), "{stdout}");
    for ext in ["safetensors", "json", "loss.png", "last.safetensors", "last.json", "last.adam.safetensors"] {
        assert!(stem.with_extension(ext).is_file(), "missing {ext}");
    }
    // Resume from STEM.last: one more epoch, the history grows to 3.
    let mut args = vec!["train"];
    args.extend(common);
    args.extend(["--epochs", "3", "--resume", "-o", &stem_s]);
    let (ok, stdout, stderr) = robopack(&args);
    assert!(ok, "{stdout}\n{stderr}");
    // Adam's moments continue: 2 epochs x 2 batches were done before.
    assert!(stderr.contains("with Adam's moments from") && stderr.contains("(4 updates)"), "{stderr}");
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(stem.with_extension("last.json")).unwrap()).unwrap();
    assert_eq!(meta["epochs"], 3);
    assert_eq!(meta["history"].as_array().unwrap().len(), 3);
    assert_eq!(meta["config"]["model"]["hidden_dim"], 16);
    assert_eq!(meta["schema_version"], 2);
    assert!(meta["config"]["ground_truth"] == true && meta["config"]["push_band_m"].is_null(), "{meta}");
    assert_eq!(meta["layout"]["objects"], 1);
    assert_eq!(meta["validation_episodes"].as_array().unwrap().len(), 1);

    // The ablation, then both in one table.
    let ablation = dir.join("bp_nt").display().to_string();
    let mut args = vec!["train"];
    args.extend(common);
    args.extend(["--epochs", "1", "--no-tactile", "-o", &ablation]);
    let (ok, stdout, stderr) = robopack(&args);
    assert!(ok, "{stdout}\n{stderr}");
    let table = dir.join("table.md").display().to_string();
    let (ok, stdout, stderr) = robopack(&["eval-dynamics", "--ckpt", &stem_s, &ablation, "--bags", bags, "--ground-truth", "--history", "10", "-o", &table, "--threads", "1"]);
    assert!(ok, "{stdout}\n{stderr}");
    let md = std::fs::read_to_string(&table).unwrap();
    // Four box configurations + "all", for each model and the static reference.
    // ... and the paired differences of the ablation against RoboPack (four boxes + "all").
    assert_eq!(md.lines().filter(|l| l.starts_with("| box_") || l.starts_with("| all")).count(), 15 + 5, "{md}");
    assert!(md.contains("Paired differences over the same windows"), "{md}");
    assert!(md.contains("static (nothing moves)"), "{md}");
    assert!(md.contains("(no tactile)") && md.contains("(RoboPack)"), "{md}");
    assert!(md.contains("Steps: every recorded step"), "{md}");
    // --physics-reset adds each model predicting from xi_0 (five rows each, one paired block more).
    let (ok, stdout, stderr) = robopack(&["eval-dynamics", "--ckpt", &stem_s, "--bags", bags, "--ground-truth", "--history", "10", "--physics-reset", "--threads", "1"]);
    assert!(ok, "{stdout}\n{stderr}");
    assert_eq!(stdout.lines().filter(|l| l.contains("(RoboPack), predicting from xi_0 |")).count(), 5 + 5, "{stdout}");
    // Scored on the push phases instead, these one-push bags have no 25-step window.
    let (ok, stdout, stderr) = robopack(&["eval-dynamics", "--ckpt", &stem_s, "--bags", bags, "--ground-truth", "--push-band-m", "0.03", "--threads", "1"]);
    assert!(!ok && stderr.contains("push-phase steps"), "{stdout}\n{stderr}");

    // The probe cross-validates over episodes: it needs at least two per box, so two short
    // episodes of each are collected (the committed bags hold one per box).
    let (ok, stdout, stderr) = robopack(&["eval-latents", "--ckpt", &stem_s, "--bags", bags, "--ground-truth", "--steps", "10", "-o", "/tmp/unused_probe", "--threads", "1"]);
    assert!(!ok && stderr.contains("at least 2 episodes"), "{stdout}\n{stderr}");
    let probe_bags = dir.join("probe_bags").display().to_string();
    let (ok, stdout, stderr) = robopack(&["collect", "--episodes", "8", "--pushes", "3", "--camera-rate-hz", "1", "--ground-truth-rate-hz", "5", "--seed", "40", "-o", &probe_bags]);
    assert!(ok, "{stdout}\n{stderr}");
    let probe = dir.join("probe");
    let probe_s = probe.display().to_string();
    let (ok, stdout, stderr) = robopack(&["eval-latents", "--ckpt", &stem_s, "--bags", &probe_bags, "--ground-truth", "--steps", "10", "--every", "5", "--scatter-at", "0,10", "-o", &probe_s, "--threads", "1", "--mlp-probe", "--write-latents"]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("over 8 episodes") && stdout.contains("2-fold cross-validation"), "{stdout}");
    let csv = std::fs::read_to_string(probe.join("latent_probe_accuracy.csv")).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.iter().map(|r| r[0]).collect::<Vec<_>>(), [0.0, 5.0, 10.0], "{csv}");
    // Columns: step, accuracy on xi / xi - xi0 / LSTM memory / touch stats / motion stats,
    // shuffled mean, shuffled p95, |xi - xi0|, |xi|, accuracy on per-bubble touch stats, on the
    // bubbles' raw force readings (collect records them), and (--mlp-probe) the MLP probe on xi
    // and its shuffled p95.
    let share_of_8 = |a: f64| (a * 8.0 - (a * 8.0).round()).abs() < 1e-3;
    for r in &rows {
        assert_eq!(r.len(), 14, "{csv}");
        assert!(share_of_8(r[12]) && (0.0..=1.0).contains(&r[12]) && (0.0..=1.0).contains(&r[13]), "{csv}");
        assert!(r[1..8].iter().all(|a| (0.0..=1.0).contains(a)) && (0.0..=1.0).contains(&r[10]) && (0.0..=1.0).contains(&r[11]), "{csv}");
        // The reference probes report the shuffled mean at step 0 (constant features there).
        assert!(share_of_8(r[1]) && share_of_8(r[7]) && (r[0] == 0.0 || (share_of_8(r[5]) && share_of_8(r[10]) && share_of_8(r[11]))), "{csv}");
    }
    // The physics vector starts at xi_0 (no change) and the estimator moves it.
    assert_eq!(rows[0][8], 0.0, "{csv}");
    assert!(rows[2][8] > 0.0 && rows[0][9] > 0.0, "{csv}");
    // --write-latents: one row per episode and step 0..=10, 16 components after 4 columns.
    let latents = std::fs::read_to_string(probe.join("latents.csv")).unwrap();
    let lines: Vec<&str> = latents.lines().collect();
    assert!(lines[0].starts_with("episode,scenario,step,stamp_ns,xi_0,") && lines[0].ends_with(",xi_15"), "{}", lines[0]);
    assert_eq!(lines.len(), 1 + 8 * 11, "{latents}");
    assert!(lines[1..].iter().all(|l| l.split(',').count() == 20 && l.split(',').nth(1).is_some_and(|s| s.starts_with("box_"))), "{latents}");
    for f in ["latent_probe_accuracy.png", "latent_pca_step000.png", "latent_pca_step010.png"] {
        assert!(Path::new(&probe).join(f).is_file(), "missing {f}");
    }

    // The default trains on the push phases: one push of these bags leaves too few steps for a
    // 25-step window, and the error says what was dropped; the collected 3-push episodes keep
    // enough, the checkpoint records the band, and eval-latents selects the same steps.
    let pp = dir.join("bp_pp").display().to_string();
    let short = ["train", "--task", "box_pushing", "--bags", bags, "--ground-truth", "--tactile-checkpoint", tactile, "--config", &pp_config, "--epochs", "1", "-o", &pp];
    let (ok, stdout, stderr) = robopack(&short);
    assert!(!ok && stderr.contains("push phases only") && stderr.contains("push_band_m: null"), "{stdout}\n{stderr}");
    let (ok, stdout, stderr) = robopack(&["train", "--task", "box_pushing", "--bags", &probe_bags, "--ground-truth", "--tactile-checkpoint", tactile, "--config", &pp_config, "--batches-per-epoch", "2", "--epochs", "1", "--threads", "1", "-o", &pp]);
    assert!(ok, "{stdout}\n{stderr}");
    let kept: Vec<usize> = stderr.split("push phases only").nth(1).unwrap().split(':').nth(1).unwrap().split_whitespace().filter_map(|w| w.parse().ok()).collect();
    assert!(kept.len() == 2 && kept[0] < kept[1] && kept[0] > 8 * 25, "{stderr}");
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(Path::new(&pp).with_extension("json")).unwrap()).unwrap();
    assert!((meta["config"]["push_band_m"].as_f64().unwrap() - 0.03).abs() < 1e-6, "{meta}");
    let (ok, stdout, stderr) = robopack(&["eval-latents", "--ckpt", &pp, "--bags", &probe_bags, "--ground-truth", "--steps", "20", "--every", "10", "--scatter-at", "0", "-o", &probe_s, "--threads", "1", "--write-latents"]);
    assert!(ok, "{stdout}\n{stderr}");
    // --from-first-motion: the history starts 2 steps before each episode's box first moves, so
    // the descent is left out: every episode starts no earlier, and some later, than with the
    // push phase's start.
    let start_stamps = |csv: &str| -> BTreeMap<String, i64> { csv.lines().skip(1).filter(|l| l.split(',').nth(2) == Some("0")).map(|l| (l.split(',').next().unwrap().to_string(), l.split(',').nth(3).unwrap().parse().unwrap())).collect() };
    let from_push = start_stamps(&std::fs::read_to_string(Path::new(&probe_s).join("latents.csv")).unwrap());
    let (ok, stdout, stderr) = robopack(&["eval-latents", "--ckpt", &pp, "--bags", &probe_bags, "--ground-truth", "--steps", "10", "--every", "5", "--scatter-at", "0", "-o", &probe_s, "--threads", "1", "--write-latents", "--from-first-motion", "2"]);
    assert!(ok && stdout.contains("--from-first-motion 2: history step 0 is 2 steps before each episode's objects first moved"), "{stdout}\n{stderr}");
    let from_contact = start_stamps(&std::fs::read_to_string(Path::new(&probe_s).join("latents.csv")).unwrap());
    assert!(from_contact.len() >= 4 && from_contact.iter().all(|(e, t)| from_push.get(e).is_some_and(|p| t >= p)), "{from_push:?}\n{from_contact:?}");
    assert!(from_contact.iter().any(|(e, t)| *t > from_push[e]), "{from_push:?}\n{from_contact:?}");
    // burn_in (not in the paper, an experiment file's field) is recorded in the checkpoint, and
    // eval-dynamics starts the windows of a checkpoint trained so the same way; resuming one
    // trained without it with it is refused, and it does not go with oracle_physics.
    let burn = dir.join("bp_burn").display().to_string();
    let burn_config = config("burn", "burn_in: true\n");
    let burn_args = ["train", "--task", "box_pushing", "--bags", &probe_bags, "--ground-truth", "--tactile-checkpoint", tactile, "--batches-per-epoch", "2", "--threads", "1"];
    let (ok, stdout, stderr) = robopack(&[&burn_args[..], &["--config", &burn_config, "--epochs", "1", "-o", &burn]].concat());
    assert!(ok && stderr.contains("burn_in (not in the paper)"), "{stdout}\n{stderr}");
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(Path::new(&burn).with_extension("json")).unwrap()).unwrap();
    assert_eq!(meta["config"]["burn_in"], true, "{meta}");
    let (ok, stdout, stderr) = robopack(&["eval-dynamics", "--ckpt", &burn, &pp, "--bags", &probe_bags, "--ground-truth", "--threads", "1"]);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("bp_burn (RoboPack) trained with burn_in |") && stdout.contains("bp_pp (RoboPack) |"), "{stdout}");
    let (ok, stdout, stderr) = robopack(&[&burn_args[..], &["--config", &burn_config, "--epochs", "2", "--resume", "-o", &pp]].concat());
    assert!(!ok && stderr.contains("burn_in differ"), "{stdout}\n{stderr}");
    // shuffle_physics (the authors' code) may be turned on when resuming: it changes the loss,
    // not the model. The checkpoint records it and eval-dynamics' label says so.
    let shuffle_config = config("burn_shuffle", "burn_in: true\nshuffle_physics: true\n");
    let (ok, stdout, stderr) = robopack(&[&burn_args[..], &["--config", &shuffle_config, "--epochs", "2", "--resume", "-o", &burn]].concat());
    assert!(ok && stderr.contains("resume: shuffle_physics changes from here on") && stderr.contains("shuffle_physics (the authors' code)"), "{stdout}\n{stderr}");
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(Path::new(&burn).with_extension("last.json")).unwrap()).unwrap();
    assert!(meta["config"]["shuffle_physics"] == true && meta["epochs"] == 2, "{meta}");
    let (ok, stdout, stderr) = robopack(&["eval-dynamics", "--ckpt", &format!("{burn}.last"), "--bags", &probe_bags, "--ground-truth", "--threads", "1"]);
    assert!(ok && stdout.contains("(RoboPack) trained with burn_in and shuffle_physics |"), "{stdout}\n{stderr}");
    let oracle_config = config("burn_oracle", "burn_in: true\noracle_physics: true\n");
    let (ok, stdout, stderr) = robopack(&[&burn_args[..], &["--config", &oracle_config, "--epochs", "1", "-o", &burn]].concat());
    assert!(!ok && stderr.contains("oracle_physics"), "{stdout}\n{stderr}");
    // Resuming with another step selection than the checkpoint's is refused, naming the field.
    let (ok, stdout, stderr) = robopack(&["train", "--task", "box_pushing", "--bags", &probe_bags, "--ground-truth", "--tactile-checkpoint", tactile, "--config", &pp_config, "--batches-per-epoch", "2", "--epochs", "4", "--resume", "--threads", "1", "-o", &stem_s]);
    assert!(!ok && stderr.contains("push_band_m differ"), "{stdout}\n{stderr}");

    // The authors-code preset: the rod is a third tool (evaluation reads that from the
    // checkpoint and scores it on the same windows as a model without it), the physics starts
    // from zeros and is shuffled among windows of a box. Over it, an experiment file takes each
    // step's physics vector as the LSTM decoder's output (model.physics_direct, the paper's
    // equation), which the checkpoint keeps, eval-dynamics names and eval-latents follows; a
    // negative or NaN std is refused, naming the field.
    let held = dir.join("bp_held").display().to_string();
    for bad in ["-0.1", ".nan"] {
        let bad_config = dir.join(format!("bad_std{}.yaml", bad.len()));
        std::fs::write(&bad_config, format!("push_band_m: null\nmodel:\n  physics_init_std: {bad}\n")).unwrap();
        let bad_config = bad_config.display().to_string();
        let (ok, stdout, stderr) = robopack(&["train", "--task", "box_pushing", "--bags", bags, "--ground-truth", "--tactile-checkpoint", tactile, "--config", &bad_config, "--epochs", "1", "-o", &held]);
        assert!(!ok && stderr.contains("model.physics_init_std: must be a finite number >= 0"), "{stdout}\n{stderr}");
    }
    let direct_config = dir.join("direct.yaml");
    std::fs::write(&direct_config, "validation_fraction: 0.25\npush_band_m: null\nmodel:\n  hidden_dim: 16\n  lstm_hidden: 16\n  physics_direct: true\n").unwrap();
    let direct_config = direct_config.display().to_string();
    let (ok, stdout, stderr) = robopack(&["train", "--task", "box_pushing", "--bags", bags, "--ground-truth", "--tactile-checkpoint", tactile, "--preset", "authors-code", "--config", &direct_config, "--batches-per-epoch", "2", "--threads", "1", "--epochs", "1", "-o", &held]);
    assert!(ok && stderr.contains("80 nodes per scene"), "{stdout}\n{stderr}");
    let meta: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(format!("{held}.json")).unwrap()).unwrap();
    assert_eq!(meta["layout"]["tools"], 3, "{meta}");
    assert!(meta["config"]["held_object_particles"] == true && meta["config"]["shuffle_physics"] == true, "{meta}");
    assert_eq!(meta["config"]["model"]["physics_init_std"].as_f64(), Some(0.0), "{meta}");
    assert!(meta["config"]["model"]["physics_direct"] == true && meta["config"]["model"]["hidden_dim"] == 16, "{meta}");
    let (ok, stdout, stderr) = robopack(&["eval-dynamics", "--ckpt", &stem_s, &held, "--bags", bags, "--ground-truth", "--history", "10", "--threads", "1"]);
    assert!(ok && stdout.contains("bp_held (RoboPack) trained with shuffle_physics with the held object as a tool, xi_0 = 0, xi_t = MLP(h_t) (model.physics_direct) |") && stdout.contains("Paired differences over the same windows"), "{stdout}\n{stderr}");
    let (ok, stdout, stderr) = robopack(&["eval-latents", "--ckpt", &held, "--bags", &probe_bags, "--ground-truth", "--steps", "10", "--every", "5", "-o", &probe_s, "--threads", "1", "--write-latents"]);
    assert!(ok && stdout.contains("over 8 episodes"), "{stdout}\n{stderr}");
    let latents = std::fs::read_to_string(Path::new(&probe_s).join("latents.csv")).unwrap();
    let xi_at = |step: &str| -> Vec<Vec<f64>> {
        latents.lines().skip(1).filter(|l| l.split(',').nth(2) == Some(step)).map(|l| l.split(',').skip(4).map(|v| v.parse().unwrap()).collect()).collect()
    };
    let (first, later) = (xi_at("0"), xi_at("10"));
    assert!(first.len() == 8 && first.iter().all(|x| x.len() == 16 && x.iter().all(|&v| v == 0.0)), "{latents}");
    assert!(later.len() == 8 && later.iter().all(|x| x.iter().any(|&v| v != 0.0)), "{latents}");

    // A bad task, and a misspelt key in an experiment file, are usage errors.
    let out = Command::new(env!("CARGO_BIN_EXE_robopack")).args(["train", "--task", "juggling", "--bags", bags, "-o", "/tmp/x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let typo = config("typo", "burnin: true\n");
    let out = Command::new(env!("CARGO_BIN_EXE_robopack")).args(["train", "--task", "box_pushing", "--bags", bags, "--config", &typo, "-o", "/tmp/x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("burnin"), "{out:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The training command keeps to the paper's and the run's settings: at most 20 options (the
/// diagnostics live in experiment files).
#[test]
fn train_help_lists_at_most_20_options() {
    let out = Command::new(env!("CARGO_BIN_EXE_robopack")).args(["train", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    // An option's line starts with `--name` or `-x, --name` (value lists start with `- `).
    let options = help.lines().map(str::trim_start).filter(|l| l.starts_with("--") || (l.starts_with('-') && l.get(2..4) == Some(", "))).count();
    assert!(out.status.success() && (10..=20).contains(&options), "{options} options:\n{help}");
    for flag in ["--preset", "--config", "--task", "--ground-truth", "--no-tactile", "--resume"] {
        assert!(help.contains(flag), "{flag} missing:\n{help}");
    }
}
