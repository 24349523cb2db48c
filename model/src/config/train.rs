//! The one training configuration of the estimator and predictor (`robopack train`): a single
//! struct that is the command line (its flags, through `clap`), the experiment file
//! (`--config FILE.yaml`, every field) and the checkpoint's record (`serde`, in `STEM.json`).
//!
//! A configuration is resolved in layers: the defaults, then a named [`Preset`], then the
//! experiment file, then the flags given on the command line ([`resolve`]). Resuming compares the
//! whole configuration with the checkpoint's ([`resume_differences`]).

use serde::{Deserialize, Serialize};
use serde_yaml::Value;

use crate::config::DynamicsConfig;
use crate::task::Task;
use crate::ModelError;

/// The training configuration. The defaults are the paper's (section 3.D, appendix A.2):
/// 25-step sequences, history k ~ U(0, 24), Adam 5e-4, batch 4; the authors' reduce-on-plateau
/// (factor 0.8, patience 3). Fields without a flag are set by a preset or an experiment file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The task.
    #[arg(long, value_enum)]
    pub task: Task,
    /// Object particles from the simulator's ground truth (/sim/particles) instead of the
    /// point tracker's (/robopack/particles).
    #[arg(long)]
    pub ground_truth: bool,
    /// The "RoboPack (no tactile)" ablation: tactile codes zeroed.
    #[arg(long)]
    pub no_tactile: bool,
    /// Epochs in all (a resumed run goes on to this many).
    #[arg(long, default_value_t = 20)]
    pub epochs: usize,
    /// Batches per epoch, drawn at random; 0 passes over every training window once.
    #[arg(long, default_value_t = 0)]
    pub batches_per_epoch: usize,
    /// Seed of the weights, the window order and the history lengths.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(skip = 25usize)]
    pub sequence_len: usize,
    /// Windows start this many steps apart.
    #[arg(skip = 2usize)]
    pub stride: usize,
    #[arg(skip = 4usize)]
    pub batch_size: usize,
    #[arg(skip = 5e-4)]
    pub learning_rate: f64,
    #[arg(skip = 0.8)]
    pub plateau_factor: f64,
    #[arg(skip = 3usize)]
    pub plateau_patience: usize,
    /// Share of the episodes used for validation (every n-th episode in path order).
    #[arg(skip = 0.2)]
    pub validation_fraction: f64,
    /// Train on the push phases only: the steps where the tools are within this height (metres)
    /// of their lowest point in the episode (see [`crate::data::EpisodeData::push_phase`]);
    /// `None`: every recorded step.
    #[arg(skip = Some(0.03f32))]
    pub push_band_m: Option<f32>,
    /// From the authors' code (the paper is silent): in each training batch the physics vectors
    /// the estimator reached are permuted among the windows of the same scenario (box type)
    /// before the predictor takes over (`training::same_box_partners`). Uses the scenario labels in
    /// training only; validation and evaluation do not shuffle.
    #[arg(skip)]
    pub shuffle_physics: bool,
    /// From the authors' code, where the rod is a graph object: the held object (the rod; the
    /// object to pack) is a third tool of 20 particles without tactile code, seen by the estimator
    /// at every step and moved rigidly with the end effector by the predictor. Its pose comes
    /// from the simulator's ground truth, so only simulated bags have it.
    #[arg(skip)]
    pub held_object_particles: bool,
    /// A diagnostic, not the paper's method: the physics vector is the one-hot code of each
    /// episode's scenario ([`Self::oracle_scenarios`]) instead of the estimator's, an upper bound
    /// on what the latent can buy.
    #[arg(skip)]
    pub oracle_physics: bool,
    /// The scenarios of the one-hot codes of `oracle_physics`, sorted; filled by the training run
    /// from its bags, empty without `oracle_physics`.
    #[arg(skip)]
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub oracle_scenarios: Vec<String>,
    /// An auxiliary objective, not in the paper: the predictor's touch head
    /// ([`DynamicsConfig::touch_head`]) predicts the tactile codes after each predicted step and
    /// the loss adds this weight (m^2 per code unit^2) times that error; 0: off.
    #[arg(skip)]
    pub touch_loss_weight: f64,
    /// Not in the paper: each window starts from the physics vector and LSTM memory the
    /// estimator builds, without gradients, along its episode up to the window
    /// (`training::burn_in`), instead of `xi_0` and a zero memory.
    #[arg(skip)]
    pub burn_in: bool,
    /// The network.
    #[arg(skip)]
    pub model: DynamicsConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            task: Task::BoxPushing,
            ground_truth: false,
            no_tactile: false,
            epochs: 20,
            batches_per_epoch: 0,
            seed: 0,
            sequence_len: 25,
            stride: 2,
            batch_size: 4,
            learning_rate: 5e-4,
            plateau_factor: 0.8,
            plateau_patience: 3,
            validation_fraction: 0.2,
            push_band_m: Some(0.03),
            shuffle_physics: false,
            held_object_particles: false,
            oracle_physics: false,
            oracle_scenarios: Vec::new(),
            touch_loss_weight: 0.0,
            burn_in: false,
            model: DynamicsConfig::default(),
        }
    }
}

/// Named starting points of a configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
#[value(rename_all = "kebab-case")]
pub enum Preset {
    /// The paper's choices: `xi_0 ~ N(0, 0.1^2)`, each window keeps its own physics estimate,
    /// the rod is not a graph object.
    #[default]
    Paper,
    /// What the authors' public code does where the paper is silent or differs: `xi_0 = 0`, the
    /// physics vectors shuffled among windows of the same box, the held object in the graph.
    AuthorsCode,
}

impl Preset {
    /// The preset's configuration for `task` (dense packing's objects deform: the per-point
    /// residual is on).
    pub fn config(&self, task: Task) -> TrainConfig {
        let mut c = TrainConfig { task, ..Default::default() };
        c.model.residual = task == Task::DensePacking;
        if *self == Preset::AuthorsCode {
            c.model.physics_init_std = 0.0;
            c.shuffle_physics = true;
            c.held_object_particles = true;
        }
        c
    }
}

/// The configuration of a run: `preset`'s for the task of `flags`, then `file` (an experiment
/// file's YAML text, named `file_name` in errors) over it, then the flags whose names are in
/// `given` (those set on the command line, by field name) from `flags`. The touch head follows
/// `touch_loss_weight`. Unknown or mistyped keys are errors naming the key.
pub fn resolve(preset: Preset, file: Option<(&str, &str)>, flags: &TrainConfig, given: &[&str]) -> Result<TrainConfig, ModelError> {
    let mut value = to_value(&preset.config(flags.task))?;
    if let Some((name, text)) = file {
        let layer: Value = serde_yaml::from_str(text).map_err(|e| ModelError::Config(format!("{name}: {e}")))?;
        match layer {
            Value::Null => {}
            Value::Mapping(_) => merge(&mut value, layer),
            _ => return Err(ModelError::Config(format!("{name}: expected a mapping of configuration fields"))),
        }
        // Check the file's keys before the flags could hide a typo in it.
        from_value(value.clone()).map_err(|e| ModelError::Config(format!("{name}: {e}")))?;
    }
    let flag_values = to_value(flags)?;
    for key in given {
        let v = flag_values.get(*key).ok_or_else(|| ModelError::Config(format!("no configuration field '{key}'")))?;
        value[*key] = v.clone();
    }
    let mut config = from_value(value)?;
    config.model.touch_head = config.touch_loss_weight > 0.0;
    config.validate()?;
    Ok(config)
}

impl TrainConfig {
    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &str, why: String| Err(ModelError::Config(format!("{field}: {why}")));
        let non_negative = |v: f64| v.is_finite() && v >= 0.0;
        if self.sequence_len < 2 {
            return bad("sequence_len", format!("at least 2 steps, got {}", self.sequence_len));
        }
        if self.stride == 0 || self.batch_size == 0 || self.epochs == 0 {
            return bad(
                if self.stride == 0 {
                    "stride"
                } else if self.batch_size == 0 {
                    "batch_size"
                } else {
                    "epochs"
                },
                "must be at least 1".into(),
            );
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad("learning_rate", format!("must be positive, got {}", self.learning_rate));
        }
        if !(self.plateau_factor > 0.0 && self.plateau_factor <= 1.0) {
            return bad("plateau_factor", format!("must be in (0, 1], got {}", self.plateau_factor));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return bad("validation_fraction", format!("must be in [0, 1), got {}", self.validation_fraction));
        }
        if let Some(b) = self.push_band_m {
            if !(b.is_finite() && b > 0.0) {
                return bad("push_band_m", format!("must be a positive height in metres (or null for every step), got {b}"));
            }
        }
        if !non_negative(self.touch_loss_weight) {
            return bad("touch_loss_weight", format!("must be a finite number >= 0, got {}", self.touch_loss_weight));
        }
        if !non_negative(self.model.physics_init_std) {
            return bad("model.physics_init_std", format!("must be a finite number >= 0, got {}", self.model.physics_init_std));
        }
        if self.model.hidden_dim <= 0 || self.model.lstm_hidden <= 0 {
            return bad("model.hidden_dim", "hidden_dim and lstm_hidden must be positive".into());
        }
        if self.oracle_physics && (self.burn_in || self.shuffle_physics) {
            return bad("oracle_physics", "does not go with burn_in or shuffle_physics (the physics vector is given, not estimated)".into());
        }
        Ok(())
    }
}

/// The fields (dotted paths, `model.hidden_dim`) whose values differ between two configurations.
pub fn differences(a: &TrainConfig, b: &TrainConfig) -> Result<Vec<String>, ModelError> {
    fn walk(prefix: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
        match (a, b) {
            (Value::Mapping(ma), Value::Mapping(mb)) => {
                let mut keys: Vec<&Value> = ma.keys().chain(mb.keys().filter(|k| !ma.contains_key(*k))).collect();
                keys.dedup();
                for k in keys {
                    let name = k.as_str().unwrap_or_default();
                    let path = if prefix.is_empty() { name.to_string() } else { format!("{prefix}.{name}") };
                    walk(&path, ma.get(k).unwrap_or(&Value::Null), mb.get(k).unwrap_or(&Value::Null), out);
                }
            }
            _ if a != b => out.push(prefix.to_string()),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk("", &to_value(a)?, &to_value(b)?, &mut out);
    Ok(out)
}

/// Fields a resumed run may change: how long it goes on, and the training-only switches whose
/// effect is on the batches rather than the network.
pub const RESUMABLE_CHANGES: [&str; 7] = ["epochs", "batches_per_epoch", "seed", "shuffle_physics", "oracle_physics", "oracle_scenarios", "touch_loss_weight"];

/// Resuming `saved` with `now`: an error naming the fields that differ and may not, else the
/// fields that differ and may (for the log).
pub fn resume_differences(saved: &TrainConfig, now: &TrainConfig) -> Result<Vec<String>, ModelError> {
    let diff = differences(saved, now)?;
    let (allowed, refused): (Vec<String>, Vec<String>) = diff.into_iter().partition(|f| RESUMABLE_CHANGES.contains(&f.as_str()));
    if !refused.is_empty() {
        return Err(ModelError::Config(format!(
            "the checkpoint was trained with a different configuration: {} differ (only {} may change on resume)",
            refused.join(", "),
            RESUMABLE_CHANGES.join(", ")
        )));
    }
    Ok(allowed)
}

fn to_value(c: &TrainConfig) -> Result<Value, ModelError> {
    serde_yaml::to_value(c).map_err(|e| ModelError::Config(e.to_string()))
}

fn from_value(v: Value) -> Result<TrainConfig, ModelError> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        ModelError::Config(format!("{path}: {}", e.into_inner()))
    })
}

/// `layer`'s keys over `base`'s; mappings (the `model` block) merge key by key.
fn merge(base: &mut Value, layer: Value) {
    match (base, layer) {
        (Value::Mapping(b), Value::Mapping(l)) => {
            for (k, v) in l {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layers_apply_in_order_preset_file_flags() {
        let flags = TrainConfig { task: Task::BoxPushing, epochs: 7, seed: 3, ..Default::default() };
        let file = "stride: 5\nseed: 9\nmodel:\n  hidden_dim: 64\n";
        // The file sets stride and seed and one model field; the flags give epochs only.
        let c = resolve(Preset::AuthorsCode, Some(("exp.yaml", file)), &flags, &["task", "epochs"]).unwrap();
        assert_eq!((c.stride, c.seed, c.epochs, c.model.hidden_dim), (5, 9, 7, 64));
        // The preset's choices survive where the file is silent; the rest of `model` stays.
        assert!(c.shuffle_physics && c.held_object_particles && c.model.physics_init_std == 0.0);
        assert_eq!(c.model.lstm_hidden, DynamicsConfig::default().lstm_hidden);
        // A flag given on the command line beats the file.
        let c = resolve(Preset::Paper, Some(("exp.yaml", file)), &flags, &["task", "seed"]).unwrap();
        assert_eq!((c.seed, c.epochs), (3, 20));
        assert!(!c.shuffle_physics && c.model.physics_init_std == 0.1);
    }

    #[test]
    fn dense_packing_gets_the_residual_and_the_touch_head_follows_its_weight() {
        let flags = TrainConfig { task: Task::DensePacking, ..Default::default() };
        let c = resolve(Preset::Paper, Some(("t.yaml", "touch_loss_weight: 1.0e-5")), &flags, &["task"]).unwrap();
        assert!(c.model.residual && c.model.touch_head);
        assert!(!resolve(Preset::Paper, None, &TrainConfig::default(), &["task"]).unwrap().model.residual);
    }

    #[test]
    fn a_misspelt_or_mistyped_key_is_an_error_naming_it() {
        let flags = TrainConfig::default();
        let e = resolve(Preset::Paper, Some(("e.yaml", "burnin: true")), &flags, &[]).unwrap_err().to_string();
        assert!(e.contains("e.yaml") && e.contains("burnin"), "{e}");
        let e = resolve(Preset::Paper, Some(("e.yaml", "model:\n  hidden_dim: wide")), &flags, &[]).unwrap_err().to_string();
        assert!(e.contains("model.hidden_dim"), "{e}");
        let e = resolve(Preset::Paper, Some(("e.yaml", "validation_fraction: 1.5")), &flags, &[]).unwrap_err().to_string();
        assert!(e.contains("validation_fraction"), "{e}");
        let e = resolve(Preset::Paper, Some(("e.yaml", "oracle_physics: true\nburn_in: true")), &flags, &[]).unwrap_err().to_string();
        assert!(e.contains("oracle_physics"), "{e}");
    }

    #[test]
    fn resuming_names_what_differs_and_allows_only_the_run_length_and_batch_switches() {
        let saved = TrainConfig::default();
        let longer = TrainConfig { epochs: 40, shuffle_physics: true, ..saved.clone() };
        assert_eq!(resume_differences(&saved, &longer).unwrap(), vec!["epochs".to_string(), "shuffle_physics".to_string()]);
        let mut wider = saved.clone();
        wider.model.hidden_dim = 64;
        wider.no_tactile = true;
        let e = resume_differences(&saved, &wider).unwrap_err().to_string();
        assert!(e.contains("no_tactile") && e.contains("model.hidden_dim"), "{e}");
    }

    #[test]
    fn the_record_round_trips_through_json() {
        let c = Preset::AuthorsCode.config(Task::DensePacking);
        let back: TrainConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }
}

#[cfg(test)]
mod experiment_files {
    use super::*;

    /// Every experiment file the docs give (`docs/experiments/*.yaml`) resolves on both presets
    /// and both tasks: no unknown keys, every value in range.
    #[test]
    fn every_experiment_file_in_the_docs_resolves() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/experiments");
        let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "yaml")).collect();
        files.sort();
        assert!(!files.is_empty(), "no experiment files under {}", dir.display());
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            for task in [Task::BoxPushing, Task::DensePacking] {
                let flags = TrainConfig { task, ..Default::default() };
                for preset in [Preset::Paper, Preset::AuthorsCode] {
                    if let Err(e) = resolve(preset, Some((&f.display().to_string(), &text)), &flags, &["task"]) {
                        // oracle_physics does not go with the authors' preset's shuffle.
                        assert!(preset == Preset::AuthorsCode && e.to_string().contains("oracle_physics"), "{}: {e}", f.display());
                    }
                }
            }
        }
    }
}
