//! `robopack train-tactile --bags DIR... -o CKPT`: the tactile autoencoder trained on recorded
//! bubble frames. Each bubble of each episode contributes its 20 particles' signals
//! `<q_x, q_y, Q_x, Q_y, |Q|>` per frame (particle pixels fixed at the episode's first frame, as the
//! node does); episodes are split into training and held-out sets; normalisation statistics come
//! from the training set and are stored with the model.

use std::path::PathBuf;
use std::time::Instant;

use episodes::{find_bags, tactile_signals};
use robopack_model::tactile_ae::{self, TactileAeConfig, TactileAutoencoder, TactileCheckpointMeta};
use tactile::signal::Normalizer;
use tch::nn;

use crate::commands::progress;

use analysis::plot::{log_plot_png, Axes, Series};
use crate::CliError;

pub struct TrainArgs {
    pub bags: Vec<PathBuf>,
    pub output: PathBuf,
    pub epochs: usize,
    pub held_out_fraction: f64,
    pub seed: u64,
    pub config: TactileAeConfig,
    pub device: String,
}

/// What training reports.
pub struct TrainReport {
    pub train_rows: usize,
    pub held_out_rows: usize,
    pub train_mse: f64,
    pub held_out_mse: f64,
    pub seconds: f64,
    pub curve: PathBuf,
}

pub fn train(args: &TrainArgs) -> Result<TrainReport, CliError> {
    let bags = find_bags(&args.bags);
    if bags.len() < 2 {
        return Err(CliError::Usage(format!("found {} bag(s) under {:?}; need at least 2 to hold one out", bags.len(), args.bags)));
    }
    if !(0.0..1.0).contains(&args.held_out_fraction) {
        return Err(CliError::Usage("--held-out-fraction must be in [0, 1)".into()));
    }
    let device = robopack_model::device::parse_device(&args.device).map_err(|e| CliError::Usage(e.to_string()))?;
    // Held-out episodes: the last ones in path order, at least one.
    let held = ((bags.len() as f64 * args.held_out_fraction).round() as usize).max(1);
    let (train_bags, test_bags) = bags.split_at(bags.len() - held);
    let collect = |set: &[PathBuf]| -> Result<Vec<[f32; 5]>, CliError> {
        let bar = progress::bar("train-tactile", set.len() as u64);
        bar.set_message("reading bags");
        let mut rows = Vec::new();
        for b in set {
            rows.extend(tactile_signals(b)?);
            bar.inc(1);
        }
        bar.finish_and_clear();
        Ok(rows)
    };
    let train_raw = collect(train_bags)?;
    let test_raw = collect(test_bags)?;
    if train_raw.is_empty() || test_raw.is_empty() {
        let topics: Vec<String> = msgs::topics::BUBBLES.iter().flat_map(|&b| [msgs::topics::bubble_depth(b).name.to_string(), msgs::topics::bubble_flow(b).name.to_string()]).collect();
        return Err(CliError::Usage(format!("no bubble frames in the bags (topics {})", topics.join(", "))));
    }
    let norm = Normalizer::fit(&train_raw);
    let normalise = |rows: &[[f32; 5]]| rows.iter().map(|r| norm.apply(r)).collect::<Vec<_>>();
    let (train_x, test_x) = (tactile_ae::to_tensor(&normalise(&train_raw), device), tactile_ae::to_tensor(&normalise(&test_raw), device));

    tch::manual_seed(args.seed as i64);
    let vs = nn::VarStore::new(device);
    let model = TactileAutoencoder::new(&vs.root(), &args.config).map_err(|e| CliError::Usage(e.to_string()))?;
    let start = Instant::now();
    let mut held_curve = Vec::new();
    let bar = progress::bar("train-tactile", args.epochs as u64);
    let losses = tactile_ae::train(&vs, &model, &args.config, &train_x, args.epochs, args.seed, |epoch, loss| {
        let held = tactile_ae::reconstruction_mse(&model, &test_x);
        held_curve.push(held);
        bar.set_position(epoch as u64 + 1);
        bar.set_message(format!("train {loss:.5} held-out {held:.5}"));
    })
    .map_err(|e| CliError::Runtime(anyhow::anyhow!("{e}")))?;
    bar.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();
    let train_mse = tactile_ae::reconstruction_mse(&model, &train_x);
    let held_out_mse = tactile_ae::reconstruction_mse(&model, &test_x);
    if let Some(dir) = args.output.parent() {
        std::fs::create_dir_all(dir).map_err(|e| CliError::Usage(format!("{}: {e}", dir.display())))?;
    }
    let meta = TactileCheckpointMeta {
        config: args.config.clone(),
        norm_mean: norm.mean.to_vec(),
        norm_scale: norm.scale.to_vec(),
        epochs: args.epochs,
        train_mse,
        validation_mse: Some(held_out_mse),
    };
    tactile_ae::save(&vs, &meta, &args.output).map_err(|e| CliError::Runtime(anyhow::anyhow!("{e}")))?;
    let curve = args.output.with_extension("loss.png");
    let axes = Axes { title: "tactile autoencoder", x_label: "epoch", y_label: "MSE", x_range: (1.0, losses.len().max(1) as f64) };
    log_plot_png(&curve, &axes, &[Series { values: &losses, colour: [30, 90, 200], label: "training" }, Series { values: &held_curve, colour: [220, 80, 30], label: "held out" }], 640, 400)
        .map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", curve.display())))?;
    Ok(TrainReport { train_rows: train_raw.len(), held_out_rows: test_raw.len(), train_mse, held_out_mse, seconds, curve })
}
