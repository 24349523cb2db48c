//! The learned models of RoboPack (paper section 3, appendix A), on libtorch through tch, one
//! module per component of the paper:
//! - tactile autoencoder: [`tactile_ae`], with its training loop and checkpoints;
//! - particle graph: [`graph`], the batched radius graph over object and tool particles;
//! - graph network: [`config`] (what a dynamics model and a scene are) and [`graph_network`],
//!   the network the estimator and the predictor share, with [`fused`], its CPU kernels at
//!   inference;
//! - state estimator: [`estimator`], the graph network with the LSTM physics vectors;
//! - dynamics predictor: [`predictor`], one step and the planner's rollouts;
//! - checkpoint: [`checkpoint`], loading and saving without the training code;
//! - training: [`data`] (sequences cut from episodes), [`training`] (the joint training loop),
//!   [`adam`] (an optimiser whose state is saved) and [`rng`] (the seeded generators);
//! - metrics: [`metrics`], the prediction errors of the paper's table 1.
//!
//! Built on [`mlp`] (the multi-layer perceptron every model uses), [`device`] (a config string
//! to a tch device), [`alloc`] (keeping freed tensor memory in the process) and [`task`] (the
//! paper's two tasks).

pub mod adam;
pub mod alloc;
pub mod checkpoint;
pub mod config;
pub mod data;
pub mod device;
pub mod estimator;
pub mod fused;
pub mod graph;
pub mod graph_network;
pub mod metrics;
pub mod mlp;
pub mod predictor;
pub mod rng;
pub mod tactile_ae;
pub mod task;
pub mod training;

/// Tests that draw from libtorch's global generator (random initial weights, `randn`) hold this
/// lock for the whole draw and seed the generator first: the harness runs tests in parallel
/// threads, and one process-wide generator shared without the lock would make them
/// nondeterministic.
#[cfg(test)]
pub(crate) fn seeded_torch(seed: i64) -> std::sync::MutexGuard<'static, ()> {
    static RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let guard = RNG.lock().unwrap_or_else(|e| e.into_inner());
    tch::manual_seed(seed);
    guard
}

/// Errors of the model crate.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("device '{0}': {1}")]
    Device(String, String),
    #[error("model config: {0}")]
    Config(String),
    #[error(transparent)]
    Torch(#[from] tch::TchError),
}
