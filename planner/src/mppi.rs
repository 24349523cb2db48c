//! The optimiser: sample -> one batched rollout -> cost -> weights -> update, `iteration_count` times.

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::{ActionBatch, MppiConfig, PlannerError, RolloutCost};

/// What one [`Mppi::optimize`] call found. Sequences are flat `[H, D]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub horizon: usize,
    pub action_dim: usize,
    /// The weighted mean after the last update (the next call's starting mean); not itself
    /// evaluated.
    pub mean: Vec<f32>,
    /// The lowest-cost sequence evaluated in any iteration of this call (the authors' planner
    /// executes the best sample).
    pub best: Vec<f32>,
    pub best_cost: f32,
    /// Costs and weights of the last iteration's samples, `[B]`.
    pub costs: Vec<f32>,
    pub weights: Vec<f32>,
    /// 1 / sum_b w_b^2 of the last iteration: B for uniform weights, 1 when one sample has them all.
    pub effective_sample_size: f32,
}

/// MPPI with temporally correlated noise over a [`RolloutCost`]; owns its mean and seeded RNG.
#[derive(Debug, Clone)]
pub struct Mppi {
    config: MppiConfig,
    rng: ChaCha8Rng,
    mean: Vec<f32>,
    batch: ActionBatch,
}

impl Mppi {
    /// Validates `config`; the mean starts at [`Mppi::reset`]'s.
    pub fn new(config: MppiConfig) -> Result<Mppi, PlannerError> {
        config.validate()?;
        let (b, h, d) = (config.num_samples, config.horizon, config.action_dim());
        let mut mppi = Mppi { rng: ChaCha8Rng::seed_from_u64(config.seed), mean: Vec::new(), batch: ActionBatch::zeros(b, h, d), config };
        mppi.reset();
        Ok(mppi)
    }

    pub fn config(&self) -> &MppiConfig {
        &self.config
    }

    /// The current mean, `[H, D]`.
    pub fn mean(&self) -> &[f32] {
        &self.mean
    }

    /// Starts from a task's own guess (the authors' box planner: a step towards the goal). A mean
    /// of the wrong length, not finite or outside the bounds is rejected, not clamped.
    pub fn set_mean(&mut self, mean: &[f32]) -> Result<(), PlannerError> {
        if mean.len() != self.mean.len() {
            return Err(PlannerError::Shape { what: "mean [H, D]", expected: self.mean.len(), got: mean.len() });
        }
        let d = self.config.action_dim();
        let bad = mean.iter().enumerate().find(|&(k, x)| !x.is_finite() || *x < self.config.u_min[k % d] || *x > self.config.u_max[k % d]);
        if let Some((index, &value)) = bad {
            return Err(PlannerError::MeanOutOfBounds { index, value });
        }
        self.mean.copy_from_slice(mean);
        Ok(())
    }

    /// Back to the state `new` left: the mean at zero (clamped into the bounds, for a range that
    /// excludes zero) and the noise stream at the start of `seed`.
    pub fn reset(&mut self) {
        let c = &self.config;
        self.mean = (0..c.horizon).flat_map(|_| (0..c.action_dim()).map(|i| 0.0f32.clamp(c.u_min[i], c.u_max[i]))).collect();
        self.rng = ChaCha8Rng::seed_from_u64(c.seed);
    }

    /// Warm start after executing the first `steps` actions: drops them and repeats the last
    /// remaining step to fill the horizon, as the authors' planner pads its initial mean and
    /// Nav2 shifts its control sequence (pytorch_mppi pads with `u_init`, zero by default). The
    /// tail of the old plan is a better guess than a stop the costs would have to undo. With
    /// `steps >= H` nothing of the old plan is left and the mean is reset (the RNG is not).
    pub fn shift(&mut self, steps: usize) {
        let (h, d) = (self.config.horizon, self.config.action_dim());
        if steps >= h {
            let rng = self.rng.clone();
            self.reset();
            self.rng = rng;
            return;
        }
        self.mean.copy_within(steps * d.., 0);
        let last = (h - steps - 1) * d;
        for t in h - steps..h {
            self.mean.copy_within(last..last + d, t * d);
        }
    }

    /// Runs `iteration_count` rounds from the current mean and leaves the updated mean for the
    /// next call (call [`Mppi::shift`] in between when actions were executed). On an error the
    /// mean keeps the updates of the rounds before it.
    pub fn optimize<C: RolloutCost>(&mut self, cost: &mut C) -> Result<Plan, PlannerError> {
        let mut costs = vec![0.0f32; self.config.num_samples];
        let mut weights = Vec::new();
        let (mut best, mut best_cost) = (self.mean.clone(), f32::INFINITY);
        for _ in 0..self.config.iteration_count {
            self.sample();
            costs.fill(0.0);
            cost.add_costs(&self.batch, &mut costs).map_err(|e| PlannerError::Rollout(Box::new(e)))?;
            weights = softmax_weights(&costs, self.config.gamma)?;
            // The first sample with the lowest cost; softmax_weights made sure one is finite.
            let (arg, &lowest) = costs.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1)).ok_or(PlannerError::NoFeasibleSample)?;
            if lowest < best_cost {
                best_cost = lowest;
                best.copy_from_slice(self.batch.sequence(arg));
            }
            self.update(&weights);
        }
        let effective_sample_size = 1.0 / weights.iter().map(|w| w * w).sum::<f32>();
        Ok(Plan { horizon: self.config.horizon, action_dim: self.config.action_dim(), mean: self.mean.clone(), best, best_cost, costs, weights, effective_sample_size })
    }

    /// Fills the batch: a_b = clamp(mean + eps_b), with eps_0 = n_0 and
    /// eps_t = beta eps_{t-1} + (1 - beta) n_t, n_t ~ N(0, sigma) per dimension (the authors'
    /// correlated-noise sampler). The filter runs on the unclamped noise, so the noise process
    /// does not depend on the mean; clamping only changes what is evaluated. Draw order: sample,
    /// step, dimension.
    fn sample(&mut self) {
        let c = &self.config;
        let (h, d) = (c.horizon, c.action_dim());
        let mut eps = vec![0.0f32; d];
        for b in 0..c.num_samples {
            let seq = self.batch.sequence_mut(b);
            if b == 0 && c.include_mean_sample {
                seq.copy_from_slice(&self.mean);
                continue;
            }
            for t in 0..h {
                for (i, e) in eps.iter_mut().enumerate() {
                    let z: f64 = StandardNormal.sample(&mut self.rng);
                    let n = c.noise_sigma[i] * z as f32;
                    *e = if t == 0 { n } else { c.beta * *e + (1.0 - c.beta) * n };
                    let k = t * d + i;
                    seq[k] = (self.mean[k] + *e).clamp(c.u_min[i], c.u_max[i]);
                }
            }
        }
    }

    /// mean := mean + sum_b w_b eps_b with the noise recomputed after clamping,
    /// eps_b = a_b - mean, which (the weights summing to 1) is sum_b w_b a_b: the update moves
    /// towards what was evaluated, and a convex combination of in-bound actions stays in bounds.
    /// The clamp after it only catches rounding.
    fn update(&mut self, weights: &[f32]) {
        weighted_mean(&self.batch, weights, &mut self.mean);
        let (c, d) = (&self.config, self.config.action_dim());
        for (k, m) in self.mean.iter_mut().enumerate() {
            *m = m.clamp(c.u_min[k % d], c.u_max[k % d]);
        }
    }
}

/// sum_b w_b a_b over the batch's sequences, accumulated in f64, into `mean` (`[H, D]`).
fn weighted_mean(batch: &ActionBatch, weights: &[f32], mean: &mut [f32]) {
    let mut acc = vec![0.0f64; mean.len()];
    for (b, &w) in weights.iter().enumerate().filter(|(_, w)| **w > 0.0) {
        for (a, &x) in acc.iter_mut().zip(batch.sequence(b)) {
            *a += w as f64 * x as f64;
        }
    }
    for (m, a) in mean.iter_mut().zip(acc) {
        *m = a as f32;
    }
}

/// MPPI's weights w = softmax(gamma (R - max R)) with rewards R = -cost, i.e.
/// w_b = exp(-gamma (c_b - min c)) / sum. The shift by the best keeps every exponent <= 0 and
/// the best sample's at 1, so nothing overflows and the sum is at least 1. Public for the tasks'
/// samplers, which re-weight their own parameters (push angle, contact particle) the same way.
/// An infinite cost gets weight 0; NaN or -inf is an error, and so is no finite cost at all.
pub fn softmax_weights(costs: &[f32], gamma: f32) -> Result<Vec<f32>, PlannerError> {
    if !(gamma.is_finite() && gamma > 0.0) {
        return Err(PlannerError::Config { field: "gamma", reason: format!("must be finite and > 0, got {gamma}") });
    }
    if let Some((sample, &value)) = costs.iter().enumerate().find(|(_, c)| c.is_nan() || **c == f32::NEG_INFINITY) {
        return Err(PlannerError::NonFiniteCost { sample, value });
    }
    let lowest = costs.iter().copied().filter(|c| c.is_finite()).min_by(f32::total_cmp).ok_or(PlannerError::NoFeasibleSample)?;
    let e: Vec<f64> = costs.iter().map(|&c| if c.is_finite() { (-(gamma as f64) * (c as f64 - lowest as f64)).exp() } else { 0.0 }).collect();
    let sum: f64 = e.iter().sum();
    Ok(e.iter().map(|x| (x / sum) as f32).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D point mass, x_{t+1} = x_t + u_t from x_0 = 0, with the quadratic cost
    /// sum_{t=1..H} |x_t - goal|^2 (plus `round_offset` per call before); records every batch.
    struct PointMass {
        goal: [f32; 2],
        round_offset: f32,
        seen: Vec<(ActionBatch, Vec<f32>)>,
    }

    impl PointMass {
        fn cost_of(&self, seq: &[f32]) -> f32 {
            let mut x = [0.0f32; 2];
            seq.chunks_exact(2)
                .map(|u| {
                    x = [x[0] + u[0], x[1] + u[1]];
                    (x[0] - self.goal[0]).powi(2) + (x[1] - self.goal[1]).powi(2)
                })
                .sum()
        }
    }

    impl RolloutCost for PointMass {
        type Error = std::convert::Infallible;
        fn add_costs(&mut self, actions: &ActionBatch, costs: &mut [f32]) -> Result<(), Self::Error> {
            for (b, c) in costs.iter_mut().enumerate() {
                *c += self.cost_of(actions.sequence(b)) + self.round_offset * self.seen.len() as f32;
            }
            self.seen.push((actions.clone(), costs.to_vec()));
            Ok(())
        }
    }

    fn point_mass() -> PointMass {
        PointMass { goal: [1.0, -0.5], round_offset: 0.0, seen: Vec::new() }
    }

    fn config() -> MppiConfig {
        MppiConfig { num_samples: 64, horizon: 8, iteration_count: 1, gamma: 100.0, noise_sigma: vec![0.1, 0.1], u_min: vec![-0.3; 2], u_max: vec![0.3; 2], ..Default::default() }
    }

    #[test]
    fn point_mass_reaches_the_goal() {
        // Optimum: full steps of 0.3 until each coordinate is there (x: 0.3, 0.6, 0.9, 1.0;
        // y: -0.3, -0.5), cost 0.49 + 0.16 + 0.01 (x) + 0.04 (y) = 0.70; doing nothing costs
        // 8 * 1.25 = 10.
        let (mut mppi, mut model) = (Mppi::new(config()).expect("valid"), point_mass());
        let start = model.cost_of(mppi.mean());
        let mut trace = Vec::new();
        for _ in 0..40 {
            mppi.optimize(&mut model).expect("no error");
            trace.push(model.cost_of(mppi.mean()));
        }
        assert_eq!(start, 10.0);
        assert!(trace[4] < 0.5 * start && trace[39] < trace[4], "{trace:?}");
        assert!(trace[39] < 0.75, "mean cost {} vs optimum 0.70", trace[39]);
        let end = mppi.mean().chunks_exact(2).fold([0.0f32; 2], |x, u| [x[0] + u[0], x[1] + u[1]]);
        assert!((end[0] - 1.0).abs() < 0.05 && (end[1] + 0.5).abs() < 0.05, "ends at {end:?}");
    }

    #[test]
    fn hand_set_weights_and_mean() {
        // costs 1, 1.5, 3 and gamma 2: R - max R = 0, -0.5, -2, so exp(gamma (R - max R)) = 1,
        // e^-1 = 0.367879, e^-4 = 0.018316, sum 1.386195: w = 0.721399, 0.265388, 0.013213.
        let w = softmax_weights(&[1.0, 1.5, 3.0], 2.0).expect("finite");
        for (got, want) in w.iter().zip([0.721399, 0.265388, 0.013213]) {
            assert!((got - want).abs() < 1e-6, "{w:?}");
        }
        // One step of one number, actions 0, 1, -2: mean = 0.265388 - 2 * 0.013213 = 0.238962.
        let mut batch = ActionBatch::zeros(3, 1, 1);
        batch.sequence_mut(1)[0] = 1.0;
        batch.sequence_mut(2)[0] = -2.0;
        let mut mean = [0.0f32];
        weighted_mean(&batch, &w, &mut mean);
        assert!((mean[0] - 0.238962).abs() < 1e-6, "{mean:?}");
        // An infinite cost drops out: weights of 1 and 1.5 alone, 1 / 1.367879 = 0.731059.
        let w = softmax_weights(&[1.0, f32::INFINITY, 1.5], 2.0).expect("one finite");
        assert!(w[1] == 0.0 && (w[0] - 0.731059).abs() < 1e-6, "{w:?}");
        assert!(matches!(softmax_weights(&[1.0, f32::NAN], 2.0), Err(PlannerError::NonFiniteCost { sample: 1, .. })));
        assert!(matches!(softmax_weights(&[f32::INFINITY], 2.0), Err(PlannerError::NoFeasibleSample)));
    }

    #[test]
    fn same_seed_same_plan_other_seed_other_plan() {
        let run = |seed| {
            let mut mppi = Mppi::new(MppiConfig { seed, iteration_count: 3, ..config() }).expect("valid");
            mppi.optimize(&mut point_mass()).expect("no error")
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7).mean, run(8).mean);
    }

    #[test]
    fn samples_stay_in_bounds_and_the_update_uses_the_clamped_noise() {
        // Noise 10x the range, asymmetric bounds, and a cost that rewards large actions: mean +
        // the raw noise would leave [u_min, u_max]; the evaluated (clamped) actions cannot.
        let cfg = MppiConfig { noise_sigma: vec![1.0, 5.0], u_min: vec![-0.1, 0.0], u_max: vec![0.2, 0.5], ..config() };
        let mut mppi = Mppi::new(cfg).expect("valid");
        mppi.set_mean(&[0.15, 0.4].repeat(8)).expect("in bounds");
        struct Large(Vec<ActionBatch>);
        impl RolloutCost for Large {
            type Error = std::convert::Infallible;
            fn add_costs(&mut self, actions: &ActionBatch, costs: &mut [f32]) -> Result<(), Self::Error> {
                for (b, c) in costs.iter_mut().enumerate() {
                    *c -= actions.sequence(b).iter().sum::<f32>();
                }
                self.0.push(actions.clone());
                Ok(())
            }
        }
        let mut large = Large(Vec::new());
        let plan = mppi.optimize(&mut large).expect("no error");
        let batch = &large.0[0];
        let (lo, hi) = ([-0.1, 0.0], [0.2, 0.5]);
        let mut on_bound = 0;
        for (k, &a) in batch.as_slice().iter().enumerate() {
            assert!(lo[k % 2] <= a && a <= hi[k % 2], "action {k} = {a}");
            on_bound += usize::from(a == lo[k % 2] || a == hi[k % 2]);
        }
        assert!(on_bound > 100, "clamping was not exercised");
        // mean = old mean + sum_b w_b (a_b - old mean) = sum_b w_b a_b (weights sum to 1).
        for (k, m) in plan.mean.iter().enumerate() {
            let expected: f32 = (0..batch.samples()).map(|b| plan.weights[b] * batch.sequence(b)[k]).sum();
            assert!((m - expected).abs() < 1e-5, "step {k}: {m} vs {expected}");
        }
    }

    #[test]
    fn correlated_noise_has_the_lag_one_autocorrelation_beta() {
        // eps_t = beta eps_{t-1} + (1 - beta) n_t, n_t ~ N(0, s^2): Cov(eps_t, eps_{t-1}) =
        // beta Var(eps_{t-1}), and the stationary variance solves V = beta^2 V + (1 - beta)^2 s^2,
        // V = s^2 (1 - beta) / (1 + beta); so once stationary corr = beta. With the paper's
        // beta = 0.2 and s = 1: V = 2/3. The first step is n_0 itself (variance s^2 = 1); by
        // t = 10 the variance is within beta^20 of V, so steps 10.. are pooled (2000 x 29 pairs,
        // std error ~0.004). Swapping the roles of beta and 1 - beta would give 0.8 and 1/9.
        let cfg = MppiConfig { num_samples: 2000, horizon: 40, beta: 0.2, noise_sigma: vec![1.0], u_min: vec![f32::NEG_INFINITY], u_max: vec![f32::INFINITY], include_mean_sample: false, ..config() };
        let mut mppi = Mppi::new(cfg).expect("valid");
        mppi.sample();
        let batch = &mppi.batch;
        let (mut xy, mut xx, mut first) = (0.0f64, 0.0f64, 0.0f64);
        for b in 0..batch.samples() {
            let s = batch.sequence(b);
            first += (s[0] as f64).powi(2);
            for t in 11..40 {
                xy += (s[t] * s[t - 1]) as f64;
                xx += (s[t - 1] as f64).powi(2);
            }
        }
        let (rho, var) = (xy / xx, xx / (2000.0 * 29.0));
        assert!((rho - 0.2).abs() < 0.02, "lag-1 autocorrelation {rho}");
        assert!((var - 2.0 / 3.0).abs() < 0.03, "stationary variance {var}");
        assert!((first / 2000.0 - 1.0).abs() < 0.1, "first-step variance {}", first / 2000.0);
    }

    #[test]
    fn shift_drops_executed_steps_and_repeats_the_last() {
        let mut mppi = Mppi::new(MppiConfig { horizon: 3, u_min: vec![-100.0; 2], u_max: vec![100.0; 2], ..config() }).expect("valid");
        let plan = [1.0, 10.0, 2.0, 20.0, 3.0, 30.0];
        mppi.set_mean(&plan).expect("in bounds");
        mppi.shift(0);
        assert_eq!(mppi.mean(), &plan);
        mppi.shift(1);
        assert_eq!(mppi.mean(), &[2.0, 20.0, 3.0, 30.0, 3.0, 30.0]);
        mppi.set_mean(&plan).expect("in bounds");
        mppi.shift(2);
        assert_eq!(mppi.mean(), &[3.0, 30.0, 3.0, 30.0, 3.0, 30.0]);
        // Nothing left of the plan: the initial mean, 0 clamped into the bounds.
        mppi.shift(3);
        assert_eq!(mppi.mean(), &[0.0; 6]);
        assert!(matches!(mppi.set_mean(&[0.0; 4]), Err(PlannerError::Shape { expected: 6, got: 4, .. })));
        assert!(matches!(mppi.set_mean(&[0.0, 0.0, 0.0, 101.0, 0.0, 0.0]), Err(PlannerError::MeanOutOfBounds { index: 3, .. })));
    }

    #[test]
    fn best_is_the_lowest_cost_sample_of_all_iterations() {
        let mut mppi = Mppi::new(MppiConfig { iteration_count: 3, ..config() }).expect("valid");
        // Later rounds score 10 worse each, so the best is in round 0 although the last round's
        // samples are closer to the goal.
        let mut model = PointMass { round_offset: 10.0, ..point_mass() };
        let plan = mppi.optimize(&mut model).expect("no error");
        let (it, b) = (0..3).flat_map(|i| (0..64).map(move |b| (i, b))).min_by(|x, y| model.seen[x.0].1[x.1].total_cmp(&model.seen[y.0].1[y.1])).expect("samples");
        assert_eq!(it, 0);
        assert_eq!(plan.best_cost, model.seen[it].1[b]);
        assert_eq!(plan.best, model.seen[it].0.sequence(b));
        assert_eq!(plan.costs, model.seen[2].1);
        // Sample 0 is the mean each round started from, without noise.
        assert_eq!(model.seen[0].0.sequence(0), &[0.0; 16]);
        assert!(plan.effective_sample_size >= 1.0 && plan.effective_sample_size <= 64.0);
    }

    #[test]
    fn a_rollout_error_is_passed_on() {
        struct Broken;
        #[derive(Debug, thiserror::Error)]
        #[error("predictor out of memory")]
        struct Oom;
        impl RolloutCost for Broken {
            type Error = Oom;
            fn add_costs(&mut self, _: &ActionBatch, _: &mut [f32]) -> Result<(), Oom> {
                Err(Oom)
            }
        }
        let err = Mppi::new(config()).expect("valid").optimize(&mut Broken).expect_err("fails");
        assert_eq!(err.to_string(), "rollout failed: predictor out of memory");
    }

    proptest::proptest! {
        #[test]
        fn weights_sum_to_one(costs in proptest::collection::vec(-1e3f32..1e3, 1..50), gamma in 0.01f32..1e3) {
            let w = softmax_weights(&costs, gamma).expect("finite costs");
            proptest::prop_assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-4);
            proptest::prop_assert!(w.iter().all(|w| (0.0..=1.0).contains(w)));
        }
    }
}
