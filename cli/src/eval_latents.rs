//! `robopack eval-latents --ckpt STEM --bags DIR... -o DIR`: what the physics vectors know (paper
//! figure 7). The estimator runs along each held-out episode from its first observed particles,
//! with touch only, over the steps the checkpoint was trained on (the push phases for a
//! checkpoint with `train.push_band_m`), recording `xi_t`; at every `--every`-th step a linear classifier of the
//! scenario (box type) is fitted on `xi_t` and scored by stratified k-fold cross-validation over
//! episodes (k = 5, or fewer when a scenario has fewer episodes). The chance level is measured:
//! the same probe with the labels shuffled (200 seeded permutations per step; mean and 95th
//! percentile). The probe is also fitted on `xi_t - xi_0`, what the estimator added to the random
//! start `xi_0 ~ N(0, 0.1^2)`, and the mean size of that change is reported, so a physics update
//! that stays small beside the random start shows as such.
//! Writes the accuracy-vs-steps curve and 2-D PCA scatter plots of `xi_t` at a few steps as PNG,
//! and the numbers as CSV.
//!
//! The classifier is linear discriminant analysis (class means and a pooled, ridge-regularised
//! covariance) on features standardised with the training folds' statistics: linear and
//! closed-form. (Leave-one-out scoring, used before, sits below chance on uninformative features
//! with few episodes per class: removing a sample pulls its class mean away from it.)

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{DMatrix, SymmetricEigen};
use robopack_model::dynamics::{sample_physics0, TouchStep};
use robopack_model::training;
use tch::{Device, Tensor};

use crate::dynamics_data::{held_object_of, load_episodes_and_forces, ParticleSource};
use crate::plot::{line_plot_png, scatter_png, Axes, Series};
use crate::CliError;

pub struct LatentArgs {
    pub checkpoint: PathBuf,
    pub bags: Vec<PathBuf>,
    pub source: ParticleSource,
    pub output: PathBuf,
    pub steps: usize,
    pub every: usize,
    pub scatter_at: Vec<usize>,
    pub threads: i32,
    /// Also fit the nonlinear probe ([`crate::mlp_probe::MlpProbe`]) on `xi_t`, beside its own
    /// shuffled-label chance ([`MLP_SHUFFLES`] shuffles): a diagnostic of whether the physics
    /// vector carries the box in a form a linear probe misses.
    pub mlp: bool,
    /// Also write every episode's `xi_t` at every step to `OUTPUT/latents.csv` (episode,
    /// scenario, step, stamp_ns, then the components), for analyses of one's own.
    pub write_latents: bool,
    /// `--from-first-motion LEAD`: count the history from the first contact instead of the
    /// start of the push phase. Each episode starts `LEAD` steps before its objects first move
    /// ([`first_motion_step`], from the particles the estimator is given, so a robot has it
    /// too); the steps before (the descent and run-up, which touch nothing) are left out, and
    /// an episode whose objects never move is dropped.
    pub from_first_motion: Option<usize>,
}

/// Label shuffles per step for the MLP probe's chance level (each costs a full cross-validation).
pub const MLP_SHUFFLES: usize = 10;

/// The probe at one step of the episodes.
pub struct ProbeRow {
    pub step: usize,
    /// Cross-validated accuracy on `xi_t` (what the predictor is conditioned on).
    pub accuracy: f64,
    /// The same on `xi_t - xi_0`: what the estimator added to the random start.
    pub accuracy_change: f64,
    /// The same on the top LSTM layer's hidden state (the estimator's memory, 150-D): a
    /// diagnostic of whether the memory knows what the physics vector does not.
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
    /// With [`LatentArgs::mlp`]: the MLP probe's cross-validated accuracy on `xi_t` and the 95th
    /// percentile of its accuracy with shuffled labels (of [`MLP_SHUFFLES`] shuffles: their
    /// largest); NaN without.
    pub accuracy_mlp: f64,
    pub mlp_shuffled_p95: f64,
    /// Mean over episodes of `|xi_t - xi_0|` and of `|xi_t|`.
    pub change_norm: f64,
    pub norm: f64,
}

pub struct LatentReport {
    pub rows: Vec<ProbeRow>,
    /// The history step at which the objects first move (see [`first_motion_step`]) per
    /// episode that moves them within the probed steps: before it nothing has been touched.
    pub first_motion: Vec<usize>,
    /// With [`LatentArgs::from_first_motion`]: the step of the push phase at which each kept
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

/// Linear discriminant analysis fitted on some rows: class means and a pooled covariance with
/// `ridge` on its diagonal, on features standardised with those rows' mean and deviation.
struct Lda {
    mean: Vec<f64>,
    std: Vec<f64>,
    /// Per class: `inv * centroid`, `-centroid . inv * centroid / 2 + ln prior`; `None` for a class
    /// absent from the rows.
    classes: Vec<Option<(nalgebra::DVector<f64>, f64)>>,
}

impl Lda {
    fn fit(x: &[Vec<f64>], y: &[usize], rows: &[usize], classes: usize, ridge: f64) -> Option<Lda> {
        let d = x.first().map_or(0, |r| r.len());
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..d).map(|k| rows.iter().map(|&i| x[i][k]).sum::<f64>() / n).collect();
        let std: Vec<f64> = (0..d).map(|k| (rows.iter().map(|&i| (x[i][k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt().max(1e-9)).collect();
        let feat = |i: usize| nalgebra::DVector::from_fn(d, |k, _| (x[i][k] - mean[k]) / std[k]);
        let mut centroids = vec![nalgebra::DVector::zeros(d); classes];
        let mut counts = vec![0usize; classes];
        for &i in rows {
            centroids[y[i]] += feat(i);
            counts[y[i]] += 1;
        }
        for c in 0..classes {
            if counts[c] > 0 {
                centroids[c] /= counts[c] as f64;
            }
        }
        let mut cov = DMatrix::<f64>::identity(d, d) * ridge;
        for &i in rows {
            let r = feat(i) - &centroids[y[i]];
            cov += &r * r.transpose() / n;
        }
        let inv = cov.try_inverse()?;
        let classes = (0..classes)
            .map(|c| {
                (counts[c] > 0).then(|| {
                    let w = &inv * &centroids[c];
                    let b = -0.5 * centroids[c].dot(&w) + (counts[c] as f64 / n).ln();
                    (w, b)
                })
            })
            .collect();
        Some(Lda { mean, std, classes })
    }

    fn predict(&self, row: &[f64]) -> usize {
        let f = nalgebra::DVector::from_fn(row.len(), |k, _| (row[k] - self.mean[k]) / self.std[k]);
        let score = |c: usize| self.classes[c].as_ref().map_or(f64::NEG_INFINITY, |(w, b)| f.dot(w) + b);
        (0..self.classes.len()).max_by(|&i, &j| score(i).total_cmp(&score(j))).unwrap_or(0)
    }
}

/// Stratified fold of each sample: within each class, the samples in order go to folds
/// 0, 1, .., k-1, 0, .. so every fold holds each class in (nearly) equal share.
pub fn stratified_folds(y: &[usize], k: usize) -> Vec<usize> {
    let mut seen: BTreeMap<usize, usize> = BTreeMap::new();
    y.iter()
        .map(|&c| {
            let n = seen.entry(c).or_default();
            *n += 1;
            (*n - 1) % k.max(1)
        })
        .collect()
}

/// Cross-validated accuracy of [`Lda`]: each fold is predicted by the classifier fitted on the
/// others.
pub fn cv_accuracy(x: &[Vec<f64>], y: &[usize], classes: usize, folds: &[usize], ridge: f64) -> f64 {
    let k = folds.iter().copied().max().map_or(0, |m| m + 1);
    let mut correct = 0;
    for fold in 0..k {
        let train: Vec<usize> = (0..x.len()).filter(|&i| folds[i] != fold).collect();
        let Some(lda) = Lda::fit(x, y, &train, classes, ridge) else { continue };
        correct += (0..x.len()).filter(|&i| folds[i] == fold && lda.predict(&x[i]) == y[i]).count();
    }
    correct as f64 / x.len().max(1) as f64
}

/// The probe's chance level measured, not assumed: the same cross-validated probe on the same
/// features with the labels shuffled (`shuffles` seeded permutations). Returns the mean and the
/// 95th percentile of the shuffled accuracies.
pub fn shuffled_chance(x: &[Vec<f64>], y: &[usize], classes: usize, k: usize, ridge: f64, shuffles: usize, seed: u64) -> (f64, f64) {
    shuffled_chance_of(y, shuffles, seed, |perm| cv_accuracy(x, perm, classes, &stratified_folds(perm, k), ridge))
}

/// The mean and 95th percentile of `probe`'s accuracy on `shuffles` seeded permutations of the
/// labels `y` (any probe: [`shuffled_chance`] is this with the LDA).
pub fn shuffled_chance_of(y: &[usize], shuffles: usize, seed: u64, mut probe: impl FnMut(&[usize]) -> f64) -> (f64, f64) {
    let mut rng = training::Rng::new(training::mix_seed(seed));
    let mut accs: Vec<f64> = (0..shuffles)
        .map(|_| {
            let mut perm = y.to_vec();
            rng.shuffle(&mut perm);
            probe(&perm)
        })
        .collect();
    accs.sort_by(f64::total_cmp);
    let mean = accs.iter().sum::<f64>() / accs.len().max(1) as f64;
    let p95 = accs.get(((accs.len() as f64 * 0.95) as usize).min(accs.len().saturating_sub(1))).copied().unwrap_or(0.0);
    (mean, p95)
}

/// The first two principal components of the rows.
fn pca2(x: &[Vec<f64>]) -> Vec<[f64; 2]> {
    let n = x.len();
    let d = x.first().map_or(0, |r| r.len());
    let mean: Vec<f64> = (0..d).map(|k| x.iter().map(|r| r[k]).sum::<f64>() / n.max(1) as f64).collect();
    let m = DMatrix::from_fn(n, d, |r, c| x[r][c] - mean[c]);
    let eig = SymmetricEigen::new(m.transpose() * &m);
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    (0..n)
        .map(|r| {
            let proj = |k: usize| (0..d).map(|c| m[(r, c)] * eig.eigenvectors[(c, order[k])]).sum::<f64>();
            [proj(0), if d > 1 { proj(1) } else { 0.0 }]
        })
        .collect()
}

/// Running statistics of the objects' motion over steps `1..=t`, for every `t` up to `steps`:
/// the objects' summed centroid travel (mm), their summed absolute turn about the vertical
/// (degrees, from a 2-D Procrustes fit of the centred points), the tools' travel (mm; steps where
/// the tools jump more than 2 cm, the joins between push phases, are left out), and the two
/// ratios: object travel per tool travel and turn per object travel. Row 0 is zeros.
pub fn motion_stats(ep: &robopack_model::data::EpisodeData, steps: usize) -> Vec<Vec<f64>> {
    let (o, p) = (ep.layout.objects as usize, ep.layout.points as usize);
    let centroid = |pts: &[[f32; 3]]| {
        let n = pts.len().max(1) as f64;
        pts.iter().fold([0.0f64; 3], |acc, q| [acc[0] + q[0] as f64 / n, acc[1] + q[1] as f64 / n, acc[2] + q[2] as f64 / n])
    };
    let dist = |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let (mut travel, mut turn, mut tool) = (0.0f64, 0.0f64, 0.0f64);
    let mut rows = vec![vec![0.0; 5]];
    for s in 1..=steps.min(ep.steps.len().saturating_sub(1)) {
        let (a, b) = (&ep.steps[s - 1], &ep.steps[s]);
        for k in 0..o {
            let (pa, pb) = (&a.objects[k * p..(k + 1) * p], &b.objects[k * p..(k + 1) * p]);
            let (ca, cb) = (centroid(pa), centroid(pb));
            travel += dist(ca, cb) * 1e3;
            let (mut cross, mut dot) = (0.0f64, 0.0f64);
            for (qa, qb) in pa.iter().zip(pb) {
                let (xa, ya) = (qa[0] as f64 - ca[0], qa[1] as f64 - ca[1]);
                let (xb, yb) = (qb[0] as f64 - cb[0], qb[1] as f64 - cb[1]);
                cross += xa * yb - ya * xb;
                dot += xa * xb + ya * yb;
            }
            turn += cross.atan2(dot).abs().to_degrees();
        }
        let moved = dist(centroid(&a.tools), centroid(&b.tools));
        if moved < 0.02 {
            tool += moved * 1e3;
        }
        rows.push(vec![travel, turn, tool, travel / (tool + 1.0), turn / (travel + 1.0)]);
    }
    rows
}

/// Running statistics of the bubbles' force readings (`forces`: per step and bubble
/// `[fx, fy, max_flow]`, see [`crate::dynamics_data::ForceReadings`]) at steps 0..=`steps` (zeros at 0): over steps
/// 1..=t, per bubble the mean of each reading, the mean of its magnitude and its peak magnitude,
/// 9 numbers per bubble.
pub fn force_stats_of(forces: &[Vec<[f32; 3]>], steps: usize) -> Vec<Vec<f64>> {
    let bubbles = forces.first().map_or(0, |f| f.len());
    let (mut sum, mut magnitude, mut peak) = (vec![0.0f64; 3 * bubbles], vec![0.0f64; 3 * bubbles], vec![0.0f64; 3 * bubbles]);
    let mut rows = vec![vec![0.0; 9 * bubbles]];
    for (t, step) in forces.iter().enumerate().skip(1).take(steps) {
        for (k, v) in step.iter().flatten().enumerate() {
            let v = *v as f64;
            sum[k] += v;
            magnitude[k] += v.abs();
            peak[k] = peak[k].max(v.abs());
        }
        rows.push(sum.iter().map(|v| v / t as f64).chain(magnitude.iter().map(|v| v / t as f64)).chain(peak.iter().copied()).collect());
    }
    rows
}

/// How far an object's centroid must be from where it started for [`first_motion_step`].
pub const FIRST_MOTION_M: f64 = 0.001;

/// The first step (up to `steps`) at which an object's centroid is more than
/// [`FIRST_MOTION_M`] in the plane from where it was at step 0: the first contact's step, in a
/// history of the episode's steps (a push moves the box 1-3 mm a step; settling moves it
/// hundredths of a millimetre). `None` where nothing moves that far.
pub fn first_motion_step(ep: &robopack_model::data::EpisodeData, steps: usize) -> Option<usize> {
    let (o, p) = (ep.layout.objects as usize, ep.layout.points as usize);
    let centre = |pts: &[[f32; 3]]| pts.iter().fold([0.0f64; 2], |acc, q| [acc[0] + q[0] as f64 / p as f64, acc[1] + q[1] as f64 / p as f64]);
    let start = ep.steps.first()?;
    (1..=steps.min(ep.steps.len().saturating_sub(1))).find(|&s| {
        (0..o).any(|k| {
            let (a, b) = (centre(&start.objects[k * p..(k + 1) * p]), centre(&ep.steps[s].objects[k * p..(k + 1) * p]));
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() > FIRST_MOTION_M
        })
    })
}

/// Running statistics of the tactile codes at steps 0..=`steps` (zeros at 0): over steps
/// 1..=t, the mean of the codes and of their magnitudes over a group's points, and the peak
/// magnitude over its points and steps, 15 numbers per group; `groups` equal groups of
/// consecutive points (1: both bubbles pooled; the tool count: per bubble).
pub fn touch_stats_of(ep: &robopack_model::data::EpisodeData, steps: usize, groups: usize) -> Vec<Vec<f64>> {
    let groups = groups.max(1);
    let mut sums = vec![0.0f64; 10 * groups];
    let mut peaks = vec![0.0f64; 5 * groups];
    let mut rows = vec![vec![0.0f64; 15 * groups]];
    for s in 1..=steps.min(ep.steps.len().saturating_sub(1)) {
        let codes = &ep.steps[s].codes;
        let per_group = (codes.len() / groups).max(1);
        let share = 1.0 / per_group as f64;
        for (i, c) in codes.iter().enumerate() {
            let g = (i / per_group).min(groups - 1);
            for k in 0..5 {
                sums[10 * g + k] += c[k] as f64 * share;
                sums[10 * g + 5 + k] += (c[k] as f64).abs() * share;
                peaks[5 * g + k] = peaks[5 * g + k].max((c[k] as f64).abs());
            }
        }
        rows.push((0..groups).flat_map(|g| sums[10 * g..10 * g + 10].iter().map(|v| v / s as f64).chain(peaks[5 * g..5 * g + 5].iter().copied()).collect::<Vec<_>>()).collect());
    }
    rows
}

/// Ridge on the standardised features' pooled covariance.
const RIDGE: f64 = 1.0;
/// Label shuffles per step for the measured chance level.
const SHUFFLES: usize = 200;

pub fn evaluate(args: &LatentArgs) -> Result<LatentReport, CliError> {
    tch::set_num_threads(args.threads);
    let (model, meta) = training::load(&args.checkpoint, Device::Cpu).map_err(|e| CliError::Usage(format!("--ckpt: {e}")))?;
    // A checkpoint with a third tool was trained with --held-object-particles.
    let held = (meta.layout.tools == 3).then(|| held_object_of(&meta.task)).transpose()?;
    let mut episodes = load_episodes_and_forces(&args.bags, std::path::Path::new(&meta.tactile_checkpoint), args.source, held, "eval-latents")?;
    if let Some(band) = meta.train.push_band_m {
        // The estimator runs along the steps it was trained on: the push phases.
        episodes.iter_mut().for_each(|(e, _)| *e = e.push_phase(band));
    }
    let aligned = args.from_first_motion.map(|lead| {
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
    let (long, long_forces): (Vec<_>, Vec<_>) = episodes.iter().filter(|(e, _)| e.steps.len() > args.steps).map(|(e, f)| (e, f.as_ref())).unzip();
    if long.len() < 4 {
        return Err(CliError::Usage(format!("{} episodes are longer than --steps {}; need at least 4", long.len(), args.steps)));
    }
    let classes: Vec<String> = long.iter().map(|e| e.scenario.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let labels: Vec<usize> = long.iter().map(|e| classes.iter().position(|c| *c == e.scenario).unwrap_or(0)).collect();
    // xi_t per episode, t = 0..=steps.
    let mut latents: Vec<Vec<Vec<f64>>> = Vec::new();
    // The top LSTM layer's hidden state per step (the estimator's memory), for the diagnostic probe.
    let mut memories: Vec<Vec<Vec<f64>>> = Vec::new();
    // A model-free reference: the running mean over steps 1..=t of the tactile codes and of their
    // magnitudes, averaged over the bubble points, and the running peak magnitude over points and
    // steps (15-D). What a linear probe gets from touch alone.
    let mut touch_stats: Vec<Vec<Vec<f64>>> = Vec::new();
    // The same per bubble (30-D): which side presses, and how, which the pooled statistics mix.
    let mut touch_per_tool: Vec<Vec<Vec<f64>>> = Vec::new();
    let mut motions: Vec<Vec<Vec<f64>>> = Vec::new();
    // The raw force readings' statistics; `None` once a bag has no force messages.
    let mut forces: Option<Vec<Vec<Vec<f64>>>> = Some(Vec::new());
    for (i, ep) in long.iter().enumerate() {
        eprint!("\r[eval-latents] estimating along episode {}/{}   ", i + 1, long.len());
        let l = meta.layout;
        let to = |pts: &[[f32; 3]], n: i64| Tensor::from_slice(&pts.iter().flatten().copied().collect::<Vec<f32>>()).view([1, n, 3]);
        let codes = |s: usize| {
            let c: Vec<f32> = ep.steps[s].codes.iter().flatten().copied().collect();
            let t = Tensor::from_slice(&c).view([1, l.tool_nodes(), 5]);
            if meta.train.no_tactile {
                t.zeros_like()
            } else {
                t
            }
        };
        let physics0 = sample_physics0(1, l.objects, meta.dynamics.physics_dim, meta.dynamics.physics_init_std, 9_000_000 + i as u64, Device::Cpu);
        let mut state = model.estimator.initial_state(&to(&ep.steps[0].objects, l.object_nodes()), &physics0);
        let mut xs = vec![Vec::<f64>::try_from(physics0.reshape([-1]).to_kind(tch::Kind::Double)).unwrap_or_default()];
        let top = |st: &robopack_model::dynamics::EstimatorState| Vec::<f64>::try_from(st.lstm.h().get(meta.dynamics.lstm_layers - 1).reshape([-1]).to_kind(tch::Kind::Double)).unwrap_or_default();
        let mut hs = vec![top(&state)];
        tch::no_grad(|| {
            for s in 1..=args.steps {
                let (tp, tn) = (to(&ep.steps[s - 1].tools, l.tool_nodes()), to(&ep.steps[s].tools, l.tool_nodes()));
                let (cp, cn) = (codes(s - 1), codes(s));
                state = model.estimator.step(&state, &TouchStep { tools_prev: &tp, tools_now: &tn, codes_prev: &cp, codes_now: &cn });
                xs.push(Vec::<f64>::try_from(state.physics.reshape([-1]).to_kind(tch::Kind::Double)).unwrap_or_default());
                hs.push(top(&state));
            }
        });
        touch_stats.push(touch_stats_of(ep, args.steps, 1));
        touch_per_tool.push(touch_stats_of(ep, args.steps, l.tools as usize));
        motions.push(motion_stats(ep, args.steps));
        if forces.is_some() {
            let stamps: Vec<i64> = ep.steps.iter().map(|s| s.stamp_ns).collect();
            match long_forces[i] {
                Some(f) => forces.iter_mut().for_each(|all| all.push(force_stats_of(&f.at(&stamps), args.steps))),
                None => forces = None,
            }
        }
        latents.push(xs);
        memories.push(hs);
    }
    eprintln!();
    std::fs::create_dir_all(&args.output).map_err(|e| CliError::Usage(format!("{}: {e}", args.output.display())))?;
    let mut files = Vec::new();
    if args.write_latents {
        let path = args.output.join("latents.csv");
        let d = latents.first().and_then(|e| e.first()).map_or(0, |x| x.len());
        let mut text = format!("episode,scenario,step,stamp_ns{}\n", (0..d).map(|k| format!(",xi_{k}")).collect::<String>());
        for (ep, xs) in long.iter().zip(&latents) {
            for (t, x) in xs.iter().enumerate() {
                text.push_str(&format!("{},{},{t},{}{}\n", ep.name, ep.scenario, ep.steps[t].stamp_ns, x.iter().map(|v| format!(",{v:.6}")).collect::<String>()));
            }
        }
        std::fs::write(&path, text).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", path.display())))?;
        files.push(path);
    }
    let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
    for &y in &labels {
        *counts.entry(y).or_default() += 1;
    }
    let majority = counts.values().copied().max().unwrap_or(0) as f64 / labels.len() as f64;
    let smallest = counts.values().copied().min().unwrap_or(0);
    if smallest < 2 {
        return Err(CliError::Usage(format!("every scenario needs at least 2 episodes longer than --steps {} for cross-validation; the smallest has {smallest}", args.steps)));
    }
    let folds = smallest.min(5);
    let fold_of = stratified_folds(&labels, folds);
    let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
    let mlp = crate::mlp_probe::MlpProbe::default();
    let mut rows = Vec::new();
    let mut t = 0;
    while t <= args.steps {
        let at_t = |per_episode: &[Vec<Vec<f64>>]| per_episode.iter().map(|e| e[t].clone()).collect::<Vec<_>>();
        let x = at_t(&latents);
        let change: Vec<Vec<f64>> = latents.iter().map(|e| e[t].iter().zip(&e[0]).map(|(a, b)| a - b).collect()).collect();
        let (shuffled_mean, shuffled_p95) = shuffled_chance(&x, &labels, classes.len(), folds, RIDGE, SHUFFLES, 77 + t as u64);
        // The reference probes at step 0 would see constant features (no change yet, a zero LSTM
        // state, no touch): chance by construction, reported as the shuffled mean.
        let probe = |features: &[Vec<f64>]| if t == 0 { shuffled_mean } else { cv_accuracy(features, &labels, classes.len(), &fold_of, RIDGE) };
        let (accuracy_mlp, mlp_shuffled_p95) = match args.mlp {
            true => (mlp.cv_accuracy(&x, &labels, classes.len(), &fold_of, 5 + t as u64), shuffled_chance_of(&labels, MLP_SHUFFLES, 97 + t as u64, |perm| mlp.cv_accuracy(&x, perm, classes.len(), &stratified_folds(perm, folds), 5 + t as u64)).1),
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
        t += args.every.max(1);
    }
    let chance = rows.iter().map(|r| r.shuffled_mean).sum::<f64>() / rows.len().max(1) as f64;
    let curve = args.output.join("latent_probe_accuracy.png");
    let acc: Vec<f64> = rows.iter().map(|r| r.accuracy).collect();
    let acc_change: Vec<f64> = rows.iter().map(|r| r.accuracy_change).collect();
    let p95: Vec<f64> = rows.iter().map(|r| r.shuffled_p95).collect();
    let series = [
        Series { values: &acc, colour: [30, 90, 200], label: "xi_t" },
        Series { values: &acc_change, colour: [44, 160, 44], label: "xi_t - xi_0" },
        Series { values: &p95, colour: [170, 170, 170], label: "shuffled labels, 95th pct" },
    ];
    let last = rows.last().map(|r| r.step as f64).unwrap_or(0.0);
    let x_label = match args.from_first_motion {
        Some(lead) => format!("history steps, from {lead} before the box first moves"),
        None => "history steps".to_string(),
    };
    let axes = Axes { title: "box type from the physics latent", x_label: &x_label, y_label: "accuracy", x_range: (rows.first().map(|r| r.step as f64).unwrap_or(0.0), last) };
    line_plot_png(&curve, &axes, &series, 0.0, 1.0, Some(("shuffled labels, mean", chance)), 640, 400).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", curve.display())))?;
    files.push(curve);
    let csv = args.output.join("latent_probe_accuracy.csv");
    let text: String = std::iter::once("step,accuracy,accuracy_change,accuracy_memory,accuracy_touch,accuracy_motion,shuffled_mean,shuffled_p95,change_norm,norm,accuracy_touch_per_tool,accuracy_force,accuracy_mlp,mlp_shuffled_p95\n".to_string())
        .chain(rows.iter().map(|r| format!("{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.5},{:.5},{:.4},{:.4},{:.4},{:.4}\n", r.step, r.accuracy, r.accuracy_change, r.accuracy_memory, r.accuracy_touch, r.accuracy_motion, r.shuffled_mean, r.shuffled_p95, r.change_norm, r.norm, r.accuracy_touch_per_tool, r.accuracy_force, r.accuracy_mlp, r.mlp_shuffled_p95)))
        .collect();
    std::fs::write(&csv, text).map_err(|e| CliError::Usage(format!("{}: {e}", csv.display())))?;
    files.push(csv);
    let colours = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189]];
    for &s in &args.scatter_at {
        if s > args.steps {
            continue;
        }
        let x: Vec<Vec<f64>> = latents.iter().map(|e| e[s].clone()).collect();
        let pts: Vec<([f64; 2], usize)> = pca2(&x).into_iter().zip(labels.iter().copied()).collect();
        let path = args.output.join(format!("latent_pca_step{s:03}.png"));
        let title = match args.from_first_motion {
            Some(_) => format!("xi at step {s} from contact"),
            None => format!("xi at step {s}"),
        };
        scatter_png(&path, &title, ["PC 1", "PC 2"], &pts, &classes, &colours, 400, 400).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", path.display())))?;
        files.push(path);
    }
    let mut first_motion: Vec<usize> = long.iter().filter_map(|e| first_motion_step(e, args.steps)).collect();
    first_motion.sort_unstable();
    Ok(LatentReport { rows, first_motion, aligned, majority, folds, classes, episodes: long.len(), files })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three classes at distinct means in 2-D, `per_class` samples each, and 16-D noise features
    /// of the same labels.
    fn separable_and_noise(per_class: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<usize>) {
        let mut x = Vec::new();
        let mut noise = Vec::new();
        let mut y = Vec::new();
        let mut state = 12345u64;
        let mut uniform = move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for c in 0..3usize {
            for k in 0..per_class {
                x.push(vec![c as f64 * 3.0 + 0.1 * k as f64, -(c as f64) + 0.05 * k as f64]);
                noise.push((0..16).map(|_| uniform()).collect());
                y.push(c);
            }
        }
        (x, noise, y)
    }

    #[test]
    fn folds_are_stratified() {
        let y = [0, 0, 0, 1, 1, 1, 2, 2, 2, 0];
        assert_eq!(stratified_folds(&y, 3), vec![0, 1, 2, 0, 1, 2, 0, 1, 2, 0]);
    }

    #[test]
    fn the_probe_separates_separable_classes_and_not_noise() {
        let (x, noise, y) = separable_and_noise(10);
        let folds = stratified_folds(&y, 5);
        assert_eq!(cv_accuracy(&x, &y, 3, &folds, 1e-3), 1.0);
        // Separable features: shuffled labels score far below the true ones.
        let (mean, p95) = shuffled_chance(&x, &y, 3, 5, 1e-3, 100, 1);
        assert!(mean < 0.55 && p95 < 0.7, "shuffled {mean} / {p95}");
        // Noise features: the true labels score like shuffled ones (about 1/3), not above their
        // 95th percentile by much.
        let acc = cv_accuracy(&noise, &y, 3, &folds, 1.0);
        let (mean, p95) = shuffled_chance(&noise, &y, 3, 5, 1.0, 100, 2);
        assert!((0.2..0.5).contains(&mean), "shuffled mean {mean}");
        assert!(acc < p95 + 0.15, "noise scored {acc}, shuffled p95 {p95}");
        // Identical features for every sample: nothing to learn.
        let same = vec![vec![1.0, 2.0]; 30];
        assert!(cv_accuracy(&same, &y, 3, &folds, 1e-3) <= 0.34);
    }

    #[test]
    fn motion_stats_measure_a_known_slide_and_turn() {
        use robopack_model::data::{EpisodeData, StepData};
        use robopack_model::dynamics::SceneLayout;
        // A square of 4 points that moves 2 mm along x and turns 1 degree per step, pushed by a
        // tool that moves 4 mm per step; at step 2 the tool jumps 5 cm (a join between pushes).
        let layout = SceneLayout { objects: 1, tools: 1, points: 4 };
        let corners = [[0.01f64, 0.01], [-0.01, 0.01], [-0.01, -0.01], [0.01, -0.01]];
        let step = |s: usize| {
            let (a, x) = ((s as f64).to_radians(), 0.3 + 0.002 * s as f64);
            let objects = corners.iter().map(|c| [(x + a.cos() * c[0] - a.sin() * c[1]) as f32, (a.sin() * c[0] + a.cos() * c[1]) as f32, 0.02]).collect();
            let tool_x = 0.2 + 0.004 * s as f32 + if s >= 2 { 0.05 } else { 0.0 };
            StepData { stamp_ns: s as i64, objects, tools: vec![[tool_x, 0.0, 0.02]; 4], codes: vec![[0.0; 5]; 4], held: None }
        };
        let ep = EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..=4).map(step).collect() };
        let rows = motion_stats(&ep, 4);
        assert_eq!(rows.len(), 5);
        assert!(rows[0].iter().all(|v| *v == 0.0));
        let last = &rows[4];
        assert!((last[0] - 8.0).abs() < 1e-3, "travel {}", last[0]);
        assert!((last[1] - 4.0).abs() < 1e-3, "turn {}", last[1]);
        // 3 of the 4 tool steps count (4 mm each); the jump does not.
        assert!((last[2] - 12.0).abs() < 1e-3, "tool travel {}", last[2]);
        assert!((last[3] - 8.0 / 13.0).abs() < 1e-4 && (last[4] - 4.0 / 9.0).abs() < 1e-4, "ratios {} {}", last[3], last[4]);
    }
    #[test]
    fn the_first_motion_is_the_first_step_an_object_has_moved_a_millimetre() {
        use robopack_model::data::{EpisodeData, StepData};
        use robopack_model::dynamics::SceneLayout;
        // Two objects of 2 points; object 1 creeps 0.1 mm a step, object 0 is pushed 2 mm at
        // step 3 (its centroid: both points move).
        let layout = SceneLayout { objects: 2, tools: 1, points: 2 };
        let step = |s: usize| {
            let push = if s >= 3 { 0.002 } else { 0.0 };
            let creep = 0.0001 * s as f32;
            StepData { stamp_ns: s as i64, objects: vec![[0.1 + push, 0.0, 0.02], [0.2 + push, 0.0, 0.02], [0.5, creep, 0.02], [0.6, creep, 0.02]], tools: vec![[0.0; 3]; 2], codes: vec![[0.0; 5]; 2], held: None }
        };
        let ep = EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..=5).map(step).collect() };
        assert_eq!(first_motion_step(&ep, 5), Some(3));
        assert_eq!(first_motion_step(&ep, 2), None, "creeping 0.2 mm is not a contact");
    }

    #[test]
    fn force_stats_are_running_means_magnitudes_and_peaks_per_bubble() {
        // Two bubbles; bubble 0 pushes fx = +2 then -4, bubble 1 reads flow 1 then 3.
        let forces = vec![vec![[0.0; 3]; 2], vec![[2.0, 0.0, 0.0], [0.0, 0.0, 1.0]], vec![[-4.0, 0.0, 0.0], [0.0, 0.0, 3.0]]];
        let rows = force_stats_of(&forces, 2);
        assert_eq!((rows.len(), rows[2].len()), (3, 18));
        assert!(rows[0].iter().all(|v| *v == 0.0));
        // Means (6), mean magnitudes (6), peaks (6), bubble-major within each.
        assert_eq!((rows[2][0], rows[2][6], rows[2][12]), (-1.0, 3.0, 4.0));
        assert_eq!((rows[2][5], rows[2][11], rows[2][17]), (2.0, 2.0, 3.0));
        assert_eq!(rows[1][0], 2.0);
    }

    #[test]
    fn touch_stats_pool_both_bubbles_or_keep_them_apart() {
        use robopack_model::data::{EpisodeData, StepData};
        use robopack_model::dynamics::SceneLayout;
        // Two bubbles of 2 points: bubble 0 presses +1 (code 0) at step 1 and +3 at step 2,
        // bubble 1 presses -1 at both steps.
        let layout = SceneLayout { objects: 1, tools: 2, points: 2 };
        let step = |s: usize| {
            let (a, b) = ([1.0f32, 3.0][s.saturating_sub(1).min(1)], -1.0f32);
            let codes = vec![[a, 0.0, 0.0, 0.0, 0.0], [a, 0.0, 0.0, 0.0, 0.0], [b, 0.0, 0.0, 0.0, 0.0], [b, 0.0, 0.0, 0.0, 0.0]];
            StepData { stamp_ns: s as i64, objects: vec![[0.0; 3]; 2], tools: vec![[0.0; 3]; 4], codes: if s == 0 { vec![[0.0; 5]; 4] } else { codes }, held: None }
        };
        let ep = EpisodeData { name: "e".into(), scenario: "box_1".into(), layout, steps: (0..=2).map(step).collect() };
        let pooled = touch_stats_of(&ep, 2, 1);
        let apart = touch_stats_of(&ep, 2, 2);
        assert_eq!((pooled.len(), pooled[2].len(), apart[2].len()), (3, 15, 30));
        assert!(pooled[0].iter().chain(&apart[0]).all(|v| *v == 0.0));
        // Pooled at step 2: mean code (0 + 1) / 2 = 0.5, mean magnitude (1 + 2) / 2 = 1.5, peak 3.
        assert_eq!((pooled[2][0], pooled[2][5], pooled[2][10]), (0.5, 1.5, 3.0));
        // Apart: bubble 0 mean 2, magnitude 2, peak 3; bubble 1 mean -1, magnitude 1, peak 1.
        assert_eq!((apart[2][0], apart[2][5], apart[2][10]), (2.0, 2.0, 3.0));
        assert_eq!((apart[2][15], apart[2][20], apart[2][25]), (-1.0, 1.0, 1.0));
    }
}
