//! MPPI settings: one struct, loaded from YAML, overridden with `..Default::default()`.

use serde::Deserialize;

use crate::PlannerError;

/// MPPI settings. Action values are in the task's units (for the box-pushing steps, metres of
/// end-effector motion per step); `noise_sigma`, `u_min` and `u_max` are in the same units and
/// have one entry per action dimension D, which is how D is set.
///
/// The default is the paper's box-pushing planner (appendix C: 400 samples, horizon 20,
/// 2 iterations, gamma 100, beta 0.2) with the action space left empty: the task must name its
/// own dimensions and bounds, and [`MppiConfig::validate`] rejects the default as it is. Dense
/// packing uses 150 samples, horizon 80, 1 iteration (the paper gives no gamma or beta for it).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MppiConfig {
    /// Action sequences sampled per iteration, B (pytorch_mppi `num_samples`, Nav2 `batch_size`).
    pub num_samples: usize,
    /// Steps per action sequence, H (pytorch_mppi `horizon`, Nav2 `time_steps`).
    pub horizon: usize,
    /// Sample -> rollout -> update rounds per [`crate::Mppi::optimize`] call (Nav2 `iteration_count`).
    pub iteration_count: usize,
    /// Inverse temperature of the weights softmax(gamma (R - max R)), R = -cost, in 1/cost units.
    /// Nav2's `temperature` and pytorch_mppi's `lambda_` are 1/gamma. Nav2's own `gamma` is a
    /// different thing (the weight of its control-cost term, which is left out here).
    pub gamma: f32,
    /// Standard deviation of the white noise n_t per action dimension, in action units. Unlike
    /// pytorch_mppi's `noise_sigma` (a covariance matrix), this is one std per dimension.
    pub noise_sigma: Vec<f32>,
    /// Temporal correlation of the noise, eps_t = beta eps_{t-1} + (1 - beta) n_t, in [0, 1);
    /// 0 gives white noise. The paper's beta (after Nagabandi et al.).
    pub beta: f32,
    /// Lower action bound per dimension (pytorch_mppi `u_min`); `-.inf` in YAML for none.
    pub u_min: Vec<f32>,
    /// Upper action bound per dimension (pytorch_mppi `u_max`); `.inf` in YAML for none.
    pub u_max: Vec<f32>,
    /// Whether sample 0 of every batch is the current mean itself, without noise. It keeps a
    /// good warm-started plan in the running (the best sample is never worse than the mean it
    /// started from); pytorch_mppi's `sample_null_action` is the zero sequence instead.
    pub include_mean_sample: bool,
    /// Seed of the noise stream (ChaCha8): the same seed, config and costs give the same plans.
    pub seed: u64,
}

impl Default for MppiConfig {
    fn default() -> Self {
        MppiConfig { num_samples: 400, horizon: 20, iteration_count: 2, gamma: 100.0, noise_sigma: Vec::new(), beta: 0.2, u_min: Vec::new(), u_max: Vec::new(), include_mean_sample: true, seed: 0 }
    }
}

impl MppiConfig {
    /// The action dimension D (the length of `noise_sigma`).
    pub fn action_dim(&self) -> usize {
        self.noise_sigma.len()
    }

    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), PlannerError> {
        let bad = |field: &'static str, reason: String| Err(PlannerError::Config { field, reason });
        let d = self.action_dim();
        if self.num_samples == 0 {
            return bad("num_samples", "must be at least 1".into());
        }
        if self.horizon == 0 {
            return bad("horizon", "must be at least 1".into());
        }
        if self.iteration_count == 0 {
            return bad("iteration_count", "must be at least 1".into());
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return bad("gamma", format!("must be finite and > 0, got {}", self.gamma));
        }
        if d == 0 {
            return bad("noise_sigma", "must have one entry per action dimension (none given)".into());
        }
        if let Some(s) = self.noise_sigma.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return bad("noise_sigma", format!("entries must be finite and >= 0, got {s}"));
        }
        if !(0.0..1.0).contains(&self.beta) {
            return bad("beta", format!("must be in [0, 1), got {}", self.beta));
        }
        for (field, bound) in [("u_min", &self.u_min), ("u_max", &self.u_max)] {
            if bound.len() != d {
                return bad(field, format!("has {} entries, noise_sigma has {d}", bound.len()));
            }
            if bound.iter().any(|b| b.is_nan()) {
                return bad(field, "must not be NaN".into());
            }
        }
        if let Some(i) = (0..d).find(|&i| self.u_min[i] > self.u_max[i]) {
            return bad("u_min", format!("u_min[{i}] = {} is above u_max[{i}] = {}", self.u_min[i], self.u_max[i]));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(config: &MppiConfig) -> &'static str {
        match config.validate() {
            Err(PlannerError::Config { field, .. }) => field,
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn validate_names_the_bad_field() {
        let good = MppiConfig { noise_sigma: vec![0.1, 0.1], u_min: vec![-1.0; 2], u_max: vec![1.0; 2], ..Default::default() };
        good.validate().expect("valid config");
        // The default leaves the action space to the task.
        assert_eq!(field_of(&MppiConfig::default()), "noise_sigma");
        assert_eq!(field_of(&MppiConfig { u_min: vec![-1.0], ..good.clone() }), "u_min");
        assert_eq!(field_of(&MppiConfig { u_max: vec![-2.0, 1.0], ..good.clone() }), "u_min");
        assert_eq!(field_of(&MppiConfig { beta: 1.0, ..good.clone() }), "beta");
        assert_eq!(field_of(&MppiConfig { gamma: 0.0, ..good.clone() }), "gamma");
        assert_eq!(field_of(&MppiConfig { horizon: 0, ..good.clone() }), "horizon");
        assert_eq!(field_of(&MppiConfig { noise_sigma: vec![0.1, f32::NAN], ..good }), "noise_sigma");
    }

    #[test]
    fn yaml_overrides_the_default_and_rejects_unknown_fields() {
        let yaml = "num_samples: 150\nhorizon: 80\niteration_count: 1\nnoise_sigma: [0.0025]\nu_min: [-.inf]\nu_max: [.inf]\n";
        let config: MppiConfig = serde_yaml::from_str(yaml).expect("valid yaml");
        assert_eq!((config.num_samples, config.horizon, config.gamma), (150, 80, 100.0));
        assert_eq!(config.u_min, vec![f32::NEG_INFINITY]);
        config.validate().expect("valid config");
        // Nav2's name for the samples is not an alias here: a misspelt or foreign key is an error.
        assert!(serde_yaml::from_str::<MppiConfig>("batch_size: 10\n").is_err());
    }
}
