//! A recorded bag played (`robopack bag play`) through the `point_tracker` process over DDS: the
//! clouds it publishes have the documented fields, 20 points per object, the cameras' stamps,
//! and the particles the core computes in-process from the same messages.
//!
//! Tracking is stateful, so a camera message lost on the way (best-effort camera QoS) changes
//! every later frame a little. The node logs each frame set it tracked without an expected
//! camera, or did not track; up to the first such set (or the first frame set that never came
//! out) the clouds must equal the core's exactly, and after it they must stay within 3 mm (both
//! follow the same box; the tracker's own error on this bag is under 1 mm).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use msgs::sensor_msgs::PointCloud2;
use msgs::topics;
use node_runtime::{RosArgs, RosNode};
use point_tracker::config::PointTrackerConfig;
use point_tracker::core::{CoreConfig, ParticleFrame, TrackerCore};
use robopack_tests::{command, wait_with_deadline};
use rosbag2::Bag;

const NODE: &str = env!("CARGO_BIN_EXE_point_tracker");
const DOMAIN: u16 = 63;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

fn robopack() -> PathBuf {
    let p = Path::new(NODE).with_file_name("robopack");
    assert!(p.exists(), "{} is missing: build it first (`cargo build -p robopack_cli --bins`; launch_scripts/test.sh builds every binary)", p.display());
    p
}

fn camera_topics() -> Vec<String> {
    let mut t: Vec<String> = (0..topics::NUM_CAMERAS)
        .flat_map(|i| [topics::camera_color(i).name.to_string(), topics::camera_depth(i).name.to_string(), topics::camera_masks(i).name.to_string(), topics::camera_info(i).name.to_string()])
        .collect();
    t.push(topics::TF_STATIC.name.to_string());
    t
}

/// The core over the bag's messages in log order, as `robopack track` runs it.
fn core_frames(bag: &Path) -> Vec<ParticleFrame> {
    let mut core = TrackerCore::new(CoreConfig::from_params(&PointTrackerConfig::default()));
    let mut frames = Vec::new();
    for m in Bag::open(bag).unwrap().messages().unwrap() {
        frames.extend(core.on_cdr(&m.topic, &m.data).unwrap());
    }
    frames.extend(core.finish());
    frames
}

/// Stamps (ns) of the frame sets the node says it tracked incompletely or not at all.
fn degraded_stamps(log: &str) -> Vec<i64> {
    log.lines()
        .filter(|l| l.contains("partial frame set") || l.contains("frame set not tracked"))
        .filter_map(|l| {
            let rest = &l[l.find("stamp_ns")?..];
            // The first long run of digits (the log may colour the field name).
            rest.split(|c: char| !c.is_ascii_digit()).find(|w| w.len() >= 10)?.parse().ok()
        })
        .collect()
}

#[test]
fn a_played_bag_comes_out_of_the_node_as_the_core_computes_it() {
    let bag = root().join("bags/box_pushing/box_pushing_box_1_seed0");
    let expected = core_frames(&bag);
    // In-process: one cloud per camera frame set (37 at 5 Hz over 7.5 s), the first initialising.
    assert_eq!(expected.len(), 37);
    assert!(expected[0].initialised && expected[1..].iter().all(|f| !f.initialised && f.cameras == vec![0, 1, 2, 3]));

    let mut node = command(NODE, DOMAIN).args(["--ros-args", "-p", "status_period_s:=2.0"]).spawn().expect("starting point_tracker");
    let stderr = node.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel();
    let log_reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("tracking object points") {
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
        let mut listener = RosNode::with_domain("point_tracker_e2e_listener", &RosArgs::default(), DOMAIN).unwrap();
        let sub = listener.subscription(&topics::PARTICLES).unwrap();
        let mut args = vec!["bag".to_string(), "play".into(), bag.display().to_string(), "--delay-s".into(), "2".into(), "--topics".into()];
        args.extend(camera_topics());
        let player = command(robopack(), DOMAIN).args(&args).spawn().expect("starting bag play");
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut last = Instant::now();
        while Instant::now() < deadline && up {
            match tokio::time::timeout(Duration::from_millis(200), sub.async_take()).await {
                Ok(Ok((c, _))) => {
                    got.push(c);
                    last = Instant::now();
                }
                Ok(Err(e)) => panic!("bad cloud from the node: {e:?}"),
                // Done once the stream has been quiet for 3 s after it started.
                Err(_) if !got.is_empty() && last.elapsed() > Duration::from_secs(3) => break,
                Err(_) => {}
            }
        }
        let (out, _) = wait_with_deadline(player, Duration::from_secs(5));
        assert!(out.status.success() || !got.is_empty(), "bag play failed: {}", String::from_utf8_lossy(&out.stderr));
        got
    });
    // SIGINT-free stop: the test only needs the node's log up to here.
    let _ = node.kill();
    let _ = node.wait();
    let log = log_reader.join().unwrap_or_default();
    assert!(up, "the node did not start:\n{log}");

    // Best-effort camera QoS on loopback may lose a few messages; most sets must come out.
    assert!(received.len() * 10 >= expected.len() * 8, "received {} of {} clouds\n{log}", received.len(), expected.len());
    let received_stamps: Vec<i64> = received.iter().map(|c| c.header.stamp.as_nanos()).collect();
    assert!(received_stamps.windows(2).all(|w| w[0] < w[1]), "clouds out of order: {received_stamps:?}");
    // Exact until the first degraded or missing frame set.
    let first_missing = expected.iter().map(|f| f.stamp.as_nanos()).find(|s| !received_stamps.contains(s));
    let diverge_at = degraded_stamps(&log).into_iter().chain(first_missing).min().unwrap_or(i64::MAX);
    let mut exact = 0;
    for c in &received {
        assert_eq!(c.field_names(), ["x", "y", "z", "object"]);
        assert_eq!(c.header.frame_id, "panda_link0");
        let t = c.header.stamp.as_nanos();
        let want = expected.iter().find(|f| f.stamp.as_nanos() == t).unwrap_or_else(|| panic!("cloud at {t} ns matches no camera frame set"));
        assert_eq!(c.len(), 20);
        assert_eq!(c.read_column::<u32>("object").unwrap(), want.particles.iter().map(|(l, _)| *l as u32).collect::<Vec<_>>());
        let tolerance = if t < diverge_at { 1e-6 } else { 3e-3 };
        for (g, (_, p)) in c.read_xyz().unwrap().iter().zip(&want.particles) {
            let d = ((g[0] - p.x).powi(2) + (g[1] - p.y).powi(2) + (g[2] - p.z).powi(2)).sqrt();
            assert!(d <= tolerance, "cloud at {t} ns: point {g:?} is {d} m from the core's {p} (tolerance {tolerance} m; divergence at {diverge_at})\n{log}");
        }
        exact += usize::from(t < diverge_at);
    }
    let status = log.lines().rfind(|l| l.contains("status")).unwrap_or_else(|| panic!("no status line in the node's log:\n{log}"));
    println!("node: {status}");
    println!("{} of {} clouds received; {exact} equal to the core's output, the rest within 3 mm", received.len(), expected.len());
}
