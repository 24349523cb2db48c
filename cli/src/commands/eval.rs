//! `robopack eval-dynamics` (paper table 1) and `robopack eval-latents` (paper figure 7): the
//! arguments, a progress bar and the printout; the evaluations are `analysis::prediction` and
//! `analysis::latents`.

use analysis::latents::LatentOptions;
use analysis::prediction::{PredictionOptions, StepSelection};
use analysis::statistics::FIRST_MOTION_M;
use analysis::{AnalysisError, Progress};
use clap::Args;
use episodes::ParticleSource;
use indicatif::ProgressBar;

use super::progress;
use crate::CliError;

/// Long-horizon prediction error of dynamics checkpoints on held-out episodes.
#[derive(Args)]
pub struct EvalDynamicsCommand {
    /// Checkpoint stems (each a row of the table).
    #[arg(long, num_args = 1.., required = true)]
    pub ckpt: Vec<std::path::PathBuf>,
    #[arg(long, num_args = 1.., required = true)]
    pub bags: Vec<std::path::PathBuf>,
    /// Object particles from the simulator's ground truth instead of the point tracker's.
    #[arg(long)]
    pub ground_truth: bool,
    /// Steps the estimator runs with touch before the predictor takes over.
    #[arg(long, default_value_t = 10)]
    pub history: usize,
    /// Score every model on the push phases within this height (metres) of the tools'
    /// lowest point (default: the steps the first checkpoint was trained on).
    #[arg(long)]
    pub push_band_m: Option<f32>,
    /// Score every model on every recorded step.
    #[arg(long, conflicts_with = "push_band_m")]
    pub all_steps: bool,
    /// Also score each model with the predictor given the initial physics vector xi_0
    /// instead of the estimated one: what the learned physics latent is worth.
    #[arg(long)]
    pub physics_reset: bool,
    /// Write the table as markdown here.
    #[arg(short, long)]
    pub output: Option<std::path::PathBuf>,
    #[arg(long, default_value_t = 2)]
    pub threads: i32,
}

/// Linear probe of the physics latents along held-out episodes.
#[derive(Args)]
pub struct EvalLatentsCommand {
    #[arg(long)]
    pub ckpt: std::path::PathBuf,
    #[arg(long, num_args = 1.., required = true)]
    pub bags: Vec<std::path::PathBuf>,
    #[arg(long)]
    pub ground_truth: bool,
    /// Output directory for the PNGs and the CSV.
    #[arg(short, long)]
    pub output: std::path::PathBuf,
    /// Steps to run the estimator along each episode.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// Fit the probe at every this many steps.
    #[arg(long, default_value_t = 5)]
    pub every: usize,
    /// Steps at which to draw the PCA scatter plots.
    #[arg(long, value_delimiter = ',', default_value = "0,10,20,50,100")]
    pub scatter_at: Vec<usize>,
    #[arg(long, default_value_t = 2)]
    pub threads: i32,
    /// Also fit a small MLP classifier on xi_t (cross-validated, beside its own chance with
    /// shuffled labels): a diagnostic of whether the physics vector carries the box in a form
    /// the linear probe misses. Adds a few seconds per probed step.
    #[arg(long)]
    pub mlp_probe: bool,
    /// Also write every episode's xi_t at every step to OUTPUT/latents.csv (episode,
    /// scenario, step, stamp_ns, xi_0..).
    #[arg(long)]
    pub write_latents: bool,
    /// Count the history steps from the first contact: each episode starts LEAD steps
    /// before its objects first move (1 mm), leaving out the descent and run-up before it;
    /// episodes whose objects never move are dropped. By default the history starts with the
    /// push phase.
    #[arg(long, value_name = "LEAD")]
    pub from_first_motion: Option<usize>,
}

/// Draws an evaluation's progress on one bar: reading bags, then the episodes or windows.
fn drawing(what: &str) -> (ProgressBar, impl FnMut(Progress)) {
    let bar = progress::bar(what, 0);
    let b = bar.clone();
    (bar, move |p| {
        let (message, done, total) = match p {
            Progress::Bags { done, total } => ("reading bags".to_string(), done, total),
            Progress::Episodes { done, total } => ("estimating along episodes".to_string(), done, total),
            Progress::Windows { model, done, total } => (format!("{model}: windows"), done, total),
        };
        b.set_message(message);
        b.set_length(total as u64);
        b.set_position(done as u64);
    })
}

/// An evaluation's error: the system's (writing a file, libtorch) or the input's, with the flag
/// that changes what is scored where the selection left nothing.
fn cli_error(e: AnalysisError) -> CliError {
    match e {
        AnalysisError::Write { .. } | AnalysisError::Torch(_) => CliError::Runtime(e.into()),
        AnalysisError::NoWindows { band_m: Some(_), .. } => CliError::Usage(format!("{e}; --all-steps scores every step")),
        e => CliError::Usage(e.to_string()),
    }
}

pub fn dynamics(a: EvalDynamicsCommand) -> Result<(), CliError> {
    let EvalDynamicsCommand { ckpt, bags, ground_truth, history, push_band_m, all_steps, physics_reset, output, threads } = a;
    tch::set_num_threads(threads);
    let selection = match (all_steps, push_band_m) {
        (true, _) => StepSelection::Every,
        (false, Some(band)) => StepSelection::PushPhases { band_m: check_push_band(band)? },
        (false, None) => StepSelection::AsTrained,
    };
    let options = PredictionOptions { checkpoints: ckpt, bags, particles: ParticleSource::of(ground_truth), history, selection, physics_reset, output: output.clone() };
    let (bar, mut on_progress) = drawing("eval-dynamics");
    let table = analysis::prediction::evaluate(&options, &mut on_progress);
    bar.finish_and_clear();
    print!("{}", table.map_err(cli_error)?);
    if let Some(p) = output {
        println!("wrote {}", p.display());
    }
    Ok(())
}

pub fn latents(a: EvalLatentsCommand) -> Result<(), CliError> {
    let EvalLatentsCommand { ckpt, bags, ground_truth, output, steps, every, scatter_at, threads, mlp_probe, write_latents, from_first_motion } = a;
    tch::set_num_threads(threads);
    let options = LatentOptions { checkpoint: ckpt, bags, particles: ParticleSource::of(ground_truth), output, steps, every, scatter_at, mlp: mlp_probe, write_latents, from_first_motion };
    let (bar, mut on_progress) = drawing("eval-latents");
    let r = analysis::latents::evaluate(&options, &mut on_progress);
    bar.finish_and_clear();
    let r = r.map_err(cli_error)?;
    println!("linear probe of the physics latents over {} episodes, classes {:?}, {}-fold cross-validation (largest class {:.2}):", r.episodes, r.classes, r.folds, r.majority);
    let mlp_header = if mlp_probe { "  MLP(xi) / shuffled p95" } else { "" };
    println!("  step  accuracy(xi)  accuracy(xi-xi0)  accuracy(LSTM h)  accuracy(touch stats)  accuracy(per bubble)  accuracy(bubble force)  accuracy(motion stats)  shuffled mean/p95  |xi-xi0|  |xi|{mlp_header}");
    for p in &r.rows {
        let mlp = if mlp_probe { format!("  {:>12.2} / {:.2}", p.accuracy_mlp, p.mlp_shuffled_p95) } else { String::new() };
        println!(
            "  {:>4}  {:>12.2}  {:>16.2}  {:>15.2}  {:>19.2}  {:>20.2}  {:>22.2}  {:>22.2}  {:>10.2} / {:.2}  {:>8.4}  {:.4}{mlp}",
            p.step,
            p.accuracy,
            p.accuracy_change,
            p.accuracy_memory,
            p.accuracy_touch,
            p.accuracy_touch_per_tool,
            p.accuracy_force,
            p.accuracy_motion,
            p.shuffled_mean,
            p.shuffled_p95,
            p.change_norm,
            p.norm
        );
    }
    match (r.first_motion.first(), r.first_motion.get(r.first_motion.len() / 2), r.first_motion.last()) {
        (Some(lo), Some(median), Some(hi)) => println!(
            "the objects first move ({} mm from their start) at history step {median} (median; {lo}-{hi} over {} of {} episodes): the steps before it touch nothing",
            FIRST_MOTION_M * 1e3,
            r.first_motion.len(),
            r.episodes
        ),
        _ => println!("the objects do not move within the probed steps in any episode"),
    }
    if let (Some(lead), Some((moved, dropped))) = (from_first_motion, &r.aligned) {
        let median = moved.get(moved.len() / 2).map_or("none".to_string(), |m| m.to_string());
        println!(
            "--from-first-motion {lead}: history step 0 is {lead} steps before each episode's objects first moved, which was at push-phase step {median} (median over {} episodes); {dropped} episodes that never moved them were dropped",
            moved.len()
        );
    }
    for f in &r.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

/// `--push-band-m`: a positive height in metres.
fn check_push_band(band_m: f32) -> Result<f32, CliError> {
    if band_m.is_finite() && band_m > 0.0 {
        Ok(band_m)
    } else {
        Err(CliError::Usage(format!("--push-band-m must be a positive height in metres, got {band_m}")))
    }
}
