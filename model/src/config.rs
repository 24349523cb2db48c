//! What a dynamics model and a scene are: [`DynamicsConfig`], the sizes and options of the
//! estimator's and the predictor's graph networks (recorded in each checkpoint), and
//! [`SceneLayout`], how many objects and tools a scene has. Plain data: the networks that read
//! them are in `graph_network`, `estimator` and `predictor`.

use serde::{Deserialize, Serialize};

use crate::mlp::Activation;

pub mod train;

/// The sizes and options of the graph networks; the default is the paper's and the authors'
/// code's setting (width 150, 3 layers, 3 propagation steps, radius 0.15 m, 16 physics numbers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DynamicsConfig {
    pub hidden_dim: i64,
    pub mlp_layers: usize,
    pub propagation_steps: usize,
    pub radius_m: f64,
    pub physics_dim: i64,
    pub tactile_dim: i64,
    pub rotation_bound_deg: f64,
    pub translation_bound_m: f64,
    /// Per-point residual on top of the rigid motion (deformable objects; off for boxes).
    pub residual: bool,
    pub residual_bound_m: f64,
    pub lstm_layers: i64,
    pub lstm_hidden: i64,
    pub physics_init_std: f64,
    pub activation: Activation,
    /// The LSTM also sees each tool's pooled input features (its displacement and tactile codes)
    /// and node states, beside the object's own (see `Estimator::step`). A config without the
    /// field reads as `false`, not the default's `true`: a checkpoint whose config does not name
    /// it was trained without the summary.
    #[serde(default)]
    pub lstm_tool_input: bool,
    /// The predictor also predicts the tactile code each tool node will read after the step,
    /// from the node's state and the mean physics vector of the scene's objects (the box's, in
    /// box pushing; `Predictor::step_with_touch`): an auxiliary objective, not in the paper,
    /// weighted by the training configuration's `touch_loss_weight`. Reading the physics vector
    /// directly, the touch error reaches it through one MLP, whether or not the graph network has
    /// learnt to use it yet. The head has no effect on the predicted particles. A config without
    /// the field reads as `false`.
    #[serde(default)]
    pub touch_head: bool,
    /// The physics vector is the LSTM decoder's output at each step, `xi_t = MLP(h_t)`, as the
    /// paper's equation for `f_dec_xi` has it, instead of the authors' code's increment
    /// `xi_t = xi_{t-1} + MLP(h_t)` (`false`, the default). `xi_0` still enters the first step's
    /// node features. A config without the field reads as `false`.
    #[serde(default)]
    pub physics_direct: bool,
}

impl Default for DynamicsConfig {
    /// The paper's and the authors' code's setting.
    fn default() -> Self {
        DynamicsConfig {
            hidden_dim: 150,
            mlp_layers: 3,
            propagation_steps: 3,
            radius_m: 0.15,
            physics_dim: 16,
            tactile_dim: 5,
            rotation_bound_deg: 30.0,
            translation_bound_m: 0.05,
            residual: false,
            residual_bound_m: 0.01,
            lstm_layers: 2,
            lstm_hidden: 150,
            physics_init_std: 0.1,
            activation: Activation::Relu,
            lstm_tool_input: true,
            touch_head: false,
            physics_direct: false,
        }
    }
}

/// How many objects and tools a scene has; each has `points` particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SceneLayout {
    pub objects: i64,
    pub tools: i64,
    pub points: i64,
}

impl SceneLayout {
    pub fn object_nodes(&self) -> i64 {
        self.objects * self.points
    }

    pub fn tool_nodes(&self) -> i64 {
        self.tools * self.points
    }

    pub fn nodes(&self) -> i64 {
        self.object_nodes() + self.tool_nodes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_without_the_tool_summary_field_reads_it_as_off() {
        let mut without = serde_json::to_value(DynamicsConfig::default()).unwrap();
        without.as_object_mut().unwrap().remove("lstm_tool_input");
        let read: DynamicsConfig = serde_json::from_value(without).unwrap();
        assert!(!read.lstm_tool_input);
        assert!(DynamicsConfig::default().lstm_tool_input);
    }
}
