//! The learned models of RoboPack (paper section 3, appendix A), on libtorch through tch.
//!
//! This crate starts with the pieces every model is built from: [`mlp::Mlp`], the multi-layer
//! perceptron of the tactile autoencoder (2 layers, hidden 32) and of the graph network's node,
//! edge and effect encoders (3 layers, width 150), and [`device`], which turns a config string
//! into a tch device with a clear error when CUDA is asked for but absent; and
//! [`tactile_ae`], the tactile autoencoder with its training loop and checkpoints; [`graph`], the
//! batched radius graph over object and tool particles; [`dynamics`], the state estimator (with
//! its LSTM physics vectors) and the dynamics predictor; [`data`] and [`training`], sequences
//! cut from episodes and the joint training loop.

pub mod adam;
pub mod alloc;
pub mod data;
pub mod device;
pub mod dynamics;
pub mod fused;
pub mod graph;
pub mod metrics;
pub mod mlp;
pub mod tactile_ae;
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
