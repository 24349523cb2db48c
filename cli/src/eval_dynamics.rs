//! `robopack eval-dynamics --ckpt STEM... --bags DIR...`: long-horizon prediction error as in the
//! paper's table 1. Each held-out episode is cut into non-overlapping windows of the checkpoint's
//! sequence length (25 steps); the estimator runs `--history` steps with touch from the observed
//! particles of the window's first step, then the predictor runs the rest of the window open-loop;
//! the errors of the predictor's steps (MSE, EMD with an exact assignment per object, Chamfer
//! distance per object) are averaged per window, and windows give the mean and its 95% confidence
//! interval, per scenario (box configuration) and overall. Writes a markdown table.

use std::collections::BTreeMap;
use std::path::PathBuf;

use robopack_model::data::{windows, SequenceBatch};
use robopack_model::dynamics::{sample_physics0, DynamicsConfig};
use robopack_model::metrics::{chamfer, emd, mean_ci95, mse};
use robopack_model::training;

use crate::dynamics_data::{held_object_of, load_episodes, push_band_text, ParticleSource};
use crate::CliError;

pub struct EvalArgs {
    pub checkpoints: Vec<PathBuf>,
    pub bags: Vec<PathBuf>,
    pub source: ParticleSource,
    pub history: usize,
    pub output: Option<PathBuf>,
    pub threads: i32,
    /// Which steps of the episodes are scored, for every model alike: `Some(Some(band))` the push
    /// phases within `band` metres of the tools' lowest height, `Some(None)` every step, `None`
    /// what the first checkpoint was trained on.
    pub selection: Option<Option<f32>>,
    /// Also score every model with the predictor given the window's initial physics vector
    /// `xi_0` instead of the estimated one (the estimated particles kept): what the physics
    /// latent is worth to the prediction.
    pub physics_reset: bool,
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

pub fn evaluate(args: &EvalArgs) -> Result<String, CliError> {
    tch::set_num_threads(args.threads);
    let mut table = String::from("| scenario | model | windows | MSE (mm^2) | EMD (mm) | CD (mm) |\n|---|---|---|---|---|---|\n");
    let mut episodes_cache: BTreeMap<(String, bool), Vec<robopack_model::data::EpisodeData>> = BTreeMap::new();
    let mut rows: Vec<(String, String, Vec<WindowError>)> = Vec::new();
    let mut window_len = 0;
    let mut static_rows: BTreeMap<String, Vec<WindowError>> = BTreeMap::new();
    let mut selection = args.selection;
    // Per model: its label and every window's error in window order, for the paired differences.
    let mut in_order: Vec<(String, Vec<Scored>)> = Vec::new();
    for (ci, ckpt) in args.checkpoints.iter().enumerate() {
        let (model, meta) = training::load(ckpt, tch::Device::Cpu).map_err(|e| CliError::Usage(format!("--ckpt: {e}")))?;
        // Every model is scored on the same steps (the windows must match for the paired
        // differences and the static reference): the cache holds the selected steps.
        let band = *selection.get_or_insert(meta.train.push_band_m);
        // A checkpoint with a third tool was trained with --held-object-particles.
        let held = (meta.layout.tools == 3).then(|| held_object_of(&meta.task)).transpose()?;
        let tactile = (meta.tactile_checkpoint.clone(), held.is_some());
        if !episodes_cache.contains_key(&tactile) {
            let eps = load_episodes(&args.bags, std::path::Path::new(&tactile.0), args.source, held, "eval-dynamics")?;
            let eps = match band {
                Some(band) => eps.iter().map(|e| e.push_phase(band)).collect(),
                None => eps,
            };
            episodes_cache.insert(tactile.clone(), eps);
        }
        let episodes = &episodes_cache[&tactile];
        let len = meta.train.sequence_len;
        window_len = len;
        if args.history + 1 >= len {
            return Err(CliError::Usage(format!("--history {} leaves no predicted step in {len}-step windows", args.history)));
        }
        let name = ckpt.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
        let all = windows(episodes, len, len);
        if all.is_empty() {
            let steps = match band {
                Some(b) => format!("push-phase steps ({}; --all-steps scores every step)", push_band_text(b)),
                None => "steps".to_string(),
            };
            return Err(CliError::Usage(format!("no episode under --bags has {len} {steps}")));
        }
        let mut label = if meta.train.no_tactile { format!("{name} (no tactile)") } else { format!("{name} (RoboPack)") };
        // A model trained with --oracle-physics is given its scenario's one-hot code as the
        // physics (none for a scenario it was not trained on); with --physics-reset, xi_0 instead.
        let oracle = !meta.train.oracle_scenarios.is_empty();
        if oracle {
            label.push_str(" trained with --oracle-physics");
        }
        if meta.train.burn_in {
            label.push_str(" trained with --burn-in");
        }
        if meta.train.shuffle_physics_by_box {
            label.push_str(if meta.train.burn_in { " and --shuffle-physics" } else { " trained with --shuffle-physics" });
        }
        if held.is_some() {
            label.push_str(" with the held object as a tool");
        }
        match meta.dynamics.physics_init_std {
            std if std == 0.0 => label.push_str(", xi_0 = 0"),
            std if std != DynamicsConfig::default().physics_init_std => label.push_str(&format!(", xi_0 ~ N(0, {std}^2)")),
            _ => {}
        }
        if meta.dynamics.physics_direct {
            label.push_str(", xi_t = MLP(h_t) (--physics-direct)");
        }
        // The model as it is, and (with --physics-reset) predicting from xi_0.
        let variants: &[bool] = if args.physics_reset { &[false, true] } else { &[false] };
        let mut per_scenario: Vec<BTreeMap<String, Vec<WindowError>>> = vec![BTreeMap::new(); variants.len()];
        let mut ordered: Vec<Vec<Scored>> = variants.iter().map(|_| Vec::new()).collect();
        for (i, w) in all.iter().enumerate() {
            eprint!("\r[eval-dynamics] {name}: window {}/{}   ", i + 1, all.len());
            let ep = &episodes[w.episode];
            if ep.layout != meta.layout {
                return Err(CliError::Usage(format!("{}: {} objects, the checkpoint was trained on {}", ep.name, ep.layout.objects, meta.layout.objects)));
            }
            let batch = SequenceBatch::new(episodes, std::slice::from_ref(w), len, tch::Device::Cpu);
            // The same initial physics vector for every model on the same window.
            let physics0 = sample_physics0(1, meta.layout.objects, meta.dynamics.physics_dim, meta.dynamics.physics_init_std, 7_000_000 + i as u64, tch::Device::Cpu);
            let n = meta.layout.object_nodes() as usize;
            let p = meta.layout.points as usize;
            let score = |got_at: &dyn Fn(usize) -> Vec<[f32; 3]>| {
                let mut errs = Vec::new();
                for s in args.history + 1..len {
                    let got = got_at(s);
                    let want = &ep.steps[w.start + s].objects;
                    let per_object = |f: &Metric| (0..n / p).map(|o| f(&got[o * p..(o + 1) * p], &want[o * p..(o + 1) * p])).sum::<f64>() / (n / p) as f64;
                    errs.push(WindowError { mse_mm2: mse(&got, want) * 1e6, emd_mm: per_object(&emd) * 1e3, cd_mm: per_object(&chamfer) * 1e3 });
                }
                let k = errs.len() as f64;
                WindowError { mse_mm2: errs.iter().map(|e| e.mse_mm2).sum::<f64>() / k, emd_mm: errs.iter().map(|e| e.emd_mm).sum::<f64>() / k, cd_mm: errs.iter().map(|e| e.cd_mm).sum::<f64>() / k }
            };
            // A checkpoint trained with --burn-in starts each window from the memory the estimator
            // built along the episode up to it, as in training.
            let memory = meta.train.burn_in.then(|| training::burn_in(&model, episodes, std::slice::from_ref(w), meta.train.no_tactile, &physics0));
            for (v, &reset) in variants.iter().enumerate() {
                let scenario_code = match oracle && !reset {
                    true => training::oracle_physics(episodes, std::slice::from_ref(w), &meta.train.oracle_scenarios, meta.layout.objects, meta.dynamics.physics_dim, tch::Device::Cpu),
                    false => None,
                };
                let start = scenario_code.as_ref().unwrap_or(&physics0);
                let given = scenario_code.as_ref().or(reset.then_some(&physics0));
                let (pred, _) = tch::no_grad(|| training::predict_sequence_from(&model, &batch, args.history, meta.train.no_tactile, start, given, memory.as_ref()));
                let pred: Vec<f32> = Vec::try_from(pred.reshape([-1])).map_err(|e| CliError::Runtime(anyhow::anyhow!("{e}")))?;
                let mean = score(&|s| pred[(s - 1) * n * 3..s * n * 3].chunks(3).map(|c| [c[0], c[1], c[2]]).collect());
                per_scenario[v].entry(ep.scenario.clone()).or_default().push(mean);
                ordered[v].push(Scored { scenario: ep.scenario.clone(), window: (w.episode, w.start), error: mean });
            }
            if ci == 0 {
                // Reference: nothing moves from the window's first observation.
                static_rows.entry(ep.scenario.clone()).or_default().push(score(&|_| ep.steps[w.start].objects.clone()));
            }
        }
        eprintln!();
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
    if let Some(path) = &args.output {
        let text = format!(
            "# Long-horizon prediction error\n\n{} history steps with touch, then the predictor open-loop to the end of each {}-step window; errors over the predicted steps; mean ± 95% confidence interval over windows. Steps: {}.\n\n{table}",
            args.history,
            window_len,
            match selection.flatten() {
                Some(band) => format!("the push phases ({})", push_band_text(band)),
                None => "every recorded step".to_string(),
            }
        );
        std::fs::write(path, text).map_err(|e| CliError::Usage(format!("{}: {e}", path.display())))?;
    }
    Ok(table)
}
