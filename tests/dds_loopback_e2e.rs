//! Separate processes on loopback, each set up like a node (`run_node`, ROS arguments):
//! a PointCloud2 and a StateEstimate cross processes intact, under a remapped topic name; the
//! receiver's log record reaches `/rosout`; `/clock` drives `use_sim_time`; and a bad parameter
//! stops a node at start-up with exit code 2 and the key named.

use std::time::Duration;

use robopack_tests::{command, wait_with_deadline};

const PROBE: &str = env!("CARGO_BIN_EXE_dds_probe");

/// The `robopack` CLI, which `cargo test --workspace` builds into the same target directory.
fn robopack() -> std::path::PathBuf {
    let p = std::path::Path::new(PROBE).with_file_name("robopack");
    assert!(p.exists(), "{} is missing: run the tests with `cargo test --workspace`", p.display());
    p
}

#[test]
fn pointcloud_and_state_estimate_cross_processes_under_a_remap() {
    let domain = 41;
    let remap = "/robopack/particles:=/e2e/particles";
    let rosout = command(robopack(), domain)
        .args(["echo", "/rosout", "--type", "rcl_interfaces/msg/Log", "--count", "20", "--qos", "reliable"])
        .spawn()
        .expect("starting the rosout monitor");
    let receiver = command(PROBE, domain)
        .args(["receive", "--ros-args", "-p", "timeout_s:=30", "-r", remap, "-r", "__node:=e2e_receiver"])
        .spawn()
        .expect("starting the receiver");
    std::thread::sleep(Duration::from_millis(300));
    let publisher = command(PROBE, domain)
        .args(["publish", "--ros-args", "-p", "times:=100", "-p", "rate_hz:=10.0", "-r", remap])
        .spawn()
        .expect("starting the publisher");
    let (out, killed) = wait_with_deadline(receiver, Duration::from_secs(40));
    // The publisher would go on for 10 s; once the receiver has its answer it is stopped.
    let (pub_out, _) = wait_with_deadline(publisher, Duration::from_secs(1));
    let (rosout_out, _) = wait_with_deadline(rosout, Duration::from_secs(2));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!killed, "receiver hung\n{stdout}\n{stderr}");
    assert!(out.status.success(), "receiver failed\n{stdout}\n{stderr}\npublisher: {}", String::from_utf8_lossy(&pub_out.stderr));
    assert!(stdout.contains("received particles: 40 points"), "{stdout}");
    assert!(stdout.contains("received state estimate: step 17, 32 physics values"), "{stdout}");

    // The same line went to /rosout as an INFO (20) record named after the remapped node.
    let logs = String::from_utf8_lossy(&rosout_out.stdout);
    let record = logs
        .split("---\n")
        .filter_map(|d| serde_yaml::from_str::<serde_yaml::Value>(d).ok())
        .find(|d| d["msg"].as_str().is_some_and(|m| m.contains("received particles: 40 points")));
    let record = record.unwrap_or_else(|| panic!("no rosout record of the receiver in:\n{logs}"));
    assert_eq!(record["name"].as_str(), Some("e2e_receiver"));
    assert_eq!(record["level"].as_u64(), Some(20));
}

#[test]
fn clock_messages_drive_use_sim_time() {
    let domain = 42;
    let clock = command(robopack(), domain)
        .args(["pub", "/clock", "rosgraph_msgs/msg/Clock", "{clock: {sec: 42, nanosec: 500}}", "--qos", "clock", "--rate", "20", "-q"])
        .spawn()
        .expect("starting the clock publisher");
    let probe = command(PROBE, domain)
        .args(["clock", "--ros-args", "-p", "use_sim_time:=true", "-p", "timeout_s:=20.0"])
        .spawn()
        .expect("starting the probe");
    let (out, killed) = wait_with_deadline(probe, Duration::from_secs(30));
    let _ = wait_with_deadline(clock, Duration::from_secs(0));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(!killed && out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    // The node's clock is the /clock value, not the wall clock.
    assert_eq!(stdout.trim(), "sim time: 42.000000500");
}

#[test]
fn bad_parameters_stop_the_node_with_exit_code_2() {
    let run = |args: &[&str]| {
        let out = command(PROBE, 49).args(args).output().unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
    };
    let (code, err) = run(&["publish", "--ros-args", "-p", "rate_hz:=-3.0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("rate_hz must be a positive number"), "{err}");
    let (code, err) = run(&["publish", "--ros-args", "-p", "tims:=3"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("unknown field `tims`"), "{err}");
    let (code, err) = run(&["publish", "--ros-args", "-p", "times:=many"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("parameter 'times'"), "{err}");
    let (code, err) = run(&["publish", "--ros-args", "--params-file", "/nonexistent/p.yaml"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("/nonexistent/p.yaml"), "{err}");
}
