//! Reads bags recorded by ROS 2's own rosbag2 (../shared/data/rosbag2) and checks topics, types,
//! counts and duration against what those bags hold (their metadata.yaml, written by rosbag2).

use std::path::PathBuf;

use rosbag2::Bag;

fn shared_bag(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/rosbag2").join(name);
    assert!(p.exists(), "{} is missing (the shared/ folder sits beside the checkout)", p.display());
    p
}

#[test]
fn talker_bag_with_zstd_chunks() {
    let info = Bag::open(&shared_bag("talker")).unwrap().info().unwrap();
    // metadata.yaml: 20 messages over 4531096768 ns from 1585866235112411371.
    assert_eq!(info.message_count, 20);
    assert_eq!(info.start_ns, 1_585_866_235_112_411_371);
    assert_eq!(info.duration_ns(), 4_531_096_768);
    let topic = info.topic("/topic").unwrap();
    assert_eq!((topic.type_name.as_str(), topic.message_count), ("std_msgs/msg/String", 10));
    let rosout = info.topic("/rosout").unwrap();
    assert_eq!((rosout.type_name.as_str(), rosout.message_count), ("rcl_interfaces/msg/Log", 10));
    let events = info.topic("/parameter_events").unwrap();
    assert_eq!((events.type_name.as_str(), events.message_count), ("rcl_interfaces/msg/ParameterEvent", 0));
    assert_eq!(info.topics.len(), 3);
    assert!(info.report().contains("Topic: /topic            | Type: std_msgs/msg/String"), "{}", info.report());
}

#[test]
fn cdr_test_bag_from_its_mcap_file_alone() {
    // Opened as a single .mcap file: everything comes from the MCAP summary.
    let info = Bag::open(&shared_bag("cdr_test/cdr_test_0.mcap")).unwrap().info().unwrap();
    assert_eq!(info.message_count, 7);
    assert_eq!(info.start_ns, 1_586_406_456_763_032_325);
    assert_eq!(info.duration_ns(), 151_137_181);
    assert_eq!(info.topic("/test_topic").map(|t| (t.type_name.as_str(), t.message_count)), Some(("test_msgs/msg/BasicTypes", 3)));
    assert_eq!(info.topic("/array_topic").map(|t| (t.type_name.as_str(), t.message_count)), Some(("test_msgs/msg/Arrays", 4)));
}

#[test]
fn real_messages_decode_with_our_types() {
    let msgs = Bag::open(&shared_bag("talker")).unwrap().messages().unwrap();
    assert_eq!(msgs.len(), 20);
    assert!(msgs.windows(2).all(|w| w[0].log_time_ns <= w[1].log_time_ns));
    let strings: Vec<String> = msgs
        .iter()
        .filter(|m| m.topic == "/topic")
        .map(|m| msgs::cdr::decode::<msgs::std_msgs::String>(&m.data).unwrap().data)
        .collect();
    let expected: Vec<String> = (0..10).map(|i| format!("Hello, world! {i}")).collect();
    assert_eq!(strings, expected);
    let log = msgs.iter().find(|m| m.topic == "/rosout").unwrap();
    let log = msgs::cdr::decode::<msgs::rcl_interfaces::Log>(&log.data).unwrap();
    assert_eq!(log.level, msgs::rcl_interfaces::Log::INFO);
}

#[test]
fn missing_or_empty_bags_are_named_errors() {
    let e = Bag::open(&PathBuf::from("/nonexistent/bag")).err().unwrap().to_string();
    assert!(e.contains("/nonexistent/bag"), "{e}");
    let empty = std::env::temp_dir().join(format!("robopack_empty_bag_{}", std::process::id()));
    std::fs::create_dir_all(&empty).unwrap();
    let e = Bag::open(&empty).err().unwrap().to_string();
    assert!(e.contains("no .mcap file"), "{e}");
    std::fs::remove_dir_all(&empty).ok();
}
