//! A recorded bag played (`robopack bag play`) through the `tactile_encoder` process over DDS:
//! the clouds it publishes have the documented fields, 40 points, the bubbles' stamps, and the
//! same particles, signals and codes the core computes in-process from the same messages.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use msgs::sensor_msgs::PointCloud2;
use msgs::{cdr, topics};
use node_runtime::{RosArgs, RosNode};
use robopack_model::tactile_ae::TactileEncoder;
use robopack_tests::{command, wait_with_deadline};
use rosbag2::Bag;
use tactile_encoder::config::TactileEncoderConfig;
use tactile_encoder::core::{CoreConfig, EncoderCore, TactileFrame};

const NODE: &str = env!("CARGO_BIN_EXE_tactile_encoder");
const DOMAIN: u16 = 61;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn robopack() -> PathBuf {
    let p = Path::new(NODE).with_file_name("robopack");
    assert!(p.exists(), "{} is missing: run the tests with `cargo build --workspace --bins` first (launch_scripts/test.sh does)", p.display());
    p
}

fn bubble_topics() -> Vec<String> {
    let mut t: Vec<String> = topics::BUBBLES
        .iter()
        .flat_map(|&b| [topics::bubble_depth(b).name.to_string(), topics::bubble_depth_info(b).name.to_string(), topics::bubble_flow(b).name.to_string(), topics::bubble_force(b).name.to_string()])
        .collect();
    t.push(topics::TF_STATIC.name.to_string());
    t.push(topics::CURRENT_POSE.name.to_string());
    t
}

/// The core over the bag's messages in log order, as the node would see them.
fn core_frames(bag: &Path, checkpoint: &Path) -> (Vec<TactileFrame>, usize) {
    let encoder = TactileEncoder::load(checkpoint, tch::Device::Cpu).unwrap();
    let mut core = EncoderCore::new(CoreConfig::from_params(&TactileEncoderConfig::default()), encoder);
    let msgs = Bag::open(bag).unwrap().messages().unwrap();
    let mut frames = Vec::new();
    let mut depth_frames = 0;
    for m in &msgs {
        let bubble = |suffix: &str| topics::BUBBLES.iter().copied().find(|b| m.topic == format!("/bubble_{b}/{suffix}"));
        if let Some(b) = bubble("depth/image_rect_raw") {
            depth_frames += usize::from(b == 1);
            frames.extend(core.on_depth(b, cdr::decode(&m.data).unwrap()).unwrap());
        } else if let Some(b) = bubble("flow") {
            frames.extend(core.on_flow(b, cdr::decode(&m.data).unwrap()).unwrap());
        } else if let Some(b) = bubble("depth/camera_info") {
            core.on_camera_info(b, &cdr::decode(&m.data).unwrap()).unwrap();
        } else if let Some(b) = bubble("force") {
            core.on_force(b, &cdr::decode(&m.data).unwrap()).unwrap();
        } else if m.topic == topics::TF_STATIC.name.as_ref() {
            core.on_tf_static(&cdr::decode(&m.data).unwrap()).unwrap();
        } else if m.topic == topics::CURRENT_POSE.name.as_ref() {
            frames.extend(core.on_pose(&cdr::decode(&m.data).unwrap(), &m.topic).unwrap());
        }
    }
    (frames, depth_frames)
}

#[test]
fn a_played_bag_comes_out_of_the_node_as_the_core_computes_it() {
    let bag = root().join("bags/box_pushing/box_pushing_box_1_seed0");
    let checkpoint = root().join("model/checkpoints/tactile/box_pushing");
    let (expected, depth_frames) = core_frames(&bag, &checkpoint);
    // In-process: one two-bubble frame per bubble frame of the bag, at the bubbles' stamps.
    assert_eq!(expected.len(), depth_frames);
    assert!(expected.iter().all(|f| f.points.len() == 40 && f.frame_id == "panda_link0"));
    assert!(expected.windows(2).all(|w| w[0].stamp.as_nanos() < w[1].stamp.as_nanos()));

    let mut node = command(NODE, DOMAIN)
        .args(["--ros-args", "-p", &format!("checkpoint:={}", checkpoint.display()), "-p", "status_period_s:=2.0"])
        .spawn()
        .expect("starting tactile_encoder");
    // Wait for the node to be up (its first log line) before playing.
    let stderr = node.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let log_reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("encoding tactile frames") {
                let _ = tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });
    let up = rx.recv_timeout(Duration::from_secs(60)).is_ok();

    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let received: Vec<PointCloud2> = runtime.block_on(async {
        let mut listener = RosNode::with_domain("tactile_e2e_listener", &RosArgs::default(), DOMAIN).unwrap();
        let sub = listener.subscription(&topics::TACTILE).unwrap();
        let mut play = robopack().to_path_buf();
        play.set_file_name("robopack");
        let mut topics_arg = vec!["bag".to_string(), "play".into(), bag.display().to_string(), "--delay-s".into(), "2".into(), "--topics".into()];
        topics_arg.extend(bubble_topics());
        let player = command(&play, DOMAIN).args(&topics_arg).spawn().expect("starting bag play");
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(40);
        let mut last = Instant::now();
        while Instant::now() < deadline && up {
            match tokio::time::timeout(Duration::from_millis(200), sub.async_take()).await {
                Ok(Ok((c, _))) => {
                    got.push(c);
                    last = Instant::now();
                }
                Ok(Err(e)) => panic!("bad cloud from the node: {e:?}"),
                // Done once the stream has been quiet for 2 s after it started.
                Err(_) if !got.is_empty() && last.elapsed() > Duration::from_secs(2) => break,
                Err(_) => {}
            }
        }
        let (out, _) = wait_with_deadline(player, Duration::from_secs(5));
        assert!(out.status.success() || !got.is_empty(), "bag play failed: {}", String::from_utf8_lossy(&out.stderr));
        got
    });
    let _ = node.kill();
    let _ = node.wait();
    let log = log_reader.join().unwrap_or_default();
    assert!(up, "the node did not start:\n{log}");

    // Best-effort QoS on loopback may lose a few; most must arrive.
    assert!(received.len() * 10 >= expected.len() * 9, "received {} of {} clouds\n{log}", received.len(), expected.len());
    let fields = ["x", "y", "z", "sensor", "q_x", "q_y", "Q_x", "Q_y", "Q_norm", "z0", "z1", "z2", "z3", "z4"];
    for c in &received {
        assert_eq!(c.field_names(), fields);
        assert_eq!(c.len(), 40);
        assert_eq!(c.header.frame_id, "panda_link0");
        let want = expected.iter().find(|f| f.stamp == c.header.stamp).unwrap_or_else(|| panic!("cloud at {:?} matches no bubble frame", c.header.stamp));
        let col = |name: &str| c.read_column::<f32>(name).unwrap();
        assert_eq!(c.read_column::<u32>("sensor").unwrap(), want.points.iter().map(|p| p.sensor).collect::<Vec<_>>());
        // Positions use the end-effector pose of the frame's stamp; should that pose be lost
        // (best effort), the node interpolates its neighbours 17 ms either side: within 0.1 mm.
        for (k, name) in ["x", "y", "z"].iter().enumerate() {
            for (g, p) in col(name).iter().zip(&want.points) {
                assert!((g - p.position[k]).abs() < 1e-4, "{name} at {:?}: {g} vs {}", c.header.stamp, p.position[k]);
            }
        }
        for (k, name) in ["q_x", "q_y", "Q_x", "Q_y", "Q_norm"].iter().enumerate() {
            assert_eq!(col(name), want.points.iter().map(|p| p.signal[k]).collect::<Vec<_>>(), "{name}");
        }
        for k in 0..5 {
            let got = col(&format!("z{k}"));
            for (g, p) in got.iter().zip(&want.points) {
                assert!((g - p.code[k]).abs() < 1e-6, "z{k}: {g} vs {}", p.code[k]);
            }
        }
    }
    // The push shows in the codes: not every frame encodes the same.
    let first = &expected[0].points[0].code;
    assert!(expected.iter().any(|f| f.points[0].code.iter().zip(first).any(|(a, b)| (a - b).abs() > 1e-3)));
    println!("{} of {} clouds received, all equal to the core's output", received.len(), expected.len());
}
