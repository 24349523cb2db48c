//! `robopack train --task TASK --bags DIR... -o CKPT`: joint training of the state estimator and
//! the dynamics predictor (paper section 3.D) on episodes read from bags, with a validation split
//! by episode, reduce-on-plateau, a checkpoint after every epoch that improves the validation
//! loss (and `<stem>.last.*` after every epoch, for `--resume`), a progress bar and a loss-curve
//! PNG. `--no-tactile` trains the "RoboPack (no tactile)" ablation.

use std::path::{Path, PathBuf};
use std::time::Instant;

use robopack_model::dynamics::DynamicsConfig;
use robopack_model::training::{self, Dynamics, DynamicsCheckpointMeta, Plateau, Rng, TrainConfig};

use crate::dynamics_data::{held_object_of, load_episodes, push_band_text, ParticleSource};
use crate::plot::{log_plot_png, Axes, Series};
use crate::CliError;

pub struct TrainArgs {
    pub task: String,
    pub bags: Vec<PathBuf>,
    pub output: PathBuf,
    pub tactile_checkpoint: Option<PathBuf>,
    pub source: ParticleSource,
    /// `--held-object-particles`: the task's held object as the scene's last tool.
    pub held_object_particles: bool,
    /// `--physics-init-std`: [`DynamicsConfig::physics_init_std`].
    pub physics_init_std: f64,
    /// `--physics-direct`: [`DynamicsConfig::physics_direct`].
    pub physics_direct: bool,
    pub epochs: usize,
    /// Batches per epoch (0: every training window once).
    pub batches_per_epoch: usize,
    pub validation_fraction: f64,
    pub max_minutes: Option<f64>,
    pub resume: bool,
    pub device: String,
    pub train: TrainConfig,
    /// `--oracle-physics`: fills [`TrainConfig::oracle_scenarios`] with the scenarios of the
    /// episodes under `--bags` (training and validation), sorted.
    pub oracle_physics: bool,
    pub hidden_dim: i64,
    /// See [`DynamicsConfig::lstm_tool_input`].
    pub lstm_tool_input: bool,
    pub threads: i32,
}

/// The per-task model setting: deformable objects (dense packing) get the per-point residual.
pub fn dynamics_config(task: &str, hidden_dim: i64) -> Result<DynamicsConfig, CliError> {
    match task {
        "box_pushing" => Ok(DynamicsConfig { hidden_dim, lstm_hidden: hidden_dim, ..Default::default() }),
        "dense_packing" => Ok(DynamicsConfig { hidden_dim, lstm_hidden: hidden_dim, residual: true, ..Default::default() }),
        other => Err(CliError::Usage(format!("--task must be box_pushing or dense_packing, got '{other}'"))),
    }
}

pub fn default_tactile_checkpoint(task: &str) -> PathBuf {
    PathBuf::from(format!("model/checkpoints/tactile/{task}"))
}

fn last_stem(stem: &Path) -> PathBuf {
    let name = stem.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    stem.with_file_name(format!("{name}.last"))
}

pub struct TrainReport {
    pub epochs: usize,
    pub best_validation: f64,
    pub seconds: f64,
    pub curve: PathBuf,
    pub train_windows: usize,
    pub validation_windows: usize,
}

pub fn train(args: &TrainArgs) -> Result<TrainReport, CliError> {
    tch::set_num_threads(args.threads);
    let device = robopack_model::device::parse_device(&args.device).map_err(|e| CliError::Usage(e.to_string()))?;
    let dyn_cfg = DynamicsConfig { lstm_tool_input: args.lstm_tool_input, touch_head: args.train.touch_loss_weight > 0.0, physics_init_std: args.physics_init_std, physics_direct: args.physics_direct, ..dynamics_config(&args.task, args.hidden_dim)? };
    if !(0.0..1.0).contains(&args.validation_fraction) {
        return Err(CliError::Usage("--validation-fraction must be in [0, 1)".into()));
    }
    let tactile = args.tactile_checkpoint.clone().unwrap_or_else(|| default_tactile_checkpoint(&args.task));
    let held = args.held_object_particles.then(|| held_object_of(&args.task)).transpose()?;
    let mut episodes = load_episodes(&args.bags, &tactile, args.source, held, "train")?;
    // What the push-phase selection kept, for the log and for a too-short error.
    let mut kept = String::new();
    if let Some(band) = args.train.push_band_m {
        let before: usize = episodes.iter().map(|e| e.steps.len()).sum();
        episodes = episodes.iter().map(|e| e.push_phase(band)).collect();
        let after: usize = episodes.iter().map(|e| e.steps.len()).sum();
        kept = format!("push phases only ({}): {after} of {before} steps", push_band_text(band));
        eprintln!("[train] {kept}");
    }
    if episodes.len() < 2 {
        return Err(CliError::Usage(format!("{} episode(s) found; need at least 2 to hold one out for validation", episodes.len())));
    }
    let layout = episodes[0].layout;
    if let Some(e) = episodes.iter().find(|e| e.layout != layout) {
        return Err(CliError::Usage(format!("{}: {} objects, but {} has {}", e.name, e.layout.objects, episodes[0].name, layout.objects)));
    }
    // Validation: every n-th episode (by path order), so each scenario is represented.
    let every = (1.0 / args.validation_fraction.max(1e-9)).round().max(2.0) as usize;
    let validation: Vec<usize> = (0..episodes.len()).filter(|i| i % every == every - 1).collect();
    let (train_w, val_w) = training::split_windows(&episodes, &validation, &args.train);
    if train_w.is_empty() || val_w.is_empty() {
        return Err(CliError::Usage(format!("episodes too short for {}-step sequences ({} training, {} validation windows){}", args.train.sequence_len, train_w.len(), val_w.len(), if kept.is_empty() { String::new() } else { format!(" after keeping the {kept}; --all-steps keeps every step") })));
    }
    let mut train_cfg = args.train.clone();
    if args.oracle_physics {
        let mut scenarios: Vec<String> = episodes.iter().map(|e| e.scenario.clone()).collect();
        scenarios.sort();
        scenarios.dedup();
        if scenarios.len() as i64 > dyn_cfg.physics_dim {
            return Err(CliError::Usage(format!("--oracle-physics: {} scenarios do not fit a {}-D physics vector", scenarios.len(), dyn_cfg.physics_dim)));
        }
        eprintln!("[train] --oracle-physics: the physics vector is the one-hot code of the scenario ({}), not the estimator's (a diagnostic)", scenarios.join(", "));
        train_cfg.oracle_scenarios = scenarios;
    }
    let stem = &args.output;
    let (model, mut meta) = if args.resume {
        let (model, mut meta) = training::load(&last_stem(stem), device).map_err(|e| CliError::Usage(format!("--resume: {e}")))?;
        if meta.dynamics != dyn_cfg || meta.train.no_tactile != args.train.no_tactile || meta.train.push_band_m != args.train.push_band_m || meta.train.burn_in != args.train.burn_in {
            return Err(CliError::Usage("--resume: the checkpoint's model config (--hidden-dim, --lstm-objects-only, --touch-loss-weight on or off, --physics-init-std, --physics-direct), --no-tactile, --burn-in or push band (--push-band-m / --all-steps) differs from this command's".into()));
        }
        meta.train.touch_loss_weight = train_cfg.touch_loss_weight;
        if meta.train.shuffle_physics_by_box != train_cfg.shuffle_physics_by_box {
            eprintln!("[train] the checkpoint was trained {} --shuffle-physics; from here on {}", if meta.train.shuffle_physics_by_box { "with" } else { "without" }, if train_cfg.shuffle_physics_by_box { "the physics vectors are shuffled among windows of the same box" } else { "each window keeps its own physics" });
        }
        meta.train.shuffle_physics_by_box = train_cfg.shuffle_physics_by_box;
        if args.oracle_physics && meta.train.oracle_scenarios != train_cfg.oracle_scenarios {
            return Err(CliError::Usage(format!("--resume --oracle-physics: the checkpoint's oracle scenarios [{}] differ from these bags' [{}]", meta.train.oracle_scenarios.join(", "), train_cfg.oracle_scenarios.join(", "))));
        }
        if !args.oracle_physics && !meta.train.oracle_scenarios.is_empty() {
            eprintln!("[train] the checkpoint was trained with --oracle-physics; from here on the predictor is given the estimator's physics");
        }
        meta.train.oracle_scenarios = train_cfg.oracle_scenarios.clone();
        (model, meta)
    } else {
        tch::manual_seed(args.train.seed as i64);
        let model = Dynamics::new(&dyn_cfg, layout, device).map_err(|e| CliError::Usage(e.to_string()))?;
        let name = |i: &usize| episodes[*i].name.clone();
        let meta = DynamicsCheckpointMeta {
            task: args.task.clone(),
            dynamics: dyn_cfg.clone(),
            layout,
            train: train_cfg.clone(),
            tactile_checkpoint: tactile.display().to_string(),
            epochs: 0,
            learning_rate: args.train.learning_rate,
            history: Vec::new(),
            best_validation: f64::INFINITY,
            train_episodes: (0..episodes.len()).filter(|i| !validation.contains(i)).map(|i| name(&i)).collect(),
            validation_episodes: validation.iter().map(name).collect(),
            seconds: 0.0,
        };
        (model, meta)
    };
    eprintln!(
        "[train] {}: {} episodes ({} validation), {} training and {} validation windows of {} steps; {} nodes per scene{}",
        args.task,
        episodes.len(),
        validation.len(),
        train_w.len(),
        val_w.len(),
        args.train.sequence_len,
        layout.nodes(),
        if args.train.no_tactile { "; tactile input zeroed (--no-tactile)" } else { "" }
    );
    if train_cfg.burn_in {
        eprintln!("[train] --burn-in (not in the paper): each window starts from the estimator's memory after running along its episode up to the window");
    }
    if train_cfg.shuffle_physics_by_box {
        eprintln!("[train] --shuffle-physics (the authors' code): in each batch the estimated physics vectors are shuffled among windows of the same box before the predictor takes over");
    }
    if train_cfg.touch_loss_weight > 0.0 {
        eprintln!("[train] auxiliary touch prediction (not in the paper): the predictor's touch head, weight {:.1e} m^2 per code unit^2", train_cfg.touch_loss_weight);
    }
    let mut opt = training::optimizer(&model, meta.learning_rate);
    if args.resume {
        let state = training::optimizer_path(&last_stem(stem));
        if state.exists() {
            opt.load(&state).map_err(|e| CliError::Usage(format!("--resume: {e}")))?;
            eprintln!("[train] resuming after epoch {} with Adam's moments from {} ({} updates)", meta.epochs, state.display(), opt.steps());
        } else {
            eprintln!("[train] resuming after epoch {}; {} not found (written by an older version): Adam's moments start afresh", meta.epochs, state.display());
        }
    }
    let mut plateau = Plateau::new(args.train.plateau_factor, args.train.plateau_patience, meta.best_validation);
    let mut rng = Rng::new(args.train.seed ^ (meta.epochs as u64).wrapping_mul(0x9e37_79b9));
    let start = Instant::now();
    let before = meta.seconds;
    let curve = stem.with_extension("loss.png");
    let first_epoch = meta.epochs;
    for epoch in first_epoch..args.epochs {
        let windows: Vec<_> = if args.batches_per_epoch > 0 {
            (0..args.batches_per_epoch * args.train.batch_size).map(|_| train_w[rng.below(train_w.len())]).collect()
        } else {
            train_w.clone()
        };
        let epoch_start = Instant::now();
        let width = 30;
        let losses = training::train_epoch(&model, &mut opt, &episodes, &windows, &train_cfg, &mut rng, &mut |i, n, mean| {
            let filled = i * width / n.max(1);
            let eta = epoch_start.elapsed().as_secs_f64() / i as f64 * (n - i) as f64;
            eprint!("\r[train] epoch {}/{} [{}{}] {i}/{n} loss {mean:.3} mm^2, {eta:.0} s left   ", epoch + 1, args.epochs, "#".repeat(filled), ".".repeat(width - filled));
        });
        let train_loss = losses.position_mm2;
        let val_loss = training::validation_loss(&model, &episodes, &val_w, &train_cfg);
        let touch = losses.touch.map(|t| format!(", touch code MSE {t:.4}")).unwrap_or_default();
        eprintln!("\r[train] epoch {}/{}: training {train_loss:.3} mm^2{touch}, validation {val_loss:.3} mm^2, lr {:.2e}, {:.0} s{}", epoch + 1, args.epochs, meta.learning_rate, epoch_start.elapsed().as_secs_f64(), " ".repeat(20));
        meta.history.push((train_loss, val_loss));
        meta.epochs = epoch + 1;
        meta.seconds = before + start.elapsed().as_secs_f64();
        let improved = val_loss < meta.best_validation;
        if improved {
            meta.best_validation = val_loss;
        }
        let lr = plateau.observe(val_loss, meta.learning_rate);
        if lr != meta.learning_rate {
            eprintln!("[train] validation loss has not improved for {} epochs: learning rate {:.2e} -> {lr:.2e}", args.train.plateau_patience + 1, meta.learning_rate);
            meta.learning_rate = lr;
            opt.set_lr(lr);
        }
        let save = |s: &Path| training::save(&model, &meta, s).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", s.display())));
        if improved {
            save(stem)?;
        }
        save(&last_stem(stem))?;
        let state = training::optimizer_path(&last_stem(stem));
        opt.save(&state).map_err(|e| CliError::Runtime(anyhow::anyhow!("{e}")))?;
        let (tr, va): (Vec<f64>, Vec<f64>) = meta.history.iter().copied().unzip();
        let title = format!("{}{}{}", args.task, if args.train.no_tactile { " (no tactile)" } else { "" }, if args.oracle_physics { " (oracle physics)" } else { "" });
        let axes = Axes { title: &title, x_label: "epoch", y_label: "MSE (mm^2)", x_range: (1.0, tr.len().max(1) as f64) };
        log_plot_png(&curve, &axes, &[Series { values: &tr, colour: [30, 90, 200], label: "training" }, Series { values: &va, colour: [220, 80, 30], label: "validation" }], 640, 400)
            .map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", curve.display())))?;
        if let Some(m) = args.max_minutes {
            if start.elapsed().as_secs_f64() > m * 60.0 {
                eprintln!("[train] --max-minutes {m} reached after epoch {}; `--resume` goes on from {}", epoch + 1, last_stem(stem).display());
                break;
            }
        }
    }
    Ok(TrainReport { epochs: meta.epochs, best_validation: meta.best_validation, seconds: meta.seconds, curve, train_windows: train_w.len(), validation_windows: val_w.len() })
}
