//! Benchmark of the tactile encoder (a bench binary; `cargo bench -p tactile_encoder`).
//!
//! Replays the bubble topics of a committed bag through the node's core with the committed
//! box-pushing autoencoder, doing what the node does per message: CDR-decode it, hand it to the
//! core, and CDR-encode each finished `/robopack/tactile` cloud. Reports
//! - per-frame latency: the time from the arrival of the message that completes a two-bubble
//!   frame to its encoded cloud (median, 95th percentile);
//! - sustained rate: two-bubble frames per second of processing when every message of the bag
//!   arrives back to back (the sensors send 30 frames/s per bubble).

use std::path::Path;
use std::time::Instant;

use msgs::cdr;
use msgs::topics;
use robopack_model::tactile_ae::TactileEncoder;
use rosbag2::Bag;
use tactile_encoder::config::TactileEncoderConfig;
use tactile_encoder::core::{CoreConfig, EncoderCore};

fn main() {
    tch::set_num_threads(1);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bag = root.join("bags/box_pushing/box_pushing_box_1_seed0");
    let msgs = Bag::open(&bag).and_then(|b| b.messages()).expect("reading the bag");
    let wanted: Vec<String> = topics::BUBBLES
        .iter()
        .flat_map(|&b| [topics::bubble_depth(b).name.to_string(), topics::bubble_depth_info(b).name.to_string(), topics::bubble_flow(b).name.to_string(), topics::bubble_force(b).name.to_string()])
        .chain([topics::TF_STATIC.name.to_string(), topics::CURRENT_POSE.name.to_string()])
        .collect();
    let stream: Vec<_> = msgs.iter().filter(|m| wanted.contains(&m.topic)).collect();
    let runs = 5;
    let mut latencies_us = Vec::new();
    let mut rates = Vec::new();
    let mut frames_per_run = 0;
    for run in 0..runs {
        let encoder = TactileEncoder::load(&root.join("model/checkpoints/tactile/box_pushing"), tch::Device::Cpu).expect("loading the checkpoint");
        let mut core = EncoderCore::new(CoreConfig::from_params(&TactileEncoderConfig::default()), encoder);
        let mut frames = 0usize;
        let mut bytes = 0usize;
        let start = Instant::now();
        for m in &stream {
            let t0 = Instant::now();
            let out = handle(&mut core, &m.topic, &m.data);
            let n = out.len();
            for c in out {
                bytes += cdr::encode(&c).expect("encoding a cloud").len();
            }
            if n > 0 {
                frames += n;
                if run > 0 {
                    latencies_us.push(t0.elapsed().as_secs_f64() * 1e6 / n as f64);
                }
            }
        }
        let secs = start.elapsed().as_secs_f64();
        if run > 0 {
            rates.push(frames as f64 / secs);
        }
        frames_per_run = frames;
        assert!(bytes > 0);
    }
    latencies_us.sort_by(f64::total_cmp);
    rates.sort_by(f64::total_cmp);
    let median = latencies_us[latencies_us.len() / 2];
    let p95 = latencies_us[(latencies_us.len() as f64 * 0.95) as usize];
    let rate = rates[rates.len() / 2];
    println!("tactile_encoder core, {} ({} two-bubble frames per run, {} timed runs, 1 libtorch thread)", bag.display(), frames_per_run, runs - 1);
    println!("  per-frame latency: median {median:.1} us, p95 {p95:.1} us");
    println!("  sustained rate: median {rate:.0} two-bubble frames/s ({:.0}x the sensors' 30 Hz)", rate / 30.0);
}

fn handle<E: tactile_encoder::core::SignalEncoder>(core: &mut EncoderCore<E>, topic: &str, data: &[u8]) -> Vec<msgs::sensor_msgs::PointCloud2> {
    let bubble = |prefix: &str| topics::BUBBLES.iter().copied().find(|&b| topic == prefix.replace("{}", &b.to_string()));
    let frames = if let Some(b) = bubble("/bubble_{}/depth/image_rect_raw") {
        core.on_depth(b, cdr::decode(data).expect("depth")).expect("depth frame")
    } else if let Some(b) = bubble("/bubble_{}/flow") {
        core.on_flow(b, cdr::decode(data).expect("flow")).expect("flow frame")
    } else if let Some(b) = bubble("/bubble_{}/depth/camera_info") {
        core.on_camera_info(b, &cdr::decode(data).expect("info")).expect("camera_info");
        Vec::new()
    } else if let Some(b) = bubble("/bubble_{}/force") {
        core.on_force(b, &cdr::decode(data).expect("force")).expect("force");
        Vec::new()
    } else if topic == topics::TF_STATIC.name.as_ref() {
        core.on_tf_static(&cdr::decode(data).expect("tf")).expect("tf_static");
        Vec::new()
    } else {
        core.on_pose(&cdr::decode(data).expect("pose"), topic).expect("pose")
    };
    frames.iter().map(|f| f.to_cloud().expect("cloud")).collect()
}
