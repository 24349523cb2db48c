//! Dynamics checkpoints: the estimator and predictor weights (`STEM.safetensors`) and what they
//! are (`STEM.json`: [`CheckpointMeta`], the whole training configuration included), saved and
//! loaded without the training code. `STEM.last.*` is the latest epoch of a run, for resuming;
//! `STEM.last.adam.safetensors` holds Adam's moments beside it.
//!
//! `schema_version` 2 records the whole [`TrainConfig`]. Files without it (version 1) are read
//! through [`v1`], which maps their fields onto the configuration; version 1 did not record the
//! particle source, which reads as tracked (`ground_truth: false`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::{nn, Device};

use crate::config::train::TrainConfig;
use crate::config::{DynamicsConfig, SceneLayout};
use crate::estimator::Estimator;
use crate::predictor::Predictor;
use crate::ModelError;

/// The schema this build writes.
pub const SCHEMA_VERSION: u32 = 2;

/// The estimator and predictor in one VarStore (keys `estimator.*`, `predictor.*`).
pub struct Dynamics {
    pub vs: nn::VarStore,
    pub estimator: Estimator,
    pub predictor: Predictor,
    pub config: DynamicsConfig,
    pub layout: SceneLayout,
}

impl Dynamics {
    pub fn new(config: &DynamicsConfig, layout: SceneLayout, device: Device) -> Result<Dynamics, ModelError> {
        let vs = nn::VarStore::new(device);
        let estimator = Estimator::new(&(vs.root() / "estimator"), config, layout)?;
        let predictor = Predictor::new(&(vs.root() / "predictor"), config, layout)?;
        Ok(Dynamics { vs, estimator, predictor, config: config.clone(), layout })
    }
}

/// What is stored next to the weights (`STEM.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    pub schema_version: u32,
    /// How the model was trained: task, particle source, touch, held object, network.
    pub config: TrainConfig,
    pub layout: SceneLayout,
    /// The tactile autoencoder whose codes the model was trained on.
    pub tactile_checkpoint: String,
    /// Epochs trained so far.
    pub epochs: usize,
    /// The learning rate after the last epoch (reduce-on-plateau lowers it).
    pub learning_rate: f64,
    /// Per epoch: (training loss, validation loss), both MSE in mm^2.
    pub history: Vec<(f64, f64)>,
    pub best_validation: f64,
    pub train_episodes: Vec<String>,
    pub validation_episodes: Vec<String>,
    pub seconds: f64,
}

/// `STEM.safetensors`, `STEM.json`: the extensions are appended, so a stem may hold dots
/// (`box_pushing.last`).
fn paths(stem: &Path) -> (PathBuf, PathBuf) {
    (with_suffix(stem, ".safetensors"), with_suffix(stem, ".json"))
}

fn with_suffix(stem: &Path, suffix: &str) -> PathBuf {
    let mut s = stem.as_os_str().to_owned();
    s.push(suffix);
    PathBuf::from(s)
}

/// The stem of a run's latest epoch: `STEM.last`.
pub fn last_stem(stem: &Path) -> PathBuf {
    with_suffix(stem, ".last")
}

/// Where the optimiser state of a checkpoint stem lives: `STEM.adam.safetensors`.
pub fn optimizer_path(stem: &Path) -> PathBuf {
    with_suffix(stem, ".adam.safetensors")
}

pub fn save(model: &Dynamics, meta: &CheckpointMeta, stem: &Path) -> Result<(), ModelError> {
    let (w, m) = paths(stem);
    if let Some(dir) = stem.parent() {
        std::fs::create_dir_all(dir).map_err(|e| ModelError::Config(format!("{}: {e}", dir.display())))?;
    }
    model.vs.save(&w)?;
    let json = serde_json::to_string_pretty(meta).map_err(|e| ModelError::Config(e.to_string()))?;
    std::fs::write(&m, json).map_err(|e| ModelError::Config(format!("{}: {e}", m.display())))
}

/// A checkpoint's description alone.
pub fn load_meta(stem: &Path) -> Result<CheckpointMeta, ModelError> {
    let (_, m) = paths(stem);
    let text = std::fs::read_to_string(&m).map_err(|e| ModelError::Config(format!("{}: {e}", m.display())))?;
    let err = |e: serde_json::Error| ModelError::Config(format!("{}: {e}", m.display()));
    let value: serde_json::Value = serde_json::from_str(&text).map_err(err)?;
    match value.get("schema_version").and_then(|v| v.as_u64()) {
        Some(v) if v == SCHEMA_VERSION as u64 => serde_json::from_value(value).map_err(err),
        Some(v) => Err(ModelError::Config(format!("{}: schema_version {v}; this build reads {SCHEMA_VERSION} and 1", m.display()))),
        None => Ok(serde_json::from_value::<v1::Meta>(value).map_err(err)?.into()),
    }
}

pub fn load(stem: &Path, device: Device) -> Result<(Dynamics, CheckpointMeta), ModelError> {
    let (w, m) = paths(stem);
    let meta = load_meta(stem)?;
    let mut model = Dynamics::new(&meta.config.model, meta.layout, device)?;
    model.vs.load(&w).map_err(|e| ModelError::Config(format!("{} does not fit the config in {}: {e}", w.display(), m.display())))?;
    Ok((model, meta))
}

/// Checkpoints written before `schema_version`: the network config and a training config of
/// their own, the task beside them.
mod v1 {
    use serde::Deserialize;

    use crate::config::train::TrainConfig;
    use crate::config::{DynamicsConfig, SceneLayout};
    use crate::task::Task;

    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Meta {
        task: Task,
        dynamics: DynamicsConfig,
        layout: SceneLayout,
        train: Train,
        tactile_checkpoint: String,
        epochs: usize,
        learning_rate: f64,
        history: Vec<(f64, f64)>,
        best_validation: f64,
        train_episodes: Vec<String>,
        validation_episodes: Vec<String>,
        seconds: f64,
    }

    /// Fields these files may lack read as the training code of the time read them.
    #[derive(Deserialize)]
    #[serde(default, deny_unknown_fields)]
    struct Train {
        sequence_len: usize,
        stride: usize,
        batch_size: usize,
        learning_rate: f64,
        plateau_factor: f64,
        plateau_patience: usize,
        no_tactile: bool,
        seed: u64,
        push_band_m: Option<f32>,
        oracle_scenarios: Vec<String>,
        touch_loss_weight: f64,
        burn_in: bool,
        shuffle_physics_by_box: bool,
    }

    impl Default for Train {
        fn default() -> Self {
            let c = TrainConfig::default();
            Train {
                sequence_len: c.sequence_len,
                stride: c.stride,
                batch_size: c.batch_size,
                learning_rate: c.learning_rate,
                plateau_factor: c.plateau_factor,
                plateau_patience: c.plateau_patience,
                no_tactile: false,
                seed: 0,
                push_band_m: None,
                oracle_scenarios: Vec::new(),
                touch_loss_weight: 0.0,
                burn_in: false,
                shuffle_physics_by_box: false,
            }
        }
    }

    impl From<Meta> for super::CheckpointMeta {
        fn from(m: Meta) -> Self {
            let t = m.train;
            let config = TrainConfig {
                task: m.task,
                ground_truth: false,
                no_tactile: t.no_tactile,
                epochs: m.epochs,
                seed: t.seed,
                sequence_len: t.sequence_len,
                stride: t.stride,
                batch_size: t.batch_size,
                learning_rate: t.learning_rate,
                plateau_factor: t.plateau_factor,
                plateau_patience: t.plateau_patience,
                push_band_m: t.push_band_m,
                shuffle_physics: t.shuffle_physics_by_box,
                // A third tool is the held object.
                held_object_particles: m.layout.tools == 3,
                oracle_physics: !t.oracle_scenarios.is_empty(),
                oracle_scenarios: t.oracle_scenarios,
                touch_loss_weight: t.touch_loss_weight,
                burn_in: t.burn_in,
                model: m.dynamics,
                ..TrainConfig::default()
            };
            super::CheckpointMeta {
                schema_version: super::SCHEMA_VERSION,
                config,
                layout: m.layout,
                tactile_checkpoint: m.tactile_checkpoint,
                epochs: m.epochs,
                learning_rate: m.learning_rate,
                history: m.history,
                best_validation: m.best_validation,
                train_episodes: m.train_episodes,
                validation_episodes: m.validation_episodes,
                seconds: m.seconds,
            }
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn a_version_1_file_maps_onto_the_configuration() {
            let json = r#"{"task": "dense_packing", "dynamics": {"hidden_dim": 64, "lstm_hidden": 64, "residual": true},
                "layout": {"objects": 6, "tools": 2, "points": 20},
                "train": {"seed": 4, "push_band_m": 0.03, "shuffle_physics_by_box": true},
                "tactile_checkpoint": "t", "epochs": 5, "learning_rate": 0.0004, "history": [[1.0, 2.0]],
                "best_validation": 2.0, "train_episodes": ["a"], "validation_episodes": ["b"], "seconds": 1.0}"#;
            let m: crate::checkpoint::CheckpointMeta = serde_json::from_str::<Meta>(json).unwrap().into();
            let c = &m.config;
            assert_eq!((c.task, c.seed, c.push_band_m, c.epochs, c.model.hidden_dim), (Task::DensePacking, 4, Some(0.03), 5, 64));
            assert!(c.shuffle_physics && !c.held_object_particles && !c.oracle_physics && c.model.residual);
            // Fields the file lacks: the network's option read as off, as the code of the time did.
            assert!(!c.model.lstm_tool_input && !c.model.physics_direct);
            assert_eq!(m.schema_version, crate::checkpoint::SCHEMA_VERSION);
        }
    }
}
