//! What the learned dynamics models know and how well they predict, on held-out recorded
//! episodes: the two evaluations of the paper's dynamics model and the probes and statistics
//! behind them.
//!
//! - [`prediction`]: long-horizon prediction error (paper table 1): MSE, EMD and Chamfer distance
//!   of the predictor's open-loop steps after a history with touch, per scenario, with 95%
//!   confidence intervals and paired differences between models, as a markdown table.
//! - [`latents`]: what the physics vectors know (paper figure 7): the estimator runs along each
//!   episode and a linear probe of the scenario is fitted on `xi_t` step by step, beside model-free
//!   references (touch, force and motion statistics) and a measured chance level; PNG plots and
//!   CSV.
//! - The pieces they are built from: [`probe`] (linear discriminant analysis, stratified folds,
//!   the chance level with shuffled labels), [`mlp_probe`] (a small nonlinear probe), [`pca`],
//!   [`statistics`] (running statistics of the motion, touch and force along an episode, the first
//!   contact), [`plot`].
//!
//! Nothing here prints: long runs report through a [`Progress`] callback and return what they
//! found; the command line (`robopack eval-dynamics`, `eval-latents`) draws and prints.
//!
//! Left out, and said so: the planning results (the paper's table 2 and the real-robot runs)
//! need the planner in the loop and are not evaluated here; everything runs on the CPU, one
//! episode or window at a time; the latent probe classifies the scenario label the bags carry
//! (`/sim/scenario`, else the bag's name), so it needs at least two labelled episodes per scenario,
//! and it probes for the label, not for continuous physical parameters.

pub mod latents;
pub mod mlp_probe;
pub mod pca;
pub mod plot;
pub mod prediction;
pub mod probe;
pub mod statistics;

use std::path::PathBuf;

/// What can go wrong in an evaluation; each names the input at fault.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    #[error("checkpoint {}: {source}", path.display())]
    Checkpoint { path: PathBuf, source: robopack_model::ModelError },
    #[error(transparent)]
    Episodes(#[from] episodes::EpisodeError),
    #[error("{episode}: {objects} objects, the checkpoint was trained on {trained}")]
    Layout { episode: String, objects: i64, trained: i64 },
    #[error("history {history} leaves no predicted step in {window_len}-step windows")]
    History { history: usize, window_len: usize },
    #[error("push band {band_m} m: must be a positive height in metres")]
    PushBand { band_m: f32 },
    #[error("no episode has {window_len} {}", match band_m {
        Some(b) => format!("push-phase steps ({})", robopack_model::training::run::push_band_text(*b)),
        None => "steps".to_string(),
    })]
    NoWindows { window_len: usize, band_m: Option<f32> },
    #[error("{longer} episodes are longer than {steps} steps; the probe needs at least 4")]
    TooFewEpisodes { longer: usize, steps: usize },
    #[error("every scenario needs at least 2 episodes longer than {steps} steps for cross-validation; the smallest has {smallest}")]
    TooFewPerScenario { smallest: usize, steps: usize },
    #[error("{}: {source}", path.display())]
    Write { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Torch(#[from] tch::TchError),
}

/// How far a long evaluation has got, for a progress bar.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress<'a> {
    /// `done` of `total` bags read into episodes.
    Bags { done: usize, total: usize },
    /// `done` of `total` episodes the estimator has run along.
    Episodes { done: usize, total: usize },
    /// `done` of `total` windows scored with the checkpoint `model`.
    Windows { model: &'a str, done: usize, total: usize },
}
