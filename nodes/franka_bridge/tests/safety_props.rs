//! The bridge's safety invariants, as properties: for any sequence of plans (any values, NaN and
//! infinities included), robot poses (followed, jumped, broken, missing), stops and resumes,
//! every published target is finite, inside the workspace, pointing down, within the step bound
//! of the previous target (unless it is an anchor: the measured pose itself), within the bound of
//! the measured pose, and none is published while the pose is stale. Seeded: the same cases run
//! every time.

use std::cell::Cell;

use franka_bridge::config::FrankaBridgeConfig;
use franka_bridge::convert::{measured_from_msg, target_to_msg};
use franka_bridge::core::{down_orientation, wrap_angle, Bridge, EePose, Target};
use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion, Vector3 as RosVector3};
use msgs::robopack_msgs::{ActionPlan, ActionStep};
use nalgebra::{UnitQuaternion, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};

/// Mostly ordinary values in `-range..range`, sometimes far outside, NaN, infinite or anything.
fn value(range: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        400 => -range..range,
        4 => -(20.0 * range)..(20.0 * range),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => any::<f64>(),
    ]
}

#[derive(Debug, Clone)]
enum Orientation {
    Down,
    /// Down, then tilted about y by this angle.
    Tilted(f64),
    /// Any four numbers.
    Raw([f64; 4]),
}

fn orientation() -> impl Strategy<Value = Orientation> {
    prop_oneof![
        8 => Just(Orientation::Down),
        1 => (-1.0f64..1.0).prop_map(Orientation::Tilted),
        1 => [value(1.0), value(1.0), value(1.0), value(1.0)].prop_map(Orientation::Raw),
    ]
}

fn wire_pose(p: [f64; 3], yaw: f64, o: &Orientation) -> Pose {
    let q = match o {
        Orientation::Down => down_orientation(yaw),
        Orientation::Tilted(a) => {
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), *a) * down_orientation(yaw)
        }
        Orientation::Raw(r) => {
            return Pose {
                position: Point {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                },
                orientation: Quaternion {
                    x: r[0],
                    y: r[1],
                    z: r[2],
                    w: r[3],
                },
            }
        }
    };
    Pose {
        position: Point {
            x: p[0],
            y: p[1],
            z: p[2],
        },
        orientation: Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

#[derive(Debug, Clone)]
struct PlanSpec {
    approach: Vec<([f64; 3], f64, Orientation)>,
    steps: Vec<[f64; 4]>,
    /// `None`: all the steps.
    steps_to_execute: Option<u32>,
    /// Planned from the estimate after the last executed step, or from this one.
    estimate_step: Option<u32>,
    frame: &'static str,
    cost: f32,
}

fn plan_spec() -> impl Strategy<Value = PlanSpec> {
    let approach = (
        (value(0.4), value(0.45), value(0.25)).prop_map(|(x, y, z)| [0.5 + x, y, 0.3 + z]),
        -4.0f64..4.0,
        orientation(),
    );
    (
        prop_oneof![3 => Just(vec![]), 1 => prop::collection::vec(approach, 1..4)],
        prop::collection::vec(
            [value(0.005), value(0.005), value(0.005), value(0.08)],
            1..12,
        ),
        prop_oneof![9 => Just(None), 1 => (0u32..14).prop_map(Some)],
        prop_oneof![9 => Just(None), 1 => any::<u32>().prop_map(Some)],
        prop_oneof![19 => Just("panda_link0"), 1 => Just("world")],
        prop_oneof![19 => -1.0f32..1.0, 1 => Just(f32::NAN)],
    )
        .prop_map(
            |(approach, steps, steps_to_execute, estimate_step, frame, cost)| PlanSpec {
                approach,
                steps,
                steps_to_execute,
                estimate_step,
                frame,
                cost,
            },
        )
}

#[derive(Debug, Clone)]
enum Event {
    /// Time passes by this many milliseconds, then a tick.
    Tick(u16),
    /// The robot moves this fraction of the way to the target and reports its pose.
    Follow(f64),
    /// The robot is moved by hand (or collides), and reports its pose.
    Jump([f64; 3], f64),
    /// A broken pose message: position, yaw, orientation, frame.
    BadPose([f64; 3], Orientation, &'static str),
    /// No pose for this many milliseconds, ticking every 10 ms.
    Silence(u16),
    Plan(PlanSpec),
    Stop,
    Resume,
}

fn event() -> impl Strategy<Value = Event> {
    prop_oneof![
        60 => (0u16..40).prop_map(Event::Tick),
        40 => (0.0f64..1.0).prop_map(Event::Follow),
        1 => ([-0.05f64..0.05, -0.05f64..0.05, -0.05f64..0.05], -0.5f64..0.5).prop_map(|(d, y)| Event::Jump(d, y)),
        1 => ([-0.6f64..0.6, -0.6f64..0.6, -0.6f64..0.6], -4.0f64..4.0).prop_map(|(d, y)| Event::Jump(d, y)),
        2 => ([value(0.5), value(0.5), value(0.5)], orientation(), prop_oneof![3 => Just("panda_link0"), 1 => Just("fr3_link0")])
            .prop_map(|(p, o, f)| Event::BadPose(p, o, f)),
        1 => (0u16..600).prop_map(Event::Silence),
        6 => plan_spec().prop_map(Event::Plan),
        1 => Just(Event::Stop),
        2 => Just(Event::Resume),
    ]
}

fn case() -> impl Strategy<Value = (EePose, Vec<Event>)> {
    // Inside the workspace three times in four.
    let position = prop_oneof![3 => [0.25f64..0.75, -0.35f64..0.35, 0.1f64..0.45], 1 => [0.1f64..0.9, -0.5f64..0.5, 0.05f64..0.6]];
    let start = (position, -3.0f64..3.0).prop_map(|(p, yaw)| EePose {
        position: Vector3::new(p[0], p[1], p[2]),
        yaw_rad: yaw,
    });
    (start, prop::collection::vec(event(), 1..300))
}

/// What a case exercised, to show the properties were not checked on nothing.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    plans_accepted: u64,
    plans_rejected: u64,
    targets: u64,
    anchors: u64,
    executed: u64,
}

struct Run {
    config: FrankaBridgeConfig,
    bridge: Bridge,
    now: i64,
    robot: EePose,
    /// The last pose the bridge took, and when.
    measured: Option<(EePose, i64)>,
    previous: Option<EePose>,
    counts: Counts,
}

impl Run {
    fn check(&mut self, t: &Target) -> Result<(), TestCaseError> {
        let c = &self.config;
        let p = t.pose.position;
        prop_assert!(
            p.iter().all(|v| v.is_finite()) && t.pose.yaw_rad.is_finite(),
            "not finite: {:?}",
            t
        );
        for i in 0..3 {
            prop_assert!(
                p[i] >= c.workspace_min_m[i] && p[i] <= c.workspace_max_m[i],
                "outside the workspace: {:?}",
                t
            );
        }
        // Pointing down, as it goes on the wire: a unit quaternion whose z axis is -z.
        let q = target_to_msg(&t.pose, &c.base_frame, Time::default())
            .pose
            .orientation;
        let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
        prop_assert!((norm - 1.0).abs() < 1e-12, "quaternion norm {}", norm);
        let r = UnitQuaternion::<f64>::try_from(q).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(
            (r * Vector3::z()).z < -1.0 + 1e-12,
            "not pointing down: {:?}",
            t
        );
        let Some((m, at)) = self.measured else {
            return Err(TestCaseError::fail("a target before any pose"));
        };
        prop_assert!(
            (self.now - at) as f64 * 1e-9 <= c.pose_timeout_s,
            "a target {} s after the last pose",
            (self.now - at) as f64 * 1e-9
        );
        let off = (p - m.position).norm();
        prop_assert!(
            off <= c.max_target_offset_m + 1e-9,
            "target {} m from the measured pose",
            off
        );
        let yaw_off = wrap_angle(t.pose.yaw_rad - m.yaw_rad).abs();
        prop_assert!(
            yaw_off <= c.max_target_yaw_offset_rad + 1e-9,
            "target yaw {} rad from the measured",
            yaw_off
        );
        if t.anchor {
            self.counts.anchors += 1;
        } else if let Some(prev) = self.previous {
            let d = (p - prev.position).norm();
            prop_assert!(
                d <= c.max_step_m + 1e-12,
                "target moved {} m in one tick",
                d
            );
            let dyaw = wrap_angle(t.pose.yaw_rad - prev.yaw_rad).abs();
            prop_assert!(
                dyaw <= c.max_step_yaw_rad + 1e-12,
                "target turned {} rad in one tick",
                dyaw
            );
        } else {
            return Err(TestCaseError::fail("the first target is not an anchor"));
        }
        self.previous = Some(t.pose);
        self.counts.targets += 1;
        Ok(())
    }

    fn tick(&mut self, dt_ms: u16) -> Result<(), TestCaseError> {
        self.now += dt_ms as i64 * 1_000_000;
        let out = self.bridge.tick(self.now);
        self.counts.executed += out.executed.len() as u64;
        if let Some(t) = out.target {
            self.check(&t)?;
        }
        Ok(())
    }

    fn pose(&mut self, msg: PoseStamped, valid: bool) -> Result<(), TestCaseError> {
        let taken = self.bridge.on_pose(&msg, self.now);
        if valid {
            prop_assert!(taken.is_ok(), "a good pose was refused: {:?}", taken);
        }
        if taken.is_ok() {
            let m = measured_from_msg(&msg, &self.config.base_frame, self.config.max_tilt_rad)
                .map_err(TestCaseError::fail)?;
            self.measured = Some((m, self.now));
        }
        Ok(())
    }

    fn robot_pose(&mut self) -> Result<(), TestCaseError> {
        let msg = target_to_msg(
            &self.robot,
            &self.config.base_frame,
            Time::from_nanos(self.now),
        );
        self.pose(msg, true)
    }

    fn plan(&mut self, s: &PlanSpec) {
        let n = self.bridge.steps_executed();
        let msg = ActionPlan {
            header: msgs::std_msgs::Header {
                stamp: Time::from_nanos(self.now),
                frame_id: s.frame.into(),
            },
            estimate_step: s.estimate_step.unwrap_or(n.saturating_sub(1)),
            approach: s
                .approach
                .iter()
                .map(|(p, yaw, o)| wire_pose(*p, *yaw, o))
                .collect(),
            steps: s
                .steps
                .iter()
                .map(|v| ActionStep {
                    displacement_m: RosVector3 {
                        x: v[0],
                        y: v[1],
                        z: v[2],
                    },
                    yaw_change_rad: v[3],
                })
                .collect(),
            steps_to_execute: s.steps_to_execute.unwrap_or(s.steps.len() as u32),
            predicted_cost: s.cost,
            ..Default::default()
        };
        match self.bridge.on_plan(&msg, self.now) {
            Ok(_) => self.counts.plans_accepted += 1,
            Err(_) => self.counts.plans_rejected += 1,
        }
    }
}

fn run_case(start: EePose, events: &[Event]) -> Result<Counts, TestCaseError> {
    let config = FrankaBridgeConfig::default();
    let mut run = Run {
        bridge: Bridge::new(config.clone()),
        config,
        now: 1_000_000_000,
        robot: start,
        measured: None,
        previous: None,
        counts: Counts::default(),
    };
    for ev in events {
        match ev {
            Event::Tick(ms) => run.tick(*ms)?,
            Event::Follow(frac) => {
                if let Some(t) = run.bridge.target() {
                    run.robot.position += (t.position - run.robot.position) * *frac;
                    run.robot.yaw_rad = wrap_angle(
                        run.robot.yaw_rad + wrap_angle(t.yaw_rad - run.robot.yaw_rad) * *frac,
                    );
                }
                run.robot_pose()?;
            }
            Event::Jump(d, dyaw) => {
                run.robot.position += Vector3::new(d[0], d[1], d[2]);
                run.robot.yaw_rad = wrap_angle(run.robot.yaw_rad + dyaw);
                run.robot_pose()?;
            }
            Event::BadPose(p, o, frame) => {
                let msg = PoseStamped {
                    header: msgs::std_msgs::Header {
                        stamp: Time::from_nanos(run.now),
                        frame_id: frame.to_string(),
                    },
                    pose: wire_pose(*p, 0.0, o),
                };
                run.pose(msg, false)?;
            }
            Event::Silence(ms) => {
                for _ in 0..ms / 10 {
                    run.tick(10)?;
                }
            }
            Event::Plan(s) => run.plan(s),
            Event::Stop => {
                run.bridge.stop();
            }
            Event::Resume => {
                let _ = run.bridge.resume();
            }
        }
    }
    Ok(run.counts)
}

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(28),
        failure_persistence: None,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(config(300))]
    #[test]
    fn every_target_is_finite_bounded_and_pointing_down((start, events) in case()) {
        run_case(start, &events)?;
    }
}

/// The same seeded cases, counted: the properties above were checked on plans that ran.
#[test]
fn the_cases_execute_plans_and_publish_targets() {
    let total = Cell::new(Counts::default());
    let mut runner = TestRunner::new(config(300));
    runner
        .run(&case(), |(start, events)| {
            let c = run_case(start, &events)?;
            let mut t = total.get();
            t.plans_accepted += c.plans_accepted;
            t.plans_rejected += c.plans_rejected;
            t.targets += c.targets;
            t.anchors += c.anchors;
            t.executed += c.executed;
            total.set(t);
            Ok(())
        })
        .unwrap();
    let t = total.get();
    eprintln!("{t:?}");
    // Floors well below what the seed gives (printed on failure), so a change that stops plans
    // from running shows up.
    assert!(t.plans_accepted >= 100 && t.plans_rejected >= 100, "{t:?}");
    assert!(
        t.targets >= 3000 && t.anchors >= 200 && t.executed >= 100,
        "{t:?}"
    );
}
