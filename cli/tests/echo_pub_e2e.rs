//! `robopack echo` and `robopack pub` against each other as separate processes over DDS, the
//! one-line exit-2 errors for bad input, and the demo launch file end to end.

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const ROBOPACK: &str = env!("CARGO_BIN_EXE_robopack");

fn robopack(domain: u16, args: &[&str]) -> Command {
    let mut c = Command::new(ROBOPACK);
    c.args(args).env("ROS_DOMAIN_ID", domain.to_string()).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

/// Waits for the child, killing it after `limit`; returns its output and whether it was killed.
fn finish(mut child: std::process::Child, limit: Duration) -> (Output, bool) {
    let start = Instant::now();
    while child.try_wait().ok().flatten().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            return (child.wait_with_output().unwrap(), true);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    (child.wait_with_output().unwrap(), false)
}

/// The YAML documents of an echo, split at the `---` lines.
fn documents(stdout: &str) -> Vec<serde_yaml::Value> {
    stdout
        .split("\n---\n")
        .map(str::trim)
        .filter(|d| !d.is_empty() && *d != "---")
        .map(|d| serde_yaml::from_str(d.trim_end_matches("---")).unwrap())
        .collect()
}

#[test]
fn echo_prints_what_pub_sends() {
    let domain = 51;
    let echo = robopack(domain, &["echo", "/e2e/target", "--type", "geometry_msgs/msg/PoseStamped", "--count", "3"]).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let yaml = "{header: {frame_id: panda_link0}, pose: {position: {x: 0.25, y: -0.5}, orientation: {z: 1.0, w: 0.0}}}";
    let publisher = robopack(domain, &["pub", "/e2e/target", "geometry_msgs/msg/PoseStamped", yaml, "--rate", "10", "--times", "50", "-q"])
        .spawn()
        .unwrap();
    let (out, killed) = finish(echo, Duration::from_secs(30));
    let _ = finish(publisher, Duration::from_secs(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!killed && out.status.success(), "echo failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let docs = documents(&stdout);
    assert_eq!(docs.len(), 3, "{stdout}");
    for d in docs {
        assert_eq!(d["header"]["frame_id"].as_str(), Some("panda_link0"));
        assert_eq!(d["pose"]["position"]["x"].as_f64(), Some(0.25));
        assert_eq!(d["pose"]["position"]["y"].as_f64(), Some(-0.5));
        assert_eq!(d["pose"]["orientation"]["z"].as_f64(), Some(1.0));
    }
}

#[test]
fn echo_finds_the_type_by_discovery() {
    let domain = 52;
    let publisher = robopack(domain, &["pub", "/e2e/force", "std_msgs/msg/Float32MultiArray", "{data: [1.5, -2.0, 0, 0, 0, 0, 3.25]}", "--rate", "10", "-q"])
        .spawn()
        .unwrap();
    let echo = robopack(domain, &["echo", "/e2e/force", "--count", "1", "--wait-s", "20"]).spawn().unwrap();
    let (out, killed) = finish(echo, Duration::from_secs(30));
    let _ = finish(publisher, Duration::from_secs(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!killed && out.status.success(), "echo failed: {stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let docs = documents(&stdout);
    let data: Vec<f64> = docs[0]["data"].as_sequence().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(data, [1.5, -2.0, 0.0, 0.0, 0.0, 0.0, 3.25]);
}

/// Runs `robopack args...`, expecting exit code 2 and one line on stderr containing `needle`.
fn expect_usage_error(args: &[&str], needle: &str) {
    let out = robopack(59, args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{args:?}: not one line: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: {stderr}");
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    expect_usage_error(&["pub", "/x", "geometry_msgs/msg/Posestamped", "{}"], "unknown message type 'geometry_msgs/msg/Posestamped'");
    expect_usage_error(&["echo", "/x", "--type", "sensor_msgs/Imag"], "unknown message type");
    expect_usage_error(&["pub", "/x", "geometry_msgs/msg/Point", "{x: [1,"], "bad YAML");
    expect_usage_error(&["pub", "/x", "geometry_msgs/msg/PoseStamped", "{pose: {positon: {x: 1}}}"], "unknown field `positon`");
    expect_usage_error(&["pub", "/x", "geometry_msgs/msg/Point", "{x: far}"], "at 'x'");
    expect_usage_error(&["echo", "/x", "--type", "std_msgs/msg/String", "--qos", "sometimes"], "unknown QoS profile");
    expect_usage_error(&["pub", "/x y", "std_msgs/msg/String", "{data: a}"], "invalid ROS name");
}

#[test]
fn demo_launch_runs_the_graph_and_stops_cleanly() {
    let domain = 53;
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let out = std::env::temp_dir().join(format!("robopack_demo_bag_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let launch = robopack(domain, &["launch", "launch_scripts/sim_demo.launch.yaml"]).current_dir(root).env("ROBOPACK_DEMO_OUT", &out).spawn().unwrap();
    let (o, killed) = finish(launch, Duration::from_secs(60));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!killed && o.status.success(), "launch failed\n{stderr}");
    assert!(stderr.contains("required process recorder exited"), "{stderr}");
    // The recorder captured the world (cameras, bubbles, the robot pose moving toward the
    // command) and the graph on it (tracked particles, state estimates).
    let info = rosbag2::Bag::open(&out).unwrap().info().unwrap();
    for t in ["/cam_0/color/image_raw", "/bubble_1/flow", "/bubble_2/force", "/franka_robot_state_broadcaster/current_pose", "/sim/particles", "/robopack/particles", "/robopack/state_estimate"] {
        assert!(info.topic(t).is_some_and(|t| t.message_count > 5), "{t} missing or empty in the demo recording\n{stderr}");
    }
    assert_eq!(info.topic("/clock").map(|t| t.type_name.as_str()), Some("rosgraph_msgs/msg/Clock"), "/clock recorded with the wrong type");
    let poses: Vec<f64> = rosbag2::Bag::open(&out)
        .unwrap()
        .messages()
        .unwrap()
        .iter()
        .filter(|m| m.topic == "/franka_robot_state_broadcaster/current_pose")
        .map(|m| msgs::cdr::decode::<msgs::geometry_msgs::PoseStamped>(&m.data).unwrap().pose.position.x)
        .collect();
    let (first, last) = (poses[0], poses[poses.len() - 1]);
    assert!((last - 0.45).abs() < (first - 0.45).abs(), "the end effector did not move toward x = 0.45: {first} -> {last}");
    let _ = std::fs::remove_dir_all(&out);
}
