//! The bridge's core without DDS: a simulated robot that follows each target (or does not), the
//! clock stepped by hand. One behaviour per test.

use franka_bridge::config::{FrankaBridgeConfig, Profile};
use franka_bridge::convert::target_to_msg;
use franka_bridge::core::{
    down_orientation, wrap_angle, Bridge, EePose, Executed, Notice, RejectKind, Target,
};
use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::{Point, Pose, Vector3 as RosVector3};
use msgs::robopack_msgs::{ActionPlan, ActionStep};
use nalgebra::Vector3;

const TICK_NS: i64 = 10_000_000;

/// A robot that moves toward the last target at up to 0.1 m/s and 1 rad/s (faster than the
/// bridge's 0.05 m/s and 0.5 rad/s, so it keeps up), publishing its pose every tick.
struct Rig {
    bridge: Bridge,
    now: i64,
    robot: EePose,
    /// Whether the robot moves, and whether it publishes its pose.
    moving: bool,
    posing: bool,
    targets: Vec<Target>,
    executed: Vec<Executed>,
    notices: Vec<Notice>,
}

impl Rig {
    fn new(config: FrankaBridgeConfig) -> Rig {
        let robot = EePose {
            position: Vector3::new(0.5, 0.2, 0.2),
            yaw_rad: 0.3,
        };
        Rig {
            bridge: Bridge::new(config),
            now: 1_000_000_000,
            robot,
            moving: true,
            posing: true,
            targets: vec![],
            executed: vec![],
            notices: vec![],
        }
    }

    fn run(&mut self, seconds: f64) {
        let dt = TICK_NS as f64 * 1e-9;
        for _ in 0..(seconds / dt).round() as usize {
            self.now += TICK_NS;
            if self.posing {
                let msg = target_to_msg(&self.robot, "panda_link0", Time::from_nanos(self.now));
                self.bridge.on_pose(&msg, self.now).unwrap();
            }
            let out = self.bridge.tick(self.now);
            self.targets.extend(out.target);
            self.executed.extend(out.executed);
            self.notices.extend(out.notices);
            if let (true, Some(t)) = (self.moving, self.bridge.target()) {
                let to_go = t.position - self.robot.position;
                self.robot.position += to_go * (0.1 * dt / to_go.norm().max(0.1 * dt));
                let dyaw = wrap_angle(t.yaw_rad - self.robot.yaw_rad);
                self.robot.yaw_rad = wrap_angle(self.robot.yaw_rad + dyaw.clamp(-dt, dt));
            }
        }
    }

    /// A plan from the estimate that follows the last executed step.
    fn plan(&self, steps: &[(f64, f64, f64, f64)]) -> ActionPlan {
        let mut p = ActionPlan::default();
        p.header.frame_id = "panda_link0".into();
        p.estimate_step = self.bridge.steps_executed().saturating_sub(1);
        p.steps = steps
            .iter()
            .map(|&(x, y, z, yaw)| ActionStep {
                displacement_m: RosVector3 { x, y, z },
                yaw_change_rad: yaw,
            })
            .collect();
        p.steps_to_execute = steps.len() as u32;
        p
    }

    fn send(&mut self, plan: &ActionPlan) -> Result<(), franka_bridge::core::Rejection> {
        self.bridge.on_plan(plan, self.now).map(|_| ())
    }
}

fn down_pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
    let q = down_orientation(yaw);
    Pose {
        position: Point { x, y, z },
        orientation: q.into(),
    }
}

#[test]
fn the_first_target_is_the_measured_pose_and_none_comes_before_a_pose() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.posing = false;
    rig.run(0.5);
    assert!(rig.targets.is_empty());
    rig.posing = true;
    rig.run(0.5);
    // One target only (the anchor): nothing else is commanded without a plan.
    assert_eq!(rig.targets.len(), 1);
    assert!(rig.targets[0].anchor);
    // Through the wire and back: exact position, yaw to rounding.
    let p = rig.targets[0].pose;
    assert_eq!(p.position, Vector3::new(0.5, 0.2, 0.2));
    assert!((p.yaw_rad - 0.3).abs() < 1e-12);
}

#[test]
fn a_plan_of_n_steps_yields_n_actions_measured_beside_commanded() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    let steps = [
        (0.006, 0.0, 0.0, 0.02),
        (0.0, -0.005, 0.0, 0.0),
        (0.003, 0.003, -0.004, -0.05),
    ];
    rig.send(&rig.plan(&steps)).unwrap();
    rig.run(3.0);
    assert_eq!(rig.executed.len(), 3);
    for (k, (e, s)) in rig.executed.iter().zip(&steps).enumerate() {
        assert_eq!(e.step, k as u32);
        assert_eq!(e.commanded.displacement_m, Vector3::new(s.0, s.1, s.2));
        // The robot reaches each end within reach_tolerance_m (2 mm) before the step is
        // reported, so the measured displacement is within 2 x 2 mm of the commanded one.
        assert!(
            (e.executed.displacement_m - e.commanded.displacement_m).norm() < 0.004,
            "{e:?}"
        );
        assert!((e.executed.yaw_change_rad - s.3).abs() < 0.04, "{e:?}");
    }
    // The sum of the steps from the start: (0.009, -0.002, -0.004), yaw -0.03.
    assert!(
        (rig.robot.position - Vector3::new(0.509, 0.198, 0.196)).norm() < 0.002,
        "{:?}",
        rig.robot
    );
    assert!(rig
        .notices
        .iter()
        .any(|n| matches!(n, Notice::PlanDone { last_step: 2 })));
    assert_eq!(rig.bridge.stats.step_timeouts, 0);
}

#[test]
fn the_target_moves_at_most_the_speed_bound_per_tick() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.send(&rig.plan(&[(0.01, 0.0, 0.0, 0.0); 5])).unwrap();
    rig.run(3.0);
    // 0.05 m/s x 10 ms = 0.5 mm per tick.
    for w in rig.targets.windows(2) {
        let d = (w[1].pose.position - w[0].pose.position).norm();
        assert!(d <= 0.0005 + 1e-12, "{d}");
    }
    assert_eq!(rig.executed.len(), 5);
}

#[test]
fn a_nan_plan_is_rejected_whole_and_the_robot_holds() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    let mut plan = rig.plan(&[(0.006, 0.0, 0.0, 0.0), (0.006, 0.0, 0.0, 0.0)]);
    plan.steps[1].displacement_m.z = f64::NAN;
    let e = rig.send(&plan).unwrap_err();
    assert_eq!(
        (e.kind, e.reason.as_str()),
        (RejectKind::NotFinite, "steps[1].displacement_m.z is NaN")
    );
    rig.run(1.0);
    assert_eq!(rig.targets.len(), 1, "only the start-up anchor");
    assert!(rig.executed.is_empty());
    assert_eq!(rig.bridge.stats.plans_rejected.get("not_finite"), Some(&1));
}

#[test]
fn a_plan_from_a_stale_estimate_is_rejected_and_a_fresh_one_taken() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.send(&rig.plan(&[(0.004, 0.0, 0.0, 0.0); 2])).unwrap();
    rig.run(1.0);
    assert_eq!(rig.bridge.steps_executed(), 2);
    // Planned from the first estimate (step 0) after two steps: stale.
    let mut stale = rig.plan(&[(0.004, 0.0, 0.0, 0.0)]);
    stale.estimate_step = 0;
    let e = rig.send(&stale).unwrap_err();
    assert_eq!(e.kind, RejectKind::StaleEstimate);
    assert!(e.reason.contains("expected estimate_step 1"), "{e}");
    // From the estimate after step 1: fresh.
    rig.send(&rig.plan(&[(0.004, 0.0, 0.0, 0.0)])).unwrap();
    rig.run(1.0);
    assert_eq!(
        rig.executed.iter().map(|e| e.step).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
}

#[test]
fn a_plan_arriving_while_one_runs_is_rejected_as_busy() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0); 4])).unwrap();
    rig.run(0.05);
    assert_eq!(
        rig.send(&rig.plan(&[(0.0, 0.006, 0.0, 0.0)]))
            .unwrap_err()
            .kind,
        RejectKind::Busy
    );
    rig.run(3.0);
    assert_eq!(rig.executed.len(), 4, "the running plan goes on");
}

#[test]
fn a_stale_pose_publishes_nothing_drops_the_plan_and_a_new_plan_resumes() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0); 10])).unwrap();
    rig.run(0.3);
    let before = rig.targets.len();
    rig.posing = false;
    rig.run(1.0);
    // Targets continue for at most pose_timeout_s (0.2 s = 20 ticks) after the last pose.
    let during = rig.targets.len() - before;
    assert!(during <= 20, "{during} targets without a pose");
    assert!(rig.notices.iter().any(|n| matches!(
        n,
        Notice::PoseLost {
            dropped: Some(_),
            ..
        }
    )));
    let done = rig.executed.len();
    let targets = rig.targets.len();
    rig.posing = true;
    rig.run(1.0);
    assert!(rig.notices.contains(&Notice::PoseBack));
    assert_eq!(
        (rig.targets.len(), rig.executed.len()),
        (targets, done),
        "poses alone do not resume"
    );
    assert_eq!(
        rig.send(&rig.plan(&[(0.0, 0.0, 0.005, 0.0)]))
            .map_err(|e| e.kind),
        Ok(())
    );
    rig.run(1.0);
    assert_eq!(rig.executed.len(), done + 1);
    assert_eq!(rig.bridge.stats.pose_losses, 1);
}

#[test]
fn a_plan_is_refused_without_a_fresh_pose() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.posing = false;
    rig.run(0.3);
    assert_eq!(
        rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0)]))
            .unwrap_err()
            .kind,
        RejectKind::NoPose
    );
}

#[test]
fn a_robot_that_does_not_follow_keeps_the_target_within_the_bound() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.moving = false;
    rig.send(&rig.plan(&[(0.008, 0.0, 0.0, 0.0); 6])).unwrap();
    rig.run(8.0);
    let start = Vector3::new(0.5, 0.2, 0.2);
    let furthest = rig
        .targets
        .iter()
        .map(|t| (t.pose.position - start).norm())
        .fold(0.0, f64::max);
    // 6 x 8 mm = 48 mm planned; the target stops at max_target_offset_m = 20 mm.
    assert!(furthest <= 0.02 && furthest > 0.0199, "{furthest}");
    // Each step times out after 1 s and is reported with what the robot did: nothing.
    assert_eq!(rig.executed.len(), 6);
    assert!(rig
        .executed
        .iter()
        .all(|e| e.executed.displacement_m.norm() < 1e-12));
    assert_eq!(rig.bridge.stats.step_timeouts, 6);
}

#[test]
fn a_robot_pushed_away_from_the_target_drops_the_plan() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0); 10])).unwrap();
    rig.run(0.3);
    rig.robot.position.y += 0.05;
    rig.moving = false;
    let before = rig.targets.len();
    rig.run(0.5);
    assert!(
        rig.notices
            .iter()
            .any(|n| matches!(n, Notice::TrackingLost { .. })),
        "{:?}",
        rig.notices
    );
    assert_eq!(
        rig.targets.len(),
        before,
        "no target once the robot is 5 cm off"
    );
    assert!(!rig.bridge.is_executing());
}

#[test]
fn stop_holds_and_resume_takes_plans_again() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0); 10])).unwrap();
    rig.run(0.3);
    assert!(rig.bridge.stop().contains("plan dropped"));
    let (targets, done) = (rig.targets.len(), rig.executed.len());
    rig.run(1.0);
    assert_eq!((rig.targets.len(), rig.executed.len()), (targets, done));
    assert_eq!(
        rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0)]))
            .unwrap_err()
            .kind,
        RejectKind::Stopped
    );
    assert!(rig.bridge.resume().is_ok());
    assert!(rig.bridge.resume().is_err(), "not stopped any more");
    rig.send(&rig.plan(&[(0.006, 0.0, 0.0, 0.0)])).unwrap();
    rig.run(1.0);
    assert_eq!(rig.executed.len(), done + 1);
}

#[test]
fn the_approach_is_visited_first_and_not_reported() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    let mut plan = rig.plan(&[(0.005, 0.0, 0.0, 0.0), (0.005, 0.0, 0.0, 0.0)]);
    // Up 3 cm, over 4 cm, down to 0.15 m, turned to yaw 0.5: then two steps in +x.
    plan.approach = vec![
        down_pose(0.5, 0.2, 0.23, 0.3),
        down_pose(0.54, 0.2, 0.23, 0.5),
        down_pose(0.54, 0.2, 0.15, 0.5),
    ];
    rig.send(&plan).unwrap();
    rig.run(6.0);
    assert_eq!(rig.executed.len(), 2);
    assert!(
        (rig.robot.position - Vector3::new(0.55, 0.2, 0.15)).norm() < 0.002,
        "{:?}",
        rig.robot
    );
    assert!((rig.robot.yaw_rad - 0.5).abs() < 0.02);
    // The first step is measured from the approach's end.
    assert!(
        (rig.executed[0].executed.displacement_m - Vector3::new(0.005, 0.0, 0.0)).norm() < 0.004
    );
    let highest = rig
        .targets
        .iter()
        .map(|t| t.pose.position.z)
        .fold(0.0, f64::max);
    assert!(
        (highest - 0.23).abs() < 1e-9,
        "the lift was commanded: {highest}"
    );
}

#[test]
fn a_plan_that_leaves_the_workspace_is_rejected() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    // 40 steps of 8 mm up from z = 0.2: z = 0.2 + 0.008 (k + 1) passes z max 0.5 at k = 37.
    let e = rig
        .send(&rig.plan(&[(0.0, 0.0, 0.008, 0.0); 40]))
        .unwrap_err();
    assert_eq!(e.kind, RejectKind::OutsideWorkspace);
    assert!(e.reason.starts_with("step 37 ends at"), "{e}");
    let mut plan = rig.plan(&[(0.001, 0.0, 0.0, 0.0)]);
    plan.approach = vec![down_pose(0.5, 0.2, 0.05, 0.3)];
    assert!(rig
        .send(&plan)
        .unwrap_err()
        .reason
        .starts_with("approach[0]"));
}

#[test]
fn a_robot_outside_the_workspace_gets_no_target() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.robot.position.z = 0.6;
    rig.run(0.5);
    assert!(rig.targets.is_empty());
    assert_eq!(
        rig.notices
            .iter()
            .filter(|n| matches!(n, Notice::OutsideWorkspace { .. }))
            .count(),
        1
    );
    assert_eq!(
        rig.send(&rig.plan(&[(0.001, 0.0, 0.0, 0.0)]))
            .unwrap_err()
            .kind,
        RejectKind::OutsideWorkspace
    );
}

#[test]
fn a_dry_run_takes_the_robot_to_follow_and_reports_what_it_really_did() {
    let mut rig = Rig::new(FrankaBridgeConfig {
        profile: Profile::DryRun,
        ..Default::default()
    });
    rig.run(0.1);
    rig.moving = false;
    rig.send(&rig.plan(&[(0.008, 0.0, 0.0, 0.0); 5])).unwrap();
    rig.run(2.0);
    // 40 mm in 0.8 s at 0.05 m/s: the target is not held back by the robot, which stays put.
    assert_eq!(rig.executed.len(), 5);
    assert_eq!(rig.bridge.stats.step_timeouts, 0);
    assert!((rig.bridge.target().unwrap().position - Vector3::new(0.54, 0.2, 0.2)).norm() < 1e-9);
    assert!(rig
        .executed
        .iter()
        .all(|e| e.executed.displacement_m.norm() < 1e-12));
}

#[test]
fn after_a_stop_far_from_the_target_the_next_plan_starts_at_the_robot() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.run(0.1);
    rig.bridge.stop();
    rig.moving = false;
    rig.robot.position.x -= 0.1;
    rig.run(0.1);
    rig.bridge.resume().unwrap();
    rig.moving = true;
    let n = rig.targets.len();
    rig.send(&rig.plan(&[(0.005, 0.0, 0.0, 0.0)])).unwrap();
    rig.run(1.0);
    // The first new target is the robot's pose, 10 cm from the old target: an anchor.
    assert!(rig.targets[n].anchor);
    assert!((rig.targets[n].pose.position - Vector3::new(0.4, 0.2, 0.2)).norm() < 1e-12);
    assert!((rig.robot.position - Vector3::new(0.405, 0.2, 0.2)).norm() < 0.002);
}

#[test]
fn yaw_steps_across_pi_turn_the_short_way() {
    let mut rig = Rig::new(FrankaBridgeConfig::default());
    rig.robot.yaw_rad = 3.1;
    rig.run(0.1);
    // Three steps of +0.05 rad from 3.1: to 3.25 rad, which the robot reports as 3.25 - 2 pi.
    rig.send(&rig.plan(&[(0.0, 0.0, 0.0, 0.05); 3])).unwrap();
    rig.run(2.0);
    assert_eq!(rig.executed.len(), 3);
    let turned: f64 = rig
        .targets
        .windows(2)
        .map(|w| wrap_angle(w[1].pose.yaw_rad - w[0].pose.yaw_rad).abs())
        .sum();
    assert!(
        (turned - 0.15).abs() < 1e-9,
        "the targets turned {turned} rad in all"
    );
    assert!(
        (wrap_angle(rig.robot.yaw_rad - 3.25)).abs() < 0.02,
        "{:?}",
        rig.robot
    );
    assert!(
        rig.executed
            .iter()
            .all(|e| (e.executed.yaw_change_rad - 0.05).abs() < 0.04),
        "{:?}",
        rig.executed
    );
}
