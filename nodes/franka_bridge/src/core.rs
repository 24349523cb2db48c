//! The bridge's logic without DDS: plans and measured poses in, bounded targets and executed
//! steps out. Time is an argument (nanoseconds on the node's clock); nothing here reads a clock.
//!
//! A plan accepted is turned at once into a path of absolute base-frame poses, gripper down, yaw
//! only: its approach poses, then the ends of its first K steps, each step integrated from the
//! previous end. The path starts at the last target when the robot is within the bound of it,
//! else at the measured pose (an *anchor*: the first target on start, and after a stop or a lost
//! pose, so nothing jumps). Each tick moves the target along the path, at most
//! `max_speed_m_s * dt` and `max_step_m`, never further than `max_target_offset_m` from the
//! measured pose, and never past the end of the step (or approach pose) in progress; a step ends
//! when the robot is within the tolerance of its end, or at the timeout, and is reported with the
//! displacement measured over it. After a timeout the target goes on from wherever it got to.
//!
//! Invariants of every [`Target`] (the property test checks them): finite; inside the
//! workspace; within `max_step_m` and `max_step_yaw_rad` of the previous target unless it is an
//! anchor; within `max_target_offset_m` and `max_target_yaw_offset_rad` of the latest measured
//! pose; none while the pose is stale. Pointing down holds by construction: a target is a
//! position and a yaw, and [`down_orientation`] turns it into the gripper-down rotation.

use std::collections::BTreeMap;
use std::f64::consts::PI;

use msgs::geometry_msgs::PoseStamped;
use msgs::robopack_msgs::ActionPlan;
use nalgebra::{UnitQuaternion, Vector3};

use crate::config::{FrankaBridgeConfig, Profile};
use crate::convert;

/// Nanoseconds on the node's clock.
pub type Nanos = i64;

/// An end-effector pose with the gripper pointing down: base-frame position and yaw about the
/// base z axis. Path yaws are unwrapped (they may leave (-pi, pi]); measured yaws are not.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EePose {
    pub position: Vector3<f64>,
    pub yaw_rad: f64,
}

/// One planned or executed motion: translation in the base frame and yaw change.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    pub displacement_m: Vector3<f64>,
    pub yaw_change_rad: f64,
}

/// A plan that passed the checks that need no state (see [`convert::plan_from_msg`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub estimate_step: u32,
    pub approach: Vec<EePose>,
    pub steps: Vec<Step>,
    pub steps_to_execute: usize,
}

/// Franka's end-effector convention: the hand's z axis points down, turned by `yaw` about the
/// base z axis (Rz(yaw) Rx(pi)).
pub fn down_orientation(yaw_rad: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_rad)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI)
}

/// The yaw of a gripper-down orientation, or its tilt from pointing down when that exceeds
/// `max_tilt_rad`.
pub fn yaw_if_down(q: &UnitQuaternion<f64>, max_tilt_rad: f64) -> Result<f64, f64> {
    // The angle between the hand's z axis and straight down (atan2 stays accurate near 0).
    let z = q * Vector3::z();
    let tilt = z.xy().norm().atan2(-z.z);
    if !(tilt <= max_tilt_rad) {
        return Err(tilt);
    }
    // Rz(yaw) Rx(pi) maps x to (cos yaw, sin yaw, 0).
    let x = q * Vector3::x();
    Ok(x.y.atan2(x.x))
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// Why a plan was rejected; [`RejectKind::as_str`] names the counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum RejectKind {
    WrongFrame,
    NotFinite,
    TooManySteps,
    StepsToExecute,
    StepTooLarge,
    BadApproach,
    BadParticles,
    OutsideWorkspace,
    StaleEstimate,
    Busy,
    NoPose,
    Stopped,
}

impl RejectKind {
    pub fn as_str(&self) -> &'static str {
        match self {
            RejectKind::WrongFrame => "wrong_frame",
            RejectKind::NotFinite => "not_finite",
            RejectKind::TooManySteps => "too_many_steps",
            RejectKind::StepsToExecute => "steps_to_execute",
            RejectKind::StepTooLarge => "step_too_large",
            RejectKind::BadApproach => "bad_approach",
            RejectKind::BadParticles => "bad_particles",
            RejectKind::OutsideWorkspace => "outside_workspace",
            RejectKind::StaleEstimate => "stale_estimate",
            RejectKind::Busy => "busy",
            RejectKind::NoPose => "no_pose",
            RejectKind::Stopped => "stopped",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Rejection {
    pub kind: RejectKind,
    pub reason: String,
}

impl Rejection {
    pub fn new(kind: RejectKind, reason: impl Into<String>) -> Rejection {
        Rejection {
            kind,
            reason: reason.into(),
        }
    }
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.reason, self.kind.as_str())
    }
}

/// A target to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    pub pose: EePose,
    /// The measured pose taken as the target (start-up, or a plan after a stop or a lost pose).
    pub anchor: bool,
}

/// A step done: what the plan asked for and what the robot's pose says happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Executed {
    /// Index of the step within the episode, from 0.
    pub step: u32,
    pub executed: Step,
    pub commanded: Step,
    pub stamp_ns: Nanos,
}

/// What the shell logs.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// The first target: the measured pose.
    Anchored {
        pose: EePose,
    },
    /// The measured pose is outside the workspace: nothing is commanded until it is inside.
    OutsideWorkspace {
        pose: EePose,
    },
    ApproachReached {
        index: usize,
    },
    StepTimedOut {
        step: u32,
        error_m: f64,
    },
    PlanDone {
        last_step: u32,
    },
    /// No pose for `silent_s`; `dropped` says where a running plan was dropped.
    PoseLost {
        silent_s: f64,
        dropped: Option<String>,
    },
    PoseBack,
    /// The robot is further from the target than the bound: the plan is dropped.
    TrackingLost {
        offset_m: f64,
        yaw_offset_rad: f64,
        dropped: String,
    },
    ApproachTimedOut {
        index: usize,
        timeout_s: f64,
        dropped: String,
    },
}

/// A plan taken: what it will do.
#[derive(Debug, Clone, PartialEq)]
pub struct Accepted {
    pub estimate_step: u32,
    /// Episode index of its first step.
    pub first_step: u32,
    pub steps_to_execute: usize,
    /// The absolute poses the target will visit: approach poses, then step ends.
    pub path: Vec<EePose>,
    /// Whether it starts from the measured pose rather than the last target.
    pub anchored: bool,
}

/// What one tick produced.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickOutput {
    pub target: Option<Target>,
    pub executed: Vec<Executed>,
    pub notices: Vec<Notice>,
}

/// Counters for the status line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stats {
    pub plans_accepted: u64,
    pub plans_rejected: BTreeMap<&'static str, u64>,
    pub plans_dropped: u64,
    pub bad_poses: u64,
    pub targets: u64,
    pub step_timeouts: u64,
    pub pose_losses: u64,
}

impl Stats {
    pub fn rejected_total(&self) -> u64 {
        self.plans_rejected.values().sum()
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    Approach {
        index: usize,
        started_ns: Nanos,
        timeout_s: f64,
    },
    Step {
        index: usize,
        started_ns: Nanos,
        start: EePose,
    },
}

#[derive(Debug, Clone, PartialEq)]
struct Execution {
    /// The approach poses, then the ends of the steps to execute.
    path: Vec<EePose>,
    /// The yaw the path was integrated from.
    base_yaw_rad: f64,
    approach_len: usize,
    steps: Vec<Step>,
    /// The path vertex the target moves to next.
    chase: usize,
    phase: Phase,
}

#[derive(Debug, Clone, PartialEq)]
enum Mode {
    /// No target yet: waiting for a measured pose inside the workspace.
    Unanchored,
    /// Holding at the last target (or, after a fault, wherever the controller holds).
    Idle,
    Executing(Execution),
    Stopped,
}

pub struct Bridge {
    config: FrankaBridgeConfig,
    mode: Mode,
    /// The last target published.
    target: Option<EePose>,
    /// A target to publish at the next tick as an anchor.
    anchor_pending: bool,
    /// The latest valid measured pose and when it arrived.
    measured: Option<(EePose, Nanos)>,
    pose_lost: bool,
    outside_reported: bool,
    /// Steps executed in this episode (the next step's index).
    steps_executed: u32,
    last_tick_ns: Option<Nanos>,
    pub stats: Stats,
}

fn seconds(ns: Nanos) -> f64 {
    ns as f64 * 1e-9
}

impl Bridge {
    pub fn new(config: FrankaBridgeConfig) -> Bridge {
        Bridge {
            config,
            mode: Mode::Unanchored,
            target: None,
            anchor_pending: false,
            measured: None,
            pose_lost: false,
            outside_reported: false,
            steps_executed: 0,
            last_tick_ns: None,
            stats: Stats::default(),
        }
    }

    pub fn config(&self) -> &FrankaBridgeConfig {
        &self.config
    }

    /// Steps executed so far; a fresh plan is planned from the estimate after step
    /// `steps_executed - 1`.
    pub fn steps_executed(&self) -> u32 {
        self.steps_executed
    }

    pub fn is_executing(&self) -> bool {
        matches!(self.mode, Mode::Executing(_))
    }

    pub fn is_stopped(&self) -> bool {
        matches!(self.mode, Mode::Stopped)
    }

    /// The last target published.
    pub fn target(&self) -> Option<EePose> {
        self.target
    }

    /// A measured pose from the robot. A bad one is counted and returned as an error; it does
    /// not count as a pose for the timeout.
    pub fn on_pose(&mut self, msg: &PoseStamped, now: Nanos) -> Result<(), String> {
        match convert::measured_from_msg(msg, &self.config.base_frame, self.config.max_tilt_rad) {
            Ok(pose) => {
                self.measured = Some((pose, now));
                Ok(())
            }
            Err(e) => {
                self.stats.bad_poses += 1;
                Err(e)
            }
        }
    }

    /// The measured pose if it is fresh at `now`.
    fn fresh_pose(&self, now: Nanos) -> Option<EePose> {
        let (pose, at) = self.measured?;
        (seconds(now - at) <= self.config.pose_timeout_s).then_some(pose)
    }

    /// The pose the motion is checked against: the measured one, or in a dry run the last
    /// target (the robot is taken to follow it exactly, since nothing is sent).
    fn motion_pose(&self, measured: EePose) -> EePose {
        match (self.config.profile, self.target) {
            (Profile::DryRun, Some(t)) => t,
            _ => measured,
        }
    }

    fn inside_workspace(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| {
            p[i] >= self.config.workspace_min_m[i] && p[i] <= self.config.workspace_max_m[i]
        })
    }

    fn within_offset(&self, a: &EePose, b: &EePose) -> bool {
        (a.position - b.position).norm() <= self.config.max_target_offset_m
            && wrap_angle(a.yaw_rad - b.yaw_rad).abs() <= self.config.max_target_yaw_offset_rad
    }

    /// A plan from `/robopack/plan`. Accepted only between plans, with a fresh robot pose, when
    /// planned from the estimate that follows the last executed step, and when its path stays in
    /// the workspace; otherwise rejected whole (and counted), and the robot holds.
    pub fn on_plan(&mut self, msg: &ActionPlan, now: Nanos) -> Result<Accepted, Rejection> {
        let result = self.accept(msg, now);
        match &result {
            Ok(_) => self.stats.plans_accepted += 1,
            Err(r) => {
                *self
                    .stats
                    .plans_rejected
                    .entry(r.kind.as_str())
                    .or_insert(0) += 1
            }
        }
        result
    }

    fn accept(&mut self, msg: &ActionPlan, now: Nanos) -> Result<Accepted, Rejection> {
        let plan = convert::plan_from_msg(msg, &self.config)?;
        let measured = match self.fresh_pose(now) {
            Some(p) => p,
            None => {
                return Err(Rejection::new(
                    RejectKind::NoPose,
                    format!("no robot pose for {} s", self.config.pose_timeout_s),
                ))
            }
        };
        match &self.mode {
            Mode::Stopped => {
                return Err(Rejection::new(
                    RejectKind::Stopped,
                    "stopped: call ~/resume first",
                ))
            }
            // Not yet anchored (no tick since the first pose): the plan starts at the robot.
            Mode::Unanchored if self.inside_workspace(&measured.position) => {}
            Mode::Unanchored => {
                return Err(Rejection::new(
                    RejectKind::OutsideWorkspace,
                    format!(
                        "the robot at {} is outside the workspace",
                        fmt_pose(&measured)
                    ),
                ))
            }
            Mode::Executing(e) => {
                let step = self.steps_executed;
                let what = match e.phase {
                    Phase::Approach { index, .. } => format!("approach pose {index}"),
                    Phase::Step { .. } => format!("step {step}"),
                };
                return Err(Rejection::new(
                    RejectKind::Busy,
                    format!("arrived during {what} of the current plan; plans are taken between plans (estimate_step {})", plan.estimate_step),
                ));
            }
            Mode::Idle => {}
        }
        // The estimate after step n - 1 carries step n - 1; before any step, the first estimate
        // carries 0 (so at n = 1 a plan from step 0's estimate or from the first one both pass).
        let n = self.steps_executed;
        let fresh =
            plan.estimate_step as u64 + 1 == n as u64 || (n == 0 && plan.estimate_step == 0);
        if !fresh {
            return Err(Rejection::new(
                RejectKind::StaleEstimate,
                format!("planned from the estimate of step {} but {n} steps have been executed (expected estimate_step {})", plan.estimate_step, n.saturating_sub(1)),
            ));
        }
        let motion = self.motion_pose(measured);
        let (base, anchored) = match self.target {
            Some(t) if self.within_offset(&t, &motion) => (t, false),
            _ => (measured, true),
        };
        if !self.inside_workspace(&base.position) {
            return Err(Rejection::new(
                RejectKind::OutsideWorkspace,
                format!("the robot at {} is outside the workspace", fmt_pose(&base)),
            ));
        }
        let mut path = Vec::with_capacity(plan.approach.len() + plan.steps_to_execute);
        let mut last = base;
        for (i, a) in plan.approach.iter().enumerate() {
            if !self.inside_workspace(&a.position) {
                return Err(Rejection::new(
                    RejectKind::OutsideWorkspace,
                    format!("approach[{i}] at {} is outside the workspace", fmt_pose(a)),
                ));
            }
            // The short way round from the previous yaw.
            last = EePose {
                position: a.position,
                yaw_rad: last.yaw_rad + wrap_angle(a.yaw_rad - last.yaw_rad),
            };
            path.push(last);
        }
        for (k, s) in plan.steps.iter().take(plan.steps_to_execute).enumerate() {
            last = EePose {
                position: last.position + s.displacement_m,
                yaw_rad: last.yaw_rad + s.yaw_change_rad,
            };
            if !self.inside_workspace(&last.position) {
                return Err(Rejection::new(
                    RejectKind::OutsideWorkspace,
                    format!(
                        "step {k} ends at {}, outside the workspace",
                        fmt_pose(&last)
                    ),
                ));
            }
            path.push(last);
        }
        // The anchor is published at the next tick (the measured pose then), and only then
        // becomes the target: a plan dropped before it leaves the last published target as is.
        self.anchor_pending = anchored;
        let phase = if plan.approach.is_empty() {
            Phase::Step {
                index: 0,
                started_ns: now,
                start: measured,
            }
        } else {
            Phase::Approach {
                index: 0,
                started_ns: now,
                timeout_s: self.leg_timeout_s(&base, &path[0]),
            }
        };
        let accepted = Accepted {
            estimate_step: plan.estimate_step,
            first_step: n,
            steps_to_execute: plan.steps_to_execute,
            path: path.clone(),
            anchored,
        };
        self.mode = Mode::Executing(Execution {
            path,
            base_yaw_rad: base.yaw_rad,
            approach_len: plan.approach.len(),
            steps: plan.steps[..plan.steps_to_execute].to_vec(),
            chase: 0,
            phase,
        });
        Ok(accepted)
    }

    /// Time for the target to cover a leg at the limits, plus the step timeout for the robot.
    fn leg_timeout_s(&self, from: &EePose, to: &EePose) -> f64 {
        let c = &self.config;
        (to.position - from.position).norm() / c.max_speed_m_s
            + (to.yaw_rad - from.yaw_rad).abs() / c.max_yaw_rate_rad_s
            + c.step_timeout_s
    }

    /// `~/stop`: drops the plan (the step in progress is not reported) and holds until
    /// `~/resume`.
    pub fn stop(&mut self) -> String {
        let dropped = self.drop_plan();
        self.mode = Mode::Stopped;
        match dropped {
            Some(d) => format!("stopped; plan dropped at {d}; holding"),
            None => "stopped; holding".into(),
        }
    }

    /// `~/resume`: takes plans again (the next one starts from the measured pose if the robot is
    /// no longer within the bound of the last target).
    pub fn resume(&mut self) -> Result<String, String> {
        match self.mode {
            Mode::Stopped => {
                self.mode = if self.target.is_some() {
                    Mode::Idle
                } else {
                    Mode::Unanchored
                };
                Ok("resumed; waiting for a plan".into())
            }
            _ => Err("not stopped".into()),
        }
    }

    /// One control tick at `now`: checks the pose, moves the target along the plan's path, ends
    /// steps. A stale pose drops the plan and publishes nothing.
    pub fn tick(&mut self, now: Nanos) -> TickOutput {
        let mut out = TickOutput::default();
        let dt_s = self.last_tick_ns.map_or(0.0, |t| seconds(now - t).max(0.0));
        self.last_tick_ns = Some(now);
        let Some(measured) = self.fresh_pose(now) else {
            if let (Some((_, at)), false) = (self.measured, self.pose_lost) {
                self.pose_lost = true;
                self.stats.pose_losses += 1;
                self.anchor_pending = false;
                let dropped = self.drop_plan();
                out.notices.push(Notice::PoseLost {
                    silent_s: seconds(now - at),
                    dropped,
                });
            }
            return out;
        };
        if self.pose_lost {
            self.pose_lost = false;
            out.notices.push(Notice::PoseBack);
        }
        match self.mode {
            Mode::Unanchored => {
                if self.inside_workspace(&measured.position) {
                    self.mode = Mode::Idle;
                    self.publish(&mut out, measured, true);
                    out.notices.push(Notice::Anchored { pose: measured });
                } else if !self.outside_reported {
                    self.outside_reported = true;
                    out.notices
                        .push(Notice::OutsideWorkspace { pose: measured });
                }
                return out;
            }
            Mode::Executing(_) => {}
            Mode::Idle | Mode::Stopped => return out,
        }
        if self.anchor_pending {
            // The plan starts where the robot is now (it was within the workspace when the plan
            // was taken; check again, it may have moved since).
            self.anchor_pending = false;
            if self.inside_workspace(&measured.position) {
                // In the path's yaw (unwrapped from the pose the path starts at), so that a yaw
                // that crossed +-pi since does not send the target the long way round.
                let base_yaw = match &self.mode {
                    Mode::Executing(e) => e.base_yaw_rad,
                    _ => measured.yaw_rad,
                };
                let yaw_rad = base_yaw + wrap_angle(measured.yaw_rad - base_yaw);
                self.publish(
                    &mut out,
                    EePose {
                        yaw_rad,
                        ..measured
                    },
                    true,
                );
            } else {
                self.drop_plan();
                out.notices
                    .push(Notice::OutsideWorkspace { pose: measured });
            }
            return out;
        }
        let Some(target) = self.target else {
            self.drop_plan();
            return out;
        };
        let motion = self.motion_pose(measured);
        let offset_m = (target.position - motion.position).norm();
        let yaw_offset_rad = wrap_angle(target.yaw_rad - motion.yaw_rad).abs();
        if offset_m > self.config.max_target_offset_m
            || yaw_offset_rad > self.config.max_target_yaw_offset_rad
        {
            let dropped = self.drop_plan().unwrap_or_default();
            out.notices.push(Notice::TrackingLost {
                offset_m,
                yaw_offset_rad,
                dropped,
            });
            return out;
        }
        let mode = std::mem::replace(&mut self.mode, Mode::Idle);
        let Mode::Executing(mut exec) = mode else {
            self.mode = mode;
            return out;
        };
        let next = self.advance(&mut exec, target, &motion, dt_s);
        // Every tick while a plan runs, moved or not: a controller that subscribed late (or was
        // restarted) picks the target up; holding, nothing is sent and it keeps the last one.
        self.publish(&mut out, next, false);
        let motion = self.motion_pose(measured);
        match self.progress(&mut exec, &motion, measured, now, &mut out) {
            true => self.mode = Mode::Executing(exec),
            false => self.mode = Mode::Idle,
        }
        out
    }

    fn publish(&mut self, out: &mut TickOutput, pose: EePose, anchor: bool) {
        self.target = Some(pose);
        self.stats.targets += 1;
        out.target = Some(Target { pose, anchor });
    }

    fn reached(&self, at: &EePose, goal: &EePose) -> bool {
        (at.position - goal.position).norm() <= self.config.reach_tolerance_m
            && wrap_angle(at.yaw_rad - goal.yaw_rad).abs() <= self.config.reach_tolerance_yaw_rad
    }

    /// Moves the target toward the path's next vertices within this tick's budget (speed and
    /// step bound) and the bound around the robot's pose.
    fn advance(&self, exec: &mut Execution, mut t: EePose, motion: &EePose, dt_s: f64) -> EePose {
        let c = &self.config;
        let mut pos_budget = (c.max_speed_m_s * dt_s).min(c.max_step_m);
        let mut yaw_budget = (c.max_yaw_rate_rad_s * dt_s).min(c.max_step_yaw_rad);
        // No further than the end of the leg or step in progress: the target waits there until
        // the robot has reached it (or the step timed out), so each step is measured between
        // settled poses.
        let last = match exec.phase {
            Phase::Approach { index, .. } => index,
            Phase::Step { index, .. } => exec.approach_len + index,
        };
        while exec.chase <= last {
            let Some(goal) = exec.path.get(exec.chase) else {
                break;
            };
            let to_go = goal.position - t.position;
            let dist = to_go.norm();
            if dist > 0.0 {
                let u = to_go / dist;
                let s = dist.min(pos_budget).min(reach_limit(
                    &t.position,
                    &u,
                    &motion.position,
                    c.max_target_offset_m,
                ));
                if s >= dist {
                    t.position = goal.position;
                } else if s > 0.0 {
                    t.position += u * s;
                }
                pos_budget -= s.max(0.0);
            }
            let dyaw = goal.yaw_rad - t.yaw_rad;
            if dyaw != 0.0 {
                // Keep the yaw within its bound of the robot's: offset e + turn in [-B, B].
                let e = wrap_angle(t.yaw_rad - motion.yaw_rad);
                let lo = (-c.max_target_yaw_offset_rad - e).min(0.0);
                let hi = (c.max_target_yaw_offset_rad - e).max(0.0);
                let turn = dyaw.clamp(-yaw_budget, yaw_budget).clamp(lo, hi);
                if turn == dyaw {
                    t.yaw_rad = goal.yaw_rad;
                } else {
                    t.yaw_rad += turn;
                }
                yaw_budget -= turn.abs();
            }
            if t.position == goal.position && t.yaw_rad == goal.yaw_rad {
                exec.chase += 1;
            } else {
                break;
            }
        }
        // The path's vertices are inside the box and the target moves on segments between them;
        // this only removes rounding at a face.
        for i in 0..3 {
            t.position[i] = t.position[i].clamp(c.workspace_min_m[i], c.workspace_max_m[i]);
        }
        t
    }

    /// Ends an approach leg or a step when the robot has reached it (a step also at its
    /// timeout). False when the plan is over (done, or dropped).
    fn progress(
        &mut self,
        exec: &mut Execution,
        motion: &EePose,
        measured: EePose,
        now: Nanos,
        out: &mut TickOutput,
    ) -> bool {
        match exec.phase {
            Phase::Approach {
                index,
                started_ns,
                timeout_s,
            } => {
                let Some(goal) = exec.path.get(index).copied() else {
                    return false;
                };
                if exec.chase > index && self.reached(motion, &goal) {
                    out.notices.push(Notice::ApproachReached { index });
                    exec.phase = match exec.path.get(index + 1) {
                        Some(next) if index + 1 < exec.approach_len => Phase::Approach {
                            index: index + 1,
                            started_ns: now,
                            timeout_s: self.leg_timeout_s(&goal, next),
                        },
                        _ => Phase::Step {
                            index: 0,
                            started_ns: now,
                            start: measured,
                        },
                    };
                } else if seconds(now - started_ns) > timeout_s {
                    self.stats.plans_dropped += 1;
                    out.notices.push(Notice::ApproachTimedOut {
                        index,
                        timeout_s,
                        dropped: format!("approach pose {index}"),
                    });
                    return false;
                }
                true
            }
            Phase::Step {
                index,
                started_ns,
                start,
            } => {
                let v = exec.approach_len + index;
                let (Some(goal), Some(commanded)) =
                    (exec.path.get(v).copied(), exec.steps.get(index).copied())
                else {
                    return false;
                };
                let reached = exec.chase > v && self.reached(motion, &goal);
                if !reached && seconds(now - started_ns) < self.config.step_timeout_s {
                    return true;
                }
                let step = self.steps_executed;
                if !reached {
                    self.stats.step_timeouts += 1;
                    out.notices.push(Notice::StepTimedOut {
                        step,
                        error_m: (motion.position - goal.position).norm(),
                    });
                }
                let executed = Step {
                    displacement_m: measured.position - start.position,
                    yaw_change_rad: wrap_angle(measured.yaw_rad - start.yaw_rad),
                };
                out.executed.push(Executed {
                    step,
                    executed,
                    commanded,
                    stamp_ns: now,
                });
                self.steps_executed += 1;
                if index + 1 >= exec.steps.len() {
                    out.notices.push(Notice::PlanDone { last_step: step });
                    return false;
                }
                exec.phase = Phase::Step {
                    index: index + 1,
                    started_ns: now,
                    start: measured,
                };
                true
            }
        }
    }

    /// Ends a running plan; says where it was.
    fn drop_plan(&mut self) -> Option<String> {
        let Mode::Executing(e) = &self.mode else {
            return None;
        };
        let at = match e.phase {
            Phase::Approach { index, .. } => format!("approach pose {index}"),
            Phase::Step { index, .. } => format!(
                "step {} ({} of {})",
                self.steps_executed,
                index + 1,
                e.steps.len()
            ),
        };
        self.stats.plans_dropped += 1;
        self.anchor_pending = false;
        self.mode = Mode::Idle;
        Some(at)
    }
}

/// The largest `s >= 0` with `|p + s u - m| <= bound` (`u` a unit vector, `|p - m| <= bound`),
/// a picometre short so that rounding (about 1e-17 m at these coordinates) cannot cross it.
fn reach_limit(p: &Vector3<f64>, u: &Vector3<f64>, m: &Vector3<f64>, bound: f64) -> f64 {
    let w = p - m;
    let b = u.dot(&w);
    let c = w.norm_squared() - bound * bound;
    if c > 0.0 {
        return 0.0;
    }
    // |w + s u|^2 = bound^2  <=>  s^2 + 2 b s + c = 0; the larger root (c <= 0 makes it >= 0).
    let s = -b + (b * b - c).sqrt();
    (s - 1e-12).max(0.0)
}

/// `(x, y, z) m, yaw rad` for logs.
pub fn fmt_pose(p: &EePose) -> String {
    format!(
        "({:.4}, {:.4}, {:.4}) m yaw {:.3} rad",
        p.position.x, p.position.y, p.position.z, p.yaw_rad
    )
}
