//! Ground-truth surface particles with fixed correspondence: sampled once on an object's surface
//! in its own frame (farthest point sampling over a dense surface grid, deterministic), then
//! carried by the object's pose, so particle k is the same surface point in every frame.

use nalgebra::{Point3, Vector3};

/// Points on the surface of a box with half extents `h`, on a grid of spacing `step`.
pub fn box_surface_grid(h: &Vector3<f32>, step: f32) -> Vec<Point3<f32>> {
    let mut pts = Vec::new();
    let n = |len: f32| ((2.0 * len / step).round() as i32).max(1);
    for axis in 0..3 {
        let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
        for sign in [-1.0f32, 1.0] {
            for i in 0..=n(h[a1]) {
                for j in 0..=n(h[a2]) {
                    let mut p = Vector3::zeros();
                    p[axis] = sign * h[axis];
                    p[a1] = -h[a1] + 2.0 * h[a1] * i as f32 / n(h[a1]) as f32;
                    p[a2] = -h[a2] + 2.0 * h[a2] * j as f32 / n(h[a2]) as f32;
                    pts.push(Point3::from(p));
                }
            }
        }
    }
    pts
}

/// Farthest point sampling of `k` points, starting from the point farthest from the centroid
/// (a deterministic start). Returns indices into `pts`.
pub fn farthest_point_sampling(pts: &[Point3<f32>], k: usize) -> Vec<usize> {
    if pts.is_empty() || k == 0 {
        return Vec::new();
    }
    let centroid = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / pts.len() as f32;
    let first = (0..pts.len())
        .max_by(|&a, &b| (pts[a].coords - centroid).norm().total_cmp(&(pts[b].coords - centroid).norm()).then(b.cmp(&a)))
        .unwrap_or(0);
    let mut chosen = vec![first];
    let mut dist: Vec<f32> = pts.iter().map(|p| (p - pts[first]).norm()).collect();
    while chosen.len() < k.min(pts.len()) {
        let next = (0..pts.len()).max_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(b.cmp(&a))).unwrap_or(0);
        chosen.push(next);
        for (i, p) in pts.iter().enumerate() {
            dist[i] = dist[i].min((p - pts[next]).norm());
        }
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_spread_over_the_surface() {
        let h = Vector3::new(0.09, 0.0475, 0.019);
        let grid = box_surface_grid(&h, 0.005);
        assert!(grid.iter().all(|p| (0..3).any(|a| (p[a].abs() - h[a]).abs() < 1e-6)), "all on the surface");
        let idx = farthest_point_sampling(&grid, 20);
        assert_eq!(idx.len(), 20);
        // The first two picks are opposite corners: the full diagonal apart, 2|h| = 0.2107 m.
        assert!(((grid[idx[0]] - grid[idx[1]]).norm() - 2.0 * h.norm()).abs() < 1e-5);
        // Spread: 20 points over 551 cm^2 of surface is ~28 cm^2 each, ~5 cm apart; FPS keeps
        // every pair at least half that apart.
        let mut min = f32::MAX;
        for &a in &idx {
            for &b in idx.iter().filter(|&&b| b != a) {
                min = min.min((grid[a] - grid[b]).norm());
            }
        }
        assert!(min > 0.025, "closest pair {min}");
        // Deterministic.
        assert_eq!(idx, farthest_point_sampling(&grid, 20));
    }
}
