//! `robopack train-tactile`: the tactile autoencoder (paper appendix A.1) on recorded bubble frames.

use clap::Args;

use crate::{train_tactile, CliError};

#[derive(Args)]
pub struct TrainTactileCommand {
    /// Bag directories, or directories holding bags.
    #[arg(long, num_args = 1.., required = true)]
    pub bags: Vec<std::path::PathBuf>,
    /// Checkpoint path stem: writes STEM.safetensors, STEM.json and STEM.loss.png.
    #[arg(short, long)]
    pub output: std::path::PathBuf,
    #[arg(long, default_value_t = 30)]
    pub epochs: usize,
    /// Share of the episodes held out for the reported reconstruction error (at least one).
    #[arg(long, default_value_t = 0.2)]
    pub held_out_fraction: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// relu (the paper) or tanh (the authors' code).
    #[arg(long, default_value = "relu")]
    pub activation: String,
    /// cpu, cuda, cuda:N or auto.
    #[arg(long, default_value = "cpu")]
    pub device: String,
}

pub fn run(a: TrainTactileCommand) -> Result<(), CliError> {
    let TrainTactileCommand { bags, output, epochs, held_out_fraction, seed, activation, device } = a;
    let activation = match activation.as_str() {
        "relu" => robopack_model::mlp::Activation::Relu,
        "tanh" => robopack_model::mlp::Activation::Tanh,
        other => return Err(CliError::Usage(format!("--activation {other}: expected relu or tanh"))),
    };
    let config = robopack_model::tactile_ae::TactileAeConfig { activation, ..Default::default() };
    let r = train_tactile::train(&train_tactile::TrainArgs { bags, output: output.clone(), epochs, held_out_fraction, seed, config, device })?;
    println!(
        "trained on {} signals, held out {}; reconstruction MSE (normalised units): train {:.3e}, held-out {:.3e}; {:.1} s; checkpoint {}; loss curve {}",
        r.train_rows,
        r.held_out_rows,
        r.train_mse,
        r.held_out_mse,
        r.seconds,
        output.display(),
        r.curve.display()
    );
    Ok(())
}
