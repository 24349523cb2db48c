//! Model-predictive control by MPPI (paper section III-E "Model-Predictive Control", appendix C
//! "Planning Implementation Details") and the box-pushing and dense-packing task layers
//! (sections IV-E "Action Space" and IV-F "Planning Cost Functions"), pure: no ROS, no model, no
//! clock, no files.
//!
//! # MPPI
//!
//! [`Mppi::optimize`] reads as the paper's loop, `iteration_count` times:
//! 1. sample B action sequences of H steps of D numbers around the mean ([`ActionBatch`],
//!    `[B, H, D]`): temporally correlated noise eps_0 = n_0, eps_t = beta eps_{t-1} +
//!    (1 - beta) n_t with n_t ~ N(0, sigma) per dimension, actions a = clamp(mean + eps) into
//!    `[u_min, u_max]`; with `include_mean_sample`, sample 0 is the mean itself;
//! 2. roll all of them out and score them in one batched call ([`RolloutCost::add_costs`]);
//! 3. weight them by softmax(gamma (R - max R)) with R = -cost ([`softmax_weights`]);
//! 4. update the mean with the noise recomputed after clamping, eps := a - mean, so the mean moves
//!    towards what was actually evaluated (and stays within the bounds).
//!
//! The [`Plan`] has both the weighted mean and the best sample (lowest cost over all the call's
//! iterations) with its cost, the last iteration's costs and weights, and the effective sample
//! size. The caller executes the first K steps of either, calls [`Mppi::shift`]`(K)` for the warm
//! start (the rest moves forward, the last step is repeated) and plans again.
//!
//! A learned model plugs in through [`RolloutCost`]: its implementation turns the batch into one
//! tensor, runs the predictor once over the B sequences, and adds each cost term's total per
//! sequence to the cost vector, as Nav2's critics add to theirs. [`add_discounted`] sums per-step
//! costs `[B, T]` with the authors' discount (sum_t 0.8^(T-t-1) c_t for the box cost).
//!
//! Names follow Nav2's MPPI controller and pytorch_mppi where the meaning is the same
//! (`num_samples`, `horizon`, `iteration_count`, `noise_sigma`, `u_min`, `u_max`); `gamma` and
//! `beta` are the paper's. gamma is an inverse temperature: Nav2's `temperature` and
//! pytorch_mppi's `lambda_` are 1/gamma, and Nav2's own `gamma` means something else.
//!
//! Determinism: the noise comes from ChaCha8 seeded by `seed` (an algorithm fixed by its
//! specification) through rand_distr's ziggurat normal, in the order sample, step, dimension;
//! the update is summed in f64 in a fixed order. The same seed, config and costs give the same
//! plan bit for bit on one platform; across platforms too, except that the ziggurat's rare tail
//! and wedge draws call the platform's `exp`/`ln`. `reset()` restarts the stream; `shift()` does
//! not, so successive replans see fresh noise.
//!
//! Following the authors' code (`planning/planner.py`, `samplers.py`): the first noise step is
//! n_0 itself, so sigma is the standard deviation of the first action's noise and later steps
//! settle at sigma sqrt((1 - beta) / (1 + beta)) (0.82 sigma at beta = 0.2); the filter runs on
//! the unclamped noise. Note that PDDM (Nagabandi et al., whose notation the paper cites) puts
//! beta on the *new* sample instead; the formula here is the authors' code.
//!
//! Left out, and said so:
//! - MPPI's control-cost term (Nav2's `gamma`, pytorch_mppi's noise-weighted action cost): the
//!   authors' weights are the softmax of the task reward alone.
//! - Covariance adaptation: sigma is fixed, only the mean is updated (as the authors' planner).
//! - The best sample is taken over all iterations of a call, where the authors keep the last
//!   iteration's; with sample 0 the mean, it is never worse than the mean the call started from.
//!   The authors' sampler has no mean sample; set `include_mean_sample: false` for theirs.
//! - The tasks' samplers and costs and the authors' holding of one noise draw for several steps
//!   (`num_repeat`) belong to the task layer (below).
//! - No threads: the time goes into the one batched rollout, which is the model's to spread.
//! - Speed is not asserted here; the rollout dominates, and it is measured with the model.
//!
//! # Task layer: box pushing
//!
//! The paper's box planner samples macro pushes rather than MPPI's per-step noise, re-weighting
//! the sampling distribution with the same [`softmax_weights`]:
//! - Tool paths: an end-effector pose ([`EePose`]: position and yaw, gripper down) and step
//!   ([`EeStep`], what `robopack_msgs/ActionStep` carries), and the tool (bubble) particles
//!   held rigidly along planned steps ([`tools_in_ee`], [`tool_paths`]: `[B, H+1, T*P, 3]`),
//!   the predictor's rollout input.
//! - [`PushBatch`] and [`ParticleModel`]: B candidate pushes (EE start poses and H steps each)
//!   in, predicted object particles `[B, H, N, 3]` out, in one batched call. The learned
//!   implementation lives with the model; this crate sees only the trait.
//! - [`plan_box_push`]: macro pushes [`MacroPush`] `(i, theta, alpha)` decomposed into
//!   `horizon` straight steps, sampled and re-weighted `iteration_count` times, scored by
//!   [`add_goal_costs`] (sum_t 0.8^(H-t-1) mean_i |p_{t,i} - g_i|), returning the best push
//!   with its approach (lift, above the start, descend), its prediction, and the cost of doing
//!   nothing. [`mean_distance`] below [`SUCCESS_DISTANCE_M`] is the paper's success. Settings in
//!   [`BoxPushConfig`]; the sampler's stream is a [`ChaCha8Rng`] the caller owns.
//!
//! # Task layer: dense packing
//!
//! The paper's packing planner pushes a row of objects in the tray inward from one of its ends
//! to make space for the held object, through the same [`PushBatch`] / [`ParticleModel`]:
//! - [`packing_contacts`]: rows ([`PackingRow`]) from the objects' centroids along
//!   [`RowAxis`], and 2 contacts per row ([`PackingContact`], [`RowEnd`]) in front of its outer
//!   objects, from each object's centre and its particles' extent along the row.
//! - [`plan_dense_packing`]: straight pushes of 40..80 steps of 2.5 mm from the contacts along
//!   the row, padded with zero steps to the horizon 80, 150 per plan, scored by the paper's
//!   [`packing_cost`] (sum_x min_y |x - y| - sum_y min_x |x - y| in the table plane, against the
//!   target points of a [`PackingGoal`] in its [`PackingRegion`]) combined over the horizon by
//!   [`add_packing_costs`], plus the bonus r for a push that continues from the EE (first
//!   action zero). The [`PackingPlan`] has the push, its approach, K = 45 steps to execute, the
//!   prediction, the cost of doing nothing and every row's best cost: the cost picks the row.
//!   Settings in [`DensePackingConfig`] ([`ChamferReduction`]: the paper's sums or the authors'
//!   means).
//!
//! Left out of the task layer, and said so:
//! - Dense packing's insertion (lower, open, lift once the pushes have made space) and its
//!   success check: the planner node's loop and the simulated world.
//! - The authors' robot script for boxes that runs correlated-noise [`Mppi`] on 6 mm steps
//!   instead of macro pushes: [`Mppi`] with a [`RolloutCost`] over the same model can do that.
//! - Replanning, executing K steps, backing off between pushes: the planner node's loop.
//! - Collision checks of the approach against the box and the cameras: the approach goes up by
//!   `lift_m` first and comes down at a start that is clear of the box by `clearance_m`.

mod box_pushing;
mod config;
mod dense_packing;
mod mppi;
mod push;
mod rollout;
mod tools;

pub use box_pushing::{add_goal_costs, mean_distance, plan_box_push, BoxPushConfig, BoxPushPlan, MacroPush, SUCCESS_DISTANCE_M};
pub use config::MppiConfig;
pub use dense_packing::{
    add_packing_costs, packing_contacts, packing_cost, plan_dense_packing, ChamferReduction, DensePackingConfig, PackingContact, PackingGoal, PackingPlan, PackingRegion, PackingRow, RowAxis, RowEnd,
};
pub use mppi::{softmax_weights, Mppi, Plan};
pub use push::{ParticleModel, PushBatch};
/// The task planners' seeded stream (ChaCha8), re-exported so callers need no rand crate.
pub use rand_chacha::ChaCha8Rng;
pub use rollout::{add_discounted, ActionBatch, RolloutCost};
pub use tools::{tool_paths, tools_in_ee, EePose, EeStep};

/// Everything the planner can reject or pass on.
#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error("invalid MPPI config field `{field}`: {reason}")]
    Config { field: &'static str, reason: String },
    #[error("{what}: expected {expected} values, got {got}")]
    Shape { what: &'static str, expected: usize, got: usize },
    #[error("mean value {index} is {value}, not finite or outside [u_min, u_max]")]
    MeanOutOfBounds { index: usize, value: f32 },
    #[error("cost of sample {sample} is {value} (NaN or -inf)")]
    NonFiniteCost { sample: usize, value: f32 },
    #[error("no sample has a finite cost")]
    NoFeasibleSample,
    #[error("invalid {what}: {reason}")]
    Input { what: &'static str, reason: String },
    #[error("no push within reach and clear of the box in {draws} draws")]
    NoFeasiblePush { draws: usize },
    #[error("rollout failed: {0}")]
    Rollout(#[source] Box<dyn std::error::Error + Send + Sync>),
}
