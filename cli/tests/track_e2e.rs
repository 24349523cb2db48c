//! `robopack track`: a recorded box-pushing episode through the point_tracker's core. The output
//! bag holds every input message unchanged plus one `/robopack/particles` cloud per camera frame
//! set (x y z object, 20 points per object, the cameras' stamps); the printed tracking error is
//! within the tracker's own bag-replay bounds; the overlay is a PNG of the camera's size x2.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

use msgs::cdr;
use msgs::sensor_msgs::{Image, PointCloud2};
use rosbag2::Bag;

const ROBOPACK: &str = env!("CARGO_BIN_EXE_robopack");

fn bag(rel: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../bags").join(rel)
}

/// The number after `key` in `text` ("mean 0.56 mm" -> 0.56).
fn number_after(text: &str, key: &str) -> f32 {
    let rest = &text[text.find(key).unwrap_or_else(|| panic!("'{key}' not in:\n{text}")) + key.len()..];
    rest.split_whitespace().next().and_then(|w| w.trim_end_matches(',').parse().ok()).unwrap_or_else(|| panic!("no number after '{key}' in:\n{text}"))
}

/// Width and height from a PNG's IHDR chunk (bytes 16..24, big-endian).
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{} is not a PNG", path.display());
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

#[test]
fn a_tracked_bag_has_every_message_and_one_particle_cloud_per_camera_frame_set() {
    let input = bag("box_pushing/box_pushing_box_1_seed0");
    let tmp = std::env::temp_dir().join(format!("robopack_track_e2e_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let (out, png) = (tmp.join("tracked"), tmp.join("overlay.png"));
    let o = Command::new(ROBOPACK).arg("track").arg(&input).arg("-o").arg(&out).arg("--overlay").arg(&png).args(["--camera", "1", "--frame", "20"]).output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    println!("{stdout}");

    // Every input message is in the output, unchanged, at its log time.
    let before = Bag::open(&input).unwrap().messages().unwrap();
    let after = Bag::open(&out).unwrap().messages().unwrap();
    let (particles, rest): (Vec<_>, Vec<_>) = after.into_iter().partition(|m| m.topic == "/robopack/particles");
    assert_eq!(rest.len(), before.len());
    let key = |m: &rosbag2::RawMessage| (m.log_time_ns, m.topic.clone(), m.data.clone());
    let (a, b): (BTreeSet<_>, BTreeSet<_>) = (before.iter().map(key).collect(), rest.iter().map(key).collect());
    assert!(a == b, "the input's messages were not copied unchanged");
    let info = Bag::open(&out).unwrap().info().unwrap();
    assert_eq!(info.topic("/robopack/particles").unwrap().type_name, "sensor_msgs/msg/PointCloud2");

    // One cloud per camera frame set, stamped like the cameras, in order.
    let camera_stamps: BTreeSet<i64> =
        before.iter().filter(|m| m.topic == "/cam_0/aligned_depth_to_color/image_raw").map(|m| cdr::decode::<Image>(&m.data).unwrap().header.stamp.as_nanos()).collect();
    assert_eq!(camera_stamps.len(), 37);
    let clouds: Vec<PointCloud2> = particles.iter().map(|m| cdr::decode(&m.data).unwrap()).collect();
    let stamps: Vec<i64> = clouds.iter().map(|c| c.header.stamp.as_nanos()).collect();
    assert_eq!(stamps, camera_stamps.into_iter().collect::<Vec<_>>());
    // Written when the set completed: never before its stamp.
    assert!(particles.iter().zip(&stamps).all(|(m, s)| m.log_time_ns as i64 >= *s));
    for c in &clouds {
        assert_eq!(c.field_names(), ["x", "y", "z", "object"]);
        assert_eq!(c.header.frame_id, "panda_link0");
        let mut per: BTreeMap<u32, usize> = BTreeMap::new();
        let objects = c.read_column::<u32>("object").unwrap();
        objects.iter().for_each(|o| *per.entry(*o).or_default() += 1);
        // box_1 is one box, label 1: 20 points, object by object.
        assert_eq!(per, BTreeMap::from([(1, 20)]));
        assert!(objects.windows(2).all(|w| w[0] <= w[1]));
    }
    // The points move with the box over the episode.
    let (x0, x1) = (clouds[0].read_xyz().unwrap(), clouds.last().unwrap().read_xyz().unwrap());
    let moved = x0.iter().zip(&x1).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).fold(0.0f32, f32::max);
    assert!(moved > 0.01, "the tracked points hardly moved ({moved} m)");

    // The tracker's bag-replay bounds (tracker/tests/bag_replay.rs): mean 2 mm, p95 4 mm; the
    // box must have moved more than 10 mm for the numbers to mean anything.
    let (mean, p95, motion) = (number_after(&stdout, "mean"), number_after(&stdout, "p95"), number_after(&stdout, "largest true motion"));
    assert!(mean < 2.0 && p95 < 4.0, "mean {mean} mm, p95 {p95} mm");
    assert!(motion > 10.0, "largest true motion {motion} mm");
    assert_eq!(number_after(&stdout, "tracked"), 37.0);

    // 320 x 240 camera, drawn at twice its size.
    assert_eq!(png_size(&png), (640, 480));
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn bad_arguments_are_usage_errors() {
    let input = bag("box_pushing/box_pushing_box_1_seed0");
    let tmp = std::env::temp_dir().join(format!("robopack_track_e2e_usage_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let run = |args: &[&str]| Command::new(ROBOPACK).arg("track").arg(&input).arg("-o").arg(tmp.join("out")).args(args).output().unwrap();
    let o = run(&["--task", "stacking"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--task"), "{}", String::from_utf8_lossy(&o.stderr));
    let o = run(&["--camera", "7", "--overlay", "/dev/null"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!tmp.join("out").exists(), "a usage error must not leave an output bag");
}
