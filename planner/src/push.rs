//! What the tasks' planners ask of a learned model: the object particles after every step of B
//! candidate pushes, predicted in one batched call.

use crate::{tool_paths, EePose, EeStep, PlannerError};

/// B candidate pushes: push b starts with the EE at `starts[b]` and makes the `horizon` steps
/// `steps[b * horizon..(b + 1) * horizon]` (`steps` is `[B, H]`, row-major). The start is
/// reached by the approach (lift, move above, descend), which the model does not predict: the
/// objects are assumed to be where they are now when the push begins.
#[derive(Debug, Clone, PartialEq)]
pub struct PushBatch {
    pub starts: Vec<EePose>,
    pub steps: Vec<EeStep>,
    pub horizon: usize,
}

impl PushBatch {
    /// B, the number of pushes.
    pub fn samples(&self) -> usize {
        self.starts.len()
    }

    /// The steps of push `b`, `[H]`. Panics if `b >= samples()`, as slice indexing does.
    pub fn steps_of(&self, b: usize) -> &[EeStep] {
        &self.steps[b * self.horizon..(b + 1) * self.horizon]
    }

    /// The tool particles along every push, `[B, H+1, T*P, 3]`, for tool particles held at
    /// `tools_in_ee` in the EE frame (see [`crate::tools_in_ee`]): the predictor's rollout input.
    pub fn tool_paths(&self, tools_in_ee: &[[f32; 3]]) -> Result<Vec<f32>, PlannerError> {
        tool_paths(tools_in_ee, &self.starts, &self.steps, self.horizon)
    }
}

/// A dynamics model behind the planners (box pushing, dense packing). `predict` returns the
/// object particles after each step of each push, flat `[B, H, N, 3]` row-major, N being all
/// object particles in the order of the particles the planner was given.
///
/// The learned implementation (outside this crate) holds the current state estimate (object
/// particles, physics vectors, the tool particles in the EE frame), turns the batch into tool
/// paths with [`PushBatch::tool_paths`] and runs the predictor's batched rollout once. An error
/// (e.g. out of device memory) ends the planning call with [`PlannerError::Rollout`].
pub trait ParticleModel {
    type Error: std::error::Error + Send + Sync + 'static;

    fn predict(&mut self, batch: &PushBatch) -> Result<Vec<f32>, Self::Error>;
}
