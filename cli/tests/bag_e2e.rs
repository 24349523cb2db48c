//! `robopack bag play` into `robopack bag record`, two processes over DDS: every message arrives
//! byte for byte, the recorded timing follows the bag's, and `/clock` carries the bag time.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use msgs::geometry_msgs::Vector3;
use msgs::robopack_msgs::{ActionStep, ExecutedAction};
use msgs::sensor_msgs::Image;
use msgs::std_msgs::Header;
use msgs::{cdr, topics};
use rosbag2::{Bag, BagWriter, WriterOptions};

const ROBOPACK: &str = env!("CARGO_BIN_EXE_robopack");
const T0: u64 = 1_734_000_000_000_000_000;

fn robopack(domain: u16, args: &[&str]) -> Command {
    let mut c = Command::new(ROBOPACK);
    c.args(args).env("ROS_DOMAIN_ID", domain.to_string()).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

fn temp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("robopack_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// 20 executed actions 50 ms apart and 5 camera frames (320x240 rgb8, 230 kB) 200 ms apart.
fn source_bag(dir: &Path) {
    let mut w = BagWriter::create(dir, WriterOptions::default()).unwrap();
    for i in 0..20u32 {
        let a = ExecutedAction {
            header: Header { frame_id: "panda_link0".into(), ..Default::default() },
            step: i,
            executed: ActionStep { displacement_m: Vector3 { x: 0.001 * i as f64, y: -0.002, z: 0.0 }, yaw_change_rad: 0.01 },
            commanded: ActionStep::default(),
        };
        w.write(&topics::ACTION.name, &topics::ACTION.qos, T0 + i as u64 * 50_000_000, &a).unwrap();
    }
    let cam = topics::camera_color(0);
    for i in 0..5u64 {
        let img = Image {
            header: Header { frame_id: "cam_0".into(), ..Default::default() },
            height: 240,
            width: 320,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 960,
            data: (0..240 * 960).map(|k| ((k as u64 * 7 + i) % 251) as u8).collect(),
        };
        w.write(&cam.name, &cam.qos, T0 + 25_000_000 + i * 200_000_000, &img).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn play_into_record_keeps_every_byte_and_the_timing() {
    let domain = 55;
    let (src, out) = (temp("play_src"), temp("record_out"));
    source_bag(&src);
    let mut record = robopack(
        domain,
        &["bag", "record", "-o", out.to_str().unwrap(), "/robopack/action", "/cam_0/color/image_raw", "/clock", "--duration-s", "9"],
    )
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let play = robopack(domain, &["bag", "play", src.to_str().unwrap(), "--clock", "20", "--delay-s", "2.5"]).output().unwrap();
    assert!(play.status.success(), "play failed: {}", String::from_utf8_lossy(&play.stderr));
    let start = Instant::now();
    let rec = loop {
        if let Some(status) = record.try_wait().unwrap() {
            break status;
        }
        assert!(start.elapsed() < Duration::from_secs(20), "record did not stop after its duration");
        std::thread::sleep(Duration::from_millis(100));
    };
    let rec_out = record.wait_with_output().unwrap();
    assert!(rec.success(), "record failed: {}", String::from_utf8_lossy(&rec_out.stderr));

    let original = Bag::open(&src).unwrap().messages().unwrap();
    let recorded = Bag::open(&out).unwrap().messages().unwrap();
    for topic in ["/robopack/action", "/cam_0/color/image_raw"] {
        let a: Vec<_> = original.iter().filter(|m| m.topic == topic).collect();
        let b: Vec<_> = recorded.iter().filter(|m| m.topic == topic).collect();
        assert_eq!(a.len(), b.len(), "{topic}: {} played, {} recorded\n{}", a.len(), b.len(), String::from_utf8_lossy(&rec_out.stderr));
        for (x, y) in a.iter().zip(&b) {
            assert!(x.data == y.data, "{topic}: a payload changed on the way");
        }
    }
    // Timing: the 19 gaps between actions were 50 ms in the bag; received gaps stay within 25 ms.
    let times: Vec<u64> = recorded.iter().filter(|m| m.topic == "/robopack/action").map(|m| m.log_time_ns).collect();
    for w in times.windows(2) {
        let gap_ms = (w[1] - w[0]) as f64 / 1e6;
        assert!((gap_ms - 50.0).abs() < 25.0, "gap of {gap_ms:.1} ms where the bag has 50 ms: {times:?}");
    }
    // /clock carried the bag's time: within the bag's span and non-decreasing.
    let clocks: Vec<i64> = recorded
        .iter()
        .filter(|m| m.topic == "/clock")
        .map(|m| cdr::decode::<msgs::rosgraph_msgs::Clock>(&m.data).unwrap().clock.as_nanos())
        .collect();
    assert!(clocks.len() >= 10, "only {} /clock messages", clocks.len());
    assert!(clocks.windows(2).all(|w| w[0] <= w[1]));
    assert!(clocks.iter().all(|&c| c as u64 >= T0 && (c as u64) <= T0 + 1_000_000_000), "{clocks:?}");

    // And `bag info` reports the recording.
    let info = robopack(domain, &["bag", "info", out.to_str().unwrap()]).output().unwrap();
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(text.contains("Type: robopack_msgs/msg/ExecutedAction") && text.contains("Count: 20"), "{text}");
    let _ = std::fs::remove_dir_all(&src);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bag_info_reads_a_real_rosbag2_bag() {
    let bag = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/rosbag2/talker");
    let out = robopack(0, &["bag", "info", bag]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("Duration:          4.531096768s"), "{text}");
    assert!(text.contains("Messages:          20"), "{text}");
    assert!(text.contains("Topic: /topic            | Type: std_msgs/msg/String               | Count: 10"), "{text}");
}

#[test]
fn bag_usage_errors_exit_2() {
    let out = robopack(0, &["bag", "record", "-o", "/tmp/x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--all"));
    let out = robopack(0, &["bag", "play", "/nonexistent"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
