//! A static 3-D k-d tree for nearest-neighbour queries (built once per object per frame).
//!
//! Implicit layout: the points are reordered so that in every range the median (split on axis
//! depth mod 3) sits in the middle, so the tree needs no nodes or pointers.

use nalgebra::Point3;

pub struct KdTree {
    points: Vec<[f32; 3]>,
}

impl KdTree {
    pub fn new(points: &[Point3<f32>]) -> Self {
        let mut pts: Vec<[f32; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
        build(&mut pts, 0);
        KdTree { points: pts }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The stored point nearest to `q`; `None` for an empty tree.
    pub fn nearest(&self, q: &Point3<f64>) -> Option<Point3<f64>> {
        if self.points.is_empty() {
            return None;
        }
        let q = [q.x, q.y, q.z];
        let mut best = (f64::INFINITY, 0usize);
        self.search(0, self.points.len(), 0, &q, &mut best);
        let p = self.points[best.1];
        Some(Point3::new(p[0] as f64, p[1] as f64, p[2] as f64))
    }

    fn search(&self, lo: usize, hi: usize, depth: usize, q: &[f64; 3], best: &mut (f64, usize)) {
        if lo >= hi {
            return;
        }
        let mid = (lo + hi) / 2;
        let p = &self.points[mid];
        let d2: f64 = (0..3).map(|k| (p[k] as f64 - q[k]).powi(2)).sum();
        if d2 < best.0 {
            *best = (d2, mid);
        }
        let axis = depth % 3;
        let diff = q[axis] - p[axis] as f64;
        let (near, far) = if diff < 0.0 { ((lo, mid), (mid + 1, hi)) } else { ((mid + 1, hi), (lo, mid)) };
        self.search(near.0, near.1, depth + 1, q, best);
        // The far side can only hold a closer point if the splitting plane is closer than the
        // best so far.
        if diff * diff < best.0 {
            self.search(far.0, far.1, depth + 1, q, best);
        }
    }
}

fn build(pts: &mut [[f32; 3]], depth: usize) {
    if pts.len() <= 1 {
        return;
    }
    let axis = depth % 3;
    let mid = pts.len() / 2;
    pts.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
    let (left, right) = pts.split_at_mut(mid);
    build(left, depth + 1);
    build(&mut right[1..], depth + 1);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_agrees_with_brute_force() {
        // A deterministic scatter (a Weyl sequence) and queries between its points.
        let frac = |x: f32| x - x.floor();
        let pts: Vec<Point3<f32>> = (0..500).map(|i| Point3::new(frac(i as f32 * 0.618_034), frac(i as f32 * 0.414_214), frac(i as f32 * 0.732_051))).collect();
        let tree = KdTree::new(&pts);
        for j in 0..100 {
            let f = |x: f64| x - x.floor();
            let q = Point3::new(f(j as f64 * 0.377), f(j as f64 * 0.291), f(j as f64 * 0.853));
            let got = tree.nearest(&q).expect("non-empty");
            let want = pts.iter().map(|p| (p.cast::<f64>() - q).norm()).fold(f64::INFINITY, f64::min);
            assert!(((got - q).norm() - want).abs() < 1e-9);
        }
        assert!(KdTree::new(&[]).nearest(&Point3::origin()).is_none());
    }
}
