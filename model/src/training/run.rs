//! A training run (`robopack train`): episodes in, checkpoints out. A validation split by
//! episode, reduce-on-plateau on the validation loss, a checkpoint after every epoch that
//! improves it (`STEM.*`), the latest epoch and Adam's moments after every epoch (`STEM.last.*`,
//! for resuming), and a stop after a time budget. What it has to say goes to an [`Observer`]
//! (the command line draws the progress bar and the loss curve).

use std::path::{Path, PathBuf};
use std::time::Instant;

use tch::Device;

use super::{optimizer, split_windows, train_epoch, validation_loss, Plateau};
use crate::checkpoint::{self, last_stem, optimizer_path, CheckpointMeta, Dynamics, SCHEMA_VERSION};
use crate::config::train::{resume_differences, TrainConfig};
use crate::data::EpisodeData;
use crate::rng::Rng;
use crate::ModelError;

/// What a run needs beside its configuration.
pub struct RunOptions<'a> {
    /// Checkpoint stem: `STEM.safetensors` + `STEM.json` (best validation), `STEM.last.*`.
    pub output: &'a Path,
    /// Go on from `STEM.last.*`.
    pub resume: bool,
    /// Stop after the epoch that passes this many minutes.
    pub max_minutes: Option<f64>,
    pub device: Device,
    /// The tactile autoencoder the episodes' codes come from (recorded in the checkpoint).
    pub tactile_checkpoint: &'a str,
}

/// Where a run reports as it goes.
pub trait Observer {
    /// A line for the log.
    fn note(&mut self, line: &str);
    /// `done` of `total` batches of epoch `epoch` (from 0) are trained; their mean loss in mm^2.
    fn batch(&mut self, epoch: usize, done: usize, total: usize, mean_mm2: f64);
    /// An epoch ended and its checkpoints are written.
    fn epoch_end(&mut self, meta: &CheckpointMeta);
}

pub struct TrainReport {
    pub epochs: usize,
    pub best_validation: f64,
    pub seconds: f64,
    pub train_windows: usize,
    pub validation_windows: usize,
}

/// The push-phase selection in words (see [`EpisodeData::push_phase`]), for logs and tables.
pub fn push_band_text(band_m: f32) -> String {
    format!("tools within {:.0} mm of their lowest height in the episode", band_m * 1000.0)
}

/// Trains on `episodes` (read as `config` asks: particle source, held object) to the
/// configuration's epoch count, resuming from `STEM.last.*` when asked.
pub fn train(config: &TrainConfig, mut episodes: Vec<EpisodeData>, options: &RunOptions, observer: &mut dyn Observer) -> Result<TrainReport, ModelError> {
    config.validate()?;
    let usage = |m: String| ModelError::Config(m);
    let mut kept = String::new();
    if let Some(band) = config.push_band_m {
        let before: usize = episodes.iter().map(|e| e.steps.len()).sum();
        episodes = episodes.iter().map(|e| e.push_phase(band)).collect();
        let after: usize = episodes.iter().map(|e| e.steps.len()).sum();
        kept = format!("push phases only ({}): {after} of {before} steps", push_band_text(band));
        observer.note(&kept);
    }
    if episodes.len() < 2 {
        return Err(usage(format!("{} episode(s) found; need at least 2 to hold one out for validation", episodes.len())));
    }
    let layout = episodes[0].layout;
    if let Some(e) = episodes.iter().find(|e| e.layout != layout) {
        return Err(usage(format!("{}: {} objects, but {} has {}", e.name, e.layout.objects, episodes[0].name, layout.objects)));
    }
    // Validation: every n-th episode (by path order), so each scenario is represented.
    let every = (1.0 / config.validation_fraction.max(1e-9)).round().max(2.0) as usize;
    let validation: Vec<usize> = (0..episodes.len()).filter(|i| i % every == every - 1).collect();
    let (train_w, val_w) = split_windows(&episodes, &validation, config);
    if train_w.is_empty() || val_w.is_empty() {
        let hint = if kept.is_empty() { String::new() } else { format!(" after keeping the {kept}; push_band_m: null keeps every step") };
        return Err(usage(format!("episodes too short for {}-step sequences ({} training, {} validation windows){hint}", config.sequence_len, train_w.len(), val_w.len())));
    }
    let mut config = config.clone();
    if config.oracle_physics {
        let mut scenarios: Vec<String> = episodes.iter().map(|e| e.scenario.clone()).collect();
        scenarios.sort();
        scenarios.dedup();
        if scenarios.len() as i64 > config.model.physics_dim {
            return Err(usage(format!("oracle_physics: {} scenarios do not fit a {}-D physics vector", scenarios.len(), config.model.physics_dim)));
        }
        observer.note(&format!("oracle_physics: the physics vector is the one-hot code of the scenario ({}), not the estimator's (a diagnostic)", scenarios.join(", ")));
        config.oracle_scenarios = scenarios;
    } else {
        config.oracle_scenarios.clear();
    }
    let stem = options.output;
    let last = last_stem(stem);
    let (model, mut meta) = if options.resume {
        let (model, mut meta) = checkpoint::load(&last, options.device).map_err(|e| usage(format!("resume: {e}")))?;
        for field in resume_differences(&meta.config, &config).map_err(|e| usage(format!("resume: {e}")))? {
            observer.note(&format!("resume: {field} changes from here on"));
        }
        meta.config = config.clone();
        (model, meta)
    } else {
        tch::manual_seed(config.seed as i64);
        let model = Dynamics::new(&config.model, layout, options.device)?;
        let name = |i: &usize| episodes[*i].name.clone();
        let meta = CheckpointMeta {
            schema_version: SCHEMA_VERSION,
            config: config.clone(),
            layout,
            tactile_checkpoint: options.tactile_checkpoint.to_string(),
            epochs: 0,
            learning_rate: config.learning_rate,
            history: Vec::new(),
            best_validation: f64::INFINITY,
            train_episodes: (0..episodes.len()).filter(|i| !validation.contains(i)).map(|i| name(&i)).collect(),
            validation_episodes: validation.iter().map(name).collect(),
            seconds: 0.0,
        };
        (model, meta)
    };
    observer.note(&format!(
        "{}: {} episodes ({} validation), {} training and {} validation windows of {} steps; {} nodes per scene{}",
        config.task,
        episodes.len(),
        validation.len(),
        train_w.len(),
        val_w.len(),
        config.sequence_len,
        layout.nodes(),
        if config.no_tactile { "; tactile input zeroed (no_tactile)" } else { "" }
    ));
    if config.burn_in {
        observer.note("burn_in (not in the paper): each window starts from the estimator's memory after running along its episode up to the window");
    }
    if config.shuffle_physics {
        observer.note("shuffle_physics (the authors' code): in each batch the estimated physics vectors are shuffled among windows of the same box before the predictor takes over");
    }
    if config.touch_loss_weight > 0.0 {
        observer.note(&format!("auxiliary touch prediction (not in the paper): the predictor's touch head, weight {:.1e} m^2 per code unit^2", config.touch_loss_weight));
    }
    let mut opt = optimizer(&model, meta.learning_rate);
    if options.resume {
        let state = optimizer_path(&last);
        if state.exists() {
            opt.load(&state).map_err(|e| usage(format!("resume: {e}")))?;
            observer.note(&format!("resuming after epoch {} with Adam's moments from {} ({} updates)", meta.epochs, state.display(), opt.steps()));
        } else {
            observer.note(&format!("resuming after epoch {}; {} not found: Adam's moments start afresh", meta.epochs, state.display()));
        }
    }
    let mut plateau = Plateau::new(config.plateau_factor, config.plateau_patience, meta.best_validation);
    let mut rng = Rng::new(config.seed ^ (meta.epochs as u64).wrapping_mul(0x9e37_79b9));
    let start = Instant::now();
    let before = meta.seconds;
    for epoch in meta.epochs..config.epochs {
        let windows: Vec<_> = if config.batches_per_epoch > 0 { (0..config.batches_per_epoch * config.batch_size).map(|_| train_w[rng.below(train_w.len())]).collect() } else { train_w.clone() };
        let epoch_start = Instant::now();
        let losses = train_epoch(&model, &mut opt, &episodes, &windows, &config, &mut rng, &mut |i, n, mean| observer.batch(epoch, i, n, mean));
        let train_loss = losses.position_mm2;
        let val_loss = validation_loss(&model, &episodes, &val_w, &config);
        let touch = losses.touch.map(|t| format!(", touch code MSE {t:.4}")).unwrap_or_default();
        observer.note(&format!(
            "epoch {}/{}: training {train_loss:.3} mm^2{touch}, validation {val_loss:.3} mm^2, lr {:.2e}, {:.0} s",
            epoch + 1,
            config.epochs,
            meta.learning_rate,
            epoch_start.elapsed().as_secs_f64()
        ));
        meta.history.push((train_loss, val_loss));
        meta.epochs = epoch + 1;
        meta.seconds = before + start.elapsed().as_secs_f64();
        let improved = val_loss < meta.best_validation;
        if improved {
            meta.best_validation = val_loss;
        }
        let lr = plateau.observe(val_loss, meta.learning_rate);
        if lr != meta.learning_rate {
            observer.note(&format!("validation loss has not improved for {} epochs: learning rate {:.2e} -> {lr:.2e}", config.plateau_patience + 1, meta.learning_rate));
            meta.learning_rate = lr;
            opt.set_lr(lr);
        }
        let at = |s: &Path, e: ModelError| ModelError::Config(format!("{}: {e}", s.display()));
        if improved {
            checkpoint::save(&model, &meta, stem).map_err(|e| at(stem, e))?;
        }
        checkpoint::save(&model, &meta, &last).map_err(|e| at(&last, e))?;
        opt.save(&optimizer_path(&last))?;
        observer.epoch_end(&meta);
        if let Some(m) = options.max_minutes {
            if start.elapsed().as_secs_f64() > m * 60.0 {
                observer.note(&format!("--max-minutes {m} reached after epoch {}; --resume goes on from {}", epoch + 1, last.display()));
                break;
            }
        }
    }
    Ok(TrainReport { epochs: meta.epochs, best_validation: meta.best_validation, seconds: meta.seconds, train_windows: train_w.len(), validation_windows: val_w.len() })
}

/// The loss-curve picture of a run: `STEM.loss.png`.
pub fn loss_curve_path(stem: &Path) -> PathBuf {
    stem.with_extension("loss.png")
}
