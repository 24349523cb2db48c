//! Farthest point sampling of an object's fused points (paper 3.B.1: points are initialised on
//! the object surfaces in the first frame; DESIGN.md: 20 per object).

use nalgebra::Point3;

/// Indices of `n` points of `points` (fewer if there are fewer points) chosen by farthest point
/// sampling, starting from the point nearest the centroid. Deterministic: ties go to the lowest
/// index, so the same cloud always gives the same points.
pub fn farthest_point_sampling(points: &[Point3<f32>], n: usize) -> Vec<usize> {
    if points.is_empty() || n == 0 {
        return Vec::new();
    }
    let centroid = points.iter().fold(nalgebra::Vector3::zeros(), |s, p| s + p.coords) / points.len() as f32;
    let d_centroid = |p: &Point3<f32>| (p.coords - centroid).norm_squared();
    let mut first = 0;
    for (i, p) in points.iter().enumerate() {
        if d_centroid(p) < d_centroid(&points[first]) {
            first = i;
        }
    }
    let mut chosen = vec![first];
    let mut dist: Vec<f32> = points.iter().map(|p| (p - points[first]).norm_squared()).collect();
    while chosen.len() < n.min(points.len()) {
        let mut next = 0;
        for (i, d) in dist.iter().enumerate() {
            if *d > dist[next] {
                next = i;
            }
        }
        chosen.push(next);
        for (d, p) in dist.iter_mut().zip(points) {
            *d = d.min((p - points[next]).norm_squared());
        }
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_start_at_the_centre_and_then_take_the_extremes() {
        // Five points on a line at x = 0, 1, 2, 3, 4: the centroid is at 2, so the first sample is
        // index 2; the farthest from it is x = 0 (tie with 4, lowest index wins), then x = 4.
        let pts: Vec<Point3<f32>> = (0..5).map(|i| Point3::new(i as f32, 0.0, 0.0)).collect();
        assert_eq!(farthest_point_sampling(&pts, 3), vec![2, 0, 4]);
        assert_eq!(farthest_point_sampling(&pts, 10).len(), 5);
        assert!(farthest_point_sampling(&[], 3).is_empty());
    }
}
