//! The learned predictor behind the planner ([`planner::ParticleModel`]): B candidate pushes as
//! tool-particle paths (the bubble particles held rigidly in the gripper's frame, moved along
//! each push), one batched rollout from the current estimate, the predicted object particles.

use planner::{ParticleModel, PlannerError, PushBatch};
use robopack_model::predictor::Predictor;
use tch::{Kind, Tensor};

/// What a rollout failed on.
#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    #[error(transparent)]
    Planner(#[from] PlannerError),
    #[error("rollout: {0}")]
    Torch(#[from] tch::TchError),
}

/// The predictor and the state it predicts from.
pub struct LearnedModel<'a> {
    predictor: &'a Predictor,
    /// `[1, O*P, 3]` the estimated object particles.
    objects: Tensor,
    /// `[1, O, D]` the estimated physics vectors, fixed while predicting.
    physics: Tensor,
    /// The bubble particles (`T*P`) in the end-effector frame.
    tools_in_ee: Vec<[f32; 3]>,
    chunk: i64,
    /// Rollouts made (for the status line).
    pub rollouts: u64,
}

impl<'a> LearnedModel<'a> {
    /// `objects` `O*P` particles, `physics` `O*D` numbers, row-major.
    pub fn new(predictor: &'a Predictor, objects: &[[f32; 3]], physics: &[f32], tools_in_ee: Vec<[f32; 3]>, chunk: usize) -> LearnedModel<'a> {
        let l = predictor.layout();
        let objects = Tensor::from_slice(objects.as_flattened()).view([1, objects.len() as i64, 3]);
        let physics = Tensor::from_slice(physics).view([1, l.objects, -1]);
        LearnedModel { predictor, objects, physics, tools_in_ee, chunk: chunk.max(1) as i64, rollouts: 0 }
    }
}

impl ParticleModel for LearnedModel<'_> {
    type Error = RolloutError;

    fn predict(&mut self, batch: &PushBatch) -> Result<Vec<f32>, RolloutError> {
        let paths = batch.tool_paths(&self.tools_in_ee)?;
        let (b, h, t) = (batch.samples() as i64, batch.horizon as i64, self.tools_in_ee.len() as i64);
        let paths = Tensor::from_slice(&paths).view([b, h + 1, t, 3]);
        let predicted = tch::no_grad(|| self.predictor.rollout_in_chunks(&self.objects, &self.physics, &paths, self.chunk));
        self.rollouts += 1;
        Ok(Vec::<f32>::try_from(predicted.to_kind(Kind::Float).contiguous().view([-1]))?)
    }
}
