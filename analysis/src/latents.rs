//! What the physics vectors know (paper figure 7). The estimator runs along each held-out episode
//! from its first observed particles, with touch only, over the steps the checkpoint was trained
//! on (the push phases for a checkpoint with `push_band_m`), recording `xi_t`; at every
//! `every`-th step a linear classifier of the scenario (box type) is fitted on `xi_t` and scored
//! by stratified k-fold cross-validation over episodes (k = 5, or fewer when a scenario has fewer
//! episodes; see [`crate::probe`]). The chance level is measured: the same probe with the labels
//! shuffled (200 seeded permutations per step; mean and 95th percentile). The probe is also fitted
//! on `xi_t - xi_0`, what the estimator added to the random start `xi_0 ~ N(0, 0.1^2)`, and the
//! mean size of that change is reported, so a physics update that stays small beside the random
//! start shows as such. Model-free references beside it: the same probe on running statistics of
//! the touch, the raw force readings and the objects' motion ([`crate::statistics`]).
//!
//! Writes the accuracy-vs-steps curve and 2-D PCA scatter plots of `xi_t` at a few steps as PNG,
//! and the numbers as CSV.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use episodes::{held_object_of, load_episodes_and_forces, EpisodeSource, ParticleSource};
use robopack_model::checkpoint::{self, CheckpointMeta, Dynamics};
use robopack_model::data::EpisodeData;
use robopack_model::estimator::{sample_physics0, EstimatorRun, EstimatorState};
use tch::{Device, Kind, Tensor};

use crate::mlp_probe::MlpProbe;
use crate::pca::pca2;
use crate::plot::{line_plot_png, scatter_png, Axes, Series};
use crate::probe::{cv_accuracy, shuffled_chance, shuffled_chance_of, stratified_folds};
use crate::statistics::{first_motion_step, force_stats_of, motion_stats, touch_stats_of};
use crate::{AnalysisError, Progress};

/// What to probe, on what, and what to write.
#[derive(Debug, Clone)]
pub struct LatentOptions {
    /// The dynamics checkpoint stem.
    pub checkpoint: PathBuf,
    /// Bag directories, or directories holding bags: the held-out episodes.
    pub bags: Vec<PathBuf>,
    pub particles: ParticleSource,
    /// The directory for the PNGs and CSVs (created).
    pub output: PathBuf,
    /// Steps the estimator runs along each episode; shorter episodes are left out.
    pub steps: usize,
    /// Fit the probes at every this many steps.
    pub every: usize,
    /// Steps at which to draw the PCA scatter plots of `xi_t`.
    pub scatter_at: Vec<usize>,
    /// Also fit the nonlinear probe ([`MlpProbe`]) on `xi_t`, beside its own shuffled-label
    /// chance ([`MLP_SHUFFLES`] shuffles): a diagnostic of whether the physics vector carries the
    /// box in a form a linear probe misses.
    pub mlp: bool,
    /// Also write every episode's `xi_t` at every step to `OUTPUT/latents.csv` (episode,
    /// scenario, step, stamp_ns, then the components), for analyses of one's own.
    pub write_latents: bool,
    /// `Some(lead)`: count the history from the first contact instead of the start of the push
    /// phase. Each episode starts `lead` steps before its objects first move
    /// ([`first_motion_step`], from the particles the estimator is given, so a robot has it
    /// too); the steps before (the descent and run-up, which touch nothing) are left out, and
    /// an episode whose objects never move is dropped.
    pub from_first_motion: Option<usize>,
}

/// Label shuffles per step for the MLP probe's chance level (each costs a full cross-validation).
pub const MLP_SHUFFLES: usize = 10;
/// Ridge on the standardised features' pooled covariance.
const RIDGE: f64 = 1.0;
/// Label shuffles per step for the measured chance level.
const SHUFFLES: usize = 200;

/// The probe at one step of the episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeRow {
    pub step: usize,
    /// Cross-validated accuracy on `xi_t` (what the predictor is conditioned on).
    pub accuracy: f64,
    /// The same on `xi_t - xi_0`: what the estimator added to the random start.
    pub accuracy_change: f64,
    /// The same on the top LSTM layer's hidden state (the estimator's memory): a diagnostic of
    /// whether the memory knows what the physics vector does not.
    pub accuracy_memory: f64,
    /// The same on running statistics of the tactile codes (mean, mean magnitude, peak
    /// magnitude; model-free: is the information in the touch at all?).
    pub accuracy_touch: f64,
    /// The same statistics per bubble instead of pooled over both (model-free: does the
    /// difference between the sides, the turning moment, tell the boxes apart?).
    pub accuracy_touch_per_tool: f64,
    /// The same on running statistics of the bubbles' raw force readings (model-free, before
    /// the tactile autoencoder: is the information in the sensor at all?); NaN where the bags
    /// have no `/bubble_N/force`. See [`force_stats_of`].
    pub accuracy_force: f64,
    /// The same on running statistics of the objects' observed motion (model-free, and not an
    /// input of the estimator during a push: do the boxes respond differently to these pushes
    /// at all?). See [`motion_stats`].
    pub accuracy_motion: f64,
    /// Mean and 95th percentile of the probe on `xi_t` with shuffled labels.
    pub shuffled_mean: f64,
    pub shuffled_p95: f64,
    /// With [`LatentOptions::mlp`]: the MLP probe's cross-validated accuracy on `xi_t` and the
    /// 95th percentile of its accuracy with shuffled labels (of [`MLP_SHUFFLES`] shuffles: their
    /// largest); NaN without.
    pub accuracy_mlp: f64,
    pub mlp_shuffled_p95: f64,
    /// Mean over episodes of `|xi_t - xi_0|` and of `|xi_t|`.
    pub change_norm: f64,
    pub norm: f64,
}

/// What the probe found, and the files it wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct LatentReport {
    pub rows: Vec<ProbeRow>,
    /// The history step at which the objects first move (see [`first_motion_step`]) per
    /// episode that moves them within the probed steps, sorted: before it nothing has been
    /// touched.
    pub first_motion: Vec<usize>,
    /// With [`LatentOptions::from_first_motion`]: the step of the push phase at which each kept
    /// episode's objects first moved (sorted), and how many episodes were dropped for never
    /// moving them.
    pub aligned: Option<(Vec<usize>, usize)>,
    /// Share of the largest class.
    pub majority: f64,
    pub folds: usize,
    pub classes: Vec<String>,
    pub episodes: usize,
    pub files: Vec<PathBuf>,
}

/// One episode's feature rows, one per step `t = 0..=steps`.
type Rows = Vec<Vec<f64>>;
/// Per episode, its rows.
type PerEpisode = Vec<Rows>;

/// A tensor as a flat row of numbers.
fn row_of(t: &Tensor) -> Result<Vec<f64>, AnalysisError> {
    Ok(Vec::<f64>::try_from(t.reshape([-1]).to_kind(Kind::Double))?)
}

/// The estimator along `ep` from its first observed particles and `physics0`, with touch only
/// ([`EstimatorRun`], the loop the `state_estimator` node runs with `vision: start_only`), for
/// `steps` steps: `xi_t` and the top LSTM layer's hidden state at `t = 0..=steps`.
fn estimate_along(model: &Dynamics, meta: &CheckpointMeta, ep: &EpisodeData, steps: usize, physics0: &Tensor) -> Result<(Rows, Rows), AnalysisError> {
    let top = |st: &EstimatorState| row_of(&st.lstm.h().get(meta.config.model.lstm_layers - 1));
    let first = &ep.steps[0];
    let mut run = EstimatorRun::start(&model.estimator, &first.objects, &first.tools, &first.codes, physics0, meta.config.no_tactile);
    let mut xs = vec![row_of(physics0)?];
    let mut hs = vec![top(run.state())?];
    for s in 1..=steps {
        run.step(&model.estimator, &ep.steps[s].tools, &ep.steps[s].codes);
        xs.push(row_of(&run.state().physics)?);
        hs.push(top(run.state())?);
    }
    Ok((xs, hs))
}

/// Runs the estimator along the episodes, fits the probes, writes the plots and CSVs.
pub fn evaluate(options: &LatentOptions, progress: &mut dyn FnMut(Progress)) -> Result<LatentReport, AnalysisError> {
    let (model, meta) = checkpoint::load(&options.checkpoint, Device::Cpu).map_err(|source| AnalysisError::Checkpoint { path: options.checkpoint.clone(), source })?;
    let held = meta.config.held_object_particles.then(|| held_object_of(meta.config.task));
    let source = EpisodeSource { tactile_checkpoint: Path::new(&meta.tactile_checkpoint), particles: options.particles, held };
    let mut episodes = load_episodes_and_forces(&options.bags, &source, &mut |done, total| progress(Progress::Bags { done, total }))?;
    if let Some(band) = meta.config.push_band_m {
        // The estimator runs along the steps it was trained on: the push phases.
        episodes.iter_mut().for_each(|(e, _)| *e = e.push_phase(band));
    }
    let aligned = options.from_first_motion.map(|lead| {
        let before = episodes.len();
        let mut moved = Vec::new();
        episodes.retain_mut(|(e, _)| match first_motion_step(e, e.steps.len().saturating_sub(1)) {
            Some(fm) => {
                moved.push(fm);
                e.steps.drain(..fm.saturating_sub(lead));
                true
            }
            None => false,
        });
        moved.sort_unstable();
        let dropped = before - moved.len();
        (moved, dropped)
    });
    let steps = options.steps;
    let (long, long_forces): (Vec<_>, Vec<_>) = episodes.iter().filter(|(e, _)| e.steps.len() > steps).map(|(e, f)| (e, f.as_ref())).unzip();
    if long.len() < 4 {
        return Err(AnalysisError::TooFewEpisodes { longer: long.len(), steps });
    }
    let classes: Vec<String> = long.iter().map(|e| e.scenario.clone()).collect::<BTreeSet<_>>().into_iter().collect();
    let labels: Vec<usize> = long.iter().map(|e| classes.iter().position(|c| *c == e.scenario).unwrap_or(0)).collect();
    // xi_t per episode, t = 0..=steps.
    let mut latents: PerEpisode = Vec::new();
    // The top LSTM layer's hidden state per step (the estimator's memory), for the diagnostic probe.
    let mut memories: PerEpisode = Vec::new();
    // A model-free reference: the running mean over steps 1..=t of the tactile codes and of their
    // magnitudes, averaged over the bubble points, and the running peak magnitude over points and
    // steps (15-D). What a linear probe gets from touch alone.
    let mut touch_stats: PerEpisode = Vec::new();
    // The same per bubble (30-D): which side presses, and how, which the pooled statistics mix.
    let mut touch_per_tool: PerEpisode = Vec::new();
    let mut motions: PerEpisode = Vec::new();
    // The raw force readings' statistics; `None` once a bag has no force messages.
    let mut forces: Option<PerEpisode> = Some(Vec::new());
    for (i, ep) in long.iter().enumerate() {
        progress(Progress::Episodes { done: i, total: long.len() });
        let l = meta.layout;
        let physics0 = sample_physics0(1, l.objects, meta.config.model.physics_dim, meta.config.model.physics_init_std, 9_000_000 + i as u64, Device::Cpu);
        let (xs, hs) = estimate_along(&model, &meta, ep, steps, &physics0)?;
        touch_stats.push(touch_stats_of(ep, steps, 1));
        touch_per_tool.push(touch_stats_of(ep, steps, l.tools as usize));
        motions.push(motion_stats(ep, steps));
        if forces.is_some() {
            let stamps: Vec<i64> = ep.steps.iter().map(|s| s.stamp_ns).collect();
            match long_forces[i] {
                Some(f) => forces.iter_mut().for_each(|all| all.push(force_stats_of(&f.at(&stamps), steps))),
                None => forces = None,
            }
        }
        latents.push(xs);
        memories.push(hs);
    }
    progress(Progress::Episodes { done: long.len(), total: long.len() });
    let write = |path: &Path, text: String| std::fs::write(path, text).map_err(|source| AnalysisError::Write { path: path.to_path_buf(), source });
    std::fs::create_dir_all(&options.output).map_err(|source| AnalysisError::Write { path: options.output.clone(), source })?;
    let mut files = Vec::new();
    if options.write_latents {
        let path = options.output.join("latents.csv");
        let d = latents.first().and_then(|e| e.first()).map_or(0, |x| x.len());
        let mut text = format!("episode,scenario,step,stamp_ns{}\n", (0..d).map(|k| format!(",xi_{k}")).collect::<String>());
        for (ep, xs) in long.iter().zip(&latents) {
            for (t, x) in xs.iter().enumerate() {
                text.push_str(&format!("{},{},{t},{}{}\n", ep.name, ep.scenario, ep.steps[t].stamp_ns, x.iter().map(|v| format!(",{v:.6}")).collect::<String>()));
            }
        }
        write(&path, text)?;
        files.push(path);
    }
    let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
    for &y in &labels {
        *counts.entry(y).or_default() += 1;
    }
    let majority = counts.values().copied().max().unwrap_or(0) as f64 / labels.len() as f64;
    let smallest = counts.values().copied().min().unwrap_or(0);
    if smallest < 2 {
        return Err(AnalysisError::TooFewPerScenario { smallest, steps });
    }
    let folds = smallest.min(5);
    let fold_of = stratified_folds(&labels, folds);
    let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
    let mlp = MlpProbe::default();
    let mut rows = Vec::new();
    let mut t = 0;
    while t <= steps {
        let at_t = |per_episode: &[Rows]| per_episode.iter().map(|e| e[t].clone()).collect::<Vec<_>>();
        let x = at_t(&latents);
        let change: Vec<Vec<f64>> = latents.iter().map(|e| e[t].iter().zip(&e[0]).map(|(a, b)| a - b).collect()).collect();
        let (shuffled_mean, shuffled_p95) = shuffled_chance(&x, &labels, classes.len(), folds, RIDGE, SHUFFLES, 77 + t as u64);
        // The reference probes at step 0 would see constant features (no change yet, a zero LSTM
        // state, no touch): chance by construction, reported as the shuffled mean.
        let probe = |features: &[Vec<f64>]| if t == 0 { shuffled_mean } else { cv_accuracy(features, &labels, classes.len(), &fold_of, RIDGE) };
        let (accuracy_mlp, mlp_shuffled_p95) = match options.mlp {
            true => (
                mlp.cv_accuracy(&x, &labels, classes.len(), &fold_of, 5 + t as u64),
                shuffled_chance_of(&labels, MLP_SHUFFLES, 97 + t as u64, |perm| mlp.cv_accuracy(&x, perm, classes.len(), &stratified_folds(perm, folds), 5 + t as u64)).1,
            ),
            false => (f64::NAN, f64::NAN),
        };
        rows.push(ProbeRow {
            step: t,
            accuracy: cv_accuracy(&x, &labels, classes.len(), &fold_of, RIDGE),
            accuracy_memory: probe(&at_t(&memories)),
            accuracy_touch: probe(&at_t(&touch_stats)),
            accuracy_touch_per_tool: probe(&at_t(&touch_per_tool)),
            accuracy_force: forces.as_ref().map_or(f64::NAN, |f| probe(&at_t(f))),
            accuracy_motion: probe(&at_t(&motions)),
            accuracy_change: probe(&change),
            shuffled_mean,
            shuffled_p95,
            accuracy_mlp,
            mlp_shuffled_p95,
            change_norm: change.iter().map(|c| norm(c)).sum::<f64>() / change.len() as f64,
            norm: x.iter().map(|c| norm(c)).sum::<f64>() / x.len() as f64,
        });
        t += options.every.max(1);
    }
    let chance = rows.iter().map(|r| r.shuffled_mean).sum::<f64>() / rows.len().max(1) as f64;
    let curve = options.output.join("latent_probe_accuracy.png");
    let acc: Vec<f64> = rows.iter().map(|r| r.accuracy).collect();
    let acc_change: Vec<f64> = rows.iter().map(|r| r.accuracy_change).collect();
    let p95: Vec<f64> = rows.iter().map(|r| r.shuffled_p95).collect();
    let series = [
        Series { values: &acc, colour: [30, 90, 200], label: "xi_t" },
        Series { values: &acc_change, colour: [44, 160, 44], label: "xi_t - xi_0" },
        Series { values: &p95, colour: [170, 170, 170], label: "shuffled labels, 95th pct" },
    ];
    let last = rows.last().map(|r| r.step as f64).unwrap_or(0.0);
    let x_label = match options.from_first_motion {
        Some(lead) => format!("history steps, from {lead} before the box first moves"),
        None => "history steps".to_string(),
    };
    let axes = Axes { title: "box type from the physics latent", x_label: &x_label, y_label: "accuracy", x_range: (rows.first().map(|r| r.step as f64).unwrap_or(0.0), last) };
    line_plot_png(&curve, &axes, &series, 0.0, 1.0, Some(("shuffled labels, mean", chance)), 640, 400).map_err(|source| AnalysisError::Write { path: curve.clone(), source })?;
    files.push(curve);
    let csv = options.output.join("latent_probe_accuracy.csv");
    let text: String = std::iter::once("step,accuracy,accuracy_change,accuracy_memory,accuracy_touch,accuracy_motion,shuffled_mean,shuffled_p95,change_norm,norm,accuracy_touch_per_tool,accuracy_force,accuracy_mlp,mlp_shuffled_p95\n".to_string())
        .chain(rows.iter().map(|r| {
            format!(
                "{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.5},{:.5},{:.4},{:.4},{:.4},{:.4}\n",
                r.step, r.accuracy, r.accuracy_change, r.accuracy_memory, r.accuracy_touch, r.accuracy_motion, r.shuffled_mean, r.shuffled_p95, r.change_norm, r.norm, r.accuracy_touch_per_tool, r.accuracy_force, r.accuracy_mlp, r.mlp_shuffled_p95
            )
        }))
        .collect();
    write(&csv, text)?;
    files.push(csv);
    let colours = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189]];
    for &s in &options.scatter_at {
        if s > steps {
            continue;
        }
        let x: Vec<Vec<f64>> = latents.iter().map(|e| e[s].clone()).collect();
        let pts: Vec<([f64; 2], usize)> = pca2(&x).into_iter().zip(labels.iter().copied()).collect();
        let path = options.output.join(format!("latent_pca_step{s:03}.png"));
        let title = match options.from_first_motion {
            Some(_) => format!("xi at step {s} from contact"),
            None => format!("xi at step {s}"),
        };
        scatter_png(&path, &title, ["PC 1", "PC 2"], &pts, &classes, &colours, 400, 400).map_err(|source| AnalysisError::Write { path: path.clone(), source })?;
        files.push(path);
    }
    let mut first_motion: Vec<usize> = long.iter().filter_map(|e| first_motion_step(e, steps)).collect();
    first_motion.sort_unstable();
    Ok(LatentReport { rows, first_motion, aligned, majority, folds, classes, episodes: long.len(), files })
}
