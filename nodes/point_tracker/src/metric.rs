//! Tracking error against simulated ground truth (`/sim/particles`), the measure of the
//! tracker's bag-replay tests: each tracked point is compared with where the ground truth's rigid
//! motion of its object since the initialising frame (a Kabsch fit of the ground-truth points)
//! puts the point's initial position. Tracked point k is not ground-truth point k (the tracker
//! samples its own points), so the motion, not the points, is compared. For a soft object the
//! rigid fit is itself off by the deformation.

use std::collections::BTreeMap;

use msgs::pointcloud::CloudError;
use msgs::sensor_msgs::PointCloud2;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::core::ParticleFrame;

/// Ground-truth points per object label, at one stamp.
pub type Truth = BTreeMap<u32, Vec<Point3<f32>>>;

/// Least-squares rigid transform taking `a` onto `b` (Kabsch); `a` and `b` pair point by point.
pub fn kabsch(a: &[Point3<f32>], b: &[Point3<f32>]) -> Isometry3<f32> {
    let n = a.len().min(b.len()).max(1) as f32;
    let ca = a.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let cb = b.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / n;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p.coords - ca) * (q.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else { return Isometry3::identity() };
    // A reflection is turned into the nearest rotation.
    let d = (vt.transpose() * u.transpose()).determinant().signum();
    let r = vt.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::from(cb - rot * ca), rot)
}

/// The points of a `/sim/particles` cloud (fields x y z object) by object.
pub fn truth_from_cloud(cloud: &PointCloud2) -> Result<Truth, CloudError> {
    let xyz = cloud.read_xyz()?;
    let object = cloud.read_column::<u32>("object")?;
    let mut per = Truth::new();
    for (p, o) in xyz.iter().zip(object) {
        per.entry(o).or_default().push(Point3::new(p[0], p[1], p[2]));
    }
    Ok(per)
}

/// The errors of an episode, frame by frame.
#[derive(Debug, Clone, Default)]
pub struct EpisodeError {
    /// The initialising frame's tracked points and the ground truth at its stamp.
    reference: Option<(ParticleFrame, Truth)>,
    /// Per scored frame, the per-point errors (m).
    pub errors: Vec<Vec<f32>>,
    /// The largest ground-truth displacement of a tracked point since initialisation (m), to
    /// show that there was motion to track.
    pub max_motion_m: f32,
}

impl EpisodeError {
    /// Scores `frame` against the ground truth at its stamp. An initialising frame becomes the
    /// reference (not scored: its points are where they were sampled).
    pub fn add(&mut self, frame: &ParticleFrame, truth: &Truth) {
        let Some((first, truth0)) = self.reference.as_ref().filter(|_| !frame.initialised) else {
            self.reference = Some((frame.clone(), truth.clone()));
            return;
        };
        let mut e = Vec::new();
        let labels: Vec<u8> = {
            let mut l: Vec<u8> = first.particles.iter().map(|(l, _)| *l).collect();
            l.dedup();
            l
        };
        for label in labels {
            let (Some(a), Some(b)) = (truth0.get(&(label as u32)), truth.get(&(label as u32))) else { continue };
            let motion = kabsch(a, b);
            let (p0, p) = (first.object(label), frame.object(label));
            e.extend(p.iter().zip(&p0).map(|(p, q)| (p - motion * q).norm()));
            self.max_motion_m = p0.iter().map(|q| (motion * q - q).norm()).fold(self.max_motion_m, f32::max);
        }
        self.errors.push(e);
    }

    fn sorted(&self) -> Vec<f32> {
        let mut v: Vec<f32> = self.errors.iter().flatten().copied().collect();
        v.sort_by(f32::total_cmp);
        v
    }

    /// Mean over every point of every scored frame, mm; `None` when nothing was scored.
    pub fn mean_mm(&self) -> Option<f32> {
        let v = self.sorted();
        (!v.is_empty()).then(|| 1000.0 * v.iter().sum::<f32>() / v.len() as f32)
    }

    /// 95th percentile (nearest rank below), mm.
    pub fn p95_mm(&self) -> Option<f32> {
        let v = self.sorted();
        (!v.is_empty()).then(|| 1000.0 * v[((v.len() as f32 * 0.95) as usize).min(v.len() - 1)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::builtin_interfaces::Time;

    fn square() -> Vec<Point3<f32>> {
        vec![Point3::new(0.0, 0.0, 0.0), Point3::new(0.1, 0.0, 0.0), Point3::new(0.1, 0.05, 0.0), Point3::new(0.0, 0.05, 0.02)]
    }

    #[test]
    fn kabsch_recovers_a_rigid_motion() {
        let m = Isometry3::new(Vector3::new(0.01, -0.02, 0.003), Vector3::new(0.0, 0.0, 0.3));
        let a = square();
        let b: Vec<Point3<f32>> = a.iter().map(|p| m * p).collect();
        let fit = kabsch(&a, &b);
        for p in &a {
            assert!((fit * p - m * p).norm() < 1e-5);
        }
    }

    #[test]
    fn points_that_follow_the_truth_score_zero_and_points_that_stay_score_the_motion() {
        let frame = |pts: &[Point3<f32>], initialised| ParticleFrame {
            stamp: Time::default(),
            frame_id: "panda_link0".into(),
            particles: pts.iter().map(|p| (1u8, *p)).collect(),
            cameras: vec![0],
            initialised,
        };
        let truth = |pts: Vec<Point3<f32>>| Truth::from([(1u32, pts)]);
        // The object moves 5 mm along x.
        let m = Isometry3::translation(0.005, 0.0, 0.0);
        let moved: Vec<Point3<f32>> = square().iter().map(|p| m * p).collect();
        let mut e = EpisodeError::default();
        e.add(&frame(&square(), true), &truth(square()));
        e.add(&frame(&moved, false), &truth(moved.clone()));
        assert!(e.mean_mm().unwrap() < 1e-3);
        // Points that did not move are off by the whole 5 mm motion.
        e.add(&frame(&square(), false), &truth(moved));
        assert!((e.p95_mm().unwrap() - 5.0).abs() < 1e-3);
        assert!((e.max_motion_m - 0.005).abs() < 1e-6);
        assert_eq!(e.errors.len(), 2);
    }
}
