//! What MPPI asks of the model side: one batched rollout that scores B action sequences.

use crate::PlannerError;

/// B action sequences of H steps of D numbers, flat and row-major: `[B, H, D]`, so the whole
/// batch goes to a model as one tensor (`Tensor::from_slice(batch.as_slice()).view([B, H, D])`).
#[derive(Debug, Clone, PartialEq)]
pub struct ActionBatch {
    data: Vec<f32>,
    samples: usize,
    horizon: usize,
    dim: usize,
}

impl ActionBatch {
    /// A batch of zeros, `[samples, horizon, dim]`.
    pub fn zeros(samples: usize, horizon: usize, dim: usize) -> ActionBatch {
        ActionBatch { data: vec![0.0; samples * horizon * dim], samples, horizon, dim }
    }

    /// A batch from `[B, H, D]` row-major data, e.g. the sequences a task's own sampler built
    /// (macro pushes) for the same [`RolloutCost`].
    pub fn from_vec(data: Vec<f32>, samples: usize, horizon: usize, dim: usize) -> Result<ActionBatch, PlannerError> {
        if data.len() != samples * horizon * dim {
            return Err(PlannerError::Shape { what: "actions [B, H, D]", expected: samples * horizon * dim, got: data.len() });
        }
        Ok(ActionBatch { data, samples, horizon, dim })
    }

    /// B, the number of sequences.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// H, the steps per sequence.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// D, the numbers per action.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// `[B, H, D]`.
    pub fn shape(&self) -> [usize; 3] {
        [self.samples, self.horizon, self.dim]
    }

    /// All actions, `[B, H, D]` row-major.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// Sequence `b`, `[H, D]`. Panics if `b >= samples`, as slice indexing does.
    pub fn sequence(&self, b: usize) -> &[f32] {
        let len = self.horizon * self.dim;
        &self.data[b * len..(b + 1) * len]
    }

    /// Action `t` of sequence `b`, `[D]`. Panics if `b` or `t` is out of range.
    pub fn action(&self, b: usize, t: usize) -> &[f32] {
        &self.sequence(b)[t * self.dim..(t + 1) * self.dim]
    }

    /// Sequence `b` to write, `[H, D]`. Panics if `b >= samples`.
    pub fn sequence_mut(&mut self, b: usize) -> &mut [f32] {
        let len = self.horizon * self.dim;
        &mut self.data[b * len..(b + 1) * len]
    }
}

/// The model and the task's cost behind MPPI: roll out every sequence of the batch (one batched
/// call, e.g. one predictor forward pass over `[B, H, D]`) and score the predicted states.
///
/// As Nav2's critics do, an implementation *adds* to `costs` (length B, zeroed before the call),
/// so one rollout can feed several cost terms in turn: `rollout -> term_a.add(..) -> term_b.add(..)`.
/// A cost is a total per sequence (lower is better; MPPI's reward is R = -cost). `f32::INFINITY`
/// marks a sequence as infeasible (weight 0); NaN or -inf is an error.
pub trait RolloutCost {
    type Error: std::error::Error + Send + Sync + 'static;

    fn add_costs(&mut self, actions: &ActionBatch, costs: &mut [f32]) -> Result<(), Self::Error>;
}

/// Adds `sum_t discount^(T - t - 1) * step_costs[b, t]` to `costs[b]` for per-step costs
/// `[B, T]` (row-major). The last step weighs 1 and earlier ones less: the authors' box cost
/// with discount 0.8 and the mean point distance to the goal as the step cost.
pub fn add_discounted(step_costs: &[f32], steps: usize, discount: f32, costs: &mut [f32]) -> Result<(), PlannerError> {
    if step_costs.len() != costs.len() * steps {
        return Err(PlannerError::Shape { what: "step_costs [B, T]", expected: costs.len() * steps, got: step_costs.len() });
    }
    for (total, row) in costs.iter_mut().zip(step_costs.chunks_exact(steps.max(1))) {
        // Horner from the first step: ((c_0 d + c_1) d + c_2) ... = sum_t d^(T-1-t) c_t.
        *total += row.iter().fold(0.0f32, |acc, c| acc * discount + c);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_accessors_are_row_major() {
        let mut batch = ActionBatch::zeros(2, 3, 2);
        batch.sequence_mut(1).copy_from_slice(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(batch.shape(), [2, 3, 2]);
        assert_eq!(batch.action(1, 2), &[5.0, 6.0]);
        // Flat index of (b, t, d) = (b H + t) D + d: (1, 1, 0) -> (3 + 1) 2 = 8.
        assert_eq!(batch.as_slice()[8], 3.0);
        assert_eq!(batch.sequence(0), &[0.0; 6]);
        assert_eq!(ActionBatch::from_vec(batch.as_slice().to_vec(), 2, 3, 2).expect("12 values"), batch);
        assert!(matches!(ActionBatch::from_vec(vec![0.0; 11], 2, 3, 2), Err(PlannerError::Shape { expected: 12, got: 11, .. })));
    }

    #[test]
    fn discounted_sum_weighs_the_last_step_most() {
        // T = 3, d = 0.8: sample 0: 0.64 * 1 + 0.8 * 2 + 1 * 3 = 5.24; sample 1: 0.64 * 10 = 6.4,
        // added to the 1.0 already there -> 7.4.
        let mut costs = vec![0.0, 1.0];
        add_discounted(&[1.0, 2.0, 3.0, 10.0, 0.0, 0.0], 3, 0.8, &mut costs).expect("shapes match");
        assert!((costs[0] - 5.24).abs() < 1e-5 && (costs[1] - 7.4).abs() < 1e-5, "{costs:?}");
        let err = add_discounted(&[1.0; 5], 3, 0.8, &mut costs);
        assert!(matches!(err, Err(PlannerError::Shape { expected: 6, got: 5, .. })), "{err:?}");
    }
}
