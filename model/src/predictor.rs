//! The dynamics predictor f (paper sections 3.C-3.D, appendix A.2; `docs/design.md`): the
//! graph network ([`crate::graph_network`]) without tactile input (22 node features), conditioned
//! on physics vectors the estimator reached and that stay fixed while it predicts; one step, or
//! a rollout of many tool paths from one state (the planner's). With
//! [`DynamicsConfig::touch_head`] it also predicts the tactile codes the tools will read.

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

use crate::config::{DynamicsConfig, SceneLayout};
use crate::graph::radius_graph;
use crate::graph_network::{node_features, GraphNet};
use crate::mlp::{Mlp, MlpConfig};
use crate::ModelError;

/// The dynamics predictor f: the same network without tactile input, conditioned on frozen
/// physics vectors.
#[derive(Debug)]
pub struct Predictor {
    net: GraphNet,
    /// With [`DynamicsConfig::touch_head`]: tool node state `[H]` and the objects' mean physics
    /// vector `[D]` -> the tool node's tactile code after the step `[tactile_dim]`.
    touch_head: Option<Mlp>,
    layout: SceneLayout,
    cfg: DynamicsConfig,
}

impl Predictor {
    /// The graph network's per-edge matrix products (most of its work) in `kind` at inference on
    /// the CPU, and everything else (node states, poses, the touch head) in the weights' kind:
    /// `Some(Kind::BFloat16)` on a float32 network uses the CPU's bfloat16 units where they pay
    /// without rounding the state to bfloat16. `None`: the weights' kind. No effect while
    /// gradients are recorded (training) or on other devices.
    pub fn set_edge_products(&mut self, kind: Option<Kind>) {
        self.net.set_edge_products(kind);
    }

    pub fn new(p: &nn::Path, cfg: &DynamicsConfig, layout: SceneLayout) -> Result<Predictor, ModelError> {
        let node_input = 3 + 3 + cfg.physics_dim;
        let touch_head = match cfg.touch_head {
            true => Some(Mlp::new(
                &(p / "touch_head"),
                &MlpConfig {
                    input_dim: cfg.hidden_dim + cfg.physics_dim,
                    hidden_dim: cfg.hidden_dim,
                    output_dim: cfg.tactile_dim,
                    layers: cfg.mlp_layers,
                    activation: cfg.activation,
                },
            )?),
            false => None,
        };
        Ok(Predictor { net: GraphNet::new(&(p / "net"), cfg, node_input)?, touch_head, layout, cfg: cfg.clone() })
    }

    pub fn layout(&self) -> SceneLayout {
        self.layout
    }

    /// Object particles at t+1 `[B, O*P, 3]` from those at t, the physics `[B, O, D]` and the tool
    /// particles at t and t+1 `[B, T*P, 3]`.
    pub fn step(&self, objects: &Tensor, physics: &Tensor, tools_prev: &Tensor, tools_now: &Tensor) -> Tensor {
        self.step_inner(objects, physics, tools_prev, tools_now, false).0
    }

    /// [`Predictor::step`], and with [`DynamicsConfig::touch_head`] the tactile codes the tool
    /// nodes are predicted to read at t+1 `[B, T*P, tactile_dim]` (`None` without the head). The
    /// head reads the tool nodes' states after propagation, which carry what the edges from the
    /// object nodes (and so their physics vectors) sent, and the objects' mean physics vector;
    /// the particles are the same as `step`'s.
    pub fn step_with_touch(&self, objects: &Tensor, physics: &Tensor, tools_prev: &Tensor, tools_now: &Tensor) -> (Tensor, Option<Tensor>) {
        self.step_inner(objects, physics, tools_prev, tools_now, true)
    }

    /// The step, with the touch head's prediction when `touch` (the planner's rollouts skip it).
    fn step_inner(&self, objects: &Tensor, physics: &Tensor, tools_prev: &Tensor, tools_now: &Tensor, touch: bool) -> (Tensor, Option<Tensor>) {
        let l = &self.layout;
        let x = node_features(l, objects, tools_prev, tools_now, physics, None);
        let graph = radius_graph(&Tensor::cat(&[objects, tools_prev], 1), self.cfg.radius_m);
        let h = self.net.propagate(&x, &graph, l);
        let touch = self.touch_head.as_ref().filter(|_| touch).map(|head| {
            let b = objects.size()[0];
            let tools = h.view([b, l.nodes(), self.cfg.hidden_dim]).narrow(1, l.object_nodes(), l.tool_nodes());
            let d = self.cfg.physics_dim;
            let mean = physics.to_kind(tools.kind()).mean_dim([1i64].as_slice(), true, tools.kind());
            let input = Tensor::cat(&[tools, mean.expand([b, l.tool_nodes(), d], false)], 2);
            head.forward(&input.reshape([b * l.tool_nodes(), self.cfg.hidden_dim + d])).view([b, l.tool_nodes(), self.cfg.tactile_dim])
        });
        (self.net.move_objects(objects, &h, l), touch)
    }

    /// Predicted object particles `[B, H, O*P, 3]` for `B` tool paths `[B, H+1, T*P, 3]` (tool
    /// particles at the start and after each of H steps) from one state: `objects` and
    /// `physics` of batch 1 (shared by all paths) or B. Without gradients when called under
    /// `tch::no_grad`.
    pub fn rollout(&self, objects: &Tensor, physics: &Tensor, tool_paths: &Tensor) -> Tensor {
        let size = tool_paths.size();
        let (b, h) = (size[0], size[1] - 1);
        let mut current = objects.expand([b, self.layout.object_nodes(), 3], false).contiguous();
        let physics = physics.expand([b, self.layout.objects, self.cfg.physics_dim], false).contiguous();
        let mut out = Vec::with_capacity(h as usize);
        for s in 0..h {
            current = self.step(&current, &physics, &tool_paths.select(1, s), &tool_paths.select(1, s + 1));
            out.push(current.shallow_clone());
        }
        Tensor::stack(&out, 1)
    }

    /// [`Predictor::rollout`] over the paths `chunk` at a time: the same result, with per-edge
    /// tensors a fraction of the size (at B = 400 one `[E, 150]` activation is 0.8 GB).
    pub fn rollout_in_chunks(&self, objects: &Tensor, physics: &Tensor, tool_paths: &Tensor, chunk: i64) -> Tensor {
        let b = tool_paths.size()[0];
        let shared = objects.size()[0] == 1;
        let parts: Vec<Tensor> = (0..b)
            .step_by(chunk.max(1) as usize)
            .map(|start| {
                let len = chunk.min(b - start);
                let (o, p) = if shared { (objects.shallow_clone(), physics.shallow_clone()) } else { (objects.narrow(0, start, len), physics.narrow(0, start, len)) };
                self.rollout(&o, &p, &tool_paths.narrow(0, start, len))
            })
            .collect();
        Tensor::cat(&parts, 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimator::sample_physics0;
    use crate::graph_network::tests::{layout, scene};
    use tch::Device;

    #[test]
    fn bfloat16_edge_products_stay_within_bfloat16_rounding_of_float32() {
        let _rng = crate::seeded_torch(45);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = DynamicsConfig { hidden_dim: 32, ..Default::default() };
        let mut pred = Predictor::new(&vs.root(), &cfg, layout()).unwrap();
        tch::no_grad(|| {
            for (name, mut v) in vs.variables() {
                if name.contains("head") {
                    let _ = v.uniform_(-0.2, 0.2);
                }
            }
        });
        let (objects, tools_prev, tools_now) = scene(2);
        let physics = sample_physics0(2, 1, 16, 0.1, 5, Device::Cpu);
        let f32_step = tch::no_grad(|| pred.step(&objects, &physics, &tools_prev, &tools_now));
        pred.set_edge_products(Some(Kind::BFloat16));
        let mixed = tch::no_grad(|| pred.step(&objects, &physics, &tools_prev, &tools_now));
        let with_grad = pred.step(&objects, &physics, &tools_prev, &tools_now);
        let (moved, diff) = ((&f32_step - &objects).abs().max().double_value(&[]), (&mixed - &f32_step).abs().max().double_value(&[]));
        assert_eq!(mixed.kind(), Kind::Float);
        assert!(moved > 1e-3, "the step moves the box: {moved}");
        // bfloat16 keeps 8 bits: products off by ~2^-8 relative, the motion by a few times that.
        assert!(diff > 0.0 && diff < 0.05 * moved, "moved {moved}, bfloat16 products changed it by {diff}");
        // With gradients recorded (training) the setting does nothing.
        assert!(with_grad.detach().allclose(&f32_step, 1e-5, 1e-7, false));
    }

    #[test]
    fn rollout_matches_repeated_steps_and_shares_one_state() {
        let _rng = crate::seeded_torch(13);
        let vs = nn::VarStore::new(Device::Cpu);
        let pred = Predictor::new(&vs.root(), &DynamicsConfig::default(), layout()).unwrap();
        let (objects, tools_prev, _) = scene(1);
        let physics = sample_physics0(1, 1, 16, 0.1, 5, Device::Cpu);
        // Three paths of 4 steps pushing at different speeds along x.
        let paths: Vec<Tensor> = (0..3)
            .map(|k| Tensor::stack(&(0..5).map(|s| &tools_prev + Tensor::from_slice(&[0.002 * (k + 1) as f32 * s as f32, 0.0, 0.0]).view([1, 1, 3])).collect::<Vec<_>>(), 1))
            .collect();
        let paths = Tensor::cat(&paths, 0);
        let out = tch::no_grad(|| pred.rollout(&objects, &physics, &paths));
        assert_eq!(out.size(), [3, 4, 20, 3]);
        for k in 0..3 {
            let mut cur = objects.shallow_clone();
            for s in 0..4 {
                cur = tch::no_grad(|| pred.step(&cur, &physics, &paths.get(k).get(s).unsqueeze(0), &paths.get(k).get(s + 1).unsqueeze(0)));
                assert!(cur.allclose(&out.get(k).get(s).unsqueeze(0), 1e-5, 1e-6, false), "path {k} step {s}");
            }
        }
    }
}
