//! Prediction-error metrics of the paper's table 1: mean squared error (same correspondence),
//! earth mover's distance with an exact assignment (Hungarian algorithm), and Chamfer distance;
//! and the mean with a 95% confidence interval. Pure Rust on point lists.

/// Mean over points of the squared distance between corresponding points.
pub fn mse(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let n = a.len().min(b.len()).max(1);
    a.iter().zip(b).map(|(p, q)| dist2(p, q)).sum::<f64>() / n as f64
}

fn dist2(p: &[f32; 3], q: &[f32; 3]) -> f64 {
    (0..3).map(|k| (p[k] as f64 - q[k] as f64).powi(2)).sum()
}

/// Earth mover's distance between two equal-size point sets: the mean distance under the best
/// one-to-one assignment (exact, Hungarian algorithm, O(n^3)).
pub fn emd(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    let cost: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| dist2(&a[i], &b[j]).sqrt()).collect()).collect();
    let assignment = hungarian(&cost);
    assignment.iter().enumerate().map(|(i, &j)| cost[i][j]).sum::<f64>() / n as f64
}

/// The minimum-cost assignment of a square cost matrix: `result[row] = column`. (Kuhn-Munkres
/// with potentials, the shortest-augmenting-path form.)
pub fn hungarian(cost: &[Vec<f64>]) -> Vec<usize> {
    let n = cost.len();
    let inf = f64::INFINITY;
    // 1-based arrays; column 0 is the virtual start.
    let (mut u, mut v) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let mut p = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        p[0] = i;
        let mut j0 = 0;
        let mut minv = vec![inf; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = p[j0];
            let (mut delta, mut j1) = (inf, 0);
            for j in 1..=n {
                if !used[j] {
                    let cur = cost[i0 - 1][j - 1] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[p[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if p[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            p[j0] = p[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut result = vec![0; n];
    for j in 1..=n {
        if p[j] > 0 {
            result[p[j] - 1] = j - 1;
        }
    }
    result
}

/// Symmetric Chamfer distance: the mean nearest-neighbour distance from a to b plus from b to a,
/// halved.
pub fn chamfer(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let one_way = |x: &[[f32; 3]], y: &[[f32; 3]]| x.iter().map(|p| y.iter().map(|q| dist2(p, q)).fold(f64::INFINITY, f64::min).sqrt()).sum::<f64>() / x.len().max(1) as f64;
    if a.is_empty() || b.is_empty() {
        return 0.0;
    }
    0.5 * (one_way(a, b) + one_way(b, a))
}

/// Mean and the half-width of its 95% confidence interval (normal approximation,
/// 1.96 standard errors).
pub fn mean_ci95(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (mean, f64::NAN);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, 1.96 * (var / n as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut s = seed | 1;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n).map(|_| [r(), r(), r()]).collect()
    }

    fn permutations(n: usize) -> Vec<Vec<usize>> {
        if n == 0 {
            return vec![vec![]];
        }
        let mut out = Vec::new();
        for p in permutations(n - 1) {
            for k in 0..=p.len() {
                let mut q = p.clone();
                q.insert(k, n - 1);
                out.push(q);
            }
        }
        out
    }

    #[test]
    fn hungarian_finds_the_brute_force_optimum() {
        for seed in 1..20 {
            let (a, b) = (points(6, seed), points(6, seed + 100));
            let cost: Vec<Vec<f64>> = a.iter().map(|p| b.iter().map(|q| dist2(p, q).sqrt()).collect()).collect();
            let best = permutations(6).iter().map(|p| p.iter().enumerate().map(|(i, &j)| cost[i][j]).sum::<f64>()).fold(f64::INFINITY, f64::min);
            let h = hungarian(&cost);
            let got: f64 = h.iter().enumerate().map(|(i, &j)| cost[i][j]).sum();
            assert!((got - best).abs() < 1e-9, "seed {seed}: {got} vs {best}");
            let mut cols = h.clone();
            cols.sort();
            assert_eq!(cols, (0..6).collect::<Vec<_>>());
        }
    }

    #[test]
    fn metrics_of_known_sets() {
        let a = points(20, 3);
        // A permutation of the same points: EMD and Chamfer 0, MSE not.
        let mut b = a.clone();
        b.reverse();
        assert!(emd(&a, &b) < 1e-12 && chamfer(&a, &b) < 1e-12);
        assert!(mse(&a, &b) > 0.01);
        // A shift by (0.3, 0, 0): MSE = 0.09; EMD <= 0.3 (the identity assignment costs 0.3 each).
        let c: Vec<[f32; 3]> = a.iter().map(|p| [p[0] + 0.3, p[1], p[2]]).collect();
        assert!((mse(&a, &c) - 0.09).abs() < 1e-6);
        assert!(emd(&a, &c) <= 0.3 + 1e-6);
        // Two values 1 and 3: mean 2, sample std sqrt(2), CI 1.96 * sqrt(2) / sqrt(2) = 1.96.
        let (m, ci) = mean_ci95(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((ci - 1.96).abs() < 1e-12);
    }
}
