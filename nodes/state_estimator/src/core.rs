//! The estimator online, pure: particle clouds, tactile clouds and executed actions in (each with
//! the time it arrived, from the caller), estimates out. No DDS, no clock.
//!
//! Every input is checked on arrival and queued; the queue is worked through in order, each
//! event once the tactile frame it pairs with is known: the first tactile frame at or after its
//! stamp has arrived (so the nearest one is among the two around it), or it has waited
//! `max_wait_s`, or [`EstimatorCore::finish`] is called (the end of a recording). A step's touch
//! is the tactile frame nearest its stamp within `tactile_tolerance_s`, earlier on a tie: the
//! pairing `episodes` uses for training.
//!
//! What the estimate does while input is bad or missing: a rejected or skipped message is not a
//! step. A skipped step's motion is folded into the next step (its touch starts where the last
//! step's ended), and the estimate published last stays the latest; nothing is published for
//! it. Before the first tracked frame (and after `~/reset`) there is no estimate: actions are
//! dropped, counted, until one arrives.

use std::collections::VecDeque;

use msgs::builtin_interfaces::Time;
use msgs::pointcloud::CloudBuilder;
use msgs::robopack_msgs::{ExecutedAction, StateEstimate};
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use robopack_model::checkpoint::{CheckpointMeta, Dynamics};
use robopack_model::config::SceneLayout;
use robopack_model::estimator::{sample_physics0, EstimatorRun};
use robopack_model::task::Task;
use tch::Device;

use crate::config::{StateEstimatorConfig, StepSource, Vision};

/// Length of a tactile code (the autoencoder's latent).
const CODE_DIM: usize = 5;
/// Tactile frames older than this behind the newest are forgotten.
const TACTILE_HISTORY_NS: i64 = 5_000_000_000;
/// At most this many tactile frames are kept (a few seconds at 30 Hz).
const TACTILE_FRAMES_KEPT: usize = 300;
/// At most this many events wait for their tactile frame; older ones are dropped first.
const QUEUE_LIMIT: usize = 1000;

/// A message that was rejected: which topic, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{topic}: {reason}")]
pub struct InputError {
    pub topic: String,
    pub kind: InputErrorKind,
    pub reason: String,
}

/// What was wrong with a rejected message, for the counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputErrorKind {
    /// Missing fields, wrong point count or grouping.
    Malformed,
    /// NaN or infinite positions, codes or displacements.
    NotFinite,
    /// The cloud's objects or tools are not the checkpoint's.
    Layout,
    /// Older than (or as old as) one already taken: an action out of order or repeated.
    OutOfOrder,
}

/// The topics the core names in its errors (the resolved names, after remapping).
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    pub particles: String,
    pub tactile: String,
    pub action: String,
}

impl Default for Topics {
    fn default() -> Self {
        Topics { particles: msgs::topics::PARTICLES.name.to_string(), tactile: msgs::topics::TACTILE.name.to_string(), action: msgs::topics::ACTION.name.to_string() }
    }
}

/// Settings of the core: the node's parameters, with the vision policy resolved for the task.
#[derive(Debug, Clone, PartialEq)]
pub struct CoreConfig {
    pub step_source: StepSource,
    /// Never [`Vision::TaskDefault`].
    pub vision: Vision,
    pub tactile_tolerance_ns: i64,
    pub max_wait_ns: i64,
    pub push_gap_ns: i64,
    pub still_motion_m: f32,
    pub first_step_duration_ns: i64,
    pub seed: u64,
    pub topics: Topics,
    /// Where the checkpoint came from, for errors.
    pub checkpoint: String,
}

impl CoreConfig {
    pub fn from_params(p: &StateEstimatorConfig, task: Task) -> CoreConfig {
        let ns = |s: f64| (s * 1e9).round() as i64;
        let vision = match (p.vision, task) {
            (Vision::TaskDefault, Task::BoxPushing) => Vision::BetweenPushes,
            (Vision::TaskDefault, Task::DensePacking) => Vision::StartOnly,
            (v, _) => v,
        };
        CoreConfig {
            step_source: p.step_source,
            vision,
            tactile_tolerance_ns: ns(p.tactile_tolerance_s),
            max_wait_ns: ns(p.max_wait_s),
            push_gap_ns: ns(p.push_gap_s),
            still_motion_m: p.still_motion_m as f32,
            first_step_duration_ns: ns(p.first_step_duration_s),
            seed: p.seed,
            topics: Topics::default(),
            checkpoint: p.checkpoint.clone(),
        }
    }
}

/// Why an estimate was published.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimateKind {
    /// The first tracked frame after the start or a reset: the observed particles, `xi_0`.
    Start,
    /// After an estimator step.
    Step,
    /// A tracked frame replaced the object particles between steps (the memory is kept).
    Observation,
}

/// One estimate, as `/robopack/state_estimate` carries it.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    pub kind: EstimateKind,
    pub stamp: Time,
    pub frame_id: String,
    /// The executed step this estimate follows (stepping on frames: the frame's index from the
    /// start, 0 for the first).
    pub step: u32,
    /// `O*P` object particles, object-major.
    pub objects: Vec<[f32; 3]>,
    /// Object number of each particle (1-based, as in `/robopack/particles`).
    pub object_ids: Vec<u32>,
    pub num_objects: u32,
    pub physics_dim: u32,
    /// `O x D` physics vectors, row-major.
    pub physics: Vec<f32>,
}

impl Estimate {
    pub fn to_msg(&self) -> Result<StateEstimate, msgs::pointcloud::CloudError> {
        let col = |k: usize| self.objects.iter().map(|p| p[k]).collect::<Vec<f32>>();
        let (x, y, z) = (col(0), col(1), col(2));
        let header = Header { stamp: self.stamp, frame_id: self.frame_id.clone() };
        let particles = CloudBuilder::new(self.objects.len()).column("x", &x)?.column("y", &y)?.column("z", &z)?.column("object", &self.object_ids)?.build(header.clone());
        Ok(StateEstimate { header, step: self.step, particles, num_objects: self.num_objects, physics_dim: self.physics_dim, physics: self.physics.clone() })
    }
}

/// Something worth a log line that is not a rejected message.
#[derive(Debug, Clone, PartialEq)]
pub enum Notice {
    /// The estimator (re)started from a tracked frame.
    Started { stamp_ns: i64, step: u32 },
    /// A step (or start) was skipped: no tactile frame within tolerance, or only one bubble's.
    Skipped { what: String, stamp_ns: i64, reason: SkipReason },
    /// Actions arrived before the first tracked frame.
    NotStarted { step: u32 },
    /// Action step numbers jumped: `missing` steps never arrived.
    Gap { after: u32, to: u32 },
    /// The queue was full; the oldest event was dropped.
    Overflow,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SkipReason {
    /// No tactile frame within `tactile_tolerance_s` (`skew_ns`: the nearest one's distance, if
    /// there was one).
    NoTactile { skew_ns: Option<i64> },
    /// The nearest tactile frame had only one bubble.
    PartialTactile,
}

/// Counters for the status line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    pub starts: u64,
    pub steps: u64,
    pub estimates: u64,
    pub observations_taken: u64,
    pub observations_ignored: u64,
    pub skipped_no_tactile: u64,
    pub skipped_partial_tactile: u64,
    pub dropped_not_started: u64,
    pub dropped_overflow: u64,
    pub action_gaps: u64,
    pub rejected_malformed: u64,
    pub rejected_not_finite: u64,
    pub rejected_layout: u64,
    pub rejected_out_of_order: u64,
    /// |pairing skew| of the steps taken: sum and largest, in ns.
    pub skew_sum_ns: u64,
    pub skew_max_ns: u64,
    pub paired: u64,
}

impl Stats {
    pub fn rejected(&self) -> u64 {
        self.rejected_malformed + self.rejected_not_finite + self.rejected_layout + self.rejected_out_of_order
    }

    pub fn mean_skew_ms(&self) -> f64 {
        if self.paired == 0 {
            0.0
        } else {
            self.skew_sum_ns as f64 / self.paired as f64 / 1e6
        }
    }
}

/// A tactile frame as the estimator reads it.
#[derive(Debug, Clone)]
struct Touch {
    stamp_ns: i64,
    tools: Vec<[f32; 3]>,
    codes: Vec<[f32; CODE_DIM]>,
    /// Both bubbles (every tool of the layout) are in it.
    complete: bool,
}

/// A tracked frame.
#[derive(Debug, Clone)]
struct Tracked {
    stamp_ns: i64,
    frame_id: String,
    objects: Vec<[f32; 3]>,
}

#[derive(Debug)]
enum Event {
    /// A tracked frame: a step (stepping on frames), an observation (on actions), or the start.
    Frame(Tracked),
    Action {
        step: u32,
        end_ns: i64,
    },
}

impl Event {
    fn stamp_ns(&self) -> i64 {
        match self {
            Event::Frame(t) => t.stamp_ns,
            Event::Action { end_ns, .. } => *end_ns,
        }
    }
}

/// The running estimate.
struct Running {
    run: EstimatorRun,
    frame_id: String,
    /// The published step index (see [`Estimate::step`]).
    step: u32,
    /// The bubbles at the last step, for the motion test of `between_pushes` on frames.
    tools: Vec<[f32; 3]>,
    /// End of the last executed step taken, and its number.
    last_action: Option<(i64, u32)>,
    /// Duration of the last step that directly followed another (ns).
    last_step_duration_ns: Option<i64>,
    /// Stamp of the last step of motion.
    last_motion_ns: Option<i64>,
}

/// The state_estimator's logic.
pub struct EstimatorCore {
    cfg: CoreConfig,
    model: Dynamics,
    layout: SceneLayout,
    physics_dim: i64,
    physics_init_std: f64,
    no_tactile: bool,
    tactile: VecDeque<Touch>,
    queue: VecDeque<(Event, i64)>,
    running: Option<Running>,
    /// Stamp of the newest tracked frame taken into the queue, and the newest action's step and
    /// stamp (checked on arrival).
    last_frame_ns: Option<i64>,
    last_action_in: Option<(u32, i64)>,
    notices: Vec<Notice>,
    pub stats: Stats,
}

impl EstimatorCore {
    /// The core for a loaded checkpoint. Checkpoints whose scene is not two bubbles and objects
    /// (a held object among the tools, or another code size) are refused: no topic carries the
    /// held object's pose.
    pub fn new(cfg: CoreConfig, model: Dynamics, meta: &CheckpointMeta) -> Result<EstimatorCore, String> {
        let layout = meta.layout;
        if meta.config.held_object_particles || layout.tools != 2 {
            return Err(format!(
                "checkpoint {}: its scene has {} tools{}; the node reads two bubbles from {} and no topic carries a held object's pose",
                cfg.checkpoint,
                layout.tools,
                if meta.config.held_object_particles { " (the held object is one)" } else { "" },
                cfg.topics.tactile
            ));
        }
        if meta.config.model.tactile_dim as usize != CODE_DIM {
            return Err(format!("checkpoint {}: tactile codes of {} numbers; the node reads {CODE_DIM} (z0..z4)", cfg.checkpoint, meta.config.model.tactile_dim));
        }
        Ok(EstimatorCore {
            model,
            layout,
            physics_dim: meta.config.model.physics_dim,
            physics_init_std: meta.config.model.physics_init_std,
            no_tactile: meta.config.no_tactile,
            tactile: VecDeque::new(),
            queue: VecDeque::new(),
            running: None,
            last_frame_ns: None,
            last_action_in: None,
            notices: Vec::new(),
            stats: Stats::default(),
            cfg,
        })
    }

    pub fn config(&self) -> &CoreConfig {
        &self.cfg
    }

    pub fn layout(&self) -> SceneLayout {
        self.layout
    }

    /// Whether an estimate is running (a tracked frame has started it).
    pub fn is_running(&self) -> bool {
        self.running.is_some()
    }

    /// `~/reset`: forgets the estimate and the memory; the next tracked frame starts again (with
    /// the same `xi_0`). Queued events are dropped; tactile frames are kept for pairing.
    pub fn reset(&mut self) {
        self.running = None;
        self.queue.clear();
        self.last_frame_ns = None;
    }

    pub fn take_notices(&mut self) -> Vec<Notice> {
        std::mem::take(&mut self.notices)
    }

    /// A `/robopack/particles` cloud that arrived at `now_ns`.
    pub fn on_particles(&mut self, cloud: &PointCloud2, now_ns: i64) -> Result<Vec<Estimate>, InputError> {
        let tracked = self.tracked_of(cloud).inspect_err(|e| self.count(e))?;
        if self.last_frame_ns.is_some_and(|t| tracked.stamp_ns <= t) {
            let e = self.error(&self.cfg.topics.particles, InputErrorKind::OutOfOrder, format!("stamp {} ns is not after the last frame's {} ns", tracked.stamp_ns, self.last_frame_ns.unwrap_or(0)));
            self.count(&e);
            return Err(e);
        }
        self.last_frame_ns = Some(tracked.stamp_ns);
        self.enqueue(Event::Frame(tracked), now_ns);
        Ok(self.work(now_ns, false))
    }

    /// A `/robopack/tactile` cloud that arrived at `now_ns`.
    pub fn on_tactile(&mut self, cloud: &PointCloud2, now_ns: i64) -> Result<Vec<Estimate>, InputError> {
        let touch = self.touch_of(cloud).inspect_err(|e| self.count(e))?;
        if let Some(last) = self.tactile.back() {
            if touch.stamp_ns <= last.stamp_ns {
                let e = self.error(&self.cfg.topics.tactile, InputErrorKind::OutOfOrder, format!("stamp {} ns is not after the last frame's {} ns", touch.stamp_ns, last.stamp_ns));
                self.count(&e);
                return Err(e);
            }
        }
        let newest = touch.stamp_ns;
        self.tactile.push_back(touch);
        while self.tactile.len() > TACTILE_FRAMES_KEPT || self.tactile.front().is_some_and(|t| t.stamp_ns < newest - TACTILE_HISTORY_NS) {
            self.tactile.pop_front();
        }
        Ok(self.work(now_ns, false))
    }

    /// A `/robopack/action` message that arrived at `now_ns`. Ignored when stepping on frames.
    pub fn on_action(&mut self, action: &ExecutedAction, now_ns: i64) -> Result<Vec<Estimate>, InputError> {
        let topic = self.cfg.topics.action.clone();
        let d = &action.executed.displacement_m;
        let c = &action.commanded.displacement_m;
        if ![d.x, d.y, d.z, action.executed.yaw_change_rad, c.x, c.y, c.z, action.commanded.yaw_change_rad].iter().all(|v| v.is_finite()) {
            let e = self.error(&topic, InputErrorKind::NotFinite, format!("step {}: a displacement or yaw change is not finite", action.step));
            self.count(&e);
            return Err(e);
        }
        let end_ns = action.header.stamp.as_nanos();
        if let Some((step, stamp)) = self.last_action_in {
            if action.step <= step || end_ns <= stamp {
                let what = if action.step == step { "repeated" } else { "out of order" };
                let e = self.error(&topic, InputErrorKind::OutOfOrder, format!("step {} ({what}) at {end_ns} ns after step {step} at {stamp} ns", action.step));
                self.count(&e);
                return Err(e);
            }
            if action.step > step + 1 {
                self.stats.action_gaps += 1;
                self.notices.push(Notice::Gap { after: step, to: action.step });
            }
        }
        self.last_action_in = Some((action.step, end_ns));
        if self.cfg.step_source == StepSource::Frames {
            return Ok(Vec::new());
        }
        self.enqueue(Event::Action { step: action.step, end_ns }, now_ns);
        Ok(self.work(now_ns, false))
    }

    /// Works off events that have waited `max_wait_s` (call it periodically).
    pub fn tick(&mut self, now_ns: i64) -> Vec<Estimate> {
        self.work(now_ns, false)
    }

    /// Works off every queued event with the tactile frames there are (the end of a recording).
    pub fn finish(&mut self) -> Vec<Estimate> {
        self.work(i64::MAX, true)
    }

    fn enqueue(&mut self, event: Event, now_ns: i64) {
        if self.queue.len() >= QUEUE_LIMIT {
            self.queue.pop_front();
            self.stats.dropped_overflow += 1;
            self.notices.push(Notice::Overflow);
        }
        self.queue.push_back((event, now_ns));
    }

    /// Processes the queue in order while its head can be paired.
    fn work(&mut self, now_ns: i64, all: bool) -> Vec<Estimate> {
        let mut out = Vec::new();
        while let Some((event, arrived)) = self.queue.front() {
            let newest = self.tactile.back().map(|t| t.stamp_ns);
            // A tracked frame between executed steps needs no touch: it is taken or ignored at once.
            let needs_touch = match event {
                Event::Frame(_) => self.running.is_none() || self.cfg.step_source == StepSource::Frames,
                Event::Action { .. } => true,
            };
            let ready = all || !needs_touch || newest.is_some_and(|n| n >= event.stamp_ns()) || now_ns.saturating_sub(*arrived) >= self.cfg.max_wait_ns;
            if !ready {
                break;
            }
            let Some((event, _)) = self.queue.pop_front() else { break };
            if let Some(e) = self.process(event) {
                self.stats.estimates += 1;
                out.push(e);
            }
        }
        out
    }

    fn process(&mut self, event: Event) -> Option<Estimate> {
        match (event, self.cfg.step_source) {
            (Event::Frame(tracked), _) if self.running.is_none() => self.start(tracked),
            (Event::Frame(tracked), StepSource::Frames) => self.frame_step(tracked),
            (Event::Frame(tracked), StepSource::Actions) => self.observe(tracked),
            (Event::Action { step, .. }, _) if self.running.is_none() => {
                self.stats.dropped_not_started += 1;
                self.notices.push(Notice::NotStarted { step });
                None
            }
            (Event::Action { step, end_ns }, _) => self.action_step(step, end_ns),
        }
    }

    /// The tactile frame nearest `t` (the earlier on a tie), if within tolerance and complete.
    fn pair(&mut self, what: &str, t: i64) -> Option<Touch> {
        let i = self.tactile.partition_point(|f| f.stamp_ns < t);
        let candidates = [i.checked_sub(1), (i < self.tactile.len()).then_some(i)];
        let best = candidates.into_iter().flatten().min_by_key(|&k| (self.tactile[k].stamp_ns - t).abs());
        let skew = best.map(|k| (self.tactile[k].stamp_ns - t).abs());
        let reason = match best {
            Some(k) if skew.unwrap_or(i64::MAX) <= self.cfg.tactile_tolerance_ns => match self.tactile[k].complete {
                true => {
                    let s = skew.unwrap_or(0) as u64;
                    self.stats.paired += 1;
                    self.stats.skew_sum_ns += s;
                    self.stats.skew_max_ns = self.stats.skew_max_ns.max(s);
                    return Some(self.tactile[k].clone());
                }
                false => SkipReason::PartialTactile,
            },
            _ => SkipReason::NoTactile { skew_ns: skew },
        };
        match reason {
            SkipReason::PartialTactile => self.stats.skipped_partial_tactile += 1,
            SkipReason::NoTactile { .. } => self.stats.skipped_no_tactile += 1,
        }
        self.notices.push(Notice::Skipped { what: what.to_string(), stamp_ns: t, reason });
        None
    }

    fn start(&mut self, tracked: Tracked) -> Option<Estimate> {
        let touch = self.pair("start", tracked.stamp_ns)?;
        let l = self.layout;
        let physics0 = sample_physics0(1, l.objects, self.physics_dim, self.physics_init_std, self.cfg.seed, Device::Cpu);
        let run = EstimatorRun::start(&self.model.estimator, &tracked.objects, &touch.tools, &touch.codes, &physics0, self.no_tactile);
        let step = match self.cfg.step_source {
            StepSource::Frames => 0,
            StepSource::Actions => self.last_action_in.map_or(0, |(s, _)| s),
        };
        self.running = Some(Running { run, frame_id: tracked.frame_id, step, tools: touch.tools, last_action: None, last_step_duration_ns: None, last_motion_ns: None });
        self.stats.starts += 1;
        self.notices.push(Notice::Started { stamp_ns: tracked.stamp_ns, step });
        self.estimate(EstimateKind::Start, tracked.stamp_ns)
    }

    /// Stepping on frames: one estimator step to this frame's touch, then vision if the policy
    /// takes the frame.
    fn frame_step(&mut self, tracked: Tracked) -> Option<Estimate> {
        let touch = self.pair("frame step", tracked.stamp_ns)?;
        let (still, gap, policy) = (self.cfg.still_motion_m, self.cfg.push_gap_ns, self.cfg.vision);
        let r = self.running.as_mut()?;
        r.run.step(&self.model.estimator, &touch.tools, &touch.codes);
        let moved = mean_distance(&r.tools, &touch.tools) > still;
        if moved {
            r.last_motion_ns = Some(tracked.stamp_ns);
        }
        r.tools = touch.tools;
        r.step += 1;
        let take = match policy {
            Vision::EveryFrame => true,
            Vision::BetweenPushes => !moved && r.last_motion_ns.is_none_or(|m| tracked.stamp_ns - m >= gap),
            Vision::StartOnly | Vision::TaskDefault => false,
        };
        if take {
            r.run.observe(&tracked.objects);
            self.stats.observations_taken += 1;
        } else {
            self.stats.observations_ignored += 1;
        }
        self.stats.steps += 1;
        self.estimate(EstimateKind::Step, tracked.stamp_ns)
    }

    /// Stepping on actions: a tracked frame between steps.
    fn observe(&mut self, tracked: Tracked) -> Option<Estimate> {
        let (gap, policy) = (self.cfg.push_gap_ns, self.cfg.vision);
        let r = self.running.as_mut()?;
        let take = match policy {
            Vision::EveryFrame => true,
            Vision::BetweenPushes => r.last_motion_ns.is_none_or(|m| tracked.stamp_ns - m >= gap),
            Vision::StartOnly | Vision::TaskDefault => false,
        };
        if !take {
            self.stats.observations_ignored += 1;
            return None;
        }
        r.run.observe(&tracked.objects);
        self.stats.observations_taken += 1;
        self.estimate(EstimateKind::Observation, tracked.stamp_ns)
    }

    /// One executed step. A step that directly follows the previous one starts from that step's
    /// touch; the first of a push starts from the tactile frame nearest its start (its end minus
    /// the last step's duration), since the robot moved in between without reported steps.
    fn action_step(&mut self, step: u32, end_ns: i64) -> Option<Estimate> {
        let touch = self.pair(&format!("action step {step}"), end_ns)?;
        let (gap, first_duration) = (self.cfg.push_gap_ns, self.cfg.first_step_duration_ns);
        let r = self.running.as_ref()?;
        let follows = r.last_action.is_some_and(|(t, s)| step == s + 1 && end_ns - t <= gap);
        let start_touch = match follows {
            true => None,
            false => {
                let duration = r.last_step_duration_ns.unwrap_or(first_duration);
                let start = end_ns - duration;
                // Not a step of its own: no skew is counted and no notice is given if none pairs.
                let i = self.tactile.partition_point(|f| f.stamp_ns < start);
                [i.checked_sub(1), (i < self.tactile.len()).then_some(i)]
                    .into_iter()
                    .flatten()
                    .min_by_key(|&k| (self.tactile[k].stamp_ns - start).abs())
                    .map(|k| self.tactile[k].clone())
                    .filter(|f| f.complete && (f.stamp_ns - start).abs() <= self.cfg.tactile_tolerance_ns && f.stamp_ns < touch.stamp_ns)
            }
        };
        let r = self.running.as_mut()?;
        if let Some(s) = start_touch {
            r.run.set_touch(&s.tools, &s.codes);
        }
        if follows {
            r.last_step_duration_ns = r.last_action.map(|(t, _)| end_ns - t);
        }
        r.run.step(&self.model.estimator, &touch.tools, &touch.codes);
        r.tools = touch.tools;
        r.last_action = Some((end_ns, step));
        r.last_motion_ns = Some(end_ns);
        r.step = step;
        self.stats.steps += 1;
        self.estimate(EstimateKind::Step, end_ns)
    }

    /// The running estimate as published (`None` when not running).
    fn estimate(&self, kind: EstimateKind, stamp_ns: i64) -> Option<Estimate> {
        let l = self.layout;
        let r = self.running.as_ref()?;
        Some(Estimate {
            kind,
            stamp: Time::from_nanos(stamp_ns),
            frame_id: r.frame_id.clone(),
            step: r.step,
            objects: r.run.objects(),
            object_ids: (0..l.objects as u32).flat_map(|o| std::iter::repeat_n(o + 1, l.points as usize)).collect(),
            num_objects: l.objects as u32,
            physics_dim: self.physics_dim as u32,
            physics: r.run.physics(),
        })
    }

    fn error(&self, topic: &str, kind: InputErrorKind, reason: String) -> InputError {
        InputError { topic: topic.to_string(), kind, reason }
    }

    fn count(&mut self, e: &InputError) {
        match e.kind {
            InputErrorKind::Malformed => self.stats.rejected_malformed += 1,
            InputErrorKind::NotFinite => self.stats.rejected_not_finite += 1,
            InputErrorKind::Layout => self.stats.rejected_layout += 1,
            InputErrorKind::OutOfOrder => self.stats.rejected_out_of_order += 1,
        }
    }

    /// A particle cloud, checked: fields x y z (float32) object (uint32); the checkpoint's
    /// objects, `P` points each, object-major, numbered from 1; finite.
    fn tracked_of(&self, cloud: &PointCloud2) -> Result<Tracked, InputError> {
        let topic = &self.cfg.topics.particles;
        let bad = |kind, reason: String| InputError { topic: topic.clone(), kind, reason };
        let xyz = cloud.read_xyz().map_err(|e| bad(InputErrorKind::Malformed, e.to_string()))?;
        let ids = cloud.read_column::<u32>("object").map_err(|e| bad(InputErrorKind::Malformed, e.to_string()))?;
        let (o, p) = (self.layout.objects as usize, self.layout.points as usize);
        let objects = ids.iter().copied().max().unwrap_or(0) as usize;
        if objects != o || xyz.len() != o * p {
            return Err(bad(InputErrorKind::Layout, format!("{} points of {objects} objects; checkpoint {} was trained on {o} objects of {p} points", xyz.len(), self.cfg.checkpoint)));
        }
        if let Some(k) = ids.iter().enumerate().position(|(k, &id)| id as usize != k / p + 1) {
            return Err(bad(InputErrorKind::Malformed, format!("point {k} has object {}; points must be object-major, {p} per object, numbered from 1", ids[k])));
        }
        if let Some(k) = xyz.iter().position(|q| !q.iter().all(|v| v.is_finite())) {
            return Err(bad(InputErrorKind::NotFinite, format!("point {k} is {:?}", xyz[k])));
        }
        Ok(Tracked { stamp_ns: cloud.header.stamp.as_nanos(), frame_id: cloud.header.frame_id.clone(), objects: xyz })
    }

    /// A tactile cloud, checked: fields x y z sensor z0..z4; `P` points per bubble, grouped by
    /// bubble; finite. One bubble's points alone make an incomplete frame (kept, but no step
    /// pairs with it, as in training).
    fn touch_of(&self, cloud: &PointCloud2) -> Result<Touch, InputError> {
        let topic = &self.cfg.topics.tactile;
        let bad = |kind, reason: String| InputError { topic: topic.clone(), kind, reason };
        let xyz = cloud.read_xyz().map_err(|e| bad(InputErrorKind::Malformed, e.to_string()))?;
        let sensor = cloud.read_column::<u32>("sensor").map_err(|e| bad(InputErrorKind::Malformed, e.to_string()))?;
        let columns = (0..CODE_DIM).map(|k| cloud.read_column::<f32>(&format!("z{k}"))).collect::<Result<Vec<_>, _>>().map_err(|e| bad(InputErrorKind::Malformed, e.to_string()))?;
        let (t, p) = (self.layout.tools as usize, self.layout.points as usize);
        if xyz.is_empty() || xyz.len() % p != 0 || xyz.len() > t * p {
            return Err(bad(InputErrorKind::Malformed, format!("{} points; {p} per bubble for up to {t} bubbles expected", xyz.len())));
        }
        for group in sensor.chunks(p) {
            if group.iter().any(|&s| s != group[0]) {
                return Err(bad(InputErrorKind::Malformed, format!("the sensor field changes within a group of {p} points: {group:?}")));
            }
        }
        let codes: Vec<[f32; CODE_DIM]> = (0..xyz.len()).map(|i| std::array::from_fn(|k| columns[k][i])).collect();
        if let Some(k) = xyz.iter().position(|q| !q.iter().all(|v| v.is_finite())) {
            return Err(bad(InputErrorKind::NotFinite, format!("point {k} is {:?}", xyz[k])));
        }
        if let Some(k) = codes.iter().position(|c| !c.iter().all(|v| v.is_finite())) {
            return Err(bad(InputErrorKind::NotFinite, format!("point {k}'s code is {:?}", codes[k])));
        }
        Ok(Touch { stamp_ns: cloud.header.stamp.as_nanos(), complete: xyz.len() == t * p, tools: xyz, codes })
    }
}

/// Mean distance between corresponding points (infinite when the counts differ).
fn mean_distance(a: &[[f32; 3]], b: &[[f32; 3]]) -> f32 {
    if a.len() != b.len() || a.is_empty() {
        return f32::INFINITY;
    }
    a.iter().zip(b).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()).sum::<f32>() / a.len() as f32
}
