//! Bags written by the project are read and fully decoded by the Python peers `rosbags` and
//! `mcap-ros2-support`: every message of every topic, compared field by field with what we wrote.

use std::path::Path;

use msgs::qos;
use msgs::registry;
use robopack_tests::{python, sample_messages_yaml, workspace_root, Fixture};
use rosbag2::{BagWriter, WriterOptions};

/// Compares a Python-decoded value with ours: same structure, numbers equal to f32 precision
/// (float32 fields reach Python as the exact double of the float, and us as its shortest text).
fn same(ours: &serde_json::Value, theirs: &serde_json::Value, path: &str) -> Result<(), String> {
    use serde_json::Value::*;
    match (ours, theirs) {
        (Object(a), Object(b)) => {
            for (k, v) in a {
                let w = b.get(k).ok_or_else(|| format!("{path}.{k}: missing in the Python decode"))?;
                same(v, w, &format!("{path}.{k}"))?;
            }
            if a.len() != b.len() {
                return Err(format!("{path}: fields {:?} vs {:?}", a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>()));
            }
            Ok(())
        }
        (Array(a), Array(b)) if a.len() == b.len() => a.iter().zip(b).enumerate().try_for_each(|(i, (v, w))| same(v, w, &format!("{path}[{i}]"))),
        (Number(a), Number(b)) => {
            let (x, y) = (a.as_f64().unwrap_or(f64::NAN), b.as_f64().unwrap_or(f64::NAN));
            if (x - y).abs() <= 1e-6 * x.abs().max(1.0) {
                Ok(())
            } else {
                Err(format!("{path}: {x} vs {y}"))
            }
        }
        (Bool(a), Number(b)) | (Number(b), Bool(a)) if b.as_u64() == Some(*a as u64) => Ok(()),
        (a, b) if a == b => Ok(()),
        (a, b) => Err(format!("{path}: {a} vs {b}")),
    }
}

#[test]
fn python_readers_decode_every_message_we_write() {
    let dir = std::env::temp_dir().join(format!("robopack_readers_bag_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
    println!("bag: {}", dir.display());
    let samples = sample_messages_yaml();
    let mut expected = serde_json::Map::new();
    for (i, (topic, type_name, yaml)) in samples.iter().enumerate() {
        let payload = registry::yaml_to_cdr(type_name, yaml).unwrap();
        w.add_topic(topic, type_name, &qos::RELIABLE).unwrap();
        // Two messages per topic, interleaved, at 10 ms spacing.
        for k in 0..2u64 {
            w.write_raw(topic, 1_734_000_000_000_000_000 + (k * 100 + i as u64) * 10_000_000, &payload).unwrap();
        }
        let v: serde_json::Value = serde_json::to_value(registry::cdr_to_yaml(type_name, &payload).unwrap()).unwrap();
        expected.insert(topic.to_string(), serde_json::Value::Array(vec![v.clone(), v]));
    }
    // And a realistic particle cloud with binary float columns.
    let cloud = Fixture::standard().particles();
    w.write("/robopack/particles", &qos::RELIABLE, 1_734_000_100_000_000_000, &cloud).unwrap();
    expected.insert("/robopack/particles".into(), serde_json::json!([serde_json::to_value(msgs::yaml::to_value(&cloud).unwrap()).unwrap()]));
    let info = w.finish().unwrap();
    assert_eq!(info.message_count, 2 * samples.len() as u64 + 1);

    let out = std::process::Command::new(python())
        .arg(workspace_root().join("tests/python/read_bag.py"))
        .arg(&dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "read_bag.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for reader in ["rosbags", "mcap_ros2"] {
        let decoded = got[reader].as_object().unwrap();
        assert_eq!(decoded.len(), expected.len(), "{reader}: topics {:?}", decoded.keys().collect::<Vec<_>>());
        for (topic, msgs) in &expected {
            let theirs = decoded.get(topic).unwrap_or_else(|| panic!("{reader}: no {topic}"));
            if let Err(e) = same(msgs, theirs, &format!("{reader} {topic}")) {
                panic!("{e}");
            }
        }
    }
    // The schema names are the ROS type names.
    assert_eq!(got["types"]["/robopack/particles"], "sensor_msgs/msg/PointCloud2");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_same_input_gives_the_same_bag_bytes() {
    // The same directory name both times: the file name is part of the bag's metadata.
    let write = || {
        let dir = std::env::temp_dir().join(format!("robopack_det_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut w = BagWriter::create(&dir, WriterOptions::default()).unwrap();
        for (i, (topic, type_name, yaml)) in sample_messages_yaml().iter().enumerate() {
            w.add_topic(topic, type_name, &qos::SENSOR_DATA).unwrap();
            w.write_raw(topic, 1_000 + i as u64, &registry::yaml_to_cdr(type_name, yaml).unwrap()).unwrap();
        }
        w.finish().unwrap();
        let file = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).find(|p| p.extension().is_some_and(|e| e == "mcap")).unwrap();
        let bytes = std::fs::read(Path::new(&file)).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        bytes
    };
    let (a, b) = (write(), write());
    assert!(a == b, "two writes of the same input differ ({} and {} bytes)", a.len(), b.len());
}

#[test]
fn python_readers_decode_the_committed_sim_bags_exactly() {
    let mut bags = Vec::new();
    for (task, count) in [("box_pushing", 4), ("dense_packing", 2)] {
        let dir = workspace_root().join("bags").join(task);
        let mut found: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).filter(|p| p.is_dir()).collect();
        assert_eq!(found.len(), count, "bags in {}", dir.display());
        found.sort();
        bags.extend(found);
    }
    for bag in bags {
        let ours = rosbag2::Bag::open(&bag).unwrap().info().unwrap();
        let out = std::process::Command::new(python()).arg(workspace_root().join("tests/python/read_bag.py")).arg("--summary").arg(&bag).output().unwrap();
        assert!(out.status.success(), "{}: {}", bag.display(), String::from_utf8_lossy(&out.stderr));
        let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        for t in ours.topics.iter().filter(|t| t.message_count > 0) {
            let g = &got[&t.name];
            // Every message decoded by both readers, and rosbags re-encodes each to the stored bytes.
            for key in ["rosbags", "rosbags_exact", "mcap_ros2"] {
                assert_eq!(g[key].as_u64(), Some(t.message_count), "{} {}: {key}", bag.display(), t.name);
            }
            assert_eq!(g["type"].as_str(), Some(t.type_name.as_str()));
        }
        assert!(ours.topics.len() >= 30, "{}: {} topics", bag.display(), ours.topics.len());
    }
}
