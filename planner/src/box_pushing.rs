//! Box pushing (paper IV-E "Action Space", IV-F "Planning Cost Functions", appendix C, and the
//! success measure of section V-D's box-pushing table): sample straight macro pushes, predict
//! each with the learned model in one batch, score them against the goal point cloud,
//! re-weight the sampling distribution, and keep the best push.
//!
//! Following the authors' `EEPositionPlanner` and `StraightLinePushSampler`
//! (`planning/planner.py`, `planning/samplers.py`):
//! - a macro push `(i, theta, alpha)` touches box particle i, moving along theta in the table
//!   plane, having travelled the fraction alpha of the push before the contact point;
//! - iteration 1 draws i uniformly, theta ~ N(atan2(goal centroid - box centroid), theta_std),
//!   alpha ~ U[0, 1]; later iterations draw theta ~ N(theta_mu, theta_std) and
//!   alpha ~ N(alpha_mu, alpha_std) around the means of the previous iteration's samples
//!   weighted by softmax(gamma (R - max R)), R = -cost, and i from the summed weights per particle;
//! - a start closer than `clearance_m` to a box particle (in xy) gets alpha += 0.05 until clear;
//! - the cost is the authors' reward with the sign flipped,
//!   sum_t discount^(H-t-1) mean_i |p_{t,i} - g_i| (corresponding particles, metres, base frame).
//!
//! Where this differs from their code, and why:
//! - alpha gives up at 1 (the push would never reach the contact point) and the draw is
//!   rejected; theirs lets alpha grow without bound. Starts *and* ends outside the reach bounds
//!   are rejected (theirs: starts, against a hard-coded table edge). Each sample gets at most
//!   `max_draws_per_sample` draws, then planning fails with [`PlannerError::NoFeasiblePush`]
//!   instead of looping for ever.
//! - The particle choice: theirs is the softmax of the per-particle mean reward with unsampled
//!   particles at reward 0, which (rewards being negative) makes an unsampled particle the most
//!   likely one. Ours is the summed MPPI weight per particle mixed with `particle_uniform_mass`
//!   of uniform probability, so every particle keeps at least `particle_uniform_mass / N`.
//! - theta_mu is the weighted circular mean (atan2 of the weighted sines and cosines), not the
//!   linear mean, so angles either side of +-pi average correctly; for samples spread around one
//!   mean the two agree to first order.
//! - One theta per push (theirs draws `[H, 1]` angles and uses them element-wise).
//! - The best push is the lowest cost over all iterations (theirs: of the last iteration).
//! - Steps of 5 mm (`step_m`): our checkpoints learned from 10 Hz particle frames of 0.05 m/s
//!   pushes; the authors' planner used 7.5 mm steps (a 15 cm push in 20).

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Standard, StandardNormal};
use serde::Deserialize;

use crate::{add_discounted, softmax_weights, EePose, EeStep, ParticleModel, PlannerError, PushBatch};

/// The paper's success measure: a trial succeeds when [`mean_distance`] to the goal is below
/// this (metres; the paper's "point-wise MSE < 0.02", about 2 cm).
pub const SUCCESS_DISTANCE_M: f32 = 0.02;

/// The authors' increment of alpha while the start is too close to the box.
const CLEARANCE_ALPHA_STEP: f32 = 0.05;

/// One straight push: EE contact at box particle `particle`, moving along `angle_rad` (from the
/// base x axis, in the table plane, in (-pi, pi]), after travelling the fraction `alpha` in
/// [0, 1] of the push. For push length L = horizon * step_m:
/// start = contact - dir L alpha, end = contact + dir L (1 - alpha), both at the push height.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MacroPush {
    pub particle: usize,
    pub angle_rad: f32,
    pub alpha: f32,
}

impl MacroPush {
    /// The EE start pose (at `config.push_height_m`, yaw `yaw_rad`) and the `config.horizon`
    /// equal straight steps of `config.step_m` along the push direction, yaw unchanged, for the
    /// contact point `contact` (box particle `self.particle`; only its xy is used).
    pub fn start_and_steps(&self, contact: [f32; 3], yaw_rad: f32, config: &BoxPushConfig) -> (EePose, Vec<EeStep>) {
        let (s, c) = self.angle_rad.sin_cos();
        let before = config.push_length_m() * self.alpha;
        let start = EePose { position: [contact[0] - c * before, contact[1] - s * before, config.push_height_m], yaw_rad };
        let step = EeStep { displacement_m: [c * config.step_m, s * config.step_m, 0.0], yaw_change_rad: 0.0 };
        (start, vec![step; config.horizon])
    }
}

/// Box-pushing planner settings. Lengths in metres, angles in radians, in the robot base frame.
/// The default is the paper's (appendix C) and the authors' sampler, with our step length.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoxPushConfig {
    /// Pushes sampled per iteration, B.
    pub num_samples: usize,
    /// Steps per push, H (the model predicts every one).
    pub horizon: usize,
    /// Sample -> predict -> re-weight rounds per [`plan_box_push`] call.
    pub iteration_count: usize,
    /// Inverse temperature of the weights softmax(gamma (R - max R)), in 1/cost units.
    pub gamma: f32,
    /// Length of one step; the push is `horizon * step_m` long. It must match the step the
    /// model was trained on (ours: 5 mm, 10 Hz frames of a 0.05 m/s push; the authors: 7.5 mm).
    pub step_m: f32,
    /// EE height during pushes. Calibration of the rig (table height, where the rod sits in the
    /// bubbles, the rod's length): the caller must set it. The default 0.16 m is a placeholder;
    /// the simulated world's rod wants `sim::scene::EE_PUSH_HEIGHT_M`.
    pub push_height_m: f32,
    /// How far above the push height the EE travels between pushes (the approach).
    pub lift_m: f32,
    /// A start closer than this (xy) to any box particle gets alpha += 0.05 until it is clear.
    pub clearance_m: f32,
    /// Standard deviation of the push angle around its mean.
    pub theta_std_rad: f32,
    /// Standard deviation of alpha around its mean, from the second iteration on.
    pub alpha_std: f32,
    /// Share of uniform probability mixed into the contact-particle choice after the first
    /// iteration, in [0, 1]: every particle keeps at least this / N, so none dies out.
    pub particle_uniform_mass: f32,
    /// Reach bounds `[x, y]`: a push whose start or end leaves them is drawn again. Keep them
    /// inside franka_bridge's workspace (which clamps, not rejects).
    pub workspace_min_m: [f32; 2],
    pub workspace_max_m: [f32; 2],
    /// Draws allowed per sample before planning gives up ([`PlannerError::NoFeasiblePush`]).
    pub max_draws_per_sample: usize,
    /// Discount of the step costs, sum_t discount^(H-t-1) c_t: the last step weighs 1.
    pub discount: f32,
    /// Seed of the sampler's stream, see [`BoxPushConfig::rng`].
    pub seed: u64,
}

impl Default for BoxPushConfig {
    fn default() -> Self {
        BoxPushConfig {
            num_samples: 400,
            horizon: 20,
            iteration_count: 2,
            gamma: 100.0,
            step_m: 0.005,
            push_height_m: 0.16,
            lift_m: 0.05,
            clearance_m: 0.05,
            theta_std_rad: std::f32::consts::FRAC_PI_3,
            alpha_std: 0.25,
            particle_uniform_mass: 0.1,
            workspace_min_m: [0.2, -0.4],
            workspace_max_m: [0.8, 0.4],
            max_draws_per_sample: 100,
            discount: 0.8,
            seed: 0,
        }
    }
}

impl BoxPushConfig {
    /// L = horizon * step_m.
    pub fn push_length_m(&self) -> f32 {
        self.horizon as f32 * self.step_m
    }

    /// The sampler's stream at the start of `seed` (ChaCha8: the same seed gives the same
    /// stream on every platform). The caller keeps it across calls so replans see fresh draws.
    pub fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(self.seed)
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), PlannerError> {
        let bad = |field: &'static str, reason: String| Err(PlannerError::Config { field, reason });
        for (field, count) in [("num_samples", self.num_samples), ("horizon", self.horizon), ("iteration_count", self.iteration_count), ("max_draws_per_sample", self.max_draws_per_sample)] {
            if count == 0 {
                return bad(field, "must be at least 1".into());
            }
        }
        for (field, value) in [("gamma", self.gamma), ("step_m", self.step_m)] {
            if !(value.is_finite() && value > 0.0) {
                return bad(field, format!("must be finite and > 0, got {value}"));
            }
        }
        if !self.push_height_m.is_finite() {
            return bad("push_height_m", format!("must be finite, got {}", self.push_height_m));
        }
        for (field, value) in [("lift_m", self.lift_m), ("clearance_m", self.clearance_m), ("theta_std_rad", self.theta_std_rad), ("alpha_std", self.alpha_std)] {
            if !(value.is_finite() && value >= 0.0) {
                return bad(field, format!("must be finite and >= 0, got {value}"));
            }
        }
        if !(0.0..=1.0).contains(&self.particle_uniform_mass) {
            return bad("particle_uniform_mass", format!("must be in [0, 1], got {}", self.particle_uniform_mass));
        }
        if let Some(i) = (0..2).find(|&i| !(self.workspace_min_m[i].is_finite() && self.workspace_max_m[i].is_finite() && self.workspace_min_m[i] < self.workspace_max_m[i])) {
            return bad("workspace_min_m", format!("axis {i} must be finite with min < max, got [{}, {}]", self.workspace_min_m[i], self.workspace_max_m[i]));
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return bad("discount", format!("must be in (0, 1], got {}", self.discount));
        }
        Ok(())
    }

    fn within_reach(&self, p: [f32; 3]) -> bool {
        (0..2).all(|i| p[i] >= self.workspace_min_m[i] && p[i] <= self.workspace_max_m[i])
    }
}

/// What [`plan_box_push`] found: the lowest-cost push of all iterations, with what a caller
/// needs to execute it (approach, start, steps) and to judge it (prediction, costs, distances).
#[derive(Debug, Clone, PartialEq)]
pub struct BoxPushPlan {
    pub push: MacroPush,
    /// EE poses visited in order before the first step, yaw kept at the current EE yaw:
    /// lift (current xy, push height + lift), above the start (start xy, push height + lift),
    /// down to the start. The model does not predict them.
    pub approach: [EePose; 3],
    /// Where the steps begin (the approach's last pose).
    pub start: EePose,
    /// The push's `horizon` steps.
    pub steps: Vec<EeStep>,
    /// The model's object particles after each step, `[H, N, 3]`.
    pub predicted: Vec<f32>,
    /// The push's cost, sum_t discount^(H-t-1) mean_i |p_{t,i} - g_i|.
    pub cost: f32,
    /// [`mean_distance`] of the last predicted step to the goal.
    pub final_distance: f32,
    /// The cost of not moving: the current particles held for H steps. A plan worth executing
    /// has `cost < do_nothing_cost`.
    pub do_nothing_cost: f32,
    /// [`mean_distance`] of the current particles to the goal.
    pub current_distance: f32,
    /// The iteration (from 0) whose sample this is.
    pub iteration: usize,
}

/// The mean distance between corresponding particles, mean_i |p_i - g_i| in metres: the
/// per-step cost, and the success measure (success when below [`SUCCESS_DISTANCE_M`]). NaN for
/// no particles. Panics if the two sets differ in length.
pub fn mean_distance(particles: &[[f32; 3]], goal: &[[f32; 3]]) -> f32 {
    assert_eq!(particles.len(), goal.len(), "particles and goal must correspond one to one");
    mean_distance_flat(particles.as_flattened(), goal)
}

/// [`mean_distance`] of `[N, 3]` flat particles.
fn mean_distance_flat(particles: &[f32], goal: &[[f32; 3]]) -> f32 {
    let sum: f64 = particles.chunks_exact(3).zip(goal).map(|(p, g)| ((p[0] - g[0]).powi(2) + (p[1] - g[1]).powi(2) + (p[2] - g[2]).powi(2)).sqrt() as f64).sum();
    (sum / goal.len() as f64) as f32
}

/// Adds the box cost of B predicted pushes, sum_t discount^(H-t-1) mean_i |p_{t,i} - g_i|, to
/// `costs` (length B), for predictions `[B, H, N, 3]` with N = `goal.len()`.
pub fn add_goal_costs(predicted: &[f32], goal: &[[f32; 3]], horizon: usize, discount: f32, costs: &mut [f32]) -> Result<(), PlannerError> {
    let frame = goal.len() * 3;
    if frame == 0 || predicted.len() != costs.len() * horizon * frame {
        return Err(PlannerError::Shape { what: "predicted particles [B, H, N, 3]", expected: costs.len() * horizon * frame, got: predicted.len() });
    }
    let step_costs: Vec<f32> = predicted.chunks_exact(frame).map(|p| mean_distance_flat(p, goal)).collect();
    add_discounted(&step_costs, horizon, discount, costs)
}

/// Plans one push of the box `box_particles` (all N object particles, base frame) towards
/// `goal` (one target per particle) from the EE at `ee_now`: `iteration_count` rounds of
/// drawing `num_samples` pushes from `rng`, one batched `model.predict` and re-weighting; see
/// the module documentation. The same config, inputs, model and `rng` state give the same plan.
pub fn plan_box_push<M: ParticleModel>(
    config: &BoxPushConfig,
    box_particles: &[[f32; 3]],
    goal: &[[f32; 3]],
    ee_now: &EePose,
    model: &mut M,
    rng: &mut ChaCha8Rng,
) -> Result<BoxPushPlan, PlannerError> {
    config.validate()?;
    check_inputs(box_particles, goal, ee_now)?;
    let (n, h) = (box_particles.len(), config.horizon);
    let current_distance = mean_distance(box_particles, goal);
    let mut do_nothing = [0.0f32];
    add_discounted(&vec![current_distance; h], h, config.discount, &mut do_nothing)?;

    let mut sampler = PushSampler::initial(box_particles, goal);
    let mut best: Option<Best> = None;
    for iteration in 0..config.iteration_count {
        let mut pushes = Vec::with_capacity(config.num_samples);
        let mut batch = PushBatch { starts: Vec::with_capacity(config.num_samples), steps: Vec::with_capacity(config.num_samples * h), horizon: h };
        for _ in 0..config.num_samples {
            let (push, start, steps) = sampler.draw(rng, box_particles, ee_now.yaw_rad, config)?;
            pushes.push(push);
            batch.starts.push(start);
            batch.steps.extend(steps);
        }
        let predicted = model.predict(&batch).map_err(|e| PlannerError::Rollout(Box::new(e)))?;
        let mut costs = vec![0.0f32; config.num_samples];
        add_goal_costs(&predicted, goal, h, config.discount, &mut costs)?;
        let weights = softmax_weights(&costs, config.gamma)?;
        // The first sample with the lowest cost; softmax_weights made sure one is finite.
        let (arg, &lowest) = costs.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1)).ok_or(PlannerError::NoFeasibleSample)?;
        if best.as_ref().is_none_or(|b| lowest < b.cost) {
            let frames = h * n * 3;
            best = Some(Best { push: pushes[arg], start: batch.starts[arg], predicted: predicted[arg * frames..(arg + 1) * frames].to_vec(), cost: lowest, iteration });
        }
        sampler = PushSampler::reweighted(&pushes, &weights, n, config.particle_uniform_mass);
    }
    let Best { push, start, predicted, cost, iteration } = best.ok_or(PlannerError::NoFeasibleSample)?;
    let final_distance = mean_distance_flat(&predicted[(h - 1) * n * 3..], goal);
    let high = config.push_height_m + config.lift_m;
    let [x, y, _] = ee_now.position;
    let approach = [EePose { position: [x, y, high], yaw_rad: ee_now.yaw_rad }, EePose { position: [start.position[0], start.position[1], high], yaw_rad: ee_now.yaw_rad }, start];
    let (_, steps) = push.start_and_steps(box_particles[push.particle], ee_now.yaw_rad, config);
    Ok(BoxPushPlan { push, approach, start, steps, predicted, cost, final_distance, do_nothing_cost: do_nothing[0], current_distance, iteration })
}

/// The lowest-cost sample so far, with its prediction `[H, N, 3]`.
struct Best {
    push: MacroPush,
    start: EePose,
    predicted: Vec<f32>,
    cost: f32,
    iteration: usize,
}

fn check_inputs(box_particles: &[[f32; 3]], goal: &[[f32; 3]], ee_now: &EePose) -> Result<(), PlannerError> {
    if box_particles.is_empty() {
        return Err(PlannerError::Input { what: "box_particles", reason: "no particles".into() });
    }
    if goal.len() != box_particles.len() {
        return Err(PlannerError::Shape { what: "goal (one target per box particle)", expected: box_particles.len(), got: goal.len() });
    }
    for (what, points) in [("box_particles", box_particles), ("goal", goal)] {
        if let Some(k) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(PlannerError::Input { what, reason: format!("particle {k} is not finite: {:?}", points[k]) });
        }
    }
    if !(ee_now.position.iter().all(|v| v.is_finite()) && ee_now.yaw_rad.is_finite()) {
        return Err(PlannerError::Input { what: "ee_now", reason: format!("not finite: {ee_now:?}") });
    }
    Ok(())
}

/// The distribution pushes are drawn from: theta ~ N(theta_mu, theta_std), alpha ~ U[0, 1]
/// (`alpha_mu` None) or N(alpha_mu, alpha_std) clamped to [0, 1], the contact particle from
/// `particle_probs` (summing to 1).
#[derive(Debug, Clone, PartialEq)]
struct PushSampler {
    theta_mu: f32,
    alpha_mu: Option<f32>,
    particle_probs: Vec<f32>,
}

impl PushSampler {
    /// Iteration 1: uniform particles, theta around the direction from the box's centroid to
    /// the goal's (atan2(0, 0) = 0 when they coincide), alpha uniform.
    fn initial(box_particles: &[[f32; 3]], goal: &[[f32; 3]]) -> PushSampler {
        let centroid = |p: &[[f32; 3]]| p.iter().fold([0.0f32; 2], |a, q| [a[0] + q[0], a[1] + q[1]]).map(|s| s / p.len() as f32);
        let (b, g) = (centroid(box_particles), centroid(goal));
        let n = box_particles.len();
        PushSampler { theta_mu: (g[1] - b[1]).atan2(g[0] - b[0]), alpha_mu: None, particle_probs: vec![1.0 / n as f32; n] }
    }

    /// The next iteration's distribution from weighted samples: theta_mu the weighted circular
    /// mean, alpha_mu the weighted mean of the (clearance-adjusted) alphas, particle
    /// probabilities (1 - m) W_i + m / N with W_i the summed weight of the samples at particle i.
    fn reweighted(pushes: &[MacroPush], weights: &[f32], n: usize, uniform_mass: f32) -> PushSampler {
        let (mut sin, mut cos, mut alpha) = (0.0f64, 0.0f64, 0.0f64);
        let mut summed = vec![0.0f64; n];
        for (push, &w) in pushes.iter().zip(weights) {
            let w = w as f64;
            sin += w * (push.angle_rad as f64).sin();
            cos += w * (push.angle_rad as f64).cos();
            alpha += w * push.alpha as f64;
            summed[push.particle] += w;
        }
        let m = uniform_mass as f64;
        let particle_probs = summed.iter().map(|w| ((1.0 - m) * w + m / n as f64) as f32).collect();
        PushSampler { theta_mu: sin.atan2(cos) as f32, alpha_mu: Some((alpha as f32).clamp(0.0, 1.0)), particle_probs }
    }

    /// One feasible push: draws (particle, theta, alpha) in that order, pushes the start clear
    /// of the box, and draws again while the start or end is out of reach or no alpha <= 1 is
    /// clear, at most `max_draws_per_sample` times.
    fn draw(&self, rng: &mut ChaCha8Rng, box_particles: &[[f32; 3]], yaw_rad: f32, config: &BoxPushConfig) -> Result<(MacroPush, EePose, Vec<EeStep>), PlannerError> {
        for _ in 0..config.max_draws_per_sample {
            let particle = self.draw_particle(rng);
            let z: f64 = StandardNormal.sample(rng);
            let theta = wrap_angle(self.theta_mu + config.theta_std_rad * z as f32);
            let alpha = match self.alpha_mu {
                None => Standard.sample(rng),
                Some(mu) => {
                    let z: f64 = StandardNormal.sample(rng);
                    (mu + config.alpha_std * z as f32).clamp(0.0, 1.0)
                }
            };
            let contact = box_particles[particle];
            let Some(alpha) = clear_alpha(contact, theta, alpha, box_particles, config) else { continue };
            let push = MacroPush { particle, angle_rad: theta, alpha };
            let (start, steps) = push.start_and_steps(contact, yaw_rad, config);
            let (s, c) = theta.sin_cos();
            let after = config.push_length_m() * (1.0 - alpha);
            let end = [contact[0] + c * after, contact[1] + s * after, config.push_height_m];
            if config.within_reach(start.position) && config.within_reach(end) {
                return Ok((push, start, steps));
            }
        }
        Err(PlannerError::NoFeasiblePush { draws: config.max_draws_per_sample })
    }

    /// Index i with probability particle_probs[i], by the cumulative sum of one U[0, 1) draw.
    fn draw_particle(&self, rng: &mut ChaCha8Rng) -> usize {
        let u: f64 = Standard.sample(rng);
        let mut target = u * self.particle_probs.iter().map(|&p| p as f64).sum::<f64>();
        for (i, &p) in self.particle_probs.iter().enumerate() {
            target -= p as f64;
            if target < 0.0 {
                return i;
            }
        }
        // Rounding left a sliver past the end: the last particle with any probability.
        self.particle_probs.iter().rposition(|&p| p > 0.0).unwrap_or(0)
    }
}

/// The smallest alpha + k * 0.05 (k = 0, 1, ...) whose start is at least `clearance_m` (xy)
/// from every box particle, or None once it would exceed 1 (the authors' rule, capped).
fn clear_alpha(contact: [f32; 3], theta: f32, alpha: f32, box_particles: &[[f32; 3]], config: &BoxPushConfig) -> Option<f32> {
    let (s, c) = theta.sin_cos();
    let clearance_sq = config.clearance_m * config.clearance_m;
    // alpha + k * step overshoots 1 by rounding only: 1 + 1e-6 still counts as 1.
    (0..).map(|k| alpha + k as f32 * CLEARANCE_ALPHA_STEP).take_while(|&a| a <= 1.0 + 1e-6).map(|a| a.min(1.0)).find(|&a| {
        let before = config.push_length_m() * a;
        let start = [contact[0] - c * before, contact[1] - s * before];
        box_particles.iter().all(|p| (p[0] - start[0]).powi(2) + (p[1] - start[1]).powi(2) >= clearance_sq)
    })
}

/// The angle in (-pi, pi].
fn wrap_angle(a: f32) -> f32 {
    let w = a.sin().atan2(a.cos());
    if w <= -std::f32::consts::PI {
        std::f32::consts::PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    /// A rigid box the EE pushes as a point: once the EE, after a step, is within
    /// `contact_radius_m` (xy) of the box's rectangle, the box moves by that step's displacement
    /// turned by `deflection_rad` (0: the box goes where it is pushed; otherwise it slides off
    /// sideways, as a box with a heavy corner would). Records every batch it sees.
    struct RigidBox {
        particles: Vec<[f32; 3]>,
        min_xy: [f32; 2],
        max_xy: [f32; 2],
        contact_radius_m: f32,
        deflection_rad: f32,
        seen: Vec<PushBatch>,
    }

    /// 20 particles on a 5 x 4 grid over an 18 x 9.5 cm box centred at (0.5, 0), at z 0.02.
    fn rigid_box() -> RigidBox {
        let (min_xy, max_xy) = ([0.41, -0.0475], [0.59, 0.0475]);
        let particles = (0..5).flat_map(|i| (0..4).map(move |j| [0.41 + 0.045 * i as f32, -0.0475 + 0.095 / 3.0 * j as f32, 0.02])).collect();
        RigidBox { particles, min_xy, max_xy, contact_radius_m: 0.01, deflection_rad: 0.0, seen: Vec::new() }
    }

    impl ParticleModel for RigidBox {
        type Error = std::convert::Infallible;
        fn predict(&mut self, batch: &PushBatch) -> Result<Vec<f32>, Self::Error> {
            let (s, c) = self.deflection_rad.sin_cos();
            let mut out = Vec::new();
            for (b, start) in batch.starts.iter().enumerate() {
                let (mut ee, mut offset) = ([start.position[0], start.position[1]], [0.0f32; 2]);
                for step in batch.steps_of(b) {
                    let [dx, dy, _] = step.displacement_m;
                    ee = [ee[0] + dx, ee[1] + dy];
                    let gap = |i: usize| (self.min_xy[i] + offset[i] - ee[i]).max(ee[i] - self.max_xy[i] - offset[i]).max(0.0);
                    if gap(0).hypot(gap(1)) < self.contact_radius_m {
                        offset = [offset[0] + c * dx - s * dy, offset[1] + s * dx + c * dy];
                    }
                    out.extend(self.particles.iter().flat_map(|p| [p[0] + offset[0], p[1] + offset[1], p[2]]));
                }
            }
            self.seen.push(batch.clone());
            Ok(out)
        }
    }

    fn shifted(points: &[[f32; 3]], dx: f32, dy: f32) -> Vec<[f32; 3]> {
        points.iter().map(|p| [p[0] + dx, p[1] + dy, p[2]]).collect()
    }

    const EE_NOW: EePose = EePose { position: [0.5, 0.2, 0.2], yaw_rad: 0.3 };

    fn plan(config: &BoxPushConfig, model: &mut RigidBox, goal: &[[f32; 3]]) -> Result<BoxPushPlan, PlannerError> {
        let particles = model.particles.clone();
        plan_box_push(config, &particles, goal, &EE_NOW, model, &mut config.rng())
    }

    /// Circular mean of the push directions of one batch.
    fn mean_angle(batch: &PushBatch) -> f32 {
        let (s, c) = (0..batch.samples()).map(|b| batch.steps_of(b)[0].displacement_m).fold((0.0, 0.0), |(s, c), d| (s + d[1], c + d[0]));
        f32::atan2(s, c)
    }

    #[test]
    fn a_macro_push_is_horizon_equal_steps_from_start_to_end() {
        // L = 20 * 0.005 = 0.1 m; along +y with alpha 0.25: start 2.5 cm before the contact
        // (0.4, 0), end 7.5 cm after it, steps of (0, 5 mm, 0), at the push height.
        let config = BoxPushConfig { push_height_m: 0.13, ..Default::default() };
        let push = MacroPush { particle: 3, angle_rad: FRAC_PI_2, alpha: 0.25 };
        let (start, steps) = push.start_and_steps([0.4, 0.0, 0.02], 0.7, &config);
        assert!((start.position[0] - 0.4).abs() < 1e-6 && (start.position[1] + 0.025).abs() < 1e-6 && start.position[2] == 0.13, "{start:?}");
        assert_eq!(start.yaw_rad, 0.7);
        assert_eq!(steps.len(), 20);
        assert!(steps.iter().all(|s| s.displacement_m[0].abs() < 1e-9 && (s.displacement_m[1] - 0.005).abs() < 1e-9 && s.displacement_m[2] == 0.0 && s.yaw_change_rad == 0.0));
        let end = steps.iter().fold(start, |pose, s| pose.after(s));
        assert!((end.position[1] - 0.075).abs() < 1e-6 && end.yaw_rad == 0.7, "{end:?}");
    }

    #[test]
    fn cost_on_a_hand_case() {
        // N = 2, H = 2, goal (0, 0, 0) and (1, 0, 0). Push 0: step 0 at (0.3, 0.4, 0) and the
        // goal (distances 0.5, 0; mean 0.25), step 1 at (0, 0, 0.1) and (1, 0.1, 0) (0.1, 0.1;
        // mean 0.1): cost 0.8 * 0.25 + 1 * 0.1 = 0.3. Push 1 is at the goal throughout: 0.
        let goal = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]];
        let push0 = [0.3, 0.4, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.1, 1.0, 0.1, 0.0];
        let push1 = [goal.concat(), goal.concat()].concat();
        let mut costs = vec![0.0; 2];
        add_goal_costs(&[push0.to_vec(), push1].concat(), &goal, 2, 0.8, &mut costs).expect("[2, 2, 2, 3]");
        assert!((costs[0] - 0.3).abs() < 1e-6 && costs[1] == 0.0, "{costs:?}");
        assert!((mean_distance(&[[0.3, 0.4, 0.0], [1.0, 0.0, 0.0]], &goal) - 0.25).abs() < 1e-6);
        let err = add_goal_costs(&push0[..9], &goal, 2, 0.8, &mut costs[..1]);
        assert!(matches!(err, Err(PlannerError::Shape { expected: 12, got: 9, .. })), "{err:?}");
    }

    #[test]
    fn reweighting_by_hand() {
        // Weights 0.5, 0.25, 0.25 on angles 0, pi/2, pi/2: weighted sines 0.5, cosines 0.5, so
        // theta_mu = atan2(0.5, 0.5) = pi/4. alpha_mu = 0.5 * 0.2 + 0.25 * 0.6 + 0.25 * 1 = 0.5.
        // Summed weight per particle (N = 3): 0.5, 0.5, 0; with 0.1 uniform mass
        // 0.9 * W + 0.1 / 3 = 0.48333, 0.48333, 0.03333: particle 2 stays possible.
        let pushes = [MacroPush { particle: 0, angle_rad: 0.0, alpha: 0.2 }, MacroPush { particle: 1, angle_rad: FRAC_PI_2, alpha: 0.6 }, MacroPush { particle: 1, angle_rad: FRAC_PI_2, alpha: 1.0 }];
        let next = PushSampler::reweighted(&pushes, &[0.5, 0.25, 0.25], 3, 0.1);
        assert!((next.theta_mu - FRAC_PI_4).abs() < 1e-6, "{next:?}");
        assert!((next.alpha_mu.expect("set") - 0.5).abs() < 1e-6, "{next:?}");
        for (got, want) in next.particle_probs.iter().zip([0.483333, 0.483333, 0.033333]) {
            assert!((got - want).abs() < 1e-6, "{next:?}");
        }
        // Angles either side of pi average to pi, where a linear mean would give 0.
        let across = [MacroPush { particle: 0, angle_rad: PI - 0.1, alpha: 0.5 }, MacroPush { particle: 0, angle_rad: -PI + 0.1, alpha: 0.5 }];
        assert!(PushSampler::reweighted(&across, &[0.5, 0.5], 1, 0.1).theta_mu.abs() > PI - 1e-5);
    }

    #[test]
    fn pushes_the_box_along_plus_x_through_its_minus_x_side() {
        let mut model = rigid_box();
        let goal = shifted(&model.particles, 0.05, 0.0);
        let plan = plan(&BoxPushConfig::default(), &mut model, &goal).expect("feasible");
        // Doing nothing: 5 cm from the goal in every step, 0.05 (1 - 0.8^20) / 0.2 = 0.247117.
        assert!((plan.current_distance - 0.05).abs() < 1e-6 && (plan.do_nothing_cost - 0.247117).abs() < 1e-5, "{plan:?}");
        assert!(plan.push.angle_rad.abs() < 0.15, "angle {}", plan.push.angle_rad);
        assert!(plan.start.position[0] < model.min_xy[0], "starts at {:?}", plan.start);
        assert!(plan.cost < 0.5 * plan.do_nothing_cost && plan.final_distance < SUCCESS_DISTANCE_M, "{plan:?}");
        // One batched prediction per iteration, and the plan is the one the model predicted.
        assert_eq!(model.seen.len(), 2);
        assert_eq!(plan.predicted.len(), 20 * 20 * 3);
        let last = &plan.predicted[19 * 60..];
        let last: Vec<[f32; 3]> = last.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
        assert!((mean_distance(&last, &goal) - plan.final_distance).abs() < 1e-7);
        // Approach: up from here, across, down to the start, at the current yaw.
        let high = 0.16 + 0.05;
        assert_eq!(plan.approach[0], EePose { position: [0.5, 0.2, high], yaw_rad: 0.3 });
        assert_eq!(plan.approach[1], EePose { position: [plan.start.position[0], plan.start.position[1], high], yaw_rad: 0.3 });
        assert_eq!((plan.approach[2], plan.start.position[2], plan.start.yaw_rad), (plan.start, 0.16, 0.3));
        // 20 equal 5 mm steps along the push's angle, yaw unchanged.
        let (s, c) = plan.push.angle_rad.sin_cos();
        let step = EeStep { displacement_m: [0.005 * c, 0.005 * s, 0.0], yaw_change_rad: 0.0 };
        assert_eq!(plan.steps, vec![step; 20]);
    }

    #[test]
    fn a_goal_behind_the_box_is_pushed_towards_across_pi() {
        // Goal 5 cm to -x: theta starts around atan2(0, -0.05) = pi, and the circular mean keeps
        // it there (a linear mean of angles near +-pi would swing to 0).
        let mut model = rigid_box();
        let goal = shifted(&model.particles, -0.05, 0.0);
        let plan = plan(&BoxPushConfig::default(), &mut model, &goal).expect("feasible");
        assert!(plan.push.angle_rad.abs() > PI - 0.15, "angle {}", plan.push.angle_rad);
        assert!(mean_angle(&model.seen[1]).abs() > PI - 0.3, "iteration 2 around {}", mean_angle(&model.seen[1]));
        assert!(plan.final_distance < plan.current_distance);
    }

    #[test]
    fn same_seed_same_plan_other_seed_other_plan() {
        let goal = shifted(&rigid_box().particles, 0.05, 0.0);
        let run = |seed| plan(&BoxPushConfig { seed, num_samples: 100, ..Default::default() }, &mut rigid_box(), &goal).expect("feasible");
        assert_eq!(run(3), run(3));
        assert_ne!(run(3).push, run(4).push);
    }

    #[test]
    fn starts_keep_clear_of_the_box_and_pushes_stay_within_reach() {
        // The reach ends at x = 0.38, 3 cm short of the box's -x side: the +x push through it
        // (which needs a start at x <= 0.36) is out of reach; every push drawn must still be in.
        let mut model = rigid_box();
        let config = BoxPushConfig { workspace_min_m: [0.38, -0.3], ..Default::default() };
        let goal = shifted(&model.particles, 0.05, 0.0);
        let plan = plan(&config, &mut model, &goal).expect("feasible");
        for batch in &model.seen {
            for b in 0..batch.samples() {
                let start = batch.starts[b].position;
                let end = batch.steps_of(b).iter().fold(batch.starts[b], |pose, s| pose.after(s)).position;
                let clear = model.particles.iter().map(|p| (p[0] - start[0]).hypot(p[1] - start[1])).fold(f32::INFINITY, f32::min);
                assert!(clear >= config.clearance_m - 1e-6, "sample {b} starts {clear} m from the box");
                for p in [start, end] {
                    assert!(p[0] >= 0.38 - 1e-6 && p[0] <= 0.8 + 1e-6 && p[1].abs() <= 0.3 + 1e-6, "sample {b} leaves the reach at {p:?}");
                }
            }
        }
        assert!(plan.start.position[0] >= 0.38, "{plan:?}");
    }

    #[test]
    fn reweighting_moves_theta_towards_the_better_angle() {
        // The box slides off 30 degrees to the left of the push (deflection +pi/6), so the push
        // that moves it 5 cm to +x goes along -30 degrees, while iteration 1 is centred on the
        // goal direction 0. The weighted update must move iteration 2 towards -pi/6.
        let mut model = RigidBox { deflection_rad: PI / 6.0, ..rigid_box() };
        let goal = shifted(&model.particles, 0.05, 0.0);
        let plan = plan(&BoxPushConfig::default(), &mut model, &goal).expect("feasible");
        let (first, second) = (mean_angle(&model.seen[0]), mean_angle(&model.seen[1]));
        assert!((second + PI / 6.0).abs() < 0.5 * (first + PI / 6.0).abs(), "iteration 1 around {first}, 2 around {second}");
        assert!((plan.push.angle_rad + PI / 6.0).abs() < 0.2, "angle {}", plan.push.angle_rad);
    }

    #[test]
    fn no_push_within_reach_is_an_error() {
        // The reach is a patch 20 cm away from the box: no push can touch it.
        let mut model = rigid_box();
        let config = BoxPushConfig { workspace_min_m: [0.2, 0.3], workspace_max_m: [0.3, 0.4], max_draws_per_sample: 20, ..Default::default() };
        let goal = shifted(&model.particles, 0.05, 0.0);
        let err = plan(&config, &mut model, &goal).expect_err("out of reach");
        assert!(matches!(err, PlannerError::NoFeasiblePush { draws: 20 }), "{err:?}");
        assert!(model.seen.is_empty());
    }

    #[test]
    fn bad_inputs_and_model_outputs_are_errors() {
        struct Short;
        impl ParticleModel for Short {
            type Error = std::convert::Infallible;
            fn predict(&mut self, batch: &PushBatch) -> Result<Vec<f32>, Self::Error> {
                Ok(vec![0.0; batch.samples()])
            }
        }
        let particles = rigid_box().particles;
        let goal = shifted(&particles, 0.05, 0.0);
        let config = BoxPushConfig { num_samples: 10, ..Default::default() };
        let err = plan_box_push(&config, &particles, &goal, &EE_NOW, &mut Short, &mut config.rng());
        assert!(matches!(err, Err(PlannerError::Shape { expected: 12000, got: 10, .. })), "{err:?}");
        let err = plan_box_push(&config, &particles, &goal[1..], &EE_NOW, &mut rigid_box(), &mut config.rng());
        assert!(matches!(err, Err(PlannerError::Shape { expected: 20, got: 19, .. })), "{err:?}");
        let mut nan = goal.clone();
        nan[4][1] = f32::NAN;
        let err = plan_box_push(&config, &particles, &nan, &EE_NOW, &mut rigid_box(), &mut config.rng());
        assert!(matches!(err, Err(PlannerError::Input { what: "goal", .. })), "{err:?}");
    }

    #[test]
    fn validate_names_the_bad_field() {
        let field_of = |config: BoxPushConfig| match config.validate() {
            Err(PlannerError::Config { field, .. }) => field,
            other => panic!("expected a config error, got {other:?}"),
        };
        BoxPushConfig::default().validate().expect("the default is valid");
        assert_eq!(field_of(BoxPushConfig { horizon: 0, ..Default::default() }), "horizon");
        assert_eq!(field_of(BoxPushConfig { step_m: 0.0, ..Default::default() }), "step_m");
        assert_eq!(field_of(BoxPushConfig { push_height_m: f32::NAN, ..Default::default() }), "push_height_m");
        assert_eq!(field_of(BoxPushConfig { alpha_std: -0.1, ..Default::default() }), "alpha_std");
        assert_eq!(field_of(BoxPushConfig { particle_uniform_mass: 1.5, ..Default::default() }), "particle_uniform_mass");
        assert_eq!(field_of(BoxPushConfig { workspace_max_m: [0.8, -0.5], ..Default::default() }), "workspace_min_m");
        assert_eq!(field_of(BoxPushConfig { discount: 0.0, ..Default::default() }), "discount");
        let config: BoxPushConfig = serde_yaml::from_str("push_height_m: 0.13\nstep_m: 0.0075\n").expect("valid yaml");
        assert_eq!((config.push_height_m, config.num_samples), (0.13, 400));
        assert!((config.push_length_m() - 0.15).abs() < 1e-6);
        assert!(serde_yaml::from_str::<BoxPushConfig>("push_length: 0.15\n").is_err());
    }
}
