//! The linear probe of a label from features: linear discriminant analysis scored by stratified
//! k-fold cross-validation, and its chance level measured with shuffled labels instead of assumed.
//!
//! The classifier is linear discriminant analysis (class means and a pooled, ridge-regularised
//! covariance) on features standardised with the training folds' statistics: linear and
//! closed-form. Cross-validation is k-fold, not leave-one-out: leaving one sample out sits below
//! chance on uninformative features with few samples per class, since removing a sample pulls its
//! class mean away from it.

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};
use robopack_model::rng::{mix_seed, Rng};

/// Linear discriminant analysis fitted on some rows: class means and a pooled covariance with
/// `ridge` on its diagonal, on features standardised with those rows' mean and deviation.
struct Lda {
    mean: Vec<f64>,
    std: Vec<f64>,
    /// Per class: `inv * centroid`, `-centroid . inv * centroid / 2 + ln prior`; `None` for a class
    /// absent from the rows.
    classes: Vec<Option<(DVector<f64>, f64)>>,
}

impl Lda {
    fn fit(x: &[Vec<f64>], y: &[usize], rows: &[usize], classes: usize, ridge: f64) -> Option<Lda> {
        let d = x.first().map_or(0, |r| r.len());
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..d).map(|k| rows.iter().map(|&i| x[i][k]).sum::<f64>() / n).collect();
        let std: Vec<f64> = (0..d).map(|k| (rows.iter().map(|&i| (x[i][k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt().max(1e-9)).collect();
        let feat = |i: usize| DVector::from_fn(d, |k, _| (x[i][k] - mean[k]) / std[k]);
        let mut centroids = vec![DVector::zeros(d); classes];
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
        let f = DVector::from_fn(row.len(), |k, _| (row[k] - self.mean[k]) / self.std[k]);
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
    let mut rng = Rng::new(mix_seed(seed));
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
}
