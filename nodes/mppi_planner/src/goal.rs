//! Goals a user can give (`robopack goal`): for box pushing, the current box particles moved
//! rigidly to a pose in the table plane; for dense packing, the free region to make.

use msgs::geometry_msgs::Point;
use msgs::pointcloud::{CloudBuilder, CloudError};
use msgs::robopack_msgs::Goal;
use msgs::std_msgs::Header;

/// The box's pose in the table plane: the particles' centroid and the yaw of their long axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarPose {
    pub x: f32,
    pub y: f32,
    pub yaw_rad: f32,
}

/// The centroid of `points` in x, y.
pub fn centroid_xy(points: &[[f32; 3]]) -> [f32; 2] {
    let n = points.len().max(1) as f32;
    [points.iter().map(|p| p[0]).sum::<f32>() / n, points.iter().map(|p| p[1]).sum::<f32>() / n]
}

/// The yaw of the points' principal axis in x, y (the box's long side), in (-pi/2, pi/2]: the
/// angle that diagonalises the 2x2 covariance, `atan2(2 c_xy, c_xx - c_yy) / 2`. A long axis
/// has no direction, so the yaw is known up to a half turn.
pub fn long_axis_yaw(points: &[[f32; 3]]) -> f32 {
    let [cx, cy] = centroid_xy(points);
    let (mut xx, mut yy, mut xy) = (0.0f32, 0.0f32, 0.0f32);
    for p in points {
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        xx += dx * dx;
        yy += dy * dy;
        xy += dx * dy;
    }
    0.5 * (2.0 * xy).atan2(xx - yy)
}

/// `a` wrapped into (-pi, pi].
pub fn wrap(a: f32) -> f32 {
    let t = std::f32::consts::TAU;
    let w = a - t * (a / t).round();
    if w <= -std::f32::consts::PI {
        w + t
    } else {
        w
    }
}

/// The points moved rigidly (a rotation about the vertical axis through `from`'s position, then
/// a translation) so that a body at `from` ends at `to`; heights are kept.
pub fn move_rigidly(points: &[[f32; 3]], from: PlanarPose, to: PlanarPose) -> Vec<[f32; 3]> {
    let (s, c) = (to.yaw_rad - from.yaw_rad).sin_cos();
    points
        .iter()
        .map(|p| {
            let (dx, dy) = (p[0] - from.x, p[1] - from.y);
            [to.x + c * dx - s * dy, to.y + s * dx + c * dy, p[2]]
        })
        .collect()
}

/// The goal particles for a box now at `points`: moved to (`x`, `y`, `yaw_rad`). `current_yaw`
/// is the box's yaw where it is known (the simulator's pose); otherwise the long axis is used,
/// and of the two turns that bring it to `yaw_rad` (a half turn apart) the smaller is taken:
/// the particles are corresponded, so a half turn would ask every point to cross the box.
pub fn box_goal(points: &[[f32; 3]], current_yaw: Option<f32>, x: f32, y: f32, yaw_rad: f32) -> Vec<[f32; 3]> {
    let [cx, cy] = centroid_xy(points);
    let turn = match current_yaw {
        Some(now) => wrap(yaw_rad - now),
        None => {
            let t = wrap(yaw_rad - long_axis_yaw(points));
            if t > std::f32::consts::FRAC_PI_2 {
                t - std::f32::consts::PI
            } else if t <= -std::f32::consts::FRAC_PI_2 {
                t + std::f32::consts::PI
            } else {
                t
            }
        }
    };
    move_rigidly(points, PlanarPose { x: cx, y: cy, yaw_rad: 0.0 }, PlanarPose { x, y, yaw_rad: turn })
}

/// A box-pushing Goal: the target particles, object-major, objects numbered from 1.
pub fn box_pushing_goal(header: Header, target: &[[f32; 3]], object_ids: &[u32]) -> Result<Goal, CloudError> {
    let col = |k: usize| target.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let (x, y, z) = (col(0), col(1), col(2));
    let cloud = CloudBuilder::new(target.len()).column("x", &x)?.column("y", &y)?.column("z", &z)?.column("object", object_ids)?.build(header.clone());
    Ok(Goal { header, task: Goal::TASK_BOX_PUSHING, target_particles: cloud, ..Default::default() })
}

/// A dense-packing Goal: the free region to make, an axis-aligned box in the base frame.
pub fn dense_packing_goal(header: Header, min: [f64; 3], max: [f64; 3]) -> Goal {
    let point = |v: [f64; 3]| Point { x: v[0], y: v[1], z: v[2] };
    Goal { header, task: Goal::TASK_DENSE_PACKING, region_min: point(min), region_max: point(max), ..Default::default() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 0.18 x 0.095 box outline of 20 points at (0.5, 0.1), its long side turned by `yaw`.
    fn box_at(yaw: f32) -> Vec<[f32; 3]> {
        let (s, c) = yaw.sin_cos();
        (0..20)
            .map(|i| {
                let (u, v) = (-0.09 + 0.18 * (i % 5) as f32 / 4.0, -0.0475 + 0.095 * (i / 5) as f32 / 3.0);
                [0.5 + c * u - s * v, 0.1 + s * u + c * v, 0.02 + 0.001 * i as f32]
            })
            .collect()
    }

    #[test]
    fn the_long_axis_gives_the_box_yaw_up_to_a_half_turn() {
        for deg in [-80.0f32, -30.0, 0.0, 10.0, 45.0, 89.0] {
            let yaw = deg.to_radians();
            assert!((long_axis_yaw(&box_at(yaw)) - yaw).abs() < 1e-4, "{deg} degrees");
        }
        assert!((long_axis_yaw(&box_at(120f32.to_radians())) - (-60f32).to_radians()).abs() < 1e-4);
    }

    #[test]
    fn a_goal_moves_the_box_rigidly_to_the_pose_by_the_smaller_turn() {
        let now = box_at(0.2);
        // To (0.6, 0.0) turned to 0.5 rad: 0.3 rad about the centroid, then the translation.
        let goal = box_goal(&now, None, 0.6, 0.0, 0.5);
        assert!((long_axis_yaw(&goal) - 0.5).abs() < 1e-4);
        let c = centroid_xy(&goal);
        assert!((c[0] - 0.6).abs() < 1e-5 && c[1].abs() < 1e-5);
        // Rigid: every pairwise distance and every height is kept.
        for (i, j) in [(0, 7), (3, 19), (11, 12)] {
            let d = |p: &[[f32; 3]]| ((p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2)).sqrt();
            assert!((d(&now) - d(&goal)).abs() < 1e-5);
        }
        assert!(now.iter().zip(&goal).all(|(a, b)| a[2] == b[2]));
        // Asking for yaw + pi from the particles alone is the same box pose: no turn at all.
        let same = box_goal(&now, None, 0.5, 0.1, 0.2 + std::f32::consts::PI);
        assert!(now.iter().zip(&same).all(|(a, b)| (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5));
        // With the yaw known (the simulator's), the half turn is made.
        let turned = box_goal(&now, Some(0.2), 0.5, 0.1, 0.2 + std::f32::consts::PI);
        assert!((turned[0][0] - (2.0 * 0.5 - now[0][0])).abs() < 1e-4, "point 0 mirrored through the centroid");
    }

    #[test]
    fn goals_carry_the_task_and_the_target() {
        let target = box_at(0.0);
        let g = box_pushing_goal(Header::default(), &target, &[1; 20]).unwrap();
        assert_eq!(g.task, Goal::TASK_BOX_PUSHING);
        assert_eq!(g.target_particles.read_xyz().unwrap(), target);
        let r = dense_packing_goal(Header::default(), [0.4, -0.1, 0.0], [0.5, 0.1, 0.3]);
        assert_eq!((r.task, r.region_min.x, r.region_max.y), (Goal::TASK_DENSE_PACKING, 0.4, 0.1));
    }
}
