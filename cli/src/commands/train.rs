//! `robopack train`: joint training of the state estimator and the dynamics predictor (paper
//! section 3.D) on recorded episodes, with the one training configuration
//! (`robopack_model::training::TrainConfig`): a preset, an experiment file, then the flags.

use std::path::PathBuf;

use clap::parser::ValueSource;
use clap::{ArgMatches, Args};
use episodes::{held_object_of, load_episodes, EpisodeSource, ParticleSource};
use indicatif::ProgressBar;
use robopack_model::checkpoint::CheckpointMeta;
use robopack_model::config::train::{self as config, Preset, TrainConfig};
use robopack_model::training::run::{self, loss_curve_path, Observer, RunOptions};

use super::progress;
use crate::error::usage;
use crate::CliError;
use analysis::plot::{log_plot_png, Axes, Series};

#[derive(Args)]
pub struct TrainArgs {
    /// Bag directories, or directories holding bags.
    #[arg(long, num_args = 1.., required = true)]
    pub bags: Vec<PathBuf>,
    /// Checkpoint path stem: STEM.safetensors + STEM.json (best validation), STEM.last.* (latest),
    /// STEM.loss.png.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Where the configuration starts: the paper's choices, or the authors' public code's.
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    pub preset: Preset,
    /// An experiment file (YAML): any field of the training configuration, over the preset.
    #[arg(long, value_name = "FILE.yaml")]
    pub config: Option<PathBuf>,
    #[command(flatten)]
    pub train: TrainConfig,
    /// Tactile autoencoder checkpoint stem (default model/checkpoints/tactile/TASK).
    #[arg(long)]
    pub tactile_checkpoint: Option<PathBuf>,
    /// Stop after the epoch that passes this many minutes (go on with --resume).
    #[arg(long)]
    pub max_minutes: Option<f64>,
    /// Go on from STEM.last.*; the configuration must be the checkpoint's but for the run length.
    #[arg(long)]
    pub resume: bool,
    /// libtorch intra-op threads.
    #[arg(long, default_value_t = 2)]
    pub threads: i32,
    /// cpu, cuda, cuda:N or auto.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

/// The fields of the configuration set on the command line, by name.
fn given(matches: &ArgMatches) -> Vec<&'static str> {
    ["task", "ground_truth", "no_tactile", "epochs", "batches_per_epoch", "seed"].into_iter().filter(|id| matches.value_source(id) == Some(ValueSource::CommandLine)).collect()
}

/// Prints notes and draws the epoch's bar and the loss curve.
struct Console {
    bar: Option<ProgressBar>,
    curve: PathBuf,
}

impl Observer for Console {
    fn note(&mut self, line: &str) {
        match &self.bar {
            Some(b) => b.println(format!("[train] {line}")),
            None => eprintln!("[train] {line}"),
        }
    }

    fn batch(&mut self, epoch: usize, done: usize, total: usize, mean_mm2: f64) {
        let bar = self.bar.get_or_insert_with(|| progress::bar("train", total as u64));
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(format!("epoch {} loss {mean_mm2:.3} mm^2", epoch + 1));
    }

    fn epoch_end(&mut self, meta: &CheckpointMeta) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
        let (tr, va): (Vec<f64>, Vec<f64>) = meta.history.iter().copied().unzip();
        let c = &meta.config;
        let title = format!("{}{}{}", c.task, if c.no_tactile { " (no tactile)" } else { "" }, if c.oracle_physics { " (oracle physics)" } else { "" });
        let axes = Axes { title: &title, x_label: "epoch", y_label: "MSE (mm^2)", x_range: (1.0, tr.len().max(1) as f64) };
        let series = [Series { values: &tr, colour: [30, 90, 200], label: "training" }, Series { values: &va, colour: [220, 80, 30], label: "validation" }];
        if let Err(e) = log_plot_png(&self.curve, &axes, &series, 640, 400) {
            self.note(&format!("{}: {e}", self.curve.display()));
        }
    }
}

pub fn run(args: TrainArgs, matches: &ArgMatches) -> Result<(), CliError> {
    let file = match &args.config {
        Some(p) => Some((p.display().to_string(), std::fs::read_to_string(p).map_err(|e| CliError::Usage(format!("--config {}: {e}", p.display())))?)),
        None => None,
    };
    let config = config::resolve(args.preset, file.as_ref().map(|(n, t)| (n.as_str(), t.as_str())), &args.train, &given(matches)).map_err(usage("configuration"))?;
    tch::set_num_threads(args.threads);
    let device = robopack_model::device::parse_device(&args.device).map_err(usage("--device"))?;
    let tactile = args.tactile_checkpoint.clone().unwrap_or_else(|| PathBuf::from(format!("model/checkpoints/tactile/{}", config.task)));
    let held = config.held_object_particles.then(|| held_object_of(config.task));
    let source = EpisodeSource { tactile_checkpoint: &tactile, particles: ParticleSource::of(config.ground_truth), held };
    let (bar, mut on_bag) = progress::reading_bags("train");
    let episodes = load_episodes(&args.bags, &source, &mut on_bag)?;
    bar.finish_and_clear();
    let curve = loss_curve_path(&args.output);
    let options = RunOptions { output: &args.output, resume: args.resume, max_minutes: args.max_minutes, device, tactile_checkpoint: &tactile.display().to_string() };
    let mut console = Console { bar: None, curve: curve.clone() };
    let r = run::train(&config, episodes, &options, &mut console).map_err(usage("train"))?;
    println!(
        "trained {} epochs on {} windows ({} validation); best validation MSE {:.3} mm^2; {:.0} s in all; checkpoint {}; loss curve {}",
        r.epochs,
        r.train_windows,
        r.validation_windows,
        r.best_validation,
        r.seconds,
        args.output.display(),
        curve.display()
    );
    Ok(())
}
