//! Adam with per-parameter learning rates and a reduce-on-plateau schedule (appendix F).

use crate::config::PlateauConfig;

pub const N: usize = 9;

pub struct Adam {
    pub lr: [f64; N],
    beta1: f64,
    beta2: f64,
    eps: f64,
    m: [f64; N],
    v: [f64; N],
    t: i32,
}

impl Adam {
    pub fn new(lr: [f64; N], beta1: f64, beta2: f64, eps: f64) -> Self {
        Adam { lr, beta1, beta2, eps, m: [0.0; N], v: [0.0; N], t: 0 }
    }

    /// One step of Adam (Kingma & Ba, with bias correction, as torch.optim.Adam).
    pub fn step(&mut self, x: &mut [f64; N], g: &[f64; N]) {
        self.t += 1;
        let (c1, c2) = (1.0 - self.beta1.powi(self.t), 1.0 - self.beta2.powi(self.t));
        for i in 0..N {
            self.m[i] = self.beta1 * self.m[i] + (1.0 - self.beta1) * g[i];
            self.v[i] = self.beta2 * self.v[i] + (1.0 - self.beta2) * g[i] * g[i];
            x[i] -= self.lr[i] * (self.m[i] / c1) / ((self.v[i] / c2).sqrt() + self.eps);
        }
    }
}

/// ReduceLROnPlateau(mode = min, threshold_mode = rel, cooldown = 0).
pub struct Plateau {
    cfg: PlateauConfig,
    best: f64,
    bad: usize,
}

impl Plateau {
    pub fn new(cfg: PlateauConfig) -> Self {
        Plateau { cfg, best: f64::INFINITY, bad: 0 }
    }

    /// Records a loss; reduces `adam`'s learning rates after `patience` steps without improvement.
    pub fn observe(&mut self, loss: f64, adam: &mut Adam) {
        if loss < self.best * (1.0 - self.cfg.threshold) {
            self.best = loss;
            self.bad = 0;
            return;
        }
        self.bad += 1;
        if self.bad > self.cfg.patience {
            for lr in adam.lr.iter_mut() {
                *lr = (*lr * self.cfg.factor).max(self.cfg.min_lr);
            }
            self.bad = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_first_step_moves_by_the_learning_rate() {
        // With bias correction, m/c1 = g and v/c2 = g^2 at t = 1, so the step is lr * g/|g|.
        let mut a = Adam::new([0.5; N], 0.9, 0.999, 0.0);
        let mut x = [0.0; N];
        let mut g = [0.0; N];
        g[0] = 3.0;
        g[1] = -0.01;
        a.step(&mut x, &g);
        assert!((x[0] + 0.5).abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn plateau_reduces_after_patience_steps() {
        // patience 10: the 11th step without improvement divides the rates by 10.
        let mut a = Adam::new([0.04; N], 0.9, 0.999, 1e-8);
        let mut p = Plateau::new(PlateauConfig::default());
        p.observe(1.0, &mut a);
        for _ in 0..10 {
            p.observe(1.0, &mut a);
        }
        assert_eq!(a.lr[0], 0.04);
        p.observe(1.0, &mut a);
        assert!((a.lr[0] - 0.004).abs() < 1e-15);
    }
}
