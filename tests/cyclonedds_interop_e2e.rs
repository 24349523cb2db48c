//! Interop with a real ROS 2 DDS implementation: a Python Cyclone DDS peer (PyPI `cyclonedds`)
//! declares the ROS 2 types with their DDS names. Cyclone matches on topic and type name, so
//! these tests fail if our type names are wrong, and compare every decoded value with the fixture.

use std::time::Duration;

use robopack_tests::{command, python, wait_with_deadline, workspace_root, Fixture};

fn fixture_file(tag: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("robopack_fixture_{tag}_{}.json", std::process::id()));
    std::fs::write(&path, serde_json::to_string(&Fixture::standard()).unwrap()).unwrap();
    path
}

fn peer() -> std::path::PathBuf {
    workspace_root().join("tests/python/cyclone_peer.py")
}

#[test]
fn cyclone_reader_decodes_our_messages() {
    let domain = 43;
    let fixture = fixture_file("read");
    let reader = command(python(), domain)
        .arg(peer())
        .args(["read", fixture.to_str().unwrap(), "--domain", &domain.to_string(), "--timeout-s", "40"])
        .spawn()
        .expect("starting the Cyclone reader");
    std::thread::sleep(Duration::from_millis(500));
    let publisher = command(env!("CARGO_BIN_EXE_dds_probe"), domain)
        .args(["publish", "--ros-args", "-p", "times:=300", "-p", "rate_hz:=10.0"])
        .spawn()
        .expect("starting our publisher");
    let (out, killed) = wait_with_deadline(reader, Duration::from_secs(50));
    let _ = wait_with_deadline(publisher, Duration::from_secs(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!killed && out.status.success(), "Cyclone reader got nothing or failed\n{stdout}\n{stderr}");

    let got: serde_json::Value = serde_json::from_str(stdout.trim()).expect("reader prints JSON");
    let f = Fixture::standard();
    let points: Vec<(f32, f32, f32, u32)> = f.points.clone();
    for key in ["particles", "estimate"] {
        let h = &got[key]["header"];
        assert_eq!(h["sec"], f.stamp_sec, "{key}");
        assert_eq!(h["nanosec"], f.stamp_nanosec, "{key}");
        assert_eq!(h["frame_id"], f.frame_id.as_str(), "{key}");
        let decoded: Vec<(f32, f32, f32, u32)> = got[key]["points"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap() as f32, p[1].as_f64().unwrap() as f32, p[2].as_f64().unwrap() as f32, p[3].as_u64().unwrap() as u32))
            .collect();
        assert_eq!(decoded, points, "{key} points");
    }
    assert_eq!(got["estimate"]["step"], f.step);
    assert_eq!(got["estimate"]["physics_dim"], f.physics_dim);
    let physics: Vec<f32> = got["estimate"]["physics"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
    assert_eq!(physics, f.physics);
    std::fs::remove_file(fixture).ok();
}

#[test]
fn we_receive_from_a_cyclone_writer() {
    let domain = 44;
    let fixture = fixture_file("write");
    let receiver = command(env!("CARGO_BIN_EXE_dds_probe"), domain)
        .args(["receive", "--ros-args", "-p", "timeout_s:=40.0"])
        .spawn()
        .expect("starting our receiver");
    let writer = command(python(), domain)
        .arg(peer())
        .args(["write", fixture.to_str().unwrap(), "--domain", &domain.to_string(), "--times", "400", "--rate", "10"])
        .spawn()
        .expect("starting the Cyclone writer");
    let (out, killed) = wait_with_deadline(receiver, Duration::from_secs(50));
    let (w, _) = wait_with_deadline(writer, Duration::from_secs(1));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        !killed && out.status.success(),
        "our receiver failed\n{stdout}\n{}\nwriter: {}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&w.stderr)
    );
    assert!(stdout.contains("received state estimate: step 17"), "{stdout}");
    std::fs::remove_file(fixture).ok();
}
