//! Two processes on loopback: one publishes a PointCloud2 and a StateEstimate, the other receives
//! both over DDS and checks every value against the shared fixture.

use std::time::Duration;

use robopack_tests::{command, wait_with_deadline};

#[test]
fn pointcloud_and_state_estimate_cross_processes() {
    let domain = 41;
    let probe = env!("CARGO_BIN_EXE_dds_probe");
    let receiver = command(probe, domain).args(["receive", "--timeout-s", "30"]).spawn().expect("starting the receiver");
    std::thread::sleep(Duration::from_millis(300));
    let publisher = command(probe, domain).args(["publish", "--times", "100", "--rate", "10"]).spawn().expect("starting the publisher");
    let (out, killed) = wait_with_deadline(receiver, Duration::from_secs(40));
    // The publisher would go on for 10 s; once the receiver has its answer it is stopped.
    let (pub_out, _) = wait_with_deadline(publisher, Duration::from_secs(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!killed, "receiver hung\n{stdout}\n{stderr}");
    assert!(out.status.success(), "receiver failed\n{stdout}\n{stderr}\npublisher: {}", String::from_utf8_lossy(&pub_out.stderr));
    assert!(stdout.contains("received particles: 40 points"), "{stdout}");
    assert!(stdout.contains("received state estimate: step 17, 32 physics values"), "{stdout}");
}
