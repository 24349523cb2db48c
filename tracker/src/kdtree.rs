//! Nearest-neighbour queries on an object's observed surface points (built once per object per
//! frame), with `kiddo`'s immutable k-d tree.
//!
//! The tree holds the points widened to f64 (exactly) and queries with f64, so the distances are
//! the ones the loss computes. `kiddo::ImmutableKdTree` is the variant that stays balanced when
//! many points share a coordinate, as back-projected depth does (depth is quantised to 1 mm).

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::Point3;

pub struct KdTree {
    points: Vec<[f64; 3]>,
    /// `None` for no points (kiddo's tree needs at least one to answer).
    tree: Option<ImmutableKdTree<f64, 3>>,
}

impl KdTree {
    pub fn new(points: &[Point3<f32>]) -> Self {
        let points: Vec<[f64; 3]> = points
            .iter()
            .map(|p| [p.x as f64, p.y as f64, p.z as f64])
            .collect();
        let tree = (!points.is_empty()).then(|| ImmutableKdTree::new_from_slice(&points));
        KdTree { points, tree }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The stored point nearest to `q`; `None` for an empty tree.
    pub fn nearest(&self, q: &Point3<f64>) -> Option<Point3<f64>> {
        let nearest = self
            .tree
            .as_ref()?
            .nearest_one::<SquaredEuclidean>(&[q.x, q.y, q.z]);
        // Items are indices into the slice the tree was built from.
        Some(Point3::from(self.points[nearest.item as usize]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_agrees_with_brute_force() {
        // A deterministic scatter (a Weyl sequence) and queries between its points.
        let frac = |x: f32| x - x.floor();
        let pts: Vec<Point3<f32>> = (0..500)
            .map(|i| {
                Point3::new(
                    frac(i as f32 * 0.618_034),
                    frac(i as f32 * 0.414_214),
                    frac(i as f32 * 0.732_051),
                )
            })
            .collect();
        let tree = KdTree::new(&pts);
        for j in 0..100 {
            let f = |x: f64| x - x.floor();
            let q = Point3::new(
                f(j as f64 * 0.377),
                f(j as f64 * 0.291),
                f(j as f64 * 0.853),
            );
            let got = tree.nearest(&q).expect("non-empty");
            let want = pts
                .iter()
                .map(|p| (p.cast::<f64>() - q).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(((got - q).norm() - want).abs() < 1e-9);
        }
        assert!(KdTree::new(&[]).nearest(&Point3::origin()).is_none());
    }

    #[test]
    fn repeated_coordinates_and_duplicates_are_handled() {
        // 400 points on one plane z = 0.5 (as a flat face at quantised depth gives), on a 20 x 20
        // grid of 1 cm, each twice. The nearest to (0.052, 0.118, 0.9) is grid point (0.05, 0.12),
        // at distance sqrt(0.002^2 + 0.002^2 + 0.4^2).
        let pts: Vec<Point3<f32>> = (0..800)
            .map(|i| Point3::new((i % 20) as f32 * 0.01, ((i / 20) % 20) as f32 * 0.01, 0.5))
            .collect();
        let tree = KdTree::new(&pts);
        assert_eq!(tree.len(), 800);
        let got = tree
            .nearest(&Point3::new(0.052, 0.118, 0.9))
            .expect("non-empty");
        assert!((got - Point3::new(0.05, 0.12, 0.5)).norm() < 1e-7, "{got}");
        // One point: the tree has no stems, only a leaf.
        assert_eq!(
            KdTree::new(&pts[..1]).nearest(&Point3::new(1.0, 1.0, 1.0)),
            Some(Point3::new(0.0, 0.0, 0.5))
        );
    }
}
