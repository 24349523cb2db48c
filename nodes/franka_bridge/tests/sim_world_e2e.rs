//! franka_bridge beside sim_world, both as processes over DDS, with this test as the planner:
//! a plan (approach + N steps) moves the simulated end effector as planned and yields N
//! ExecutedAction messages; bad plans are rejected with a logged reason and nothing moves; a
//! stale pose (the robot's pose relayed through this test, then held back) holds, and only a new
//! plan resumes; `~/stop` holds
//! and `~/resume` takes plans again.
//!
//! sim_world must be built first (`cargo build -p sim_world`; launch_scripts/test.sh builds
//! every binary before `cargo test`).

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::Child;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use franka_bridge::convert::measured_from_msg;
use franka_bridge::core::{down_orientation, EePose};
use msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion, Vector3 as RosVector3};
use msgs::robopack_msgs::{ActionPlan, ActionStep, ExecutedAction};
use msgs::std_srvs::{Trigger_Request, Trigger_Response};
use msgs::topics::{self, Topic};
use msgs::RosMessage;
use nalgebra::Vector3;
use node_runtime::ros2_client::dds::{Client, Publisher, ServiceMapping, Subscription};
use node_runtime::ros2_client::{Name, ServiceTypeName};
use node_runtime::{RosArgs, RosNode};

const BRIDGE: &str = env!("CARGO_BIN_EXE_franka_bridge");
/// Where the bridge reads the robot's pose in this test.
const RELAY: &str = "/franka_bridge_e2e/current_pose";

/// target/debug/sim_world, beside this test's own directory (target/debug/deps).
fn sim_world_exe() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let p = dir.join("sim_world");
    assert!(
        p.is_file(),
        "{} is missing: run `cargo build -p sim_world` first",
        p.display()
    );
    p
}

/// A child process whose output is collected line by line; killed when dropped.
struct Proc {
    name: String,
    child: Child,
    log: Arc<Mutex<Vec<String>>>,
}

impl Proc {
    fn start(name: &str, exe: impl AsRef<std::ffi::OsStr>, args: &[&str], domain: u16) -> Proc {
        let mut child = robopack_tests::command(exe, domain)
            .args(args)
            .spawn()
            .unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        let out: Box<dyn Read + Send> = Box::new(child.stdout.take().unwrap());
        let err: Box<dyn Read + Send> = Box::new(child.stderr.take().unwrap());
        for stream in [out, err] {
            let log = log.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    log.lock().unwrap().push(line);
                }
            });
        }
        Proc {
            name: name.into(),
            child,
            log,
        }
    }

    fn logged(&self, needle: &str) -> bool {
        self.line(needle).is_some()
    }

    fn line(&self, needle: &str) -> Option<String> {
        self.log
            .lock()
            .unwrap()
            .iter()
            .find(|l| l.contains(needle))
            .cloned()
    }

    fn dump(&self) -> String {
        self.log.lock().unwrap().join("\n")
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if std::thread::panicking() {
            let log = self.log.lock().map(|l| l.clone()).unwrap_or_default();
            let tail = log.len().saturating_sub(80);
            eprintln!(
                "--- {} (last {} lines) ---\n{}",
                self.name,
                log.len() - tail,
                log[tail..].join("\n")
            );
        }
    }
}

/// Messages received on a topic, with the time they arrived.
struct Seen<M>(Arc<Mutex<Vec<(Instant, M)>>>);

impl<M: Clone> Seen<M> {
    fn all(&self) -> Vec<(Instant, M)> {
        self.0.lock().unwrap().clone()
    }
    fn len(&self) -> usize {
        self.0.lock().unwrap().len()
    }
    fn last(&self) -> Option<M> {
        self.0.lock().unwrap().last().map(|(_, m)| m.clone())
    }
}

fn collect<M: RosMessage + serde::de::DeserializeOwned + Clone + Send + Sync + 'static>(
    sub: Subscription<M>,
) -> Seen<M> {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s = seen.clone();
    tokio::spawn(async move {
        loop {
            if let Ok((m, _)) = sub.async_take().await {
                s.lock().unwrap().push((Instant::now(), m));
            }
        }
    });
    Seen(seen)
}

/// Sim_world's poses, collected and passed on to [`RELAY`] while `on` is set.
fn relay_poses(
    sub: Subscription<PoseStamped>,
    relay: Publisher<PoseStamped>,
    on: Arc<AtomicBool>,
) -> Seen<PoseStamped> {
    let seen = Arc::new(Mutex::new(Vec::new()));
    let s = seen.clone();
    tokio::spawn(async move {
        loop {
            if let Ok((m, _)) = sub.async_take().await {
                if on.load(Ordering::SeqCst) {
                    let _ = relay.publish(m.clone());
                }
                s.lock().unwrap().push((Instant::now(), m));
            }
        }
    });
    Seen(seen)
}

async fn wait_until(timeout_s: f64, what: &str, f: impl Fn() -> bool) {
    let end = Instant::now() + Duration::from_secs_f64(timeout_s);
    while !f() {
        assert!(
            Instant::now() < end,
            "timed out after {timeout_s} s waiting for {what}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

fn down_pose(p: Vector3<f64>, yaw: f64) -> Pose {
    let q = down_orientation(yaw);
    Pose {
        position: Point {
            x: p.x,
            y: p.y,
            z: p.z,
        },
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

fn plan(estimate_step: u32, approach: Vec<Pose>, steps: &[(Vector3<f64>, f64)]) -> ActionPlan {
    let mut p = ActionPlan {
        estimate_step,
        approach,
        steps_to_execute: steps.len() as u32,
        ..Default::default()
    };
    p.header.frame_id = "panda_link0".into();
    p.steps = steps
        .iter()
        .map(|(d, yaw)| ActionStep {
            displacement_m: RosVector3 {
                x: d.x,
                y: d.y,
                z: d.z,
            },
            yaw_change_rad: *yaw,
        })
        .collect();
    p
}

fn trigger_client(node: &mut RosNode, name: &str) -> Client<Trigger_Request, Trigger_Response> {
    let q = node_runtime::node::qos_profile(&msgs::qos::RELIABLE);
    node.inner()
        .create_client(
            ServiceMapping::Enhanced,
            &Name::parse(name).unwrap(),
            &ServiceTypeName::new("std_srvs", "Trigger"),
            q.clone(),
            q,
        )
        .unwrap()
}

#[test]
fn the_bridge_moves_sim_world_as_planned_and_fails_safe() {
    let started = Instant::now();
    let domain = 150 + (std::process::id() % 80) as u16;
    let sim = Proc::start(
        "sim_world",
        sim_world_exe(),
        &["--ros-args", "-p", "seed:=3", "-p", "real_time_factor:=1.0"],
        domain,
    );
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let mut node = RosNode::with_domain("franka_bridge_e2e", &RosArgs::default(), domain).unwrap();
        let relaying = Arc::new(AtomicBool::new(true));
        let relay = node.publisher(&Topic::<PoseStamped>::owned(RELAY.into(), topics::CURRENT_POSE.qos)).unwrap();
        let poses = relay_poses(node.subscription(&topics::CURRENT_POSE).unwrap(), relay, relaying.clone());
        let targets = collect::<PoseStamped>(node.subscription(&topics::EQUILIBRIUM_POSE).unwrap());
        let actions = collect::<ExecutedAction>(node.subscription(&topics::ACTION).unwrap());
        let plans = node.publisher(&topics::PLAN).unwrap();
        let stop = trigger_client(&mut node, "/franka_bridge/stop");
        let resume = trigger_client(&mut node, "/franka_bridge/resume");
        // Started once this test's readers and the relay exist.
        let params = concat!(env!("CARGO_MANIFEST_DIR"), "/config/franka_bridge.yaml");
        // The limits of the params file, with room for a shared CI machine where the simulation may
        // run slower than real time: a longer step timeout (steps end by being reached, not timed
        // out) and pose timeout (a busy machine is not a lost robot; the outage below is 1.5 s).
        // The bridge reads the pose from this test's relay, so that the test can cut it off: a
        // frozen sim_world would not do (RustDDS's event loops end on the EINTR of SIGSTOP/SIGCONT).
        let bridge = Proc::start(
            "franka_bridge",
            BRIDGE,
            &[
                "--ros-args",
                "--params-file",
                params,
                "-p",
                "step_timeout_s:=5.0",
                "-p",
                "pose_timeout_s:=0.5",
                "-p",
                "status_period_s:=0",
                "-r",
                &format!("{}:={RELAY}", topics::CURRENT_POSE.name),
            ],
            domain,
        );
        let measured = || poses.last().map(|m| measured_from_msg(&m, "panda_link0", 0.15).unwrap());

        // Start-up: the first target is the measured pose.
        wait_until(60.0, "sim_world's pose and the bridge's first target", || measured().is_some() && bridge.logged("first target")).await;
        let end = Instant::now() + Duration::from_secs(10);
        while plans.get_subscription_count(node.inner()) == 0 {
            assert!(Instant::now() < end, "the bridge did not subscribe /robopack/plan");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        // From the log rather than the topic, which this test may have joined after it: "first
        // target: the measured pose (x, y, z) m yaw ...", to 0.1 mm. The robot rests until a plan.
        let p0: EePose = measured().unwrap();
        let line = bridge.line("first target: the measured pose (").unwrap();
        let xyz: Vec<f64> = line.split('(').nth(1).and_then(|t| t.split(')').next()).unwrap().split(", ").map(|v| v.parse().unwrap()).collect();
        assert!((Vector3::from_column_slice(&xyz) - p0.position).norm() < 2e-4, "{line}; robot at {p0:?}");
        eprintln!("[{:.1} s] robot at {p0:?}", started.elapsed().as_secs_f64());

        // Plan 1: up 2 cm (the approach), then N = 5 steps of 6 mm away from the box (near
        // (0.5, 0)), turning 0.02 rad each.
        let away = Vector3::new(p0.position.x - 0.5, p0.position.y, 0.0).normalize();
        let lifted = p0.position + Vector3::new(0.0, 0.0, 0.02);
        let steps = vec![(away * 0.006, 0.02); 5];
        plans.publish(plan(0, vec![down_pose(lifted, p0.yaw_rad)], &steps)).unwrap();
        wait_until(30.0, "5 executed actions", || actions.len() >= 5).await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        let done = actions.all();
        assert_eq!(done.len(), 5, "one action per step");
        for (k, (_, a)) in done.iter().enumerate() {
            assert_eq!(a.step, k as u32);
            let (e, c) = (&a.executed.displacement_m, &a.commanded.displacement_m);
            let err = Vector3::new(e.x - c.x, e.y - c.y, e.z - c.z).norm();
            // Each step ends within reach_tolerance_m (2 mm) of its end: 2 x 2 mm at most.
            assert!(err < 0.004, "step {k}: measured {e:?}, commanded {c:?}");
            assert!((a.executed.yaw_change_rad - a.commanded.yaw_change_rad).abs() < 0.04, "step {k}: {a:?}");
        }
        let p1 = measured().unwrap();
        let planned = lifted + away * 0.03;
        assert!((p1.position - planned).norm() < 0.003, "robot at {p1:?}, planned {planned}");
        assert!((p1.yaw_rad - (p0.yaw_rad + 0.1)).abs() < 0.03, "yaw {} planned {}", p1.yaw_rad, p0.yaw_rad + 0.1);
        eprintln!("[{:.1} s] plan 1 done: robot at {p1:?}", started.elapsed().as_secs_f64());

        // Bad plans: NaN, stale, wrong frame, a step above the bound. Each is rejected with its
        // reason in the log; nothing is executed and no target published.
        let (n_targets, n_actions) = (targets.len(), actions.len());
        let mut nan = plan(4, vec![], &[(away * 0.006, 0.0), (away * 0.006, 0.0)]);
        nan.steps[1].displacement_m.x = f64::NAN;
        plans.publish(nan).unwrap();
        plans.publish(plan(0, vec![], &[(away * 0.006, 0.0)])).unwrap();
        let mut world = plan(4, vec![], &[(away * 0.006, 0.0)]);
        world.header.frame_id = "world".into();
        plans.publish(world).unwrap();
        plans.publish(plan(4, vec![], &[(away * 0.02, 0.0)])).unwrap();
        for reason in [
            "plan rejected, holding: steps[1].displacement_m.x is NaN",
            "plan rejected, holding: planned from the estimate of step 0 but 5 steps have been executed",
            "plan rejected, holding: header.frame_id 'world' is not the base frame panda_link0",
            "plan rejected, holding: steps[0] moves 0.0200 m (max_step_m 0.01)",
        ] {
            wait_until(10.0, reason, || bridge.logged(reason)).await;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
        assert_eq!((targets.len(), actions.len()), (n_targets, n_actions), "a rejected plan moves nothing");
        assert!((measured().unwrap().position - p1.position).norm() < 1e-3, "the robot holds");

        // A stale pose holds: the pose stops coming during a 10-step plan.
        let back = steps.iter().map(|(d, _)| (-d, 0.0)).collect::<Vec<_>>();
        plans.publish(plan(4, vec![], &[back.clone(), back.clone()].concat())).unwrap();
        wait_until(20.0, "2 steps of the long plan", || actions.len() >= n_actions + 2).await;
        relaying.store(false, Ordering::SeqCst);
        let cut = Instant::now();
        tokio::time::sleep(Duration::from_millis(1500)).await;
        wait_until(5.0, "the bridge to report the lost pose", || bridge.logged("no robot pose for")).await;
        assert!(bridge.logged("plan dropped at step"), "{}", bridge.dump());
        // Targets may still go out within pose_timeout_s (0.5 s) of the cut, none after.
        let late = targets.all().iter().filter(|(at, _)| at.duration_since(cut) > Duration::from_millis(600)).count();
        assert_eq!(late, 0, "targets published without a pose");
        let (n_targets, n_actions) = (targets.len(), actions.len());
        relaying.store(true, Ordering::SeqCst);
        wait_until(10.0, "poses back", || bridge.logged("robot poses are back")).await;
        tokio::time::sleep(Duration::from_millis(800)).await;
        assert_eq!((targets.len(), actions.len()), (n_targets, n_actions), "poses alone do not resume the plan");

        // ... and a new plan does.
        let last = actions.last().unwrap().step;
        plans.publish(plan(last, vec![], &back[..2])).unwrap();
        wait_until(20.0, "2 steps of the plan after the freeze", || actions.len() >= n_actions + 2).await;
        eprintln!("[{:.1} s] resumed after the stale pose", started.elapsed().as_secs_f64());

        // ~/stop during a plan holds; a plan is refused until ~/resume.
        tokio::time::timeout(Duration::from_secs(10), stop.wait_for_service(node.inner())).await.expect("~/stop service");
        tokio::time::timeout(Duration::from_secs(10), resume.wait_for_service(node.inner())).await.expect("~/resume service");
        let last = actions.last().unwrap().step;
        plans.publish(plan(last, vec![], &[back.clone(), back.clone()].concat())).unwrap();
        wait_until(20.0, "a step of the plan to stop", || actions.last().map(|a| a.step) > Some(last)).await;
        let r = tokio::time::timeout(Duration::from_secs(10), stop.async_call_service(Trigger_Request::default())).await.unwrap().unwrap();
        assert!(r.success && r.message.starts_with("stopped"), "{r:?}");
        tokio::time::sleep(Duration::from_millis(300)).await;
        let (n_targets, n_actions) = (targets.len(), actions.len());
        let last = actions.last().unwrap().step;
        plans.publish(plan(last, vec![], &back[..1])).unwrap();
        wait_until(10.0, "the refusal while stopped", || bridge.logged("plan rejected, holding: stopped: call ~/resume first")).await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        assert_eq!((targets.len(), actions.len()), (n_targets, n_actions), "stopped: nothing moves");
        let r = tokio::time::timeout(Duration::from_secs(10), resume.async_call_service(Trigger_Request::default())).await.unwrap().unwrap();
        assert!(r.success, "{r:?}");
        plans.publish(plan(last, vec![], &back[..1])).unwrap();
        wait_until(20.0, "a step after ~/resume", || actions.len() > n_actions).await;
        eprintln!("[{:.1} s] done", started.elapsed().as_secs_f64());
        drop(bridge);
    });
    drop(sim);
}
