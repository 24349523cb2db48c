//! The graph network the state estimator and the dynamics predictor share (paper sections
//! 3.C-3.D, appendix A.2; `docs/design.md`, "The models", says where the authors' code and the
//! paper differ), over object and tool particles ([`crate::graph`]):
//! - node features: tool displacement this step (3, tool nodes only), the tactile codes at t-1
//!   and t (2 x 5, tool nodes, estimator only), the offset from the node's object (or tool)
//!   centroid (3) and the object's physics vector (16; zero for tool nodes): 32 for the
//!   estimator, 22 for the predictor;
//! - a node encoder, an edge encoder and an edge-effect MLP, each 3 layers of width 150; 3
//!   propagation steps; after each, a node's state is `relu(W_c code + W_a agg + b) + previous
//!   state`, the one-layer residual node propagator of DPI-Net (the network the authors' code
//!   descends from), where `agg` is the *mean* of the incoming effects, not their sum: with a
//!   0.15 m radius almost every pair of a tabletop scene is an edge (~60 per node), and summed
//!   effects grew about 30x per propagation step and saturated the bounded heads after one
//!   optimiser step (measured with the overfit test), so the sum is divided by the in-degree;
//! - per object, the mean of its nodes' states gives a rigid transform: Euler angles
//!   `tanh(.) x 30 deg` and a translation `tanh(.) x 0.05 m`, applied to the offsets from the
//!   object's centroid, plus (deformable objects) a bounded per-point residual.
//!
//! The first layer of the edge encoder and of the effect MLP is split by input: the parts that
//! depend on one node only are multiplied once per node and gathered per edge, so per-edge work
//! starts at the second layer (the same function as a first layer on the concatenated input).
//! At inference on the CPU (no gradient), the gather-add-activation of those first layers and
//! the activation-mean into receivers run as [`crate::fused`] kernels instead of separate
//! libtorch ops; training keeps the autograd ops. The weights those forms derive (folded pairs,
//! stacked node parts, bfloat16 copies) are cached between inference calls
//! (`DerivedWeights`), and the small per-step work on a few rows (the radius graph, the edge
//! selection and degrees, the Euler matrices, the node features) runs in plain loops there: at
//! batch 1 each libtorch op's fixed cost (~5 us) outweighs its work. Each loop form has a
//! libtorch form (`_loops` / `_libtorch`), the one gradients and other devices take, and a test
//! that the two agree.
//!
//! On top of that, at inference on the CPU the per-edge work runs in blocks of edges
//! ([`fused::EdgeBlocks`], sized from the L2 cache by default): each core takes a block, runs all
//! of a phase's per-edge layers on it (the edge encoder's; per propagation step the effect MLP's
//! and the mean into the receivers), then takes the next, so that a block's activations never
//! leave its core's cache and no barrier separates the layers. Layer by layer, each layer's
//! `[E, 150]` output (about 116 MB for 50 scenes) streamed through memory between the products.
//!
//! The heads' last layers start at zero, so an untrained network predicts "no motion" rather
//! than a saturated tanh.
//!
//! Node order in a scene: object 0's points, object 1's, ..., then tool 0's, tool 1's.

use std::cell::RefCell;
use std::rc::Rc;

use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

use crate::config::{DynamicsConfig, SceneLayout};
use crate::fused::{self, EdgeBase};
use crate::graph::{aggregate, Graph};
use crate::mlp::{Activation, Mlp, MlpConfig};
use crate::ModelError;

/// An MLP whose first layer takes its input in parts: `l0(concat(x_0, x_1, ..)) =
/// sum_k W_k x_k + b`, so a part can be multiplied before it is gathered.
#[derive(Debug)]
struct SplitMlp {
    first: Vec<nn::Linear>,
    rest: Vec<nn::Linear>,
    activation: Activation,
}

impl SplitMlp {
    fn new(p: &nn::Path, parts: &[i64], hidden: i64, output: i64, layers: usize, activation: Activation) -> SplitMlp {
        let first = parts
            .iter()
            .enumerate()
            .map(|(k, &d)| {
                let out = if layers == 1 { output } else { hidden };
                nn::linear(p / format!("l0_part{k}"), d, out, nn::LinearConfig { bias: k == 0, ..Default::default() })
            })
            .collect();
        let rest = (1..layers).map(|i| nn::linear(p / format!("l{i}"), hidden, if i + 1 == layers { output } else { hidden }, Default::default())).collect();
        SplitMlp { first, rest, activation }
    }

    /// `W_k x` (with the bias for part 0).
    fn part(&self, k: usize, x: &Tensor) -> Tensor {
        self.first[k].forward(x)
    }

    /// The rest of the MLP on the summed first-layer parts.
    fn finish(&self, first: Tensor) -> Tensor {
        let mut h = first;
        for l in &self.rest {
            h = l.forward(&self.activation.apply(&h));
        }
        h
    }

    /// `next(last(x))` as one linear map `(W, b)` with `W = W_next W_last`,
    /// `b = W_next b_last (+ b_next)`: two matrix products with nothing between them, folded.
    fn fold_last_into(&self, next: &nn::Linear) -> (Tensor, Tensor) {
        let last = &self.rest[self.rest.len() - 1];
        let w = next.ws.matmul(&last.ws);
        let mut b = last.bs.as_ref().map(|b| next.ws.matmul(&b.unsqueeze(1)).squeeze_dim(1)).unwrap_or_else(|| Tensor::zeros([w.size()[0]], (w.kind(), w.device())));
        if let Some(nb) = &next.bs {
            b += nb;
        }
        (w, b)
    }
}

/// Node encoder, edge encoder, effect MLP and the rigid/residual heads.
#[derive(Debug)]
pub(crate) struct GraphNet {
    node_encoder: Mlp,
    edge_encoder: SplitMlp,
    effect: SplitMlp,
    node_update: SplitMlp,
    rigid_head: Mlp,
    residual_head: Option<Mlp>,
    cfg: DynamicsConfig,
    /// The kind of the per-edge products at inference, where it differs from the weights' (see
    /// [`GraphNet::set_edge_products`]).
    edge_products: Option<Kind>,
    /// The inference path's [`DerivedWeights`], kept while the weights they come from are
    /// unchanged.
    derived: RefCell<Option<Rc<DerivedWeights>>>,
}

/// What [`GraphNet::propagate_folded`] computes from the weights before it touches the graph:
/// - the linear maps that follow one another with nothing between them, folded (the edge
///   encoder's last layer into the effect MLP's edge part, the effect MLP's last layer into the
///   node update's effect part);
/// - with the fused kernels (`split`): the node parts that read the same input, stacked into
///   one matrix product (the edge encoder's receiver and sender parts and the node update's code
///   part read the node codes; the effect MLP's receiver and sender parts read the node states;
///   with gradients the parts stay apart: the backward pass of a column slice fills a whole
///   zero matrix); the per-edge weights in the per-edge products' kind, their
///   biases kept apart for the pass that activates them, and the folded edge bias moved into the
///   receivers' part of the effect MLP (every edge's first layer sums both: the same function).
///
/// At inference the same numbers serve every call until a weight changes (an optimiser step, a
/// load, a copy: each bumps the weight's version counter), so they are cached, keyed on every
/// source weight's storage and version ([`GraphNet::derived_weights`]); with gradients recorded
/// they are recomputed, and differentiated through, on every call.
#[derive(Debug)]
struct DerivedWeights {
    key: Vec<(usize, i64)>,
    products: Kind,
    split: bool,
    /// Node codes -> `[edge encoder receiver part | sender part | node update code part]`
    /// (weights, bias), with `split`.
    code_stack: Option<(Tensor, Tensor)>,
    /// The edge encoder's hidden layers after the first (all but the last).
    edge_hidden: Vec<(Tensor, Option<Tensor>)>,
    /// The edge encoder's last layer folded into the effect MLP's edge part.
    w_edge: Tensor,
    /// Its bias, per edge (`None` where `split` moved it into `state_stack`).
    b_edge: Option<Tensor>,
    /// Node states -> `[effect receiver part | sender part]` (weights, bias: the folded edge
    /// bias on the receiver part), with `split`.
    state_stack: Option<(Tensor, Tensor)>,
    /// The effect MLP's hidden layers after the first (all but the last).
    effect_hidden: Vec<(Tensor, Option<Tensor>)>,
    /// The effect MLP's last layer folded into the node update's effect part, transposed
    /// (`[H, H]`, for `addmm`), and its bias.
    w_eff_t: Tensor,
    b_eff: Tensor,
}

impl GraphNet {
    pub(crate) fn new(p: &nn::Path, cfg: &DynamicsConfig, node_input: i64) -> Result<GraphNet, ModelError> {
        let h = cfg.hidden_dim;
        let mlp = |i, o| MlpConfig { input_dim: i, hidden_dim: h, output_dim: o, layers: cfg.mlp_layers, activation: cfg.activation };
        let mut rigid_head = Mlp::new(&(p / "rigid_head"), &mlp(h, 6))?;
        rigid_head.zero_last_layer();
        let residual_head = match cfg.residual {
            true => {
                let mut m = Mlp::new(&(p / "residual_head"), &mlp(h, 3))?;
                m.zero_last_layer();
                Some(m)
            }
            false => None,
        };
        Ok(GraphNet {
            node_encoder: Mlp::new(&(p / "node_encoder"), &mlp(node_input, h))?,
            edge_encoder: SplitMlp::new(&(p / "edge_encoder"), &[4, h, h], h, h, cfg.mlp_layers, cfg.activation),
            effect: SplitMlp::new(&(p / "effect"), &[h, h, h], h, h, cfg.mlp_layers, cfg.activation),
            node_update: SplitMlp::new(&(p / "node_update"), &[h, h], h, h, 1, cfg.activation),
            rigid_head,
            residual_head,
            cfg: cfg.clone(),
            edge_products: None,
            derived: RefCell::new(None),
        })
    }

    /// The per-edge matrix products (most of the work) in `kind` at inference on the CPU, and
    /// everything else in the weights' kind: `Some(Kind::BFloat16)` on a float32 network uses the
    /// CPU's bfloat16 units without rounding the node states to bfloat16. `None`: the weights'
    /// kind. No effect while gradients are recorded (training) or on other devices.
    pub(crate) fn set_edge_products(&mut self, kind: Option<Kind>) {
        self.edge_products = kind;
    }

    /// Every weight [`DerivedWeights`] is computed from.
    fn derived_sources(&self) -> Vec<&Tensor> {
        let mut out = Vec::new();
        for l in self.edge_encoder.first[1..].iter().chain(&self.edge_encoder.rest).chain(&self.effect.first).chain(&self.effect.rest).chain(&self.node_update.first) {
            out.push(&l.ws);
            out.extend(l.bs.as_ref());
        }
        out
    }

    /// The [`DerivedWeights`] for per-edge products of kind `products`: cached at inference on the
    /// CPU (see there), recomputed otherwise. Needs 2+ MLP layers.
    fn derived_weights(&self, products: Kind) -> Rc<DerivedWeights> {
        // The kernels' form (`split`) is the inference form, the one cached.
        let split = fused::applies(&self.edge_encoder.rest[0].ws);
        let key: Vec<(usize, i64)> = match split {
            true => self.derived_sources().iter().map(|t| (t.data_ptr() as usize, t.internal_version())).collect(),
            false => Vec::new(),
        };
        if split {
            if let Some(d) = self.derived.borrow().as_ref().filter(|d| d.key == key && d.products == products) {
                return d.clone();
            }
        }
        let h = self.cfg.hidden_dim;
        let zeros = |n: i64| Tensor::zeros([n], (self.kind(), self.edge_encoder.rest[0].ws.device()));
        let (ee, eff, nu) = (&self.edge_encoder, &self.effect, &self.node_update);
        let code_stack = split.then(|| {
            let w = Tensor::cat(&[&ee.first[1].ws, &ee.first[2].ws, &nu.first[0].ws], 0);
            (w, Tensor::cat(&[zeros(2 * h), nu.first[0].bs.as_ref().map_or_else(|| zeros(h), |b| b.shallow_clone())], 0))
        });
        // With the kernels, the per-edge products' weights in their kind and the biases apart.
        let hidden = |layers: &[nn::Linear]| layers.iter().map(|l| (if split { l.ws.to_kind(products) } else { l.ws.shallow_clone() }, l.bs.as_ref().map(|b| b.shallow_clone()))).collect::<Vec<_>>();
        let (w_edge, b_edge) = ee.fold_last_into(&eff.first[0]);
        let (state_stack, b_edge) = match split {
            true => (Some((Tensor::cat(&[&eff.first[1].ws, &eff.first[2].ws], 0), Tensor::cat(&[b_edge, zeros(h)], 0))), None),
            false => (None, Some(b_edge)),
        };
        let (w_eff, b_eff) = eff.fold_last_into(&nu.first[1]);
        let d = Rc::new(DerivedWeights {
            key,
            products,
            split,
            code_stack,
            edge_hidden: hidden(&ee.rest[..ee.rest.len() - 1]),
            w_edge: if split { w_edge.to_kind(products) } else { w_edge },
            b_edge,
            state_stack,
            effect_hidden: hidden(&eff.rest[..eff.rest.len() - 1]),
            w_eff_t: w_eff.tr(),
            b_eff,
        });
        if split {
            *self.derived.borrow_mut() = Some(d.clone());
        }
        d
    }

    /// The kind the weights are stored in (`Float`, or `BFloat16` for a planner's copy).
    fn kind(&self) -> Kind {
        self.node_encoder.kind()
    }

    /// Node states after propagation: `x` `[M, F]` -> `[M, H]`, computed in the weights' kind.
    /// Only object nodes' states are used afterwards, so the last step computes the effects of
    /// the edges that end at an object node only (the same object-node states; tool nodes keep
    /// their previous state).
    pub(crate) fn propagate(&self, x: &Tensor, graph: &Graph, layout: &SceneLayout) -> Tensor {
        self.propagate_folded(x, graph, layout, true)
    }

    /// Propagation, written so that per-edge work is as small as the same function allows:
    /// - the edge encoder's last layer and the effect MLP's edge-code part are two linear maps in
    ///   a row, folded into one per-edge product;
    /// - the first layers' gathers, additions and activation, and the last activation with the
    ///   mean, are one pass each ([`crate::fused`]) where no gradient is needed;
    /// - the effect MLP's last layer, the mean over incoming edges and the node propagator's
    ///   effect part are linear too, so the mean is taken over the last layer's *input* and the
    ///   folded map applied once per node instead of once per edge (a node without incoming
    ///   edges gets 0, as in the literal form: the folded bias is masked by "has an edge");
    /// - at inference, the node parts that read the same input are one matrix product
    ///   ([`DerivedWeights`]).
    ///
    /// [`GraphNet::propagate_literal`] is the literal form; a test checks they agree.
    fn propagate_folded(&self, x: &Tensor, graph: &Graph, layout: &SceneLayout, prune_last: bool) -> Tensor {
        self.propagate_folded_in(x, graph, layout, prune_last, fused::edge_blocks())
    }

    /// [`GraphNet::propagate_folded`] with the per-edge work split as `blocks` says, where the
    /// fused kernels apply: over the whole graph one layer at a time, or
    /// ([`GraphNet::propagate_blocked`]) block by block.
    fn propagate_folded_in(&self, x: &Tensor, graph: &Graph, layout: &SceneLayout, prune_last: bool, blocks: fused::EdgeBlocks) -> Tensor {
        if self.cfg.mlp_layers < 2 {
            return self.propagate_literal(x, graph, layout, prune_last);
        }
        let kind = self.kind();
        // With the fused kernels, the per-edge products are taken without their bias, which the
        // kernel that activates them adds (libtorch's bias pass over the edges costs as much as a
        // kernel); the per-edge tensors' kind is the weights', or bfloat16 products in a float32
        // network (node-level work stays in the weights' kind).
        let ek = match self.edge_products {
            Some(k) if fused::applies(&self.edge_encoder.rest[0].ws) && self.cfg.activation == Activation::Relu => k,
            _ => kind,
        };
        let w = self.derived_weights(ek);
        let hd = self.cfg.hidden_dim;
        if w.split {
            let elem_bytes = if ek == Kind::BFloat16 { 2 } else { 4 };
            if let Some(rows) = fused::block_rows_for(blocks, hd as usize, elem_bytes).filter(|&r| graph.num_edges() as usize > r) {
                return self.propagate_blocked(x, graph, layout, prune_last, &w, ek, rows);
            }
        }
        let code = self.node_encoder.forward(&x.to_kind(kind));
        // The node code's three parts: one product and its column slices, or three.
        let (code_a, code_b, code_part) = match &w.code_stack {
            Some((ws, bs)) => {
                let parts = code.linear(ws, Some(bs));
                (parts.narrow(1, 0, hd), parts.narrow(1, hd, hd), parts.narrow(1, 2 * hd, hd))
            }
            None => (self.edge_encoder.part(1, &code), self.edge_encoder.part(2, &code), self.node_update.part(0, &code)),
        };
        // The edge encoder: first layer (features inline, node parts gathered), activated.
        let first = &self.edge_encoder.first;
        let edge_act = self.first_activated(
            EdgeBase::Linear { x: &graph.features, w: &first[0].ws, bias: first[0].bs.as_ref() },
            || self.edge_encoder.part(0, &graph.features.to_kind(kind)),
            &code_a,
            &code_b,
            &graph.receivers,
            &graph.senders,
            ek,
        );
        let edge_hidden = self.hidden_layers(edge_act, &w.edge_hidden, w.split);
        let edge_part = edge_hidden.linear(&w.w_edge, w.b_edge.as_ref());
        let inv_degree = inverse_degree(graph).to_kind(kind);
        let mut update = NodeUpdate { code_part: &code_part, w: &w, activation: self.cfg.activation, full_steps: None };
        let mut h = code.shallow_clone();
        let steps = self.cfg.propagation_steps;
        for step in 0..steps {
            let pruned = prune_last && step + 1 == steps;
            let (rows, receivers, senders) = step_edges(graph, layout, pruned);
            let (state_a, state_b) = match &w.state_stack {
                Some((ws, bs)) => {
                    let parts = h.linear(ws, Some(bs));
                    (parts.narrow(1, 0, hd), parts.narrow(1, hd, hd))
                }
                None => (self.effect.part(1, &h), self.effect.part(2, &h)),
            };
            let act = self.first_activated(
                EdgeBase::Rows { values: &edge_part, rows: rows.as_ref() },
                || rows.as_ref().map_or_else(|| edge_part.shallow_clone(), |r| edge_part.index_select(0, r)),
                &state_a,
                &state_b,
                &receivers,
                &senders,
                ek,
            );
            let mean_hidden = self.mean_effect_hidden(act, &w, &receivers, &inv_degree, graph.num_nodes);
            h = update.apply(&h, &mean_hidden, &receivers, pruned);
        }
        h
    }

    /// [`GraphNet::propagate_folded`]'s function, computed edge block by edge block: each block
    /// of about `block_rows` edges runs all of a phase's per-edge layers (the edge encoder's, then
    /// in each propagation step the effect MLP's and the mean into the receivers) before the
    /// next block, so that its activations stay in the cores' L2 caches instead of each layer
    /// streaming an `[E, H]` tensor through memory. Blocks end at receiver boundaries, so every
    /// node's incoming edges are averaged in one block, in the same order as over the whole graph;
    /// only the per-edge encoder output (read by every step) is kept for all edges. Inference on
    /// the CPU only (the fused kernels' case, `w.split`).
    #[allow(clippy::too_many_arguments)]
    fn propagate_blocked(&self, x: &Tensor, graph: &Graph, layout: &SceneLayout, prune_last: bool, w: &DerivedWeights, ek: Kind, block_rows: usize) -> Tensor {
        let kind = self.kind();
        let hd = self.cfg.hidden_dim;
        let code = self.node_encoder.forward(&x.to_kind(kind));
        let (ws, bs) = w.code_stack.as_ref().expect("the fused form stacks the code parts");
        let parts = code.linear(ws, Some(bs));
        let (code_a, code_b, code_part) = (parts.narrow(1, 0, hd), parts.narrow(1, hd, hd), parts.narrow(1, 2 * hd, hd));
        let num_edges = graph.num_edges();
        // Blocks of about `block_rows` edges at most, as many as a multiple of the team's size,
        // of about equal sizes, so that the threads finish together.
        let team = (tch::get_num_threads().max(1) as usize).min(8);
        let block_count = |edges: usize| edges.div_ceil(block_rows.max(1) * team).max(1) * team;
        let receivers_all = Vec::<i64>::try_from(&graph.receivers).expect("int64 receivers");
        let all_blocks = node_aligned_blocks(&receivers_all, graph.num_nodes as usize, block_count(receivers_all.len()));
        let activation = self.cfg.activation;
        let inv_degree = inverse_degree(graph).to_kind(Kind::Float).contiguous();
        let (ws, bs) = w.state_stack.as_ref().expect("the fused form stacks the state parts");
        let steps = self.cfg.propagation_steps;
        // The first propagation step reads each edge's encoder output right after the block
        // computes it (unless it is the pruned last step): the two run in one pass.
        let first_step_merged = steps >= 1 && !(prune_last && steps == 1);
        let states0 = code.linear(ws, Some(bs));
        let mean0 = Tensor::empty([graph.num_nodes, hd], (kind, x.device()));
        // The edge encoder, block by block, into the per-edge part every step reads.
        let edge_part = Tensor::empty([num_edges, hd], (ek, x.device()));
        let w_edge_t = w.w_edge.tr();
        let first = &self.edge_encoder.first[0];
        {
            let (s0a, s0b) = (states0.narrow(1, 0, hd), states0.narrow(1, hd, hd));
            let shared = fused::SharedRead((&all_blocks, graph, &code_a, &code_b, &edge_part, &w_edge_t, first, w, (&s0a, &s0b, &inv_degree, &mean0)));
            fused::for_each_block(all_blocks.len(), &|i| {
                let (blocks, graph, code_a, code_b, edge_part, w_edge_t, first, w, (s0a, s0b, inv_degree, mean0)) = *shared.get();
                let (e0, len) = (blocks[i].edges.start as i64, blocks[i].edges.len() as i64);
                if len > 0 {
                    let act = fused::gather_add_relu(
                        &EdgeBase::Linear { x: &graph.features.narrow(0, e0, len), w: &first.ws, bias: first.bs.as_ref() },
                        code_a,
                        code_b,
                        &graph.receivers.narrow(0, e0, len),
                        &graph.senders.narrow(0, e0, len),
                        ek,
                    )
                    .expect("the fused kernels apply (checked by `split`)");
                    let (pre, bias) = hidden_pre(act, &w.edge_hidden, activation);
                    let hidden = if w.edge_hidden.is_empty() { pre } else { activation.apply_with_bias(pre, bias.as_ref()) };
                    let _ = hidden.to_kind(ek).mm_out(&edge_part.narrow(0, e0, len), w_edge_t);
                }
                if first_step_merged {
                    effect_block(&blocks[i], None, &graph.receivers, &graph.senders, edge_part, (s0a, s0b), inv_degree, mean0, w, activation, ek);
                }
            });
        }
        let mut update = NodeUpdate { code_part: &code_part, w, activation: self.cfg.activation, full_steps: None };
        let mut h = code.shallow_clone();
        for step in 0..steps {
            let pruned = prune_last && step + 1 == steps;
            let (rows, receivers, senders) = step_edges(graph, layout, pruned);
            let mean_hidden = match (step, first_step_merged) {
                (0, true) => mean0.shallow_clone(),
                _ => {
                    // The pruned last step's edges are a subset in the same order: blocks of
                    // their own.
                    let pruned_blocks = rows.as_ref().map(|_| {
                        let r = Vec::<i64>::try_from(&receivers).expect("int64 receivers");
                        node_aligned_blocks(&r, graph.num_nodes as usize, block_count(r.len()))
                    });
                    let blocks = pruned_blocks.as_ref().unwrap_or(&all_blocks);
                    let states = h.linear(ws, Some(bs));
                    let (state_a, state_b) = (states.narrow(1, 0, hd), states.narrow(1, hd, hd));
                    let mean_hidden = Tensor::empty([graph.num_nodes, hd], (kind, x.device()));
                    let shared = fused::SharedRead((blocks, &rows, &receivers, &senders, &edge_part, (&state_a, &state_b), &inv_degree, &mean_hidden, w));
                    fused::for_each_block(blocks.len(), &|i| {
                        let (blocks, rows, receivers, senders, edge_part, states, inv_degree, mean_hidden, w) = *shared.get();
                        effect_block(&blocks[i], rows.as_ref(), receivers, senders, edge_part, states, inv_degree, mean_hidden, w, activation, ek);
                    });
                    mean_hidden
                }
            };
            h = update.apply(&h, &mean_hidden, &receivers, pruned);
        }
        h
    }

    /// `layers` in turn on the activated `act`, each activated; with `split` the products are
    /// taken without their bias and in the weights' kind, the bias added in the pass that
    /// activates them ([`Activation::apply_with_bias`]).
    fn hidden_layers(&self, act: Tensor, layers: &[(Tensor, Option<Tensor>)], split: bool) -> Tensor {
        let (pre, bias) = self.hidden_layers_pre(act, layers, split);
        match layers.len() {
            0 => pre,
            _ => self.cfg.activation.apply_with_bias(pre, bias.as_ref()),
        }
    }

    /// As [`GraphNet::hidden_layers`] but the last layer's output before its activation, as
    /// (product, bias still to add); `act` itself for no layers.
    fn hidden_layers_pre(&self, act: Tensor, layers: &[(Tensor, Option<Tensor>)], split: bool) -> (Tensor, Option<Tensor>) {
        let mut h = act;
        for (i, (ws, bs)) in layers.iter().enumerate() {
            let (y, bias) = match split {
                true => (h.to_kind(ws.kind()).linear(ws, None::<&Tensor>), bs.as_ref().map(|b| b.shallow_clone())),
                false => (h.linear(ws, bs.as_ref()), None),
            };
            if i + 1 == layers.len() {
                return (y, bias);
            }
            h = self.cfg.activation.apply_with_bias(y, bias.as_ref());
        }
        (h, None)
    }

    /// `act(base + a[receivers] + b[senders])`: the fused kernel where it applies (ReLU, CPU, no
    /// gradient), else the libtorch ops on `base_tensor()`.
    #[allow(clippy::too_many_arguments)]
    fn first_activated(&self, base: EdgeBase, base_tensor: impl FnOnce() -> Tensor, a: &Tensor, b: &Tensor, receivers: &Tensor, senders: &Tensor, out: Kind) -> Tensor {
        if self.cfg.activation == Activation::Relu {
            if let Some(out) = fused::gather_add_relu(&base, a, b, receivers, senders, out) {
                return out;
            }
        }
        self.cfg.activation.apply(&(base_tensor().to_kind(a.kind()) + a.index_select(0, receivers) + b.index_select(0, senders))).to_kind(out)
    }

    /// The mean over each node's incoming edges of the effect MLP's last-layer input, given the
    /// activated first layer `act` `[E, H]` -> `[N, H]`. With ReLU the last activation is fused
    /// with the mean where the kernel applies.
    fn mean_effect_hidden(&self, act: Tensor, w: &DerivedWeights, receivers: &Tensor, inv_degree: &Tensor, num_nodes: i64) -> Tensor {
        let kind = self.kind();
        // The last layer's input before its activation (and its bias when still to add): `act`
        // itself for 2 layers (already activated; ReLU is idempotent, so the fused mean may
        // apply it again).
        let activated = w.effect_hidden.is_empty();
        let (pre, bias) = self.hidden_layers_pre(act, &w.effect_hidden, w.split);
        if self.cfg.activation == Activation::Relu {
            if let Some(mean) = fused::relu_mean_into_receivers(&pre, bias.as_ref(), receivers, inv_degree, num_nodes, kind) {
                return mean;
            }
        }
        let hidden = if activated { pre } else { self.cfg.activation.apply_with_bias(pre, bias.as_ref()) }.to_kind(kind);
        Tensor::zeros([num_nodes, hidden.size()[1]], (kind, hidden.device())).index_add(0, receivers, &hidden) * inv_degree
    }

    /// The node codes and the edge encoder's first layer (split: each node's part once per node,
    /// gathered per edge), shared by both forms of the propagation.
    fn encode(&self, x: &Tensor, graph: &Graph) -> (Tensor, Tensor) {
        let kind = self.kind();
        let code = self.node_encoder.forward(&x.to_kind(kind));
        let edge_first = self.edge_encoder.part(0, &graph.features.to_kind(kind))
            + self.edge_encoder.part(1, &code).index_select(0, &graph.receivers)
            + self.edge_encoder.part(2, &code).index_select(0, &graph.senders);
        (code, edge_first)
    }

    /// The literal propagation: per-edge effects, their mean, the node propagator.
    fn propagate_literal(&self, x: &Tensor, graph: &Graph, layout: &SceneLayout, prune_last: bool) -> Tensor {
        let kind = self.kind();
        let (code, edge_first) = self.encode(x, graph);
        let edge_code = self.edge_encoder.finish(edge_first);
        let edge_part = self.effect.part(0, &edge_code);
        let mut h = code.shallow_clone();
        let ones = Tensor::ones([graph.num_edges(), 1], (Kind::Float, x.device()));
        let inv_degree = aggregate(&ones, graph).clamp_min(1.0).reciprocal().to_kind(kind);
        let steps = self.cfg.propagation_steps;
        for step in 0..steps {
            let (rows, receivers, senders) = step_edges(graph, layout, prune_last && step + 1 == steps);
            let edge_part = rows.map_or_else(|| edge_part.shallow_clone(), |r| edge_part.index_select(0, &r));
            let first = &edge_part + self.effect.part(1, &h).index_select(0, &receivers) + self.effect.part(2, &h).index_select(0, &senders);
            let effects = self.effect.finish(first);
            let summed = Tensor::zeros([graph.num_nodes, effects.size()[1]], (kind, x.device())).index_add(0, &receivers, &effects);
            let update = self.node_update.part(0, &code) + self.node_update.part(1, &(summed * &inv_degree));
            h = self.cfg.activation.apply(&update) + h;
        }
        h
    }

    /// New object particles from the propagated states. `objects` `[B, O*P, 3]` (float),
    /// `h` `[B*N, H]`.
    pub(crate) fn move_objects(&self, objects: &Tensor, h: &Tensor, layout: &SceneLayout) -> Tensor {
        let b = objects.size()[0];
        let (o, p) = (layout.objects, layout.points);
        let hd = self.cfg.hidden_dim;
        let h = h.view([b, layout.nodes(), hd]).narrow(1, 0, o * p);
        let pooled = h.view([b, o, p, hd]).mean_dim([2i64].as_slice(), false, h.kind());
        let raw = self.rigid_head.forward(&pooled).to_kind(Kind::Float);
        let (r, t) = bounded_transform(&raw, self.cfg.rotation_bound_deg, self.cfg.translation_bound_m);
        let pts = objects.view([b, o, p, 3]);
        let centroid = pts.mean_dim([2i64].as_slice(), true, Kind::Float);
        let offsets = &pts - &centroid;
        // Row vectors: q' = q R^T.
        let rotated = offsets.matmul(&r.transpose(-1, -2));
        let mut moved = centroid + t.unsqueeze(2) + rotated;
        if let Some(head) = &self.residual_head {
            let res = head.forward(&h).to_kind(Kind::Float).tanh() * self.cfg.residual_bound_m;
            moved += res.view([b, o, p, 3]);
        }
        moved.view([b, o * p, 3])
    }
}

/// The node propagator after a step's mean of the effects' last hidden layer `mean`:
/// `h' = act(fixed + mean W_eff^T) + h`. The fixed part, the node code's and the folded effect
/// bias for the nodes that receive an effect, does not change from step to step: it is computed
/// once for the full steps, and for the pruned last step's receivers (object nodes only).
struct NodeUpdate<'a> {
    code_part: &'a Tensor,
    w: &'a DerivedWeights,
    activation: Activation,
    full_steps: Option<Tensor>,
}

impl NodeUpdate<'_> {
    fn apply(&mut self, h: &Tensor, mean: &Tensor, receivers: &Tensor, pruned: bool) -> Tensor {
        let fixed = |receivers: &Tensor| Tensor::zeros([h.size()[0], 1], (h.kind(), h.device())).index_fill(0, receivers, 1.0) * self.w.b_eff.unsqueeze(0) + self.code_part;
        let base = match (&self.full_steps, pruned) {
            (_, true) => fixed(receivers),
            (Some(f), false) => f.shallow_clone(),
            (None, false) => {
                let f = fixed(receivers);
                self.full_steps = Some(f.shallow_clone());
                f
            }
        };
        self.activation.apply(&base.addmm(mean, &self.w.w_eff_t)) + h
    }
}

/// One block of a propagation step in [`GraphNet::propagate_blocked`]: the effect MLP on the
/// block's edges (their rows of `edge_part`, through `rows` for a subset of the graph's edges)
/// and the mean of its last hidden layer into the block's nodes' rows of `mean_hidden` (zeros
/// for a block without edges).
#[allow(clippy::too_many_arguments)]
fn effect_block(
    block: &EdgeBlock,
    rows: Option<&Tensor>,
    receivers: &Tensor,
    senders: &Tensor,
    edge_part: &Tensor,
    (state_a, state_b): (&Tensor, &Tensor),
    inv_degree: &Tensor,
    mean_hidden: &Tensor,
    w: &DerivedWeights,
    activation: Activation,
    ek: Kind,
) {
    let (e0, len) = (block.edges.start as i64, block.edges.len() as i64);
    let (n0, nodes) = (block.nodes.start as i64, block.nodes.len() as i64);
    let mut out = mean_hidden.narrow(0, n0, nodes);
    if len == 0 {
        let _ = out.zero_();
        return;
    }
    let block_rows = rows.map(|r| r.narrow(0, e0, len));
    let values = match &block_rows {
        Some(_) => edge_part.shallow_clone(),
        None => edge_part.narrow(0, e0, len),
    };
    let (recv, send) = (receivers.narrow(0, e0, len), senders.narrow(0, e0, len));
    let act = fused::gather_add_relu(&EdgeBase::Rows { values: &values, rows: block_rows.as_ref() }, state_a, state_b, &recv, &send, ek).expect("the fused kernels apply (checked by `split`)");
    let (pre, bias) = hidden_pre(act, &w.effect_hidden, activation);
    assert!(fused::relu_mean_into_rows(&pre, bias.as_ref(), &recv, inv_degree, n0, &out), "the blocked mean applies");
}

/// [`GraphNet::hidden_layers_pre`] in the fused kernels' form (bias-free products, each bias
/// added by the pass that activates it), for [`GraphNet::propagate_blocked`]'s threads.
fn hidden_pre(act: Tensor, layers: &[(Tensor, Option<Tensor>)], activation: Activation) -> (Tensor, Option<Tensor>) {
    let mut h = act;
    for (i, (ws, bs)) in layers.iter().enumerate() {
        let y = h.to_kind(ws.kind()).linear(ws, None::<&Tensor>);
        if i + 1 == layers.len() {
            return (y, bs.as_ref().map(|b| b.shallow_clone()));
        }
        h = activation.apply_with_bias(y, bs.as_ref());
    }
    (h, None)
}

/// A block of the blocked propagation: edges `edges` of a sorted receiver list, whose receivers
/// all lie in `nodes`; the blocks' node ranges partition all nodes, their edge ranges all edges.
#[derive(Clone, Debug, PartialEq)]
struct EdgeBlock {
    edges: std::ops::Range<usize>,
    nodes: std::ops::Range<usize>,
}

/// `count` blocks (fewer where nodes have many edges) of about equal edge counts over
/// `receivers` (ascending, in `0..num_nodes`): block `i` ends at the receiver boundary nearest
/// to `E (i + 1) / count`, so no node's edges are split.
fn node_aligned_blocks(receivers: &[i64], num_nodes: usize, count: usize) -> Vec<EdgeBlock> {
    let e = receivers.len();
    let count = count.clamp(1, e.max(1));
    let mut blocks = Vec::with_capacity(count);
    let (mut e0, mut n0) = (0usize, 0usize);
    for i in 0..count {
        let ideal = e * (i + 1) / count;
        let e1 = if i + 1 == count || ideal >= e {
            e
        } else {
            // The boundaries around `ideal`: the start of its receiver's edges and their end.
            let r = receivers[ideal];
            let (start, end) = (receivers.partition_point(|&x| x < r), receivers.partition_point(|&x| x <= r));
            // (The end where the start would leave this block empty.)
            if start > e0 && ideal - start <= end - ideal {
                start
            } else {
                end
            }
        };
        // (A previous block may already reach past this one's share.)
        let e1 = e1.max(e0);
        if e1 == e0 && e1 < e {
            continue;
        }
        let n1 = if e1 < e { receivers[e1] as usize } else { num_nodes };
        blocks.push(EdgeBlock { edges: e0..e1, nodes: n0..n1 });
        (e0, n0) = (e1, n1);
        if e1 == e {
            break;
        }
    }
    blocks
}

/// `1 / max(1, incoming edges)` per node, `[N, 1]` float32: counted in one loop on the CPU at
/// inference (five libtorch ops otherwise).
fn inverse_degree(graph: &Graph) -> Tensor {
    if fused::enabled() && graph.receivers.device() == Device::Cpu && !graph.features.requires_grad() {
        let mut count = vec![0u32; graph.num_nodes as usize];
        for r in Vec::<i64>::try_from(&graph.receivers).expect("int64 receivers") {
            count[r as usize] += 1;
        }
        let inv: Vec<f32> = count.iter().map(|&c| 1.0 / c.max(1) as f32).collect();
        return Tensor::from_slice(&inv).view([graph.num_nodes, 1]);
    }
    let ones = Tensor::ones([graph.num_edges(), 1], (Kind::Float, graph.receivers.device()));
    aggregate(&ones, graph).clamp_min(1.0).reciprocal()
}

/// The edges a propagation step computes: all, or (`to_objects_only`) those ending at an object
/// node, as (which of the graph's edges, `None` for all; receivers; senders).
fn step_edges(graph: &Graph, layout: &SceneLayout, to_objects_only: bool) -> (Option<Tensor>, Tensor, Tensor) {
    match (to_objects_only, fused::enabled() && graph.receivers.device() == Device::Cpu) {
        (true, true) => edges_to_objects_loops(graph, layout),
        (true, false) => edges_to_objects_libtorch(graph, layout),
        (false, _) => (None, graph.receivers.shallow_clone(), graph.senders.shallow_clone()),
    }
}

/// The edges that end at an object node, in one loop on the CPU (six libtorch ops otherwise).
fn edges_to_objects_loops(graph: &Graph, layout: &SceneLayout) -> (Option<Tensor>, Tensor, Tensor) {
    let (receivers, senders) = (Vec::<i64>::try_from(&graph.receivers).expect("int64 receivers"), Vec::<i64>::try_from(&graph.senders).expect("int64 senders"));
    let (mut keep, mut r, mut s) = (Vec::new(), Vec::new(), Vec::new());
    for (e, (&rv, &sv)) in receivers.iter().zip(&senders).enumerate() {
        if rv.rem_euclid(layout.nodes()) < layout.object_nodes() {
            keep.push(e as i64);
            r.push(rv);
            s.push(sv);
        }
    }
    (Some(Tensor::from_slice(&keep)), Tensor::from_slice(&r), Tensor::from_slice(&s))
}

/// [`edges_to_objects_loops`] in libtorch ops (any device).
fn edges_to_objects_libtorch(graph: &Graph, layout: &SceneLayout) -> (Option<Tensor>, Tensor, Tensor) {
    let keep = graph.receivers.remainder(layout.nodes()).lt(layout.object_nodes()).nonzero().squeeze_dim(1);
    let (receivers, senders) = (graph.receivers.index_select(0, &keep), graph.senders.index_select(0, &keep));
    (Some(keep), receivers, senders)
}

/// Rotation matrices `[.., 3, 3]` and translations `[.., 3]` from raw head outputs `[.., 6]`:
/// Euler angles `tanh(raw[0..3]) x bound` (R = Rz(c) Ry(b) Rx(a)) and `tanh(raw[3..6]) x bound`.
pub fn bounded_transform(raw: &Tensor, rotation_bound_deg: f64, translation_bound_m: f64) -> (Tensor, Tensor) {
    if fused::applies_f32(raw) {
        bounded_transform_loops(raw, rotation_bound_deg, translation_bound_m)
    } else {
        bounded_transform_libtorch(raw, rotation_bound_deg, translation_bound_m)
    }
}

/// [`bounded_transform`] in libtorch ops (differentiable).
fn bounded_transform_libtorch(raw: &Tensor, rotation_bound_deg: f64, translation_bound_m: f64) -> (Tensor, Tensor) {
    let angles = raw.narrow(-1, 0, 3).tanh() * rotation_bound_deg.to_radians();
    let t = raw.narrow(-1, 3, 3).tanh() * translation_bound_m;
    (euler_to_matrix(&angles), t)
}

/// [`bounded_transform`] in a loop over the rows, for float32 CPU outputs that need no gradient
/// (inference): the ~40 libtorch ops of the Euler matrices on a few rows cost ~0.1 ms.
fn bounded_transform_loops(raw: &Tensor, rotation_bound_deg: f64, translation_bound_m: f64) -> (Tensor, Tensor) {
    let size = raw.size();
    let lead = &size[..size.len() - 1];
    let v = Vec::<f32>::try_from(raw.detach().contiguous().view([-1])).expect("float32 head outputs");
    let (rb, tb) = (rotation_bound_deg.to_radians() as f32, translation_bound_m as f32);
    let (mut r, mut t) = (Vec::with_capacity(v.len() / 6 * 9), Vec::with_capacity(v.len() / 2));
    for row in v.chunks_exact(6) {
        let (a, b, c) = (row[0].tanh() * rb, row[1].tanh() * rb, row[2].tanh() * rb);
        let (ca, sa, cb, sb, cc, sc) = (a.cos(), a.sin(), b.cos(), b.sin(), c.cos(), c.sin());
        r.extend_from_slice(&[cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa, sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa, -sb, cb * sa, cb * ca]);
        t.extend(row[3..].iter().map(|x| x.tanh() * tb));
    }
    let shape = |tail: &[i64]| lead.iter().chain(tail).copied().collect::<Vec<i64>>();
    (Tensor::from_slice(&r).view(shape(&[3, 3]).as_slice()), Tensor::from_slice(&t).view(shape(&[3]).as_slice()))
}

/// `R = Rz(angles[2]) Ry(angles[1]) Rx(angles[0])`, `[.., 3] -> [.., 3, 3]`.
pub fn euler_to_matrix(angles: &Tensor) -> Tensor {
    let (a, b, c) = (angles.select(-1, 0), angles.select(-1, 1), angles.select(-1, 2));
    let (ca, sa, cb, sb, cc, sc) = (a.cos(), a.sin(), b.cos(), b.sin(), c.cos(), c.sin());
    let rows = [[&cc * &cb, &cc * &sb * &sa - &sc * &ca, &cc * &sb * &ca + &sc * &sa], [&sc * &cb, &sc * &sb * &sa + &cc * &ca, &sc * &sb * &ca - &cc * &sa], [-&sb, &cb * &sa, &cb * &ca]];
    let rows: Vec<Tensor> = rows.iter().map(|r| Tensor::stack(r, -1)).collect();
    Tensor::stack(&rows, -2)
}

/// Node features of a scene batch: `[B*N, F]`.
/// `objects` `[B, O*P, 3]`, `tools_prev`/`tools_now` `[B, T*P, 3]`, `physics` `[B, O, D]`,
/// `codes` optional `([B, T*P, C], [B, T*P, C])` at t-1 and t.
pub(crate) fn node_features(layout: &SceneLayout, objects: &Tensor, tools_prev: &Tensor, tools_now: &Tensor, physics: &Tensor, codes: Option<(&Tensor, &Tensor)>) -> Tensor {
    let mut inputs = [objects, tools_prev, tools_now, physics].into_iter().chain(codes.map(|c| c.0)).chain(codes.map(|c| c.1));
    if inputs.all(fused::applies_f32) {
        node_features_loops(layout, objects, tools_prev, tools_now, physics, codes)
    } else {
        node_features_libtorch(layout, objects, tools_prev, tools_now, physics, codes)
    }
}

/// [`node_features`] in libtorch ops (differentiable).
fn node_features_libtorch(layout: &SceneLayout, objects: &Tensor, tools_prev: &Tensor, tools_now: &Tensor, physics: &Tensor, codes: Option<(&Tensor, &Tensor)>) -> Tensor {
    let b = objects.size()[0];
    let (o, t, p) = (layout.objects, layout.tools, layout.points);
    let d = physics.size()[2];
    let opts = (objects.kind(), objects.device());
    let centred = |x: &Tensor, groups: i64| {
        let g = x.view([b, groups, p, 3]);
        (&g - g.mean_dim([2i64].as_slice(), true, Kind::Float)).view([b, groups * p, 3])
    };
    let action = Tensor::cat(&[Tensor::zeros([b, o * p, 3], opts), tools_now - tools_prev], 1);
    let offset = Tensor::cat(&[centred(objects, o), centred(tools_prev, t)], 1);
    let phys = Tensor::cat(&[physics.unsqueeze(2).expand([b, o, p, d], false).reshape([b, o * p, d]), Tensor::zeros([b, t * p, d], opts)], 1);
    let mut parts = vec![action];
    if let Some((prev, now)) = codes {
        let c = prev.size()[2];
        parts.push(Tensor::cat(&[Tensor::zeros([b, o * p, 2 * c], opts), Tensor::cat(&[prev, now], 2)], 1));
    }
    parts.push(offset);
    parts.push(phys);
    let x = Tensor::cat(&parts, 2);
    let f = x.size()[2];
    x.view([b * layout.nodes(), f])
}

/// [`node_features`] in one loop over the nodes, for float32 CPU inputs that need no gradient
/// (about 15 libtorch ops otherwise). A test checks the two agree.
fn node_features_loops(layout: &SceneLayout, objects: &Tensor, tools_prev: &Tensor, tools_now: &Tensor, physics: &Tensor, codes: Option<(&Tensor, &Tensor)>) -> Tensor {
    let floats = |t: &Tensor| Vec::<f32>::try_from(t.contiguous().view([-1])).expect("float32 inputs");
    let b = objects.size()[0] as usize;
    let (o, t, p) = (layout.objects as usize, layout.tools as usize, layout.points as usize);
    let d = physics.size()[2] as usize;
    let c = codes.map_or(0, |c| c.0.size()[2] as usize);
    let (objects, prev, now, physics) = (floats(objects), floats(tools_prev), floats(tools_now), floats(physics));
    let codes = codes.map(|(a, b)| (floats(a), floats(b)));
    let f = 3 + 2 * c + 3 + d;
    let mut x = Vec::with_capacity(b * layout.nodes() as usize * f);
    // Offsets from the mean of the group's points (`groups` groups of p in scene `scene`).
    let offsets = |points: &[f32], groups: usize, scene: usize, group: usize| -> Vec<[f32; 3]> {
        let rows: Vec<[f32; 3]> = (0..p).map(|j| std::array::from_fn(|k| points[((scene * groups + group) * p + j) * 3 + k])).collect();
        let mut mean = [0.0f32; 3];
        rows.iter().for_each(|r| (0..3).for_each(|k| mean[k] += r[k]));
        mean.iter_mut().for_each(|m| *m /= p as f32);
        rows.iter().map(|r| std::array::from_fn(|k| r[k] - mean[k])).collect()
    };
    for scene in 0..b {
        for object in 0..o {
            let phys = &physics[(scene * o + object) * d..][..d];
            for offset in offsets(&objects, o, scene, object) {
                x.extend_from_slice(&[0.0; 3]);
                x.extend(std::iter::repeat_n(0.0, 2 * c));
                x.extend_from_slice(&offset);
                x.extend_from_slice(phys);
            }
        }
        for tool in 0..t {
            for (j, offset) in offsets(&prev, t, scene, tool).into_iter().enumerate() {
                let row = (scene * t + tool) * p + j;
                x.extend((0..3).map(|k| now[row * 3 + k] - prev[row * 3 + k]));
                if let Some((a, b)) = &codes {
                    x.extend_from_slice(&a[row * c..][..c]);
                    x.extend_from_slice(&b[row * c..][..c]);
                }
                x.extend_from_slice(&offset);
                x.extend(std::iter::repeat_n(0.0, d));
            }
        }
    }
    Tensor::from_slice(&x).view([(b * layout.nodes() as usize) as i64, f as i64])
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::graph::radius_graph;
    use proptest::prelude::*;

    /// One box and two bubbles of 20 points each: the scene the model's tests use.
    pub(crate) fn layout() -> SceneLayout {
        SceneLayout { objects: 1, tools: 2, points: 20 }
    }

    /// A box's 20 points and two bubbles' 20 points each, near each other; batch `b`.
    pub(crate) fn scene(b: i64) -> (Tensor, Tensor, Tensor) {
        let grid = |x0: f32, y0: f32| -> Vec<f32> { (0..20).flat_map(|i| [x0 + 0.01 * (i % 5) as f32, y0 + 0.01 * (i / 5) as f32, 0.02 + 0.001 * i as f32]).collect() };
        let objects = Tensor::from_slice(&grid(0.4, 0.0)).view([1, 20, 3]).repeat([b, 1, 1]);
        let tools: Vec<f32> = [grid(0.3, 0.05), grid(0.3, -0.05)].concat();
        let tools_prev = Tensor::from_slice(&tools).view([1, 40, 3]).repeat([b, 1, 1]);
        let tools_now = &tools_prev + Tensor::from_slice(&[0.005f32, 0.0, 0.0]).view([1, 1, 3]);
        (objects, tools_prev, tools_now)
    }

    #[test]
    fn the_folded_propagation_equals_the_literal_one() {
        // The two forms associate the same products differently, so float32 rounding differs:
        // the bound is relative to the output's scale (a wrong fold is off by O(1) of it).
        let _rng = crate::seeded_torch(0);
        let mut worst = 0.0f64;
        for seed in 0..50 {
            tch::manual_seed(seed);
            let vs = nn::VarStore::new(Device::Cpu);
            let l = layout();
            let net = GraphNet::new(&vs.root(), &DynamicsConfig { hidden_dim: 24, ..Default::default() }, 22).unwrap();
            let (objects, tools, _) = scene(2);
            // One node far from everything: no incoming edges (the masked bias).
            tch::no_grad(|| objects.get(0).get(0).copy_(&Tensor::from_slice(&[5.0f32, 5.0, 5.0])));
            let graph = radius_graph(&Tensor::cat(&[&objects, &tools], 1), 0.15);
            let x = Tensor::randn([2 * l.nodes(), 22], (Kind::Float, Device::Cpu));
            // With gradients the folded form runs on libtorch ops; without, on the fused kernels.
            for (prune, grad) in [(false, true), (true, true), (false, false), (true, false)] {
                let literal = net.propagate_literal(&x, &graph, &l, prune);
                let runs = fused::runs_on_this_thread();
                let off = fused::EdgeBlocks::Off;
                let folded = if grad { net.propagate_folded_in(&x, &graph, &l, prune, off) } else { tch::no_grad(|| net.propagate_folded_in(&x, &graph, &l, prune, off)) };
                // Without gradients: the edge encoder's first layer and its hidden layer's bias
                // and ReLU, and per step the first layer and the mean (3 steps); none with.
                assert_eq!(fused::runs_on_this_thread() - runs, if grad { 0 } else { 8 });
                let scale = literal.abs().max().double_value(&[]);
                let diff = (&literal - &folded).abs().max().double_value(&[]);
                worst = worst.max(diff / scale);
                assert!(scale > 0.1 && diff <= 1e-4 * scale, "seed {seed}, prune {prune}, grad {grad}: max diff {diff} at output scale {scale}");
            }
        }
        // Over 200 seeds the worst was 8.3e-7 of the scale: the bound leaves 100x for other CPUs.
        println!("worst relative difference {worst:e}");
    }

    #[test]
    fn edge_blocks_end_at_receiver_boundaries_and_cover_everything() {
        // Receivers of 12 nodes: none for 0, 1 and 9; node 5 has 7 edges.
        let recv: Vec<i64> = [2, 2, 3, 4, 4, 4, 5, 5, 5, 5, 5, 5, 5, 6, 7, 7, 8, 10, 10, 11].to_vec();
        for count in [1, 2, 3, 4, 6, 19, 20, 100] {
            let blocks = node_aligned_blocks(&recv, 12, count);
            assert!(blocks.len() <= count, "count {count}: {blocks:?}");
            assert_eq!((blocks[0].edges.start, blocks[0].nodes.start), (0, 0));
            assert_eq!((blocks.last().unwrap().edges.end, blocks.last().unwrap().nodes.end), (recv.len(), 12));
            for pair in blocks.windows(2) {
                assert_eq!(pair[0].edges.end, pair[1].edges.start, "count {count}: {blocks:?}");
                assert_eq!(pair[0].nodes.end, pair[1].nodes.start, "count {count}: {blocks:?}");
            }
            for b in &blocks {
                assert!(!b.edges.is_empty(), "count {count}: an empty block {b:?}");
                assert!(recv[b.edges.clone()].iter().all(|&r| b.nodes.contains(&(r as usize))), "count {count}: {b:?}");
                // No block is more than the largest node's edges (7) away from an even share.
                assert!(b.edges.len() <= recv.len().div_ceil(count) + 7, "count {count}: {b:?}");
            }
        }
        // Two halves: edge 10 is one of node 5's (edges 6..13); its end is the nearer boundary.
        assert_eq!(node_aligned_blocks(&recv, 12, 2), vec![EdgeBlock { edges: 0..13, nodes: 0..6 }, EdgeBlock { edges: 13..20, nodes: 6..12 }]);
        assert_eq!(node_aligned_blocks(&[], 4, 3), vec![EdgeBlock { edges: 0..0, nodes: 0..4 }]);
        // Trailing nodes without edges belong to the last block.
        assert_eq!(node_aligned_blocks(&[0, 0, 1], 5, 2), vec![EdgeBlock { edges: 0..2, nodes: 0..1 }, EdgeBlock { edges: 2..3, nodes: 1..5 }]);
    }

    #[test]
    fn the_blocked_propagation_equals_the_layer_by_layer_one() {
        // Each block runs the same products on its rows and averages each node's edges in one
        // block in the same order, so the numbers match the layer-by-layer form's to the
        // product's row-count-dependent rounding (the same here); bfloat16 per-edge products too.
        let _rng = crate::seeded_torch(5);
        for seed in 0..6 {
            tch::manual_seed(seed);
            let vs = nn::VarStore::new(Device::Cpu);
            let l = layout();
            let mut net = GraphNet::new(&vs.root(), &DynamicsConfig { hidden_dim: 24, ..Default::default() }, 22).unwrap();
            let (objects, tools, _) = scene(3);
            // An isolated node (no incoming edges) and a far cluster.
            tch::no_grad(|| objects.get(1).get(0).copy_(&Tensor::from_slice(&[5.0f32, 5.0, 5.0])));
            let graph = radius_graph(&Tensor::cat(&[&objects, &tools], 1), 0.15);
            let x = Tensor::randn([3 * l.nodes(), 22], (Kind::Float, Device::Cpu));
            for products in [None, Some(Kind::BFloat16)] {
                net.set_edge_products(products);
                for prune in [false, true] {
                    let reference = tch::no_grad(|| net.propagate_folded_in(&x, &graph, &l, prune, fused::EdgeBlocks::Off));
                    let scale = reference.abs().max().double_value(&[]);
                    // One node's edges per block (59), a few nodes', a third of the graph, all.
                    for rows in [1usize, 40, 200, 3500, 1 << 20] {
                        let runs = fused::runs_on_this_thread();
                        let blocked = tch::no_grad(|| net.propagate_folded_in(&x, &graph, &l, prune, fused::EdgeBlocks::Rows(rows)));
                        assert!(fused::runs_on_this_thread() > runs, "the kernels ran (counted for this thread)");
                        let diff = (&blocked - &reference).abs().max().double_value(&[]);
                        assert!(scale > 0.1 && diff <= 1e-5 * scale, "seed {seed}, {products:?}, prune {prune}, blocks of {rows}: max diff {diff} at scale {scale}");
                    }
                }
            }
        }
    }

    /// A width-24 graph network on 22 input features, [`scene`]'s `b` scenes' graph and random
    /// node features (draws from libtorch's generator: seed it first).
    fn small_net(b: i64) -> (nn::VarStore, GraphNet, Graph, Tensor) {
        let vs = nn::VarStore::new(Device::Cpu);
        let net = GraphNet::new(&vs.root(), &DynamicsConfig { hidden_dim: 24, ..Default::default() }, 22).unwrap();
        let (objects, tools, _) = scene(b);
        let graph = radius_graph(&Tensor::cat(&[&objects, &tools], 1), 0.15);
        let x = Tensor::randn([b * layout().nodes(), 22], (Kind::Float, Device::Cpu));
        (vs, net, graph, x)
    }

    #[test]
    fn the_cached_derived_weights_follow_every_weight_change() {
        let _rng = crate::seeded_torch(3);
        let (vs, net, graph, x) = small_net(1);
        let l = layout();
        let folded = || tch::no_grad(|| net.propagate_folded(&x, &graph, &l, false));
        let first = folded();
        let cached = net.derived.borrow().clone().expect("inference caches the derived weights");
        assert!(Rc::ptr_eq(&cached, &tch::no_grad(|| net.derived_weights(Kind::Float))), "unchanged weights reuse the cache");
        // An in-place change of any source weight (an optimiser step, a load) is seen: one of
        // each folded pair, a stacked part and a hidden layer's bias, in turn.
        let mut previous = first;
        for name in ["edge_encoder.l2.weight", "node_update.l0_part1.weight", "effect.l0_part2.weight", "effect.l1.bias", "node_update.l0_part0.bias"] {
            let v = vs.variables().remove(name).unwrap_or_else(|| panic!("no variable {name}"));
            tch::no_grad(|| {
                let _ = v.shallow_clone().g_add_(&(v.randn_like() * 0.1));
            });
            let now = folded();
            let literal = net.propagate_literal(&x, &graph, &l, false);
            let scale = literal.abs().max().double_value(&[]);
            assert!((&now - &literal).abs().max().double_value(&[]) <= 1e-4 * scale, "{name}: the cached form missed the change");
            assert!((&now - &previous).abs().max().double_value(&[]) > 1e-3 * scale, "{name}: the change should move the output");
            previous = now;
        }
    }

    #[test]
    fn the_loop_bounded_transform_equals_the_libtorch_one() {
        let _rng = crate::seeded_torch(5);
        let raw = Tensor::randn([4, 3, 6], (Kind::Float, Device::Cpu)) * 2.0;
        let (r, t) = bounded_transform_loops(&raw, 30.0, 0.05);
        let (r_libtorch, t_libtorch) = bounded_transform_libtorch(&raw, 30.0, 0.05);
        assert_eq!((r.size(), t.size()), (vec![4, 3, 3, 3], vec![4, 3, 3]));
        assert!(r.allclose(&r_libtorch, 1e-5, 1e-6, false), "rotations differ by {}", (&r - &r_libtorch).abs().max());
        assert!(t.allclose(&t_libtorch, 1e-5, 1e-7, false), "translations differ by {}", (&t - &t_libtorch).abs().max());
        // Outputs that need a gradient take the libtorch form.
        assert!(bounded_transform(&raw.set_requires_grad(true), 30.0, 0.05).0.requires_grad());
    }

    #[test]
    fn the_loop_edge_selection_and_degree_equal_the_libtorch_ones() {
        let (objects, tools, _) = scene(3);
        let graph = radius_graph(&Tensor::cat(&[&objects, &tools], 1), 0.15);
        let (loops, libtorch) = (edges_to_objects_loops(&graph, &layout()), edges_to_objects_libtorch(&graph, &layout()));
        let ints = |t: &Tensor| Vec::<i64>::try_from(t).unwrap();
        assert!(ints(&loops.1).len() > 100 && ints(&loops.1).len() < graph.num_edges() as usize);
        assert_eq!(ints(loops.0.as_ref().unwrap()), ints(libtorch.0.as_ref().unwrap()));
        assert_eq!((ints(&loops.1), ints(&loops.2)), (ints(&libtorch.1), ints(&libtorch.2)));
        let ones = Tensor::ones([graph.num_edges(), 1], (Kind::Float, Device::Cpu));
        let want = aggregate(&ones, &graph).clamp_min(1.0).reciprocal();
        assert!(inverse_degree(&graph).allclose(&want, 1e-7, 0.0, false));
    }

    #[test]
    fn the_loop_node_features_equal_the_libtorch_ones() {
        let _rng = crate::seeded_torch(9);
        let l = SceneLayout { objects: 2, tools: 2, points: 20 };
        let opts = (Kind::Float, Device::Cpu);
        let (objects, prev) = (Tensor::rand([3, 40, 3], opts), Tensor::rand([3, 40, 3], opts));
        let now = &prev + Tensor::randn([3, 40, 3], opts) * 0.01;
        let physics = Tensor::randn([3, 2, 16], opts);
        let (ca, cb) = (Tensor::randn([3, 40, 5], opts), Tensor::randn([3, 40, 5], opts));
        for codes in [Some((&ca, &cb)), None] {
            let loops = node_features_loops(&l, &objects, &prev, &now, &physics, codes);
            let libtorch = node_features_libtorch(&l, &objects, &prev, &now, &physics, codes);
            assert_eq!(loops.size(), libtorch.size());
            // One float32 rounding of the offsets (the means sum in another order).
            assert!(loops.allclose(&libtorch, 1e-6, 1e-6, false), "{}", (&loops - &libtorch).abs().max());
        }
    }

    #[test]
    fn the_pruned_last_step_gives_the_same_object_states() {
        let _rng = crate::seeded_torch(11);
        let (_vs, net, graph, x) = small_net(3);
        let l = layout();
        let (full, pruned) = (net.propagate_folded(&x, &graph, &l, false), net.propagate_folded(&x, &graph, &l, true));
        let objects_of = |h: &Tensor| h.view([3, l.nodes(), 24]).narrow(1, 0, l.object_nodes());
        assert!(objects_of(&full).allclose(&objects_of(&pruned), 1e-5, 1e-6, false));
        // The tool nodes' states do differ: the shortcut is not a no-op.
        assert!(!full.allclose(&pruned, 1e-5, 1e-6, false));
    }

    #[test]
    fn the_split_first_layer_equals_a_layer_on_the_concatenated_input() {
        let _rng = crate::seeded_torch(12);
        let vs = nn::VarStore::new(Device::Cpu);
        let m = SplitMlp::new(&vs.root(), &[4, 6], 8, 3, 3, Activation::Relu);
        let (a, b) = (Tensor::randn([5, 4], (Kind::Float, Device::Cpu)), Tensor::randn([5, 6], (Kind::Float, Device::Cpu)));
        let split = m.finish(m.part(0, &a) + m.part(1, &b));
        // The same weights as one [8, 10] matrix on concat(a, b).
        let w = Tensor::cat(&[&m.first[0].ws, &m.first[1].ws], 1);
        let joined = Tensor::cat(&[&a, &b], 1).matmul(&w.tr()) + m.first[0].bs.as_ref().unwrap();
        assert!(split.allclose(&m.finish(joined), 1e-5, 1e-6, false));
    }

    /// Euler angles back from R = Rz(c) Ry(b) Rx(a) (|b| < 90 deg).
    fn euler_of(r: &[f32]) -> [f64; 3] {
        let (r00, r10, r20, r21, r22) = (r[0] as f64, r[3] as f64, r[6] as f64, r[7] as f64, r[8] as f64);
        [r21.atan2(r22), (-r20).asin(), r10.atan2(r00)]
    }

    proptest! {
        #[test]
        fn rotations_stay_within_the_bound_for_any_output(raw in proptest::collection::vec(-1e6f32..1e6, 6)) {
            let (r, t) = bounded_transform(&Tensor::from_slice(&raw), 30.0, 0.05);
            let r: Vec<f32> = Vec::try_from(r.reshape([-1])).unwrap();
            let t: Vec<f32> = Vec::try_from(t).unwrap();
            // Orthonormal with determinant 1, each Euler angle within 30 degrees (a hair of float
            // slack), each translation component within 5 cm.
            let m = |i: usize, j: usize| r[i * 3 + j] as f64;
            for i in 0..3 {
                for j in 0..3 {
                    let dot: f64 = (0..3).map(|k| m(k, i) * m(k, j)).sum();
                    let want = if i == j { 1.0 } else { 0.0 };
                    prop_assert!((dot - want).abs() < 1e-5, "column dot {} vs {}", dot, want);
                }
            }
            let det = m(0, 0) * (m(1, 1) * m(2, 2) - m(1, 2) * m(2, 1)) - m(0, 1) * (m(1, 0) * m(2, 2) - m(1, 2) * m(2, 0)) + m(0, 2) * (m(1, 0) * m(2, 1) - m(1, 1) * m(2, 0));
            prop_assert!((det - 1.0).abs() < 1e-5);
            for a in euler_of(&r) {
                prop_assert!(a.abs() <= 30f64.to_radians() + 1e-5, "angle {} deg", a.to_degrees());
            }
            for x in t {
                prop_assert!(x.abs() <= 0.05 + 1e-7);
            }
        }
    }
}
