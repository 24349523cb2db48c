//! Long-horizon prediction error as in the paper's table 1. Each held-out episode is cut into
//! non-overlapping windows of the checkpoint's sequence length (25 steps); the estimator runs
//! `history` steps with touch from the observed particles of the window's first step, then the
//! predictor runs the rest of the window open-loop; the errors of the predictor's steps (MSE, EMD
//! with an exact assignment per object, Chamfer distance per object) are averaged per window, and
//! windows give the mean and its 95% confidence interval, per scenario (box configuration) and
//! overall, as a markdown table. A static reference (nothing moves from the window's first
//! observation) and the paired differences of every later model against the first close it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use episodes::{held_object_of, load_episodes, EpisodeSource, ParticleSource};
use robopack_model::checkpoint;
use robopack_model::config::DynamicsConfig;
use robopack_model::data::{windows, EpisodeData, SequenceBatch};
use robopack_model::estimator::sample_physics0;
use robopack_model::metrics::{chamfer, emd, mean_ci95, mse};
use robopack_model::training::{self, run::push_band_text, TrainConfig};

use crate::{AnalysisError, Progress};

/// Which steps of the episodes are scored, the same for every model (the windows must match for
/// the paired differences and the static reference).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum StepSelection {
    /// The steps the first checkpoint was trained on (its `push_band_m`).
    #[default]
    AsTrained,
    /// The push phases: the steps where the tools are within `band_m` metres of their lowest
    /// height in the episode.
    PushPhases { band_m: f32 },
    /// Every recorded step.
    Every,
}

/// What to evaluate, on what.
#[derive(Debug, Clone)]
pub struct PredictionOptions {
    /// Checkpoint stems, each a model (rows) of the table, the first the reference of the paired
    /// differences.
    pub checkpoints: Vec<PathBuf>,
    /// Bag directories, or directories holding bags: the held-out episodes.
    pub bags: Vec<PathBuf>,
    pub particles: ParticleSource,
    /// Steps the estimator runs with touch before the predictor takes over.
    pub history: usize,
    pub selection: StepSelection,
    /// Also score every model with the predictor given the window's initial physics vector
    /// `xi_0` instead of the estimated one (the estimated particles kept): what the physics
    /// latent is worth to the prediction.
    pub physics_reset: bool,
    /// Also write the table here as a markdown document, under a heading and a line saying what
    /// was scored.
    pub output: Option<PathBuf>,
}

/// A point-set distance.
type Metric = dyn Fn(&[[f32; 3]], &[[f32; 3]]) -> f64;

/// Per-window errors: MSE (mm^2), EMD (mm), CD (mm).
#[derive(Debug, Clone, Copy)]
struct WindowError {
    mse_mm2: f64,
    emd_mm: f64,
    cd_mm: f64,
}

/// One model's error on one window, kept in window order for the paired differences.
struct Scored {
    scenario: String,
    /// (episode, first step): the window's identity.
    window: (usize, usize),
    error: WindowError,
}

/// Paired differences of every later model against the first on the same windows (the windows
/// and the initial physics vectors are the same for every model, so the per-window difference
/// cancels the spread between windows that the unpaired intervals carry). Empty with one model or
/// when the models were scored on different windows (different tactile checkpoints' episodes).
fn paired_differences(models: &[(String, Vec<Scored>)]) -> String {
    let Some((first, base)) = models.first() else { return String::new() };
    let mut scenarios: Vec<&str> = base.iter().map(|b| b.scenario.as_str()).collect();
    scenarios.sort();
    scenarios.dedup();
    scenarios.push("all");
    let mut out = String::new();
    for (label, errs) in &models[1..] {
        if errs.len() != base.len() || errs.iter().zip(base).any(|(a, b)| a.window != b.window) {
            continue;
        }
        if out.is_empty() {
            out.push_str(&format!("Paired differences over the same windows (model - {first}; positive: {first} predicts better):\n\n| scenario | model | windows | MSE (mm^2) | EMD (mm) | CD (mm) |\n|---|---|---|---|---|---|\n"));
        }
        for &scenario in &scenarios {
            let pairs: Vec<(&WindowError, &WindowError)> = errs.iter().zip(base).filter(|(a, _)| scenario == "all" || a.scenario == scenario).map(|(a, b)| (&a.error, &b.error)).collect();
            let f = |g: &dyn Fn(&WindowError) -> f64| {
                let (m, ci) = mean_ci95(&pairs.iter().map(|(a, b)| g(a) - g(b)).collect::<Vec<_>>());
                format!("{m:+.3} ± {ci:.3}")
            };
            out.push_str(&format!("| {scenario} | {label} | {} | {} | {} | {} |\n", pairs.len(), f(&|e| e.mse_mm2), f(&|e| e.emd_mm), f(&|e| e.cd_mm)));
        }
    }
    out
}

/// A model's name in the table: the checkpoint's file name, whether it has touch, and what of its
/// training configuration departs from the paper's method (named by the configuration's fields).
fn label_of(name: &str, config: &TrainConfig) -> String {
    let mut label = if config.no_tactile { format!("{name} (no tactile)") } else { format!("{name} (RoboPack)") };
    if !config.oracle_scenarios.is_empty() {
        label.push_str(" trained with oracle_physics");
    }
    if config.burn_in {
        label.push_str(" trained with burn_in");
    }
    if config.shuffle_physics {
        label.push_str(if config.burn_in { " and shuffle_physics" } else { " trained with shuffle_physics" });
    }
    if config.held_object_particles {
        label.push_str(" with the held object as a tool");
    }
    let std = config.model.physics_init_std;
    if std == 0.0 {
        label.push_str(", xi_0 = 0");
    } else if std != DynamicsConfig::default().physics_init_std {
        label.push_str(&format!(", xi_0 ~ N(0, {std}^2)"));
    }
    if config.model.physics_direct {
        label.push_str(", xi_t = MLP(h_t) (model.physics_direct)");
    }
    label
}

/// The markdown table of every checkpoint's error (and, with
/// [`PredictionOptions::output`], the document written there).
pub fn evaluate(options: &PredictionOptions, progress: &mut dyn FnMut(Progress)) -> Result<String, AnalysisError> {
    // `None` until the first checkpoint says what it was trained on; then the push band, if any.
    let mut selection: Option<Option<f32>> = match options.selection {
        StepSelection::AsTrained => None,
        StepSelection::PushPhases { band_m } if band_m.is_finite() && band_m > 0.0 => Some(Some(band_m)),
        StepSelection::PushPhases { band_m } => return Err(AnalysisError::PushBand { band_m }),
        StepSelection::Every => Some(None),
    };
    let mut table = String::from("| scenario | model | windows | MSE (mm^2) | EMD (mm) | CD (mm) |\n|---|---|---|---|---|---|\n");
    let mut episodes_cache: BTreeMap<(String, bool), Vec<EpisodeData>> = BTreeMap::new();
    let mut rows: Vec<(String, String, Vec<WindowError>)> = Vec::new();
    let mut window_len = 0;
    let mut static_rows: BTreeMap<String, Vec<WindowError>> = BTreeMap::new();
    // Per model: its label and every window's error in window order, for the paired differences.
    let mut in_order: Vec<(String, Vec<Scored>)> = Vec::new();
    for (ci, ckpt) in options.checkpoints.iter().enumerate() {
        let (model, meta) = checkpoint::load(ckpt, tch::Device::Cpu).map_err(|source| AnalysisError::Checkpoint { path: ckpt.clone(), source })?;
        let config = &meta.config;
        // Every model is scored on the same steps: the cache holds the selected steps.
        let band = *selection.get_or_insert(config.push_band_m);
        let held = config.held_object_particles.then(|| held_object_of(config.task));
        let tactile = (meta.tactile_checkpoint.clone(), held.is_some());
        if !episodes_cache.contains_key(&tactile) {
            let source = EpisodeSource { tactile_checkpoint: Path::new(&tactile.0), particles: options.particles, held };
            let eps = load_episodes(&options.bags, &source, &mut |done, total| progress(Progress::Bags { done, total }))?;
            let eps = match band {
                Some(band) => eps.iter().map(|e| e.push_phase(band)).collect(),
                None => eps,
            };
            episodes_cache.insert(tactile.clone(), eps);
        }
        let episodes = &episodes_cache[&tactile];
        let len = config.sequence_len;
        window_len = len;
        if options.history + 1 >= len {
            return Err(AnalysisError::History { history: options.history, window_len: len });
        }
        let name = ckpt.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        let all = windows(episodes, len, len);
        if all.is_empty() {
            return Err(AnalysisError::NoWindows { window_len: len, band_m: band });
        }
        let label = label_of(&name, config);
        // A model trained with oracle_physics is given its scenario's one-hot code as the physics
        // (none for a scenario it was not trained on); with physics_reset, xi_0 instead.
        let oracle = !config.oracle_scenarios.is_empty();
        // The model as it is, and (with physics_reset) predicting from xi_0.
        let variants: &[bool] = if options.physics_reset { &[false, true] } else { &[false] };
        let mut per_scenario: Vec<BTreeMap<String, Vec<WindowError>>> = vec![BTreeMap::new(); variants.len()];
        let mut ordered: Vec<Vec<Scored>> = variants.iter().map(|_| Vec::new()).collect();
        for (i, w) in all.iter().enumerate() {
            progress(Progress::Windows { model: &name, done: i, total: all.len() });
            let ep = &episodes[w.episode];
            if ep.layout != meta.layout {
                return Err(AnalysisError::Layout { episode: ep.name.clone(), objects: ep.layout.objects, trained: meta.layout.objects });
            }
            let batch = SequenceBatch::new(episodes, std::slice::from_ref(w), len, tch::Device::Cpu);
            // The same initial physics vector for every model on the same window.
            let physics0 = sample_physics0(1, meta.layout.objects, config.model.physics_dim, config.model.physics_init_std, 7_000_000 + i as u64, tch::Device::Cpu);
            let n = meta.layout.object_nodes() as usize;
            let p = meta.layout.points as usize;
            let score = |got_at: &dyn Fn(usize) -> Vec<[f32; 3]>| {
                let mut errs = Vec::new();
                for s in options.history + 1..len {
                    let got = got_at(s);
                    let want = &ep.steps[w.start + s].objects;
                    let per_object = |f: &Metric| (0..n / p).map(|o| f(&got[o * p..(o + 1) * p], &want[o * p..(o + 1) * p])).sum::<f64>() / (n / p) as f64;
                    errs.push(WindowError { mse_mm2: mse(&got, want) * 1e6, emd_mm: per_object(&emd) * 1e3, cd_mm: per_object(&chamfer) * 1e3 });
                }
                let k = errs.len() as f64;
                WindowError { mse_mm2: errs.iter().map(|e| e.mse_mm2).sum::<f64>() / k, emd_mm: errs.iter().map(|e| e.emd_mm).sum::<f64>() / k, cd_mm: errs.iter().map(|e| e.cd_mm).sum::<f64>() / k }
            };
            // A checkpoint trained with burn_in starts each window from the memory the estimator
            // built along the episode up to it, as in training.
            let memory = config.burn_in.then(|| training::burn_in(&model, episodes, std::slice::from_ref(w), config.no_tactile, &physics0));
            for (v, &reset) in variants.iter().enumerate() {
                let scenario_code = match oracle && !reset {
                    true => training::oracle_physics(episodes, std::slice::from_ref(w), &config.oracle_scenarios, meta.layout.objects, config.model.physics_dim, tch::Device::Cpu),
                    false => None,
                };
                let start = scenario_code.as_ref().unwrap_or(&physics0);
                let given = scenario_code.as_ref().or(reset.then_some(&physics0));
                let (pred, _) = tch::no_grad(|| training::predict_sequence_from(&model, &batch, options.history, config.no_tactile, start, given, memory.as_ref()));
                let pred: Vec<f32> = Vec::try_from(pred.reshape([-1]))?;
                let mean = score(&|s| pred[(s - 1) * n * 3..s * n * 3].chunks(3).map(|c| [c[0], c[1], c[2]]).collect());
                per_scenario[v].entry(ep.scenario.clone()).or_default().push(mean);
                ordered[v].push(Scored { scenario: ep.scenario.clone(), window: (w.episode, w.start), error: mean });
            }
            if ci == 0 {
                // Reference: nothing moves from the window's first observation.
                static_rows.entry(ep.scenario.clone()).or_default().push(score(&|_| ep.steps[w.start].objects.clone()));
            }
        }
        progress(Progress::Windows { model: &name, done: all.len(), total: all.len() });
        for ((per_scenario, ordered), &reset) in per_scenario.into_iter().zip(ordered).zip(variants) {
            let label = match (reset, oracle) {
                (true, _) => format!("{label}, predicting from xi_0"),
                (false, true) => format!("{label}, given the scenario"),
                (false, false) => label.clone(),
            };
            let everything: Vec<WindowError> = per_scenario.values().flatten().copied().collect();
            for (scenario, errs) in per_scenario {
                rows.push((scenario, label.clone(), errs));
            }
            in_order.push((label.clone(), ordered));
            rows.push(("all".into(), label, everything));
        }
    }
    let everything: Vec<WindowError> = static_rows.values().flatten().copied().collect();
    for (scenario, errs) in static_rows {
        rows.push((scenario, "static (nothing moves)".into(), errs));
    }
    rows.push(("all".into(), "static (nothing moves)".into(), everything));
    // By scenario ("all" last), keeping the models' order within one.
    rows.sort_by(|a, b| (a.0 == "all", &a.0).cmp(&(b.0 == "all", &b.0)));
    for (scenario, label, errs) in &rows {
        let f = |g: &dyn Fn(&WindowError) -> f64| {
            let (m, ci) = mean_ci95(&errs.iter().map(g).collect::<Vec<_>>());
            format!("{m:.3} ± {ci:.3}")
        };
        table.push_str(&format!("| {scenario} | {label} | {} | {} | {} | {} |\n", errs.len(), f(&|e| e.mse_mm2), f(&|e| e.emd_mm), f(&|e| e.cd_mm)));
    }
    let paired = paired_differences(&in_order);
    if !paired.is_empty() {
        table.push_str(&format!("\n{paired}"));
    }
    if let Some(path) = &options.output {
        let text = format!(
            "# Long-horizon prediction error\n\n{} history steps with touch, then the predictor open-loop to the end of each {}-step window; errors over the predicted steps; mean ± 95% confidence interval over windows. Steps: {}.\n\n{table}",
            options.history,
            window_len,
            match selection.flatten() {
                Some(band) => format!("the push phases ({})", push_band_text(band)),
                None => "every recorded step".to_string(),
            }
        );
        std::fs::write(path, text).map_err(|source| AnalysisError::Write { path: path.clone(), source })?;
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_names_what_departs_from_the_paper_by_its_configuration_field() {
        let paper = TrainConfig::default();
        assert_eq!(label_of("bp", &paper), "bp (RoboPack)");
        assert_eq!(label_of("bp_nt", &TrainConfig { no_tactile: true, ..paper.clone() }), "bp_nt (no tactile)");
        let burn = TrainConfig { burn_in: true, shuffle_physics: true, ..paper.clone() };
        assert_eq!(label_of("b", &burn), "b (RoboPack) trained with burn_in and shuffle_physics");
        let oracle = TrainConfig { oracle_physics: true, oracle_scenarios: vec!["box_1".into()], ..paper.clone() };
        assert_eq!(label_of("o", &oracle), "o (RoboPack) trained with oracle_physics");
        // The committed box_pushing_rod: shuffled physics, the rod as a tool, xi_0 = 0.
        let mut rod = TrainConfig { shuffle_physics: true, held_object_particles: true, ..paper.clone() };
        rod.model.physics_init_std = 0.0;
        assert_eq!(label_of("box_pushing_rod", &rod), "box_pushing_rod (RoboPack) trained with shuffle_physics with the held object as a tool, xi_0 = 0");
        rod.model.physics_init_std = 0.5;
        rod.model.physics_direct = true;
        assert!(label_of("r", &rod).ends_with(", xi_0 ~ N(0, 0.5^2), xi_t = MLP(h_t) (model.physics_direct)"));
    }

    #[test]
    fn a_bad_push_band_is_refused_before_anything_is_read() {
        for band_m in [0.0, -0.01, f32::NAN] {
            let options = PredictionOptions {
                checkpoints: vec![PathBuf::from("/nonexistent")],
                bags: vec![],
                particles: ParticleSource::GroundTruth,
                history: 10,
                selection: StepSelection::PushPhases { band_m },
                physics_reset: false,
                output: None,
            };
            assert!(matches!(evaluate(&options, &mut |_| {}), Err(AnalysisError::PushBand { .. })), "{band_m}");
        }
    }
}
