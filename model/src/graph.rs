//! The particle graph (paper section 3.C, appendix A.2; DESIGN.md section 3): object particles
//! (20 per object) and tool particles (20 per bubble) are the nodes of one graph per scene, and
//! every ordered pair closer than the radius (0.15 m) is an edge, rebuilt from the current
//! positions at every step. Many scenes are batched: node `i` of scene `b` is flat node
//! `b * N + i`, and the edges of all scenes form one list, so message passing is a gather, a
//! batched MLP and a scatter-add, with no loop over scenes.
//!
//! Edge feature (the authors' code): `(p_receiver - p_sender) / r` and its norm, 4 numbers.

use tch::{Kind, Tensor};

/// The edges of a batch of scenes.
#[derive(Debug)]
pub struct Graph {
    /// `[E]` flat index of each edge's receiving node.
    pub receivers: Tensor,
    /// `[E]` flat index of each edge's sending node.
    pub senders: Tensor,
    /// `[E, 4]`: relative position over the radius, and its norm; differentiable in the
    /// positions.
    pub features: Tensor,
    /// `B * N`.
    pub num_nodes: i64,
}

impl Graph {
    pub fn num_edges(&self) -> i64 {
        self.receivers.size()[0]
    }
}

/// Every ordered pair `(i, j)`, `i != j`, of the same scene with `|p_i - p_j| < radius`.
/// `positions` is `[B, N, 3]`. The edge set is not differentiable (a pair is in or out); the
/// features are. At inference (float32 on the CPU, no gradient) the pairs are tested in plain
/// loops (`radius_graph_loops`); otherwise in libtorch ops (`radius_graph_libtorch`); a test
/// checks they agree.
pub fn radius_graph(positions: &Tensor, radius: f64) -> Graph {
    if crate::fused::applies_f32(positions) {
        radius_graph_loops(positions, radius)
    } else {
        radius_graph_libtorch(positions, radius)
    }
}

/// [`radius_graph`] in libtorch ops: the pairwise distances as a `[B, N, N]` tensor, its
/// nonzeros, gathers for the features (differentiable).
fn radius_graph_libtorch(positions: &Tensor, radius: f64) -> Graph {
    let size = positions.size();
    let (b, n) = (size[0], size[1]);
    let device = positions.device();
    let selection = tch::no_grad(|| {
        let p = positions.detach();
        let diff = p.unsqueeze(2) - p.unsqueeze(1);
        let d2 = (&diff * &diff).sum_dim_intlist([-1i64].as_slice(), false, Kind::Float);
        let not_self = Tensor::eye(n, (Kind::Bool, device)).logical_not().unsqueeze(0);
        d2.lt(radius * radius).logical_and(&not_self).nonzero()
    });
    // selection: [E, 3] rows (scene, receiver, sender), in scene-major, receiver-major order.
    let scene = selection.select(1, 0);
    let receivers = &scene * n + selection.select(1, 1);
    let senders = &scene * n + selection.select(1, 2);
    let flat = positions.reshape([b * n, 3]);
    let rel = (flat.index_select(0, &receivers) - flat.index_select(0, &senders)) / radius;
    let norm = rel.norm_scalaropt_dim(2, [-1i64].as_slice(), true);
    let features = Tensor::cat(&[rel, norm], 1);
    Graph { receivers, senders, features, num_nodes: b * n }
}

/// [`radius_graph`] in plain loops over the pairs, for float32 CPU positions whose features need
/// no gradient (inference): the same edges in the same order and the same features as
/// [`radius_graph_libtorch`] (the squared distance compared in float32, as there). At batch 1 the
/// dozen libtorch ops cost ~0.35 ms for 80 nodes; this takes a few microseconds.
fn radius_graph_loops(positions: &Tensor, radius: f64) -> Graph {
    let size = positions.size();
    let (b, n) = (size[0] as usize, size[1] as usize);
    let p = Vec::<f32>::try_from(positions.detach().contiguous().view([-1])).expect("float32 positions");
    let (r, r2) = (radius as f32, (radius * radius) as f32);
    let (mut receivers, mut senders, mut features) = (Vec::new(), Vec::new(), Vec::new());
    for scene in 0..b {
        let pts = &p[scene * n * 3..(scene + 1) * n * 3];
        for i in 0..n {
            let pi = &pts[i * 3..i * 3 + 3];
            for j in 0..n {
                let pj = &pts[j * 3..j * 3 + 3];
                let d = [pi[0] - pj[0], pi[1] - pj[1], pi[2] - pj[2]];
                if i == j || d[0] * d[0] + d[1] * d[1] + d[2] * d[2] >= r2 {
                    continue;
                }
                receivers.push((scene * n + i) as i64);
                senders.push((scene * n + j) as i64);
                let rel = [d[0] / r, d[1] / r, d[2] / r];
                let norm = (rel.iter().map(|&x| x as f64 * x as f64).sum::<f64>()).sqrt() as f32;
                features.extend_from_slice(&[rel[0], rel[1], rel[2], norm]);
            }
        }
    }
    let e = receivers.len() as i64;
    Graph { receivers: Tensor::from_slice(&receivers), senders: Tensor::from_slice(&senders), features: Tensor::from_slice(&features).view([e, 4]), num_nodes: (b * n) as i64 }
}

/// Sums `values` `[E, D]` into their receivers: `[num_nodes, D]`.
pub fn aggregate(values: &Tensor, graph: &Graph) -> Tensor {
    let d = values.size()[1];
    Tensor::zeros([graph.num_nodes, d], (values.kind(), values.device())).index_add(0, &graph.receivers, values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    /// Deterministic pseudo-random positions in a 0.4 m cube.
    fn positions(b: usize, n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (0..b * n * 3)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((s >> 40) as f32 / (1u64 << 24) as f32) * 0.4
            })
            .collect()
    }

    #[test]
    fn edges_match_a_brute_force_radius_search() {
        let (b, n, r) = (3usize, 50usize, 0.15f32);
        let p = positions(b, n, 7);
        let g = radius_graph(&Tensor::from_slice(&p).view([b as i64, n as i64, 3]), r as f64);
        let recv = Vec::<i64>::try_from(&g.receivers).unwrap();
        let send = Vec::<i64>::try_from(&g.senders).unwrap();
        let mut got: Vec<(i64, i64)> = recv.iter().copied().zip(send.iter().copied()).collect();
        let mut want = Vec::new();
        for s in 0..b {
            for i in 0..n {
                for j in 0..n {
                    let d: f32 = (0..3).map(|k| (p[(s * n + i) * 3 + k] - p[(s * n + j) * 3 + k]).powi(2)).sum::<f32>().sqrt();
                    if i != j && d < r {
                        want.push(((s * n + i) as i64, (s * n + j) as i64));
                    }
                }
            }
        }
        got.sort();
        assert_eq!(got, want);
        assert!(want.len() > 100, "the test should have many edges, has {}", want.len());
        // Features: relative position over r and its norm, for every edge.
        let f = Vec::<f32>::try_from(g.features.reshape([-1])).unwrap();
        for (e, (&i, &j)) in recv.iter().zip(&send).enumerate() {
            let rel: Vec<f32> = (0..3).map(|k| (p[i as usize * 3 + k] - p[j as usize * 3 + k]) / r).collect();
            let norm = rel.iter().map(|x| x * x).sum::<f32>().sqrt();
            for k in 0..3 {
                assert!((f[e * 4 + k] - rel[k]).abs() < 1e-5);
            }
            assert!((f[e * 4 + 3] - norm).abs() < 1e-5 && norm < 1.0);
        }
    }

    #[test]
    fn the_loop_graph_equals_the_libtorch_one() {
        let (b, n) = (4usize, 60usize);
        let p = Tensor::from_slice(&positions(b, n, 11)).view([b as i64, n as i64, 3]);
        let (loops, libtorch) = (radius_graph_loops(&p, 0.15), radius_graph_libtorch(&p, 0.15));
        assert!(loops.num_edges() > 500, "{} edges", loops.num_edges());
        assert_eq!(Vec::<i64>::try_from(&loops.receivers).unwrap(), Vec::<i64>::try_from(&libtorch.receivers).unwrap());
        assert_eq!(Vec::<i64>::try_from(&loops.senders).unwrap(), Vec::<i64>::try_from(&libtorch.senders).unwrap());
        assert_eq!(loops.num_nodes, libtorch.num_nodes);
        let diff = (&loops.features - &libtorch.features).abs().max().double_value(&[]);
        assert!(diff < 1e-6, "features differ by {diff}");
        // Positions that need a gradient take the libtorch form, whose features carry it.
        let q = p.set_requires_grad(true);
        let g = radius_graph(&q, 0.15);
        assert!(g.features.requires_grad());
        assert_eq!(g.num_edges(), loops.num_edges());
    }

    #[test]
    fn aggregation_sums_into_receivers() {
        let p = Tensor::from_slice(&[0.0f32, 0.0, 0.0, 0.1, 0.0, 0.0, 0.2, 0.0, 0.0]).view([1, 3, 3]);
        let g = radius_graph(&p, 0.15);
        // Chain 0 - 1 - 2: edges (0<-1), (1<-0), (1<-2), (2<-1).
        assert_eq!(g.num_edges(), 4);
        let ones = Tensor::ones([4, 1], (Kind::Float, Device::Cpu));
        assert_eq!(Vec::<f32>::try_from(aggregate(&ones, &g).view([-1])).unwrap(), [1.0, 2.0, 1.0]);
    }
}
