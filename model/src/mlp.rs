//! A multi-layer perceptron with a configurable depth, width and activation.
//!
//! Paper appendix A: the tactile encoder and decoder are 2-layer MLPs with hidden size 32 (ReLU in
//! the paper, tanh in the authors' code, hence the option); the graph network's encoders and
//! effect MLPs are 3 layers of width 150. "Layers" counts linear layers; the activation follows
//! every layer but the last.

use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

use crate::ModelError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    #[default]
    Relu,
    Tanh,
}

impl Activation {
    pub fn apply(&self, x: &Tensor) -> Tensor {
        match self {
            Activation::Relu => x.relu(),
            Activation::Tanh => x.tanh(),
        }
    }

    /// [`Activation::apply`] on a tensor the caller gives up: in place when nothing needs its
    /// gradient (inference: no new buffer), else as `apply`.
    pub fn apply_owned(&self, x: Tensor) -> Tensor {
        self.apply_with_bias(x, None)
    }

    /// `act(x + bias)` (bias `[H]` over the last dimension of a 2-D `x`) on a tensor the caller
    /// gives up: one fused in-place pass for ReLU where [`crate::fused`] applies, else libtorch
    /// ops (in place without gradients).
    pub fn apply_with_bias(&self, mut x: Tensor, bias: Option<&Tensor>) -> Tensor {
        if *self == Activation::Relu && crate::fused::bias_relu_in_place(&mut x, bias) {
            return x;
        }
        let mut x = match bias {
            Some(b) => x + b,
            None => x,
        };
        if x.requires_grad() {
            return self.apply(&x);
        }
        match self {
            Activation::Relu => x.relu_(),
            Activation::Tanh => x.tanh_(),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpConfig {
    pub input_dim: i64,
    pub hidden_dim: i64,
    pub output_dim: i64,
    /// Number of linear layers (at least 1).
    pub layers: usize,
    pub activation: Activation,
}

impl Default for MlpConfig {
    /// The graph network's MLP: 3 layers of width 150.
    fn default() -> Self {
        MlpConfig { input_dim: 150, hidden_dim: 150, output_dim: 150, layers: 3, activation: Activation::Relu }
    }
}

/// `[.., input_dim] -> [.., output_dim]`.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
    activation: Activation,
}

impl Mlp {
    /// Layers live at `p / "l0"`, `p / "l1"`, ... so checkpoint keys read `encoder.l0.weight`.
    pub fn new(p: &nn::Path, cfg: &MlpConfig) -> Result<Mlp, ModelError> {
        if cfg.layers == 0 {
            return Err(ModelError::Config("an MLP needs at least 1 layer".into()));
        }
        if cfg.input_dim <= 0 || cfg.output_dim <= 0 || (cfg.layers > 1 && cfg.hidden_dim <= 0) {
            return Err(ModelError::Config(format!("MLP sizes must be positive, got {cfg:?}")));
        }
        let layers = (0..cfg.layers)
            .map(|i| {
                let input = if i == 0 { cfg.input_dim } else { cfg.hidden_dim };
                let output = if i + 1 == cfg.layers { cfg.output_dim } else { cfg.hidden_dim };
                nn::linear(p / format!("l{i}"), input, output, Default::default())
            })
            .collect();
        Ok(Mlp { layers, activation: cfg.activation })
    }
}

impl Mlp {
    /// The kind of the weights.
    pub fn kind(&self) -> tch::Kind {
        self.layers[0].ws.kind()
    }

    /// Sets the last layer's weights and bias to zero, so the MLP starts by outputting 0 (heads
    /// whose output is a bounded correction start at "no change" instead of a saturated tanh).
    pub fn zero_last_layer(&mut self) {
        if let Some(l) = self.layers.last_mut() {
            tch::no_grad(|| {
                let _ = l.ws.zero_();
                if let Some(b) = l.bs.as_mut() {
                    let _ = b.zero_();
                }
            });
        }
    }
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Tensor {
        let last = self.layers.len() - 1;
        self.layers.iter().enumerate().fold(x.shallow_clone(), |h, (i, l)| {
            let y = l.forward(&h);
            if i == last {
                y
            } else {
                self.activation.apply(&y)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Device, Kind};

    #[test]
    fn shapes_follow_the_config() {
        let _rng = crate::seeded_torch(31);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = MlpConfig { input_dim: 5, hidden_dim: 32, output_dim: 5, layers: 2, ..Default::default() };
        let mlp = Mlp::new(&vs.root(), &cfg).unwrap();
        let y = mlp.forward(&Tensor::zeros([7, 40, 5], (Kind::Float, Device::Cpu)));
        assert_eq!(y.size(), [7, 40, 5]);
        let mut keys: Vec<String> = vs.variables().into_keys().collect();
        keys.sort();
        assert_eq!(keys, ["l0.bias", "l0.weight", "l1.bias", "l1.weight"]);
    }

    #[test]
    fn fixed_weights_give_the_derived_value() {
        // 1 -> 2 -> 1 with l0 = [[1], [-1]], b0 = 0, l1 = [[1, 1]], b1 = 0.5.
        // x = 2: hidden = relu([2, -2]) = [2, 0], out = 2 + 0 + 0.5 = 2.5; tanh: tanh(2) - tanh(2) + 0.5 = 0.5.
        for (act, want) in [(Activation::Relu, 2.5), (Activation::Tanh, 0.5)] {
            let vs = nn::VarStore::new(Device::Cpu);
            let cfg = MlpConfig { input_dim: 1, hidden_dim: 2, output_dim: 1, layers: 2, activation: act };
            let mlp = Mlp::new(&vs.root(), &cfg).unwrap();
            // The VarStore's tensors share storage with the layers' parameters.
            let mut vars = vs.variables();
            tch::no_grad(|| {
                vars.get_mut("l0.weight").unwrap().copy_(&Tensor::from_slice(&[1.0f32, -1.0]).view([2, 1]));
                let _ = vars.get_mut("l0.bias").unwrap().zero_();
                vars.get_mut("l1.weight").unwrap().copy_(&Tensor::from_slice(&[1.0f32, 1.0]).view([1, 2]));
                let _ = vars.get_mut("l1.bias").unwrap().fill_(0.5);
            });
            let y = mlp.forward(&Tensor::from_slice(&[2.0f32]).view([1, 1]));
            assert!((y.double_value(&[0, 0]) - want).abs() < 1e-6, "{act:?}: {y}");
        }
    }

    #[test]
    fn zero_layers_is_a_config_error() {
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = MlpConfig { layers: 0, ..Default::default() };
        assert!(Mlp::new(&vs.root(), &cfg).is_err());
    }
}
