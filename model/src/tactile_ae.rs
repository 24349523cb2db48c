//! The tactile autoencoder (paper appendix A.1): each bubble point's 5-D signal
//! `<q_x, q_y, Q_x, Q_y, |Q|>` (normalised) goes through a 2-layer MLP encoder (hidden 32) to a
//! 5-D code, and a 2-layer MLP decoder reconstructs it; trained with MSE, Adam 5e-4, batch 32.
//! The paper uses ReLU, the authors' code tanh: the activation is a config option.
//!
//! Checkpoints are two files: `<stem>.safetensors` (tch VarStore; keys `encoder.l0.weight`, ...)
//! and `<stem>.json` ([`TactileCheckpointMeta`]: config, input normalisation, training record).
//! Loading builds the model from the JSON's config, so a tensor whose shape disagrees with it is
//! an error naming the file and the tensor.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module, OptimizerConfig};
use tch::{Device, Kind, Tensor};

use crate::mlp::{Activation, Mlp, MlpConfig};
use crate::rng::Rng;
use crate::ModelError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TactileAeConfig {
    pub input_dim: i64,
    pub hidden_dim: i64,
    pub latent_dim: i64,
    pub activation: Activation,
    pub learning_rate: f64,
    pub batch_size: i64,
}

impl Default for TactileAeConfig {
    /// The paper's setting.
    fn default() -> Self {
        TactileAeConfig { input_dim: 5, hidden_dim: 32, latent_dim: 5, activation: Activation::Relu, learning_rate: 5e-4, batch_size: 32 }
    }
}

/// `[N, input_dim] -> [N, latent_dim] -> [N, input_dim]`.
#[derive(Debug)]
pub struct TactileAutoencoder {
    encoder: Mlp,
    decoder: Mlp,
}

impl TactileAutoencoder {
    pub fn new(p: &nn::Path, cfg: &TactileAeConfig) -> Result<Self, ModelError> {
        let mlp = |i, o| MlpConfig { input_dim: i, hidden_dim: cfg.hidden_dim, output_dim: o, layers: 2, activation: cfg.activation };
        Ok(TactileAutoencoder {
            encoder: Mlp::new(&(p / "encoder"), &mlp(cfg.input_dim, cfg.latent_dim))?,
            decoder: Mlp::new(&(p / "decoder"), &mlp(cfg.latent_dim, cfg.input_dim))?,
        })
    }

    /// `[N, 5] -> [N, latent]`.
    pub fn encode(&self, x: &Tensor) -> Tensor {
        self.encoder.forward(x)
    }

    pub fn decode(&self, z: &Tensor) -> Tensor {
        self.decoder.forward(z)
    }

    pub fn reconstruct(&self, x: &Tensor) -> Tensor {
        self.decode(&self.encode(x))
    }
}

/// What is stored next to the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TactileCheckpointMeta {
    pub config: TactileAeConfig,
    /// Input normalisation (per component): `clip((x - mean) / scale, +-2) / 2`.
    pub norm_mean: Vec<f32>,
    pub norm_scale: Vec<f32>,
    /// Training record: epochs run and the last losses.
    pub epochs: usize,
    pub train_mse: f64,
    pub validation_mse: Option<f64>,
}

fn paths(stem: &Path) -> (PathBuf, PathBuf) {
    (stem.with_extension("safetensors"), stem.with_extension("json"))
}

/// Saves weights and metadata under `stem` (`stem.safetensors`, `stem.json`).
pub fn save(vs: &nn::VarStore, meta: &TactileCheckpointMeta, stem: &Path) -> Result<(), ModelError> {
    let (w, m) = paths(stem);
    vs.save(&w)?;
    let json = serde_json::to_string_pretty(meta).map_err(|e| ModelError::Config(e.to_string()))?;
    std::fs::write(&m, json).map_err(|e| ModelError::Config(format!("{}: {e}", m.display())))?;
    Ok(())
}

/// Loads a checkpoint saved with [`save`].
pub fn load(stem: &Path, device: Device) -> Result<(nn::VarStore, TactileAutoencoder, TactileCheckpointMeta), ModelError> {
    let (w, m) = paths(stem);
    let text = std::fs::read_to_string(&m).map_err(|e| ModelError::Config(format!("{}: {e}", m.display())))?;
    let meta: TactileCheckpointMeta = serde_json::from_str(&text).map_err(|e| ModelError::Config(format!("{}: {e}", m.display())))?;
    if meta.norm_mean.len() != meta.config.input_dim as usize || meta.norm_scale.len() != meta.config.input_dim as usize {
        return Err(ModelError::Config(format!("{}: normalisation has {} values for input_dim {}", m.display(), meta.norm_mean.len(), meta.config.input_dim)));
    }
    let mut vs = nn::VarStore::new(device);
    let model = TactileAutoencoder::new(&vs.root(), &meta.config)?;
    vs.load(&w).map_err(|e| ModelError::Config(format!("{} does not fit the config in {}: {e}", w.display(), m.display())))?;
    Ok((vs, model, meta))
}

/// Mean squared error of the reconstruction over `data` `[N, 5]`, without gradients.
pub fn reconstruction_mse(model: &TactileAutoencoder, data: &Tensor) -> f64 {
    tch::no_grad(|| model.reconstruct(data).mse_loss(data, tch::Reduction::Mean).double_value(&[]))
}

/// Trains for `epochs` passes over `data` `[N, input_dim]` in shuffled batches (the shuffle is
/// seeded by `seed` through a local generator, not the global one), calling `progress(epoch,
/// mean loss)` after each; returns the per-epoch mean training losses.
pub fn train(
    vs: &nn::VarStore,
    model: &TactileAutoencoder,
    cfg: &TactileAeConfig,
    data: &Tensor,
    epochs: usize,
    seed: u64,
    mut progress: impl FnMut(usize, f64),
) -> Result<Vec<f64>, ModelError> {
    let n = data.size()[0];
    if n == 0 {
        return Err(ModelError::Config("no training samples".into()));
    }
    let mut opt = nn::Adam::default().build(vs, cfg.learning_rate)?;
    let mut rng = Rng::from_state(seed ^ 0x2545_f491_4f6c_dd1d);
    let mut losses = Vec::with_capacity(epochs);
    for epoch in 0..epochs {
        let mut order: Vec<i64> = (0..n).collect();
        rng.shuffle(&mut order);
        let index = Tensor::from_slice(&order).to_device(data.device());
        let shuffled = data.index_select(0, &index);
        let (mut total, mut batches) = (0.0, 0);
        for start in (0..n).step_by(cfg.batch_size.max(1) as usize) {
            let len = cfg.batch_size.min(n - start);
            let x = shuffled.narrow(0, start, len);
            let loss = model.reconstruct(&x).mse_loss(&x, tch::Reduction::Mean);
            opt.backward_step(&loss);
            total += loss.double_value(&[]);
            batches += 1;
        }
        let mean = total / batches as f64;
        losses.push(mean);
        progress(epoch, mean);
    }
    Ok(losses)
}

/// Inference with a loaded checkpoint: raw signals in, codes out, normalised with the checkpoint's
/// statistics (`clip((x - mean) / scale, +-2) / 2`, the same formula training used).
pub struct TactileEncoder {
    _vs: nn::VarStore,
    model: TactileAutoencoder,
    meta: TactileCheckpointMeta,
    device: Device,
}

impl TactileEncoder {
    pub fn load(stem: &Path, device: Device) -> Result<TactileEncoder, ModelError> {
        let (vs, model, meta) = load(stem, device)?;
        if meta.config.input_dim != 5 {
            return Err(ModelError::Config(format!("{}: input_dim {} is not the 5-D tactile signal", stem.display(), meta.config.input_dim)));
        }
        Ok(TactileEncoder { _vs: vs, model, meta, device })
    }

    pub fn meta(&self) -> &TactileCheckpointMeta {
        &self.meta
    }

    pub fn latent_dim(&self) -> usize {
        self.meta.config.latent_dim as usize
    }

    /// The normalised model input for one raw signal.
    pub fn normalise(&self, x: &[f32; 5]) -> [f32; 5] {
        std::array::from_fn(|k| ((x[k] - self.meta.norm_mean[k]) / self.meta.norm_scale[k]).clamp(-2.0, 2.0) / 2.0)
    }

    /// Codes of raw signals `[N, 5]` as `N` rows of `latent_dim` values, in one batch, without
    /// gradients.
    pub fn encode(&self, raw: &[[f32; 5]]) -> Vec<Vec<f32>> {
        if raw.is_empty() {
            return Vec::new();
        }
        let rows: Vec<[f32; 5]> = raw.iter().map(|x| self.normalise(x)).collect();
        let z = tch::no_grad(|| self.model.encode(&to_tensor(&rows, self.device))).to_device(Device::Cpu).contiguous();
        let d = self.latent_dim();
        let flat = Vec::<f32>::try_from(z.view([-1])).unwrap_or_default();
        flat.chunks(d).map(|c| c.to_vec()).collect()
    }
}

/// `[N, 5]` float tensor from rows.
pub fn to_tensor(rows: &[[f32; 5]], device: Device) -> Tensor {
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    Tensor::from_slice(&flat).view([rows.len() as i64, 5]).to_kind(Kind::Float).to_device(device)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> Vec<[f32; 5]> {
        // Correlated signals like the real ones: Q follows q, |Q| >= |q|.
        (0..256)
            .map(|i| {
                let a = (i as f32 * 0.37).sin();
                let b = (i as f32 * 0.11).cos();
                [a, b, 0.5 * a, 0.5 * b, (a * a + b * b).sqrt()]
            })
            .collect()
    }

    #[test]
    fn training_reduces_the_reconstruction_error() {
        let _rng = crate::seeded_torch(21);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = TactileAeConfig { learning_rate: 5e-3, ..Default::default() };
        let model = TactileAutoencoder::new(&vs.root(), &cfg).unwrap();
        let data = to_tensor(&samples(), Device::Cpu);
        let before = reconstruction_mse(&model, &data);
        let losses = train(&vs, &model, &cfg, &data, 60, 1, |_, _| {}).unwrap();
        let after = reconstruction_mse(&model, &data);
        assert_eq!(losses.len(), 60);
        assert!(after < before / 5.0, "MSE {before} -> {after}");
    }

    #[test]
    fn checkpoints_round_trip_and_mismatched_ones_are_named() {
        let dir = std::env::temp_dir().join(format!("robopack_ae_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stem = dir.join("tactile_ae");
        let _rng = crate::seeded_torch(22);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = TactileAeConfig::default();
        let model = TactileAutoencoder::new(&vs.root(), &cfg).unwrap();
        let meta = TactileCheckpointMeta { config: cfg.clone(), norm_mean: vec![0.0; 5], norm_scale: vec![1.0; 5], epochs: 0, train_mse: 0.0, validation_mse: None };
        save(&vs, &meta, &stem).unwrap();
        let (_vs2, model2, meta2) = load(&stem, Device::Cpu).unwrap();
        assert_eq!(meta2, meta);
        let x = to_tensor(&samples()[..4], Device::Cpu);
        let (a, b) = (tch::no_grad(|| model.encode(&x)), tch::no_grad(|| model2.encode(&x)));
        assert_eq!(Vec::<f32>::try_from(a.flatten(0, -1)).unwrap(), Vec::<f32>::try_from(b.flatten(0, -1)).unwrap());
        // The JSON now claims a latent of 8: the stored tensors do not fit, and the error says so.
        let bad = TactileCheckpointMeta { config: TactileAeConfig { latent_dim: 8, ..cfg }, ..meta };
        std::fs::write(stem.with_extension("json"), serde_json::to_string(&bad).unwrap()).unwrap();
        let e = load(&stem, Device::Cpu).err().unwrap().to_string();
        assert!(e.contains("does not fit") && e.contains("tactile_ae.safetensors"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
