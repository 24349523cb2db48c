//! `robopack eval-latents --ckpt STEM --bags DIR... -o DIR`: what the physics vectors know (paper
//! figure 7). The estimator runs along each held-out episode from its first observed particles,
//! with touch only, recording `xi_t`; at every `--every`-th step a linear classifier of the
//! scenario (box type) is fitted on `xi_t` and scored by leave-one-episode-out cross-validation.
//! Writes the accuracy-vs-steps curve and 2-D PCA scatter plots of `xi_t` at a few steps as PNG,
//! and the accuracies as CSV.
//!
//! The classifier is linear discriminant analysis (class means and a pooled, ridge-regularised
//! covariance) on features standardised with the training fold's statistics: linear, closed-form
//! and seeded by nothing.

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{DMatrix, SymmetricEigen};
use robopack_model::dynamics::{sample_physics0, TouchStep};
use robopack_model::training;
use tch::{Device, Tensor};

use crate::dynamics_data::{load_episodes, ParticleSource};
use crate::plot::{line_plot_png, scatter_png, Series};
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
}

pub struct LatentReport {
    /// (step, accuracy).
    pub accuracy: Vec<(usize, f64)>,
    pub chance: f64,
    pub classes: Vec<String>,
    pub episodes: usize,
    pub files: Vec<PathBuf>,
}

/// Leave-one-out accuracy of linear discriminant analysis (class means, a pooled covariance
/// with `ridge` added to its diagonal, on features standardised with the training fold).
pub fn loo_accuracy(x: &[Vec<f64>], y: &[usize], classes: usize, ridge: f64) -> f64 {
    let n = x.len();
    let d = x.first().map_or(0, |r| r.len());
    let mut correct = 0;
    for held in 0..n {
        let train: Vec<usize> = (0..n).filter(|&i| i != held).collect();
        let mean: Vec<f64> = (0..d).map(|k| train.iter().map(|&i| x[i][k]).sum::<f64>() / train.len() as f64).collect();
        let std: Vec<f64> = (0..d)
            .map(|k| (train.iter().map(|&i| (x[i][k] - mean[k]).powi(2)).sum::<f64>() / train.len() as f64).sqrt().max(1e-9))
            .collect();
        let feat = |i: usize| nalgebra::DVector::from_fn(d, |k, _| (x[i][k] - mean[k]) / std[k]);
        let mut centroids = vec![nalgebra::DVector::zeros(d); classes];
        let mut counts = vec![0usize; classes];
        for &i in &train {
            centroids[y[i]] += feat(i);
            counts[y[i]] += 1;
        }
        for c in 0..classes {
            if counts[c] > 0 {
                centroids[c] /= counts[c] as f64;
            }
        }
        let mut cov = DMatrix::<f64>::identity(d, d) * ridge;
        for &i in &train {
            let r = feat(i) - &centroids[y[i]];
            cov += &r * r.transpose() / train.len() as f64;
        }
        let Some(inv) = cov.try_inverse() else { continue };
        let f = feat(held);
        let score = |c: usize| {
            if counts[c] == 0 {
                return f64::NEG_INFINITY;
            }
            let w = &inv * &centroids[c];
            f.dot(&w) - 0.5 * centroids[c].dot(&w) + (counts[c] as f64 / train.len() as f64).ln()
        };
        let guess = (0..classes).max_by(|&i, &j| score(i).total_cmp(&score(j))).unwrap_or(0);
        if guess == y[held] {
            correct += 1;
        }
    }
    correct as f64 / n.max(1) as f64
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

pub fn evaluate(args: &LatentArgs) -> Result<LatentReport, CliError> {
    tch::set_num_threads(args.threads);
    let (model, meta) = training::load(&args.checkpoint, Device::Cpu).map_err(|e| CliError::Usage(format!("--ckpt: {e}")))?;
    let episodes = load_episodes(&args.bags, std::path::Path::new(&meta.tactile_checkpoint), args.source, "eval-latents")?;
    let long: Vec<_> = episodes.iter().filter(|e| e.steps.len() > args.steps).collect();
    if long.len() < 4 {
        return Err(CliError::Usage(format!("{} episodes are longer than --steps {}; need at least 4", long.len(), args.steps)));
    }
    let classes: Vec<String> = long.iter().map(|e| e.scenario.clone()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
    let labels: Vec<usize> = long.iter().map(|e| classes.iter().position(|c| *c == e.scenario).unwrap_or(0)).collect();
    // xi_t per episode, t = 0..=steps.
    let mut latents: Vec<Vec<Vec<f64>>> = Vec::new();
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
        tch::no_grad(|| {
            for s in 1..=args.steps {
                let (tp, tn) = (to(&ep.steps[s - 1].tools, l.tool_nodes()), to(&ep.steps[s].tools, l.tool_nodes()));
                let (cp, cn) = (codes(s - 1), codes(s));
                state = model.estimator.step(&state, &TouchStep { tools_prev: &tp, tools_now: &tn, codes_prev: &cp, codes_now: &cn });
                xs.push(Vec::<f64>::try_from(state.physics.reshape([-1]).to_kind(tch::Kind::Double)).unwrap_or_default());
            }
        });
        latents.push(xs);
    }
    eprintln!();
    std::fs::create_dir_all(&args.output).map_err(|e| CliError::Usage(format!("{}: {e}", args.output.display())))?;
    let mut accuracy = Vec::new();
    let mut t = 0;
    while t <= args.steps {
        let x: Vec<Vec<f64>> = latents.iter().map(|e| e[t].clone()).collect();
        accuracy.push((t, loo_accuracy(&x, &labels, classes.len(), 1.0)));
        t += args.every.max(1);
    }
    let chance = {
        let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
        for &y in &labels {
            *counts.entry(y).or_default() += 1;
        }
        counts.values().copied().max().unwrap_or(0) as f64 / labels.len() as f64
    };
    let mut files = Vec::new();
    let curve = args.output.join("latent_probe_accuracy.png");
    let acc: Vec<f64> = accuracy.iter().map(|a| a.1).collect();
    line_plot_png(&curve, &[Series { values: &acc, colour: [30, 90, 200] }], 0.0, 1.0, Some(chance), 640, 400).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", curve.display())))?;
    files.push(curve);
    let csv = args.output.join("latent_probe_accuracy.csv");
    let text: String = std::iter::once("step,accuracy\n".to_string()).chain(accuracy.iter().map(|(s, a)| format!("{s},{a:.4}\n"))).collect();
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
        scatter_png(&path, &pts, &colours, 400, 400).map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", path.display())))?;
        files.push(path);
    }
    Ok(LatentReport { accuracy, chance, classes, episodes: long.len(), files })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probe_separates_separable_classes_and_not_noise() {
        // Three classes at distinct means in 2-D, five samples each: leave-one-out gets them all.
        let mut x = Vec::new();
        let mut y = Vec::new();
        for c in 0..3usize {
            for k in 0..5 {
                x.push(vec![c as f64 * 3.0 + 0.1 * k as f64, -(c as f64) + 0.05 * k as f64]);
                y.push(c);
            }
        }
        assert_eq!(loo_accuracy(&x, &y, 3, 1e-3), 1.0);
        // Identical features for every sample: nothing to learn, accuracy at most chance-like.
        let same = vec![vec![1.0, 2.0]; 15];
        assert!(loo_accuracy(&same, &y, 3, 1e-3) <= 0.34);
    }
}
