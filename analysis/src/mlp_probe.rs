//! A small nonlinear probe: a cross-validated multilayer perceptron classifier, for features whose
//! relation to the label is not linear (what a push makes the grip feel depends on the box *and*
//! on where and at what angle the push met it, and not additively: the sideways force a push
//! raises is zero at the face's centre line and changes sign across it).
//!
//! Deterministic: the initial weights come from a seeded generator of our own, not libtorch's
//! process-wide one, and training is full-batch.

use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

use robopack_model::rng::{mix_seed, Rng};

/// The probe's shape and training: two tanh hidden layers, full-batch Adam with L2 weight decay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlpProbe {
    pub hidden: i64,
    pub iterations: usize,
    pub lr: f64,
    pub weight_decay: f64,
}

impl Default for MlpProbe {
    fn default() -> Self {
        MlpProbe { hidden: 64, iterations: 600, lr: 1e-2, weight_decay: 1e-3 }
    }
}

/// Uniform in [-1, 1).
fn unit(rng: &mut Rng) -> f32 {
    ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) as f32
}

impl MlpProbe {
    /// Fits on `train` rows and predicts the `test` rows' classes. Features are standardised by
    /// the training rows' mean and deviation.
    pub fn fit_predict(&self, x: &[Vec<f64>], y: &[usize], train: &[usize], test: &[usize], classes: usize, seed: u64) -> Vec<usize> {
        let d = x.first().map_or(0, |r| r.len());
        if train.is_empty() || test.is_empty() || d == 0 {
            return vec![0; test.len()];
        }
        let n = train.len() as f64;
        let mean: Vec<f64> = (0..d).map(|k| train.iter().map(|&i| x[i][k]).sum::<f64>() / n).collect();
        let sd: Vec<f64> = (0..d).map(|k| (train.iter().map(|&i| (x[i][k] - mean[k]).powi(2)).sum::<f64>() / n).sqrt().max(1e-12)).collect();
        let rows = |idx: &[usize]| {
            let flat: Vec<f32> = idx.iter().flat_map(|&i| (0..d).map(|k| ((x[i][k] - mean[k]) / sd[k]) as f32).collect::<Vec<_>>()).collect();
            Tensor::from_slice(&flat).view([idx.len() as i64, d as i64])
        };
        let (xt, xe) = (rows(train), rows(test));
        let yt = Tensor::from_slice(&train.iter().map(|&i| y[i] as i64).collect::<Vec<_>>());

        let vs = nn::VarStore::new(Device::Cpu);
        let root = vs.root();
        let mut rng = Rng::new(mix_seed(seed));
        let mut layer = |name: &str, fan_in: i64, fan_out: i64| {
            // Glorot-uniform weights, zero biases.
            let bound = (6.0 / (fan_in + fan_out) as f32).sqrt();
            let w: Vec<f32> = (0..fan_in * fan_out).map(|_| unit(&mut rng) * bound).collect();
            let w = root.var_copy(&format!("{name}_weight"), &Tensor::from_slice(&w).view([fan_in, fan_out]));
            let b = root.var_copy(&format!("{name}_bias"), &Tensor::zeros([fan_out], (Kind::Float, Device::Cpu)));
            (w, b)
        };
        let h = self.hidden;
        let l1 = layer("l1", d as i64, h);
        let l2 = layer("l2", h, h);
        let l3 = layer("l3", h, classes as i64);
        let forward = |x: &Tensor| (x.matmul(&l1.0) + &l1.1).tanh().matmul(&l2.0).g_add(&l2.1).tanh().matmul(&l3.0) + &l3.1;
        let Ok(mut opt) = (nn::Adam { wd: self.weight_decay, ..Default::default() }).build(&vs, self.lr) else {
            return vec![0; test.len()];
        };
        for _ in 0..self.iterations {
            let loss = forward(&xt).cross_entropy_for_logits(&yt);
            opt.backward_step(&loss);
        }
        let pred = tch::no_grad(|| forward(&xe).argmax(1, false));
        Vec::<i64>::try_from(&pred).unwrap_or_default().into_iter().map(|c| c as usize).collect()
    }

    /// Cross-validated accuracy: each fold (`folds[i]` is row `i`'s) predicted by the probe fitted
    /// on the others.
    ///
    /// Runs libtorch on one thread (and restores its setting after): the probe is thousands of
    /// tiny operations, and a thread pool's hand-offs cost more than they save, badly so on a
    /// busy machine (two OpenMP threads each waiting for a core the other holds).
    pub fn cv_accuracy(&self, x: &[Vec<f64>], y: &[usize], classes: usize, folds: &[usize], seed: u64) -> f64 {
        let threads = tch::get_num_threads();
        tch::set_num_threads(1);
        let acc = self.cv_accuracy_here(x, y, classes, folds, seed);
        tch::set_num_threads(threads);
        acc
    }

    fn cv_accuracy_here(&self, x: &[Vec<f64>], y: &[usize], classes: usize, folds: &[usize], seed: u64) -> f64 {
        let k = folds.iter().copied().max().map_or(0, |m| m + 1);
        let mut correct = 0;
        for fold in 0..k {
            let train: Vec<usize> = (0..x.len()).filter(|&i| folds[i] != fold).collect();
            let test: Vec<usize> = (0..x.len()).filter(|&i| folds[i] == fold).collect();
            let pred = self.fit_predict(x, y, &train, &test, classes, seed.wrapping_add(fold as u64));
            correct += test.iter().zip(&pred).filter(|(&i, &p)| y[i] == p).count();
        }
        correct as f64 / x.len().max(1) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mlp_probe_learns_a_label_no_linear_probe_can_and_not_shuffled_ones() {
        // Two classes on an XOR of the features' signs: no linear boundary separates them.
        let mut rng = Rng::new(3);
        let x: Vec<Vec<f64>> = (0..200).map(|_| vec![unit(&mut rng) as f64, unit(&mut rng) as f64]).collect();
        let y: Vec<usize> = x.iter().map(|r| usize::from((r[0] > 0.0) != (r[1] > 0.0))).collect();
        let folds: Vec<usize> = (0..x.len()).map(|i| i % 5).collect();
        let probe = MlpProbe::default();
        let acc = probe.cv_accuracy(&x, &y, 2, &folds, 1);
        assert!(acc > 0.9, "{acc}");
        let linear = crate::probe::cv_accuracy(&x, &y, 2, &folds, 1e-3);
        assert!(linear < 0.7, "a linear probe cannot: {linear}");
        assert_eq!(probe.cv_accuracy(&x, &y, 2, &folds, 1), acc, "deterministic");
        let mut shuffled = y.clone();
        Rng::new(9).shuffle(&mut shuffled);
        let chance = probe.cv_accuracy(&x, &shuffled, 2, &folds, 1);
        assert!(chance < 0.65, "shuffled labels: {chance}");
    }
}
