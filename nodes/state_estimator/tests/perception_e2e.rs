//! The perception graph across processes over DDS: `robopack bag play` of a committed bag ->
//! `point_tracker` and `tactile_encoder` -> `state_estimator` (stepping on frames: the bag has no
//! bridge) -> estimates received and decoded by a subscriber here.
//!
//! The tactile frames travel best effort, so a few may be lost on loopback and the steps that
//! would pair with them are skipped (the node counts them); most must come through.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use msgs::robopack_msgs::StateEstimate;
use msgs::topics;
use node_runtime::{RosArgs, RosNode};
use robopack_tests::{command, sibling_binary, wait_with_deadline, workspace_root, LoggedChild};

const NODE: &str = env!("CARGO_BIN_EXE_state_estimator");
const DOMAIN: u16 = 65;

fn root() -> PathBuf {
    workspace_root()
}

fn binary(name: &str) -> PathBuf {
    sibling_binary(NODE, name)
}

/// A node of the graph, started in the workspace root.
fn start(program: PathBuf, args: &[&str], ready_line: &'static str) -> LoggedChild {
    LoggedChild::start(program, DOMAIN, args, ready_line)
}

fn played_topics() -> Vec<String> {
    let mut t: Vec<String> = (0..topics::NUM_CAMERAS)
        .flat_map(|i| [topics::camera_color(i).name.to_string(), topics::camera_depth(i).name.to_string(), topics::camera_masks(i).name.to_string(), topics::camera_info(i).name.to_string()])
        .collect();
    for b in topics::BUBBLES {
        t.extend([topics::bubble_depth(b).name.to_string(), topics::bubble_depth_info(b).name.to_string(), topics::bubble_flow(b).name.to_string(), topics::bubble_force(b).name.to_string()]);
    }
    t.push(topics::TF_STATIC.name.to_string());
    t.push(topics::CURRENT_POSE.name.to_string());
    t
}

#[test]
fn a_played_bag_through_the_perception_nodes_gives_estimates_a_subscriber_decodes() {
    let bag = root().join("bags/box_pushing/box_pushing_box_1_seed0");
    let nodes = [
        start(binary("point_tracker"), &["--ros-args", "--params-file", "nodes/point_tracker/config/point_tracker.yaml"], "tracking object points"),
        start(binary("tactile_encoder"), &["--ros-args", "--params-file", "nodes/tactile_encoder/config/tactile_encoder.yaml"], "encoding tactile frames"),
        start(
            PathBuf::from(NODE),
            &["--ros-args", "--params-file", "nodes/state_estimator/config/state_estimator.yaml", "-p", "step_source:=frames", "-p", "status_period_s:=1.0"],
            "estimating object states",
        ),
    ];
    let up = nodes.iter().all(|n| n.ready.recv_timeout(Duration::from_secs(90)).is_ok());

    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let received: Vec<StateEstimate> = runtime.block_on(async {
        let mut listener = RosNode::with_domain("state_estimator_e2e_listener", &RosArgs::default(), DOMAIN).unwrap();
        let sub = listener.subscription(&topics::STATE_ESTIMATE).unwrap();
        let mut got = Vec::new();
        if !up {
            return got;
        }
        let mut args = vec!["bag".to_string(), "play".into(), bag.display().to_string(), "--delay-s".into(), "3".into(), "--topics".into()];
        args.extend(played_topics());
        let player = command(binary("robopack"), DOMAIN).current_dir(root()).args(&args).spawn().expect("starting bag play");
        let deadline = Instant::now() + Duration::from_secs(90);
        let mut last = Instant::now();
        while Instant::now() < deadline {
            match tokio::time::timeout(Duration::from_millis(200), sub.async_take()).await {
                Ok(Ok((e, _))) => {
                    got.push(e);
                    last = Instant::now();
                }
                Ok(Err(e)) => panic!("an estimate that does not decode: {e:?}"),
                // Done once the stream has been quiet for 4 s after it started.
                Err(_) if !got.is_empty() && last.elapsed() > Duration::from_secs(4) => break,
                Err(_) => {}
            }
        }
        let (out, _) = wait_with_deadline(player, Duration::from_secs(10));
        assert!(out.status.success() || !got.is_empty(), "bag play failed: {}", String::from_utf8_lossy(&out.stderr));
        got
    });
    let logs: Vec<String> = nodes.into_iter().map(LoggedChild::stop).collect();
    let estimator_log = &logs[2];
    assert!(up, "the nodes did not all start:\n{}", logs.join("\n----\n"));

    // The tracker publishes one cloud per camera frame set (37 in this bag); most pair with touch.
    assert!(received.len() >= 25, "{} estimates received\n{estimator_log}", received.len());
    assert_eq!(received[0].step, 0, "the first estimate is the start");
    assert!(received.windows(2).all(|w| w[0].step < w[1].step), "steps increase: {:?}", received.iter().map(|e| e.step).collect::<Vec<_>>());
    for e in &received {
        assert_eq!((e.num_objects, e.physics_dim, e.physics.len()), (1, 16, 16));
        assert_eq!(e.header.frame_id, "panda_link0");
        assert_eq!(e.particles.field_names(), ["x", "y", "z", "object"]);
        let xyz = e.particles.read_xyz().unwrap();
        assert_eq!(xyz.len(), 20);
        assert!(xyz.iter().flatten().chain(&e.physics).all(|v| v.is_finite()));
        assert_eq!(e.particles.read_column::<u32>("object").unwrap(), vec![1; 20]);
    }
    let first = &received[0].physics;
    let last = &received.last().unwrap().physics;
    let moved = first.iter().zip(last).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(moved > 1e-3, "the physics vectors moved with the touch ({moved})");
    let status = estimator_log.lines().rfind(|l| l.contains("status")).unwrap_or_else(|| panic!("no status line:\n{estimator_log}"));
    println!("{} estimates; state_estimator: {status}", received.len());
}
