//! The state estimator g (paper sections 3.C-3.D, appendix A.2; `docs/design.md`): from the
//! estimate at t-1 and the touch between t-1 and t (tool motion and tactile codes), the object
//! particles and the physics vectors at t.
//!
//! It runs the graph network ([`crate::graph_network`]) on 32 node features (with the tactile
//! codes at t-1 and t) and keeps, per object, an LSTM (2 layers, hidden 150) over the pooled
//! input features and node states; the physics vector is updated residually
//! `xi <- xi + MLP(h)` (the authors' code) or, with [`DynamicsConfig::physics_direct`], replaced, `xi <- MLP(h)`
//! (the paper's equation). An object's own nodes carry no touch (their input is the centred
//! offsets, whose mean is zero, and the physics vector), so with [`DynamicsConfig::lstm_tool_input`] (the default)
//! the LSTM also gets each tool's mean input features (displacement, tactile codes at t-1 and
//! t) and mean node states: the touch reaches the memory directly rather than only through the
//! object's propagated states. With several objects every object sees the same tool summary (a
//! simplification: it is not weighted by which object the tool touches; the object's own states
//! tell that). `xi_0 ~ N(0, 0.1^2)` ([`sample_physics0`]) and the LSTM state starts at zero.
//! The state is an explicit value ([`EstimatorState`]) the caller keeps and passes back.
//!
//! The physics head's last layer starts at zero, so an untrained estimator predicts "no physics
//! change". At inference on the CPU the LSTM input's pooling and the LSTM's gates run in plain
//! loops (at batch 1 each libtorch op's fixed cost outweighs its work), each checked against
//! libtorch's form by a test.

use tch::nn::{self, Module, RNN};
use tch::{Device, Kind, Tensor};

use crate::config::{DynamicsConfig, SceneLayout};
use crate::fused;
use crate::graph::radius_graph;
use crate::graph_network::{node_features, GraphNet};
use crate::mlp::{Mlp, MlpConfig};
use crate::rng::{mix_seed, Rng};
use crate::ModelError;

/// What the estimator carries from step to step, for a batch of `B` scenes.
#[derive(Debug)]
pub struct EstimatorState {
    /// `[B, O*P, 3]` estimated object particles.
    pub objects: Tensor,
    /// `[B, O, D]` physics vectors.
    pub physics: Tensor,
    /// LSTM state per object: `h`, `c` of `[layers, B*O, hidden]`.
    pub lstm: nn::LSTMState,
}

impl EstimatorState {
    pub fn shallow_clone(&self) -> EstimatorState {
        EstimatorState { objects: self.objects.shallow_clone(), physics: self.physics.shallow_clone(), lstm: nn::LSTMState((self.lstm.h(), self.lstm.c())) }
    }
}

/// One step of touch: tool particles at t-1 and t `[B, T*P, 3]` and their tactile codes
/// `[B, T*P, 5]`.
#[derive(Debug)]
pub struct TouchStep<'a> {
    pub tools_prev: &'a Tensor,
    pub tools_now: &'a Tensor,
    pub codes_prev: &'a Tensor,
    pub codes_now: &'a Tensor,
}

/// The state estimator g.
#[derive(Debug)]
pub struct Estimator {
    net: GraphNet,
    lstm: nn::LSTM,
    /// The LSTM's weights per layer (`W_ih`, `W_hh`, `b_ih`, `b_hh`, sharing the variables'
    /// storage), for [`Estimator::lstm_step_written_out`].
    lstm_weights: Vec<[Tensor; 4]>,
    physics_head: Mlp,
    layout: SceneLayout,
    cfg: DynamicsConfig,
}

impl Estimator {
    pub fn new(p: &nn::Path, cfg: &DynamicsConfig, layout: SceneLayout) -> Result<Estimator, ModelError> {
        let node_input = 3 + 2 * cfg.tactile_dim + 3 + cfg.physics_dim;
        let net = GraphNet::new(&(p / "net"), cfg, node_input)?;
        let lstm_cfg = nn::RNNConfig { num_layers: cfg.lstm_layers, batch_first: true, ..Default::default() };
        let per_group = node_input + cfg.hidden_dim;
        let lstm_input = if cfg.lstm_tool_input { per_group * (1 + layout.tools) } else { per_group };
        let lstm = nn::lstm(p / "physics_lstm", lstm_input, cfg.lstm_hidden, lstm_cfg);
        let mut physics_head =
            Mlp::new(&(p / "physics_head"), &MlpConfig { input_dim: cfg.lstm_hidden, hidden_dim: cfg.hidden_dim, output_dim: cfg.physics_dim, layers: cfg.mlp_layers, activation: cfg.activation })?;
        physics_head.zero_last_layer();
        let sub = p / "physics_lstm";
        let lstm_weights = (0..cfg.lstm_layers)
            .map(|l| {
                let get = |name: String| sub.get(&name).ok_or_else(|| ModelError::Config(format!("the LSTM has no variable {name}")));
                Ok([get(format!("weight_ih_l{l}"))?, get(format!("weight_hh_l{l}"))?, get(format!("bias_ih_l{l}"))?, get(format!("bias_hh_l{l}"))?])
            })
            .collect::<Result<Vec<_>, ModelError>>()?;
        Ok(Estimator { net, lstm, lstm_weights, physics_head, layout, cfg: cfg.clone() })
    }

    pub fn layout(&self) -> SceneLayout {
        self.layout
    }

    /// The graph network's per-edge matrix products (most of its work) in `kind` at inference
    /// on the CPU, and everything else (node states, poses, the LSTM and the physics head) in
    /// the weights' kind: `Some(Kind::BFloat16)` on a float32 network uses the CPU's bfloat16
    /// units without rounding the state to bfloat16. `None`: the weights' kind. No effect while
    /// gradients are recorded (training) or on other devices.
    pub fn set_edge_products(&mut self, kind: Option<Kind>) {
        self.net.set_edge_products(kind);
    }

    /// The state at the start of an episode: the observed particles, `physics0` (see
    /// [`sample_physics0`]) and a zero LSTM state.
    pub fn initial_state(&self, objects: &Tensor, physics0: &Tensor) -> EstimatorState {
        let b = objects.size()[0];
        EstimatorState { objects: objects.shallow_clone(), physics: physics0.shallow_clone(), lstm: self.lstm.zero_state(b * self.layout.objects) }
    }

    /// One step: from the estimate at t-1 and the touch between t-1 and t, the estimate at t.
    pub fn step(&self, state: &EstimatorState, touch: &TouchStep) -> EstimatorState {
        let l = &self.layout;
        let b = state.objects.size()[0];
        let x = node_features(l, &state.objects, touch.tools_prev, touch.tools_now, &state.physics, Some((touch.codes_prev, touch.codes_now)));
        let graph = radius_graph(&Tensor::cat(&[&state.objects, touch.tools_prev], 1), self.cfg.radius_m);
        let h = self.net.propagate(&x, &graph, l);
        let objects = self.net.move_objects(&state.objects, &h, l);
        let lstm_in = match fused::applies_f32(&x) && fused::applies_f32(&h) {
            true => self.lstm_input_loops(&x, &h, b),
            false => self.lstm_input_libtorch(&x, &h, b),
        };
        let lstm = self.lstm_step_written_out(&lstm_in, &state.lstm).unwrap_or_else(|| self.lstm.step(&lstm_in, &state.lstm));
        let top = lstm.h().get(self.cfg.lstm_layers - 1);
        let decoded = self.physics_head.forward(&top).view([b, l.objects, self.cfg.physics_dim]);
        let physics = match self.cfg.physics_direct {
            true => decoded,
            false => &state.physics + decoded,
        };
        EstimatorState { objects, physics, lstm }
    }

    /// The LSTM's input per object `[B*O, ..]`: the mean input features and mean node states of
    /// its points; with `lstm_tool_input`, also each tool's, the same for every object. `x`
    /// `[B*N, F]`, `h` `[B*N, H]`.
    fn lstm_input_libtorch(&self, x: &Tensor, h: &Tensor, b: i64) -> Tensor {
        let l = &self.layout;
        let (o, t, p) = (l.objects, l.tools, l.points);
        let pool = |x: &Tensor| {
            let f = x.size()[1];
            x.view([b, l.nodes(), f]).narrow(1, 0, o * p).view([b, o, p, f]).mean_dim([2i64].as_slice(), false, Kind::Float).view([b * o, f])
        };
        let pool_tools = |x: &Tensor| {
            let f = x.size()[1];
            let per_tool = x.view([b, l.nodes(), f]).narrow(1, o * p, t * p).view([b, t, p, f]).mean_dim([2i64].as_slice(), false, Kind::Float);
            per_tool.view([b, 1, t * f]).expand([b, o, t * f], false).reshape([b * o, t * f])
        };
        let mut parts = vec![pool(x), pool(h)];
        if self.cfg.lstm_tool_input {
            parts.push(pool_tools(x));
            parts.push(pool_tools(h));
        }
        Tensor::cat(&parts, 1)
    }

    /// [`Estimator::lstm_input_libtorch`] in one loop over the points, for float32 CPU tensors that
    /// need no gradient (the ~20 libtorch ops of the pooling cost more than their work at batch
    /// 1). A test checks the two agree.
    fn lstm_input_loops(&self, x: &Tensor, h: &Tensor, b: i64) -> Tensor {
        let l = &self.layout;
        let (o, t, p, n) = (l.objects as usize, l.tools as usize, l.points as usize, l.nodes() as usize);
        let (fx, fh) = (x.size()[1] as usize, h.size()[1] as usize);
        let xs = Vec::<f32>::try_from(x.contiguous().view([-1])).expect("float32 node features");
        let hs = Vec::<f32>::try_from(h.contiguous().view([-1])).expect("float32 node states");
        // The mean of `group`'s p points of `values` (`width` per node) in scene `scene`.
        let mean = |values: &[f32], width: usize, scene: usize, group: usize, out: &mut Vec<f32>| {
            let first = out.len();
            out.resize(first + width, 0.0);
            for point in 0..p {
                let row = &values[((scene * n) + group * p + point) * width..][..width];
                out[first..].iter_mut().zip(row).for_each(|(acc, v)| *acc += v);
            }
            out[first..].iter_mut().for_each(|acc| *acc /= p as f32);
        };
        let mut out = Vec::new();
        for scene in 0..b as usize {
            for object in 0..o {
                mean(&xs, fx, scene, object, &mut out);
                mean(&hs, fh, scene, object, &mut out);
                if self.cfg.lstm_tool_input {
                    (0..t).for_each(|tool| mean(&xs, fx, scene, o + tool, &mut out));
                    (0..t).for_each(|tool| mean(&hs, fh, scene, o + tool, &mut out));
                }
            }
        }
        let width = out.len() / (b as usize * o).max(1);
        Tensor::from_slice(&out).view([b * o as i64, width as i64])
    }

    /// One LSTM step written out per layer (PyTorch's gate order i, f, g, o: `c' = f c + i g`,
    /// `h' = o tanh(c')`), for inference on the CPU: libtorch's `lstm` op takes about as long for
    /// this one step of a few rows as the graph network's edge encoder (0.8 ms here, its set-up
    /// dominating). The gates' element-wise work is one loop over the rows. `None` where
    /// gradients are recorded or the weights are not float32 on the CPU: the caller runs the op.
    /// A test checks the two agree.
    fn lstm_step_written_out(&self, input: &Tensor, state: &nn::LSTMState) -> Option<nn::LSTMState> {
        let w0 = &self.lstm_weights.first()?[0];
        if !fused::applies_f32(w0) || input.kind() != Kind::Float {
            return None;
        }
        let (h0, c0) = (state.h(), state.c());
        let size = h0.size();
        let (rows, width) = (size[1] as usize, size[2] as usize);
        // The gates' element-wise work (three sigmoids, two tanh, the products) in one loop over
        // the few rows: a dozen libtorch ops of 2 x 150 numbers each cost more than their work.
        let c_all = Vec::<f32>::try_from(c0.contiguous().view([-1])).ok()?;
        let (mut h_all, mut c_new_all) = (Vec::with_capacity(c_all.len()), Vec::with_capacity(c_all.len()));
        let sigmoid = |v: f32| 1.0 / (1.0 + (-v).exp());
        let mut x = input.shallow_clone();
        for (l, [w_ih, w_hh, b_ih, b_hh]) in self.lstm_weights.iter().enumerate() {
            let gates = x.linear(w_ih, Some(b_ih)) + h0.get(l as i64).linear(w_hh, Some(b_hh));
            let gates = Vec::<f32>::try_from(gates.contiguous().view([-1])).ok()?;
            let first = h_all.len();
            for r in 0..rows {
                let g = &gates[r * 4 * width..(r + 1) * 4 * width];
                let c = &c_all[(l * rows + r) * width..(l * rows + r + 1) * width];
                for j in 0..width {
                    let c_new = sigmoid(g[width + j]) * c[j] + sigmoid(g[j]) * g[2 * width + j].tanh();
                    h_all.push(sigmoid(g[3 * width + j]) * c_new.tanh());
                    c_new_all.push(c_new);
                }
            }
            x = Tensor::from_slice(&h_all[first..]).view([rows as i64, width as i64]);
        }
        let shape = [self.lstm_weights.len() as i64, rows as i64, width as i64];
        Some(nn::LSTMState((Tensor::from_slice(&h_all).view(shape), Tensor::from_slice(&c_new_all).view(shape))))
    }
}

/// The estimator along one observed sequence at batch 1, on plain point lists: what
/// `eval-latents` runs along an episode and the `state_estimator` node runs online. It keeps the
/// state and the touch of the last step (tool particles and codes), so that each call takes the
/// touch at the next step only; with `no_tactile` (the ablation's checkpoints) the codes are
/// zeroed as in training.
#[derive(Debug)]
pub struct EstimatorRun {
    state: EstimatorState,
    tools: Tensor,
    codes: Tensor,
    no_tactile: bool,
}

impl EstimatorRun {
    /// From the observed object particles (`O*P`), the touch at the same time (`T*P` tool
    /// particles and codes), `physics0` `[1, O, D]` and a zero LSTM state. Runs without
    /// gradients.
    pub fn start(estimator: &Estimator, objects: &[[f32; 3]], tools: &[[f32; 3]], codes: &[[f32; 5]], physics0: &Tensor, no_tactile: bool) -> EstimatorRun {
        let state = tch::no_grad(|| estimator.initial_state(&points_tensor(objects), physics0));
        EstimatorRun { state, tools: points_tensor(tools), codes: codes_tensor(codes, no_tactile), no_tactile }
    }

    /// One estimator step with the touch from the last step's to this one.
    pub fn step(&mut self, estimator: &Estimator, tools: &[[f32; 3]], codes: &[[f32; 5]]) {
        let (tools, codes) = (points_tensor(tools), codes_tensor(codes, self.no_tactile));
        self.state = tch::no_grad(|| estimator.step(&self.state, &TouchStep { tools_prev: &self.tools, tools_now: &tools, codes_prev: &self.codes, codes_now: &codes }));
        self.tools = tools;
        self.codes = codes;
    }

    /// Vision: the object particles become the observed ones; the physics vectors and the
    /// memory are kept.
    pub fn observe(&mut self, objects: &[[f32; 3]]) {
        self.state.objects = points_tensor(objects);
    }

    /// Takes `tools` and `codes` as the last step's touch without stepping: where the tools
    /// moved between steps without a reported action (the approach to the next push), the next
    /// step starts from where they are rather than from where the last one ended.
    pub fn set_touch(&mut self, tools: &[[f32; 3]], codes: &[[f32; 5]]) {
        self.tools = points_tensor(tools);
        self.codes = codes_tensor(codes, self.no_tactile);
    }

    pub fn state(&self) -> &EstimatorState {
        &self.state
    }

    /// The estimated object particles, object-major.
    pub fn objects(&self) -> Vec<[f32; 3]> {
        let flat = Vec::<f32>::try_from(self.state.objects.to_kind(Kind::Float).contiguous().view([-1])).unwrap_or_default();
        flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
    }

    /// The physics vectors, `O x D` row-major.
    pub fn physics(&self) -> Vec<f32> {
        Vec::<f32>::try_from(self.state.physics.to_kind(Kind::Float).contiguous().view([-1])).unwrap_or_default()
    }
}

/// Points as a `[1, N, 3]` float32 tensor.
fn points_tensor(points: &[[f32; 3]]) -> Tensor {
    Tensor::from_slice(points.as_flattened()).view([1, points.len() as i64, 3])
}

/// Tactile codes as a `[1, N, 5]` float32 tensor, zeroed when `zeroed`.
fn codes_tensor(codes: &[[f32; 5]], zeroed: bool) -> Tensor {
    let t = Tensor::from_slice(codes.as_flattened()).view([1, codes.len() as i64, 5]);
    if zeroed {
        t.zeros_like()
    } else {
        t
    }
}

/// `xi_0 ~ N(0, std^2)` of `[B, O, D]`, from a seeded generator owned by the call (not libtorch's
/// global one), so a seed gives the same vectors in any thread. Callers use consecutive seeds
/// (one per window or episode): the seed is mixed ([`mix_seed`]) before it starts the xorshift
/// stream, whose first outputs for seeds that differ in a few low bits are otherwise strongly
/// related (unmixed, the first component over seeds 9,000,000.. had a deviation of 0.039 for
/// 0.1 and consecutive vectors a mean cosine of -0.10).
pub fn sample_physics0(b: i64, o: i64, d: i64, std: f64, seed: u64, device: Device) -> Tensor {
    let mut rng = Rng::from_state(mix_seed(seed));
    let values: Vec<f32> = (0..b * o * d)
        .map(|_| {
            let (u1, u2) = (rng.open_unit(), rng.open_unit());
            ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos() * std) as f32
        })
        .collect();
    Tensor::from_slice(&values).view([b, o, d]).to_device(device)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph_network::tests::{layout, scene};

    #[test]
    fn physics0_of_consecutive_seeds_are_independent_draws() {
        // Over 500 consecutive seeds each component has the asked deviation (0.1, within the
        // sampling error of ~0.003 x 3) and consecutive vectors are unrelated (the mean cosine of
        // 500 independent pairs in 16-D has a deviation of 0.25 / sqrt(500) = 0.011).
        let draws: Vec<Vec<f32>> = (0..501u64).map(|k| Vec::try_from(sample_physics0(1, 1, 16, 0.1, 9_000_000 + k, Device::Cpu).reshape([-1])).unwrap()).collect();
        for c in 0..16 {
            let v: Vec<f64> = draws.iter().map(|d| d[c] as f64).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            assert!((0.09..0.11).contains(&sd) && mean.abs() < 0.015, "component {c}: mean {mean}, deviation {sd}");
        }
        let cos = |a: &[f32], b: &[f32]| {
            let dot: f32 = a.iter().zip(b).map(|(x, y)| x * y).sum();
            (dot / (a.iter().map(|x| x * x).sum::<f32>().sqrt() * b.iter().map(|x| x * x).sum::<f32>().sqrt())) as f64
        };
        let mean_cos = (0..500).map(|k| cos(&draws[k], &draws[k + 1])).sum::<f64>() / 500.0;
        assert!(mean_cos.abs() < 0.04, "mean cosine of consecutive seeds' vectors {mean_cos}");
    }

    #[test]
    fn an_estimator_step_with_all_zero_weights_changes_nothing() {
        // With every weight and bias zero: each MLP outputs 0, so the rigid head's Euler angles
        // and translation are tanh(0) x bound = 0 and R = I: every particle stays where it was.
        // The physics head adds 0, so xi is unchanged. The LSTM's gates are sigmoid(0) = 1/2
        // and its candidate tanh(0) = 0, so c' = c/2 + 0 = 0 from a zero state, h' = tanh(0)/2 = 0.
        let vs = nn::VarStore::new(Device::Cpu);
        let est = Estimator::new(&vs.root(), &DynamicsConfig::default(), layout()).unwrap();
        tch::no_grad(|| {
            for (_, mut v) in vs.variables() {
                let _ = v.zero_();
            }
        });
        let (objects, tools_prev, tools_now) = scene(2);
        let physics0 = sample_physics0(2, 1, 16, 0.1, 3, Device::Cpu);
        let s0 = est.initial_state(&objects, &physics0);
        let codes = Tensor::ones([2, 40, 5], (Kind::Float, Device::Cpu));
        let s1 = est.step(&s0, &TouchStep { tools_prev: &tools_prev, tools_now: &tools_now, codes_prev: &codes, codes_now: &codes });
        assert!(s1.objects.allclose(&objects, 0.0, 1e-7, false));
        assert!(s1.physics.allclose(&physics0, 0.0, 0.0, false));
        assert_eq!(s1.lstm.h().abs().max().double_value(&[]), 0.0);
        assert_eq!(s1.lstm.c().abs().max().double_value(&[]), 0.0);
    }

    #[test]
    fn the_direct_physics_update_replaces_xi_where_the_residual_one_adds_to_it() {
        // A fresh estimator's physics head has a zero last layer (it decodes 0), and its other
        // weights are random, so the LSTM's h is not 0. The residual update keeps xi_0 after a
        // step; the direct one (the paper's equation) replaces it with the decoded 0. After the
        // last layer is set to non-zero values, the direct xi is the same for any xi_0 that
        // leaves h alone, and the two updates differ by exactly xi_0.
        let (objects, tools_prev, tools_now) = scene(2);
        let physics0 = sample_physics0(2, 1, 16, 0.1, 5, Device::Cpu);
        let codes = Tensor::ones([2, 40, 5], (Kind::Float, Device::Cpu));
        let touch = TouchStep { tools_prev: &tools_prev, tools_now: &tools_now, codes_prev: &codes, codes_now: &codes };
        let step = |direct: bool, last: Option<f64>| {
            let _rng = crate::seeded_torch(47);
            let vs = nn::VarStore::new(Device::Cpu);
            let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, physics_direct: direct, ..Default::default() };
            let est = Estimator::new(&vs.root(), &cfg, layout()).unwrap();
            if let Some(value) = last {
                tch::no_grad(|| {
                    for (name, mut v) in vs.variables() {
                        if name.starts_with("physics_head.l2") {
                            let _ = v.fill_(value);
                        }
                    }
                });
            }
            let s1 = est.step(&est.initial_state(&objects, &physics0), &touch);
            assert!(s1.lstm.h().abs().max().double_value(&[]) > 0.0, "h is not 0");
            s1.physics
        };
        assert!(step(false, None).allclose(&physics0, 0.0, 0.0, false), "residual: xi_0 + 0");
        assert_eq!(step(true, None).abs().max().double_value(&[]), 0.0, "direct: the decoded 0");
        let (residual, direct) = (step(false, Some(0.01)), step(true, Some(0.01)));
        assert!(direct.abs().max().double_value(&[]) > 1e-4, "the decoded xi is not 0");
        assert!((residual - &direct).allclose(&physics0, 1e-6, 1e-6, false), "the two differ by xi_0");
    }

    #[test]
    fn the_written_out_lstm_step_equals_libtorch_s() {
        let _rng = crate::seeded_torch(44);
        let vs = nn::VarStore::new(Device::Cpu);
        let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 12, ..Default::default() };
        let est = Estimator::new(&vs.root(), &cfg, layout()).unwrap();
        let width = est.lstm_weights[0][0].size()[1];
        let input = Tensor::randn([3, width], (Kind::Float, Device::Cpu));
        let state = nn::LSTMState((Tensor::randn([2, 3, 12], (Kind::Float, Device::Cpu)), Tensor::randn([2, 3, 12], (Kind::Float, Device::Cpu))));
        assert!(est.lstm_step_written_out(&input, &state).is_none(), "with gradients: libtorch's op");
        let (ours, theirs) = tch::no_grad(|| (est.lstm_step_written_out(&input, &state).unwrap(), est.lstm.step(&input, &state)));
        for (a, b) in [(ours.h(), theirs.h()), (ours.c(), theirs.c())] {
            assert_eq!(a.size(), [2, 3, 12]);
            assert!(a.allclose(&b, 1e-5, 1e-6, false), "max difference {}", (&a - &b).abs().max());
            assert!(a.abs().max().double_value(&[]) > 0.05);
        }
    }

    #[test]
    fn with_the_tool_summary_the_physics_feels_touch_the_object_nodes_cannot() {
        // The tools 1 m from the box: no edge reaches the box's nodes, so its propagated states
        // are the same whatever the bubbles feel, and without the tool summary so is the physics
        // update. With it (the default), other tactile codes give another physics vector.
        let _rng = crate::seeded_torch(31);
        let (objects, tools_prev, tools_now) = scene(1);
        let (tools_prev, tools_now) = (tools_prev + 1.0, tools_now + 1.0);
        let physics0 = sample_physics0(1, 1, 16, 0.1, 3, Device::Cpu);
        let quiet = Tensor::zeros([1, 40, 5], (Kind::Float, Device::Cpu));
        let pressed = Tensor::ones([1, 40, 5], (Kind::Float, Device::Cpu));
        let change = |tool_input: bool| {
            let vs = nn::VarStore::new(Device::Cpu);
            let cfg = DynamicsConfig { hidden_dim: 16, lstm_hidden: 16, lstm_tool_input: tool_input, ..Default::default() };
            let est = Estimator::new(&vs.root(), &cfg, layout()).unwrap();
            tch::no_grad(|| {
                for mut v in vs.trainable_variables() {
                    let r = v.randn_like() * 0.3;
                    v.copy_(&r);
                }
            });
            let s0 = est.initial_state(&objects, &physics0);
            let step = |codes: &Tensor| tch::no_grad(|| est.step(&s0, &TouchStep { tools_prev: &tools_prev, tools_now: &tools_now, codes_prev: codes, codes_now: codes }));
            let (a, b) = (step(&quiet), step(&pressed));
            assert!(a.objects.allclose(&b.objects, 0.0, 0.0, false), "no edge reaches the box");
            let moved = (&a.physics - &physics0).abs().max().double_value(&[]);
            assert!(moved > 1e-3, "the physics head is non-zero: moved {moved}");
            (a.physics - b.physics).abs().max().double_value(&[])
        };
        assert_eq!(change(false), 0.0);
        let with = change(true);
        assert!(with > 1e-3, "touch changed the physics by {with}");
    }

    #[test]
    fn the_loop_lstm_input_equals_the_libtorch_one() {
        let _rng = crate::seeded_torch(8);
        let vs = nn::VarStore::new(Device::Cpu);
        let l = SceneLayout { objects: 2, tools: 2, points: 20 };
        for tool_input in [true, false] {
            let est = Estimator::new(&(vs.root() / format!("e{tool_input}")), &DynamicsConfig { hidden_dim: 16, lstm_tool_input: tool_input, ..Default::default() }, l).unwrap();
            let (x, h) = (Tensor::randn([3 * l.nodes(), 29], (Kind::Float, Device::Cpu)), Tensor::randn([3 * l.nodes(), 16], (Kind::Float, Device::Cpu)));
            let (loops, libtorch) = (est.lstm_input_loops(&x, &h, 3), est.lstm_input_libtorch(&x, &h, 3));
            assert_eq!(loops.size(), [6, if tool_input { 3 * 45 } else { 45 }]);
            assert!(loops.allclose(&libtorch, 1e-5, 1e-6, false), "{tool_input}: {}", (&loops - &libtorch).abs().max());
        }
    }
}
