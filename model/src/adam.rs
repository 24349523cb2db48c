//! Adam whose moments can be saved and restored, so `robopack train --resume` continues the
//! optimisation where it stopped (tch's `nn::Optimizer` keeps its state inside libtorch, with no
//! way to read it out). The update is PyTorch's Adam without weight decay or AMSGrad, the setting
//! the training uses: `m <- b1 m + (1 - b1) g`, `v <- b2 v + (1 - b2) g^2`, then
//! `w <- w - lr / (1 - b1^t) * m / (sqrt(v / (1 - b2^t)) + eps)`, with b1 0.9, b2 0.999,
//! eps 1e-8 (tch's and PyTorch's defaults); a test checks it against tch's `nn::Adam`.
//!
//! The state file (`STEM.adam.safetensors`) holds `m.NAME` and `v.NAME` for every trainable
//! variable of the store, by its VarStore name, and `step` (the number of updates so far).

use std::path::Path;

use tch::{nn, Kind, Tensor};

use crate::ModelError;

pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    eps: f64,
    step: i64,
    /// (name, variable, first moment, second moment), sorted by name.
    slots: Vec<(String, Tensor, Tensor, Tensor)>,
}

impl Adam {
    /// Fresh moments (zero) over every trainable variable of `vs`.
    pub fn new(vs: &nn::VarStore, lr: f64) -> Adam {
        let mut named: Vec<(String, Tensor)> = vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        let slots = named
            .into_iter()
            .map(|(name, var)| {
                let m = tch::no_grad(|| var.zeros_like());
                let v = tch::no_grad(|| var.zeros_like());
                (name, var, m, v)
            })
            .collect();
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, step: 0, slots }
    }

    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// Updates done so far.
    pub fn steps(&self) -> i64 {
        self.step
    }

    /// Clears the gradients, back-propagates `loss` and updates every variable that got a
    /// gradient.
    pub fn backward_step(&mut self, loss: &Tensor) {
        for (_, var, _, _) in self.slots.iter_mut() {
            var.zero_grad();
        }
        loss.backward();
        self.step += 1;
        let bias1 = 1.0 - self.beta1.powi(self.step as i32);
        let bias2 = 1.0 - self.beta2.powi(self.step as i32);
        let (b1, b2, eps, lr) = (self.beta1, self.beta2, self.eps, self.lr);
        tch::no_grad(|| {
            for (_, var, m, v) in self.slots.iter_mut() {
                let g = var.grad();
                if !g.defined() {
                    continue;
                }
                let new_m = &*m * b1 + &g * (1.0 - b1);
                let new_v = &*v * b2 + g.square() * (1.0 - b2);
                m.copy_(&new_m);
                v.copy_(&new_v);
                let update = &new_m / ((new_v / bias2).sqrt() + eps) * (lr / bias1);
                let _ = var.g_sub_(&update);
            }
        });
    }

    /// Writes the moments and the step count to `path` (safetensors).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        let mut tensors: Vec<(String, Tensor)> = Vec::with_capacity(2 * self.slots.len() + 1);
        tensors.push(("step".into(), Tensor::from_slice(&[self.step])));
        for (name, _, m, v) in &self.slots {
            tensors.push((format!("m.{name}"), m.shallow_clone()));
            tensors.push((format!("v.{name}"), v.shallow_clone()));
        }
        Tensor::write_safetensors(&tensors, path).map_err(|e| ModelError::Config(format!("{}: {e}", path.display())))
    }

    /// Restores moments and step count written by [`Adam::save`] for the same variables; a file
    /// that lacks a variable or has another shape is an error naming it.
    pub fn load(&mut self, path: &Path) -> Result<(), ModelError> {
        let err = |what: String| ModelError::Config(format!("{}: {what}", path.display()));
        let read: std::collections::HashMap<String, Tensor> = Tensor::read_safetensors(path).map_err(|e| err(e.to_string()))?.into_iter().collect();
        let step = read.get("step").ok_or_else(|| err("no 'step' entry".into()))?;
        let step = step.to_kind(Kind::Int64).reshape([-1]).int64_value(&[0]);
        let mut restored = Vec::with_capacity(self.slots.len());
        for (name, var, _, _) in &self.slots {
            let mut pair = Vec::with_capacity(2);
            for key in [format!("m.{name}"), format!("v.{name}")] {
                let t = read.get(&key).ok_or_else(|| err(format!("no moment '{key}' (another model?)")))?;
                if t.size() != var.size() {
                    return Err(err(format!("'{key}' has shape {:?}, the variable {:?}", t.size(), var.size())));
                }
                pair.push(t.to_kind(var.kind()).to_device(var.device()));
            }
            restored.push(pair);
        }
        if read.len() != 1 + 2 * self.slots.len() {
            return Err(err(format!("{} entries for {} variables (another model?)", read.len(), self.slots.len())));
        }
        tch::no_grad(|| {
            for ((_, _, m, v), pair) in self.slots.iter_mut().zip(restored) {
                m.copy_(&pair[0]);
                v.copy_(&pair[1]);
            }
        });
        self.step = step;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::nn::{Module, OptimizerConfig};
    use tch::Device;

    fn net(vs: &nn::VarStore) -> impl Module {
        nn::seq().add(nn::linear(vs.root() / "a", 4, 8, Default::default())).add_fn(|x| x.tanh()).add(nn::linear(vs.root() / "b", 8, 2, Default::default()))
    }

    fn loss(m: &impl Module, i: i64) -> Tensor {
        let x = Tensor::arange(12, (Kind::Float, Device::Cpu)).view([3, 4]) * (0.1 * (i + 1) as f64);
        (m.forward(&x) - 1.0).square().mean(Kind::Float)
    }

    fn weights(vs: &nn::VarStore) -> Vec<(String, Tensor)> {
        let mut v: Vec<_> = vs.variables().into_iter().collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    }

    #[test]
    fn it_takes_the_same_steps_as_tch_adam() {
        let _rng = crate::seeded_torch(41);
        let (vs_a, mut vs_b) = (nn::VarStore::new(Device::Cpu), nn::VarStore::new(Device::Cpu));
        let (net_a, net_b) = (net(&vs_a), net(&vs_b));
        vs_b.copy(&vs_a).unwrap();
        let before = tch::no_grad(|| loss(&net_a, 0)).double_value(&[]);
        let mut ours = Adam::new(&vs_a, 0.01);
        let mut theirs = nn::Adam::default().build(&vs_b, 0.01).unwrap();
        for i in 0..30 {
            if i == 20 {
                ours.set_lr(0.003);
                theirs.set_lr(0.003);
            }
            ours.backward_step(&loss(&net_a, i));
            theirs.backward_step(&loss(&net_b, i));
        }
        let moved = weights(&vs_a).iter().zip(weights(&vs_b)).map(|((_, a), (_, b))| (a - b).abs().max().double_value(&[])).fold(0.0, f64::max);
        assert!(moved < 1e-6, "ours and tch's Adam differ by {moved}");
        let after = tch::no_grad(|| loss(&net_a, 0)).double_value(&[]);
        assert!(after < 0.5 * before, "the loss went from {before} to {after}");
        assert_eq!(ours.steps(), 30);
    }

    #[test]
    fn a_saved_and_restored_run_continues_as_if_never_stopped() {
        let _rng = crate::seeded_torch(42);
        let dir = std::env::temp_dir().join(format!("robopack_adam_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (vs_a, mut vs_b) = (nn::VarStore::new(Device::Cpu), nn::VarStore::new(Device::Cpu));
        let (net_a, net_b) = (net(&vs_a), net(&vs_b));
        vs_b.copy(&vs_a).unwrap();
        // A: 10 steps straight. B: 5 steps, save, a fresh optimiser loads it, 5 more.
        let mut a = Adam::new(&vs_a, 0.02);
        for i in 0..10 {
            a.backward_step(&loss(&net_a, i));
        }
        let mut b = Adam::new(&vs_b, 0.02);
        for i in 0..5 {
            b.backward_step(&loss(&net_b, i));
        }
        let path = dir.join("opt.adam.safetensors");
        b.save(&path).unwrap();
        let mut b2 = Adam::new(&vs_b, 0.02);
        b2.load(&path).unwrap();
        assert_eq!(b2.steps(), 5);
        for i in 5..10 {
            b2.backward_step(&loss(&net_b, i));
        }
        let diff = weights(&vs_a).iter().zip(weights(&vs_b)).map(|((_, x), (_, y))| (x - y).abs().max().double_value(&[])).fold(0.0, f64::max);
        assert!(diff < 1e-7, "resumed run differs by {diff}");
        // Fresh moments instead would not continue the same way.
        let mut c = Adam::new(&vs_b, 0.02);
        c.backward_step(&loss(&net_b, 10));
        a.backward_step(&loss(&net_a, 10));
        let apart = weights(&vs_a).iter().zip(weights(&vs_b)).map(|((_, x), (_, y))| (x - y).abs().max().double_value(&[])).fold(0.0, f64::max);
        assert!(apart > 1e-4, "a fresh optimiser's first step is not the continued one ({apart})");
        // Another model's state is refused, naming what is missing.
        let vs_c = nn::VarStore::new(Device::Cpu);
        let _other = nn::linear(vs_c.root() / "z", 4, 1, Default::default());
        let err = Adam::new(&vs_c, 0.02).load(&path).unwrap_err().to_string();
        assert!(err.contains("m.z."), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
