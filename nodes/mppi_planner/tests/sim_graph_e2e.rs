//! The planning graph across processes over DDS: sim_world, point_tracker, tactile_encoder,
//! state_estimator and mppi_planner (the small CPU configuration) running; `robopack goal --sim`
//! gives a goal 4 cm beyond the simulated box (the estimate's particles moved: the goal must
//! correspond to what the planner plans from, the tracker's particles); a plan arrives whose
//! steps are finite and within the step size, planned from the estimate of step 0, with its
//! approach and predicted particles.
//!
//! The binaries must be built first (`cargo build --workspace --bins`; launch_scripts/test.sh
//! does).

use std::path::PathBuf;
use std::time::Duration;

use msgs::robopack_msgs::ActionPlan;
use msgs::tf2_msgs::TFMessage;
use msgs::topics;
use nalgebra::{Isometry3, Vector3};
use node_runtime::{RosArgs, RosNode};
use robopack_tests::{command, sibling_binary, workspace_root, LoggedChild};

const NODE: &str = env!("CARGO_BIN_EXE_mppi_planner");
const DOMAIN: u16 = 66;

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

#[test]
fn with_the_graph_running_a_goal_gives_a_plan_of_bounded_steps() {
    let procs = vec![
        start(binary("sim_world"), &["--ros-args", "--params-file", "nodes/sim_world/config/sim_world.yaml", "-p", "scenario:=box_3", "-p", "seed:=2"], "started"),
        start(binary("point_tracker"), &["--ros-args", "--params-file", "nodes/point_tracker/config/point_tracker.yaml"], "tracking object points"),
        start(binary("tactile_encoder"), &["--ros-args", "--params-file", "nodes/tactile_encoder/config/tactile_encoder.yaml"], "encoding tactile frames"),
        start(binary("state_estimator"), &["--ros-args", "--params-file", "nodes/state_estimator/config/state_estimator.yaml"], "estimating object states"),
        start(PathBuf::from(NODE), &["--ros-args", "--params-file", "nodes/mppi_planner/config/mppi_planner_small.yaml", "-p", "status_period_s:=2.0"], "planning pushes"),
    ];
    let up = procs.iter().all(|p| p.ready.recv_timeout(Duration::from_secs(90)).is_ok());

    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let (plan, goal_log) = runtime.block_on(async {
        let mut listener = RosNode::with_domain("mppi_planner_e2e_listener", &RosArgs::default(), DOMAIN).unwrap();
        let plans = listener.subscription(&topics::PLAN).unwrap();
        let poses = listener.subscription(&topics::SIM_OBJECT_POSES).unwrap();
        if !up {
            return (None, String::new());
        }
        // Where the simulator put the box: the goal is 4 cm further along x, the same yaw (by
        // the estimated particles' long axis).
        let box_pose = loop {
            let (tf, _): (TFMessage, _) = tokio::time::timeout(Duration::from_secs(60), poses.async_take()).await.expect("no /sim/object_poses").unwrap();
            if let Some(t) = tf.transforms.into_iter().find(|t| t.child_frame_id == "object_1") {
                break Isometry3::<f32>::try_from(t.transform).unwrap();
            }
        };
        let x = box_pose.rotation * Vector3::x();
        let pose = format!("{},{},{}", box_pose.translation.x + 0.04, box_pose.translation.y, x.y.atan2(x.x).to_degrees());
        let goal = command(binary("robopack"), DOMAIN)
            .current_dir(root())
            .args(["goal", "--task", "box_pushing", "--box-pose", &pose, "--wait-s", "60", "--duration-s", "150"])
            .spawn()
            .expect("robopack goal");
        let got = tokio::time::timeout(Duration::from_secs(150), plans.async_take()).await.ok().map(|r| r.expect("a plan that decodes").0);
        let mut goal = goal;
        let _ = goal.kill();
        let out = goal.wait_with_output().unwrap();
        (got, format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
    });
    let logs: Vec<String> = procs.into_iter().map(LoggedChild::stop).collect();
    assert!(up, "the nodes did not all start:\n{}", logs.join("\n----\n"));
    let plan: ActionPlan = plan.unwrap_or_else(|| panic!("no plan within 150 s\nrobopack goal: {goal_log}\nstate_estimator:\n{}\nmppi_planner:\n{}", logs[3], logs[4]));

    assert_eq!(plan.header.frame_id, "panda_link0");
    assert_eq!(plan.estimate_step, 0, "planned from the start's estimate: nothing has been executed");
    assert_eq!((plan.steps.len(), plan.steps_to_execute), (20, 20));
    for s in &plan.steps {
        let d = &s.displacement_m;
        let len = (d.x * d.x + d.y * d.y + d.z * d.z).sqrt();
        assert!(len.is_finite() && len <= 0.005 + 1e-6 && s.yaw_change_rad.is_finite(), "step {d:?}");
    }
    assert_eq!(plan.approach.len(), 3);
    assert!(plan.approach.iter().all(|p| [p.position.x, p.position.y, p.position.z].iter().all(|v| v.is_finite())));
    let predicted = plan.predicted_particles.read_xyz().unwrap();
    assert_eq!(predicted.len(), 20);
    assert!(predicted.iter().flatten().all(|v| v.is_finite()) && plan.predicted_cost.is_finite());
    let published = logs[4].lines().find(|l| l.contains("plan published")).unwrap_or_default();
    println!("robopack goal: {goal_log}\nmppi_planner: {published}");
}
