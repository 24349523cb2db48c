//! Principal components, for scatter plots of high-dimensional features (the physics vectors).

use nalgebra::{DMatrix, SymmetricEigen};

/// Each row's coordinates on the first two principal components of the rows (the eigenvectors
/// of the centred rows' scatter matrix with the largest eigenvalues); the second is 0 for
/// one-dimensional rows, both for empty ones. A component's sign is arbitrary.
pub fn pca2(x: &[Vec<f64>]) -> Vec<[f64; 2]> {
    let n = x.len();
    let d = x.first().map_or(0, |r| r.len());
    if d == 0 {
        return vec![[0.0; 2]; n];
    }
    let mean: Vec<f64> = (0..d).map(|k| x.iter().map(|r| r[k]).sum::<f64>() / n.max(1) as f64).collect();
    let m = DMatrix::from_fn(n, d, |r, c| x[r][c] - mean[c]);
    let eig = SymmetricEigen::new(m.transpose() * &m);
    let mut order: Vec<usize> = (0..d).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    (0..n)
        .map(|r| {
            let proj = |k: usize| (0..d).map(|c| m[(r, c)] * eig.eigenvectors[(c, order[k])]).sum::<f64>();
            [proj(0), if d > 1 { proj(1) } else { 0.0 }]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_component_runs_along_the_spread_and_the_second_across_it() {
        // Points at t * (1, 1, 0) + s * (1, -1, 0) for t = -2..2 and s = +-0.1 alternating, shifted
        // by (5, 5, 5): the spread along (1, 1, 0) / sqrt 2 is t sqrt 2, across it s sqrt 2, so
        // the projections are (+-t sqrt 2, +-s sqrt 2) up to each component's sign.
        let x: Vec<Vec<f64>> = (-2..=2)
            .map(|t| {
                let (t, s) = (t as f64, if t % 2 == 0 { 0.1 } else { -0.1 });
                vec![5.0 + t + s, 5.0 + t - s, 5.0]
            })
            .collect();
        let pts = pca2(&x);
        // The mean of s over the five points is 0.1 / 5 = 0.02, which centring removes.
        for (t, p) in (-2..=2).zip(&pts) {
            let s = if t % 2 == 0 { 0.1 } else { -0.1 };
            assert!((p[0].abs() - (t as f64).abs() * 2f64.sqrt()).abs() < 1e-9, "{t}: {p:?}");
            assert!((p[1].abs() - (s - 0.02f64).abs() * 2f64.sqrt()).abs() < 1e-9, "{t}: {p:?}");
        }
        assert_eq!(pca2(&[vec![], vec![]]), vec![[0.0; 2]; 2]);
    }
}
