//! `robopack collect`: the same seed gives identical bags (every payload and stamp), every
//! sensor and ground-truth topic is in them at its rate, and another seed gives another bag.

use std::path::{Path, PathBuf};
use std::process::Command;

use rosbag2::Bag;

const ROBOPACK: &str = env!("CARGO_BIN_EXE_robopack");

fn collect(out: &Path, seed: u64) -> PathBuf {
    let _ = std::fs::remove_dir_all(out);
    let o = Command::new(ROBOPACK)
        .args(["collect", "--episodes", "1", "--pushes", "1", "--boxes", "box_4", "--camera-rate-hz", "2", "--seed", &seed.to_string(), "-o"])
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out.join(format!("box_pushing_box_4_seed{seed}"))
}

#[test]
fn same_seed_same_bag_and_every_topic_at_its_rate() {
    let tmp = std::env::temp_dir().join(format!("robopack_collect_{}", std::process::id()));
    let a = Bag::open(&collect(&tmp.join("a"), 7)).unwrap().messages().unwrap();
    let b = Bag::open(&collect(&tmp.join("b"), 7)).unwrap().messages().unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x == y, "{} at {} differs between two collections with seed 7", x.topic, x.log_time_ns);
    }
    let c = Bag::open(&collect(&tmp.join("c"), 8)).unwrap().messages().unwrap();
    let same = a.iter().zip(&c).filter(|(x, y)| x.data == y.data).count();
    assert!(same < a.len() / 2, "seed 8 repeated seed 7 ({same} of {} messages equal)", a.len());

    let info = Bag::open(&tmp.join("a/box_pushing_box_4_seed7")).unwrap().info().unwrap();
    let secs = info.duration_ns() as f64 * 1e-9;
    let rate = |t: &str| info.topic(t).map(|t| t.message_count as f64 / secs).unwrap_or(0.0);
    // Nominal rates: bubbles 30 Hz, pose 60 Hz, cameras 2 Hz (as asked), ground truth with them.
    for (topic, hz) in [
        ("/bubble_1/force", 30.0),
        ("/bubble_2/flow", 30.0),
        ("/franka_robot_state_broadcaster/current_pose", 60.0),
        ("/clock", 60.0),
        ("/cam_3/color/image_raw", 2.0),
        ("/cam_0/aligned_depth_to_color/image_raw", 2.0),
        ("/cam_1/masks", 2.0),
        ("/sim/particles", 2.0),
    ] {
        let r = rate(topic);
        assert!((r - hz).abs() < 0.1 * hz + 0.6, "{topic}: {r:.2} Hz, expected {hz}");
    }
    assert_eq!(info.topic("/tf_static").map(|t| t.message_count), Some(1));
    assert_eq!(info.topic("/sim/scenario").map(|t| t.message_count), Some(1));
    let _ = std::fs::remove_dir_all(&tmp);
}
