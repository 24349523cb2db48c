//! The physics behaves as a push should: the rod moves the box, a heavier box resists more.

use nalgebra::Vector3;
use sim::scene::{BoxConfig, EE_PUSH_HEIGHT_M};
use sim::world::{EeTarget, World, WorldConfig};

/// Pushes along +x through the box's -x face centre for `seconds`; returns (box displacement,
/// box yaw change, peak grip force).
fn push(cfg: BoxConfig, y_offset: f32, seconds: f32) -> (f32, f32, f32) {
    let start = EeTarget { position: Vector3::new(0.35, y_offset, EE_PUSH_HEIGHT_M), yaw_rad: 0.0 };
    let mut w = World::box_pushing(WorldConfig::default(), cfg, [0.5, 0.0, 0.0], start);
    // Settle.
    for _ in 0..120 {
        w.step();
    }
    let p0 = w.box_pose();
    w.command(EeTarget { position: Vector3::new(0.6, y_offset, EE_PUSH_HEIGHT_M), yaw_rad: 0.0 });
    let mut peak = 0.0f32;
    for _ in 0..(seconds / w.dt_s()) as usize {
        w.step();
        peak = peak.max(w.grip_force_ee().norm());
    }
    let p1 = w.box_pose();
    let d = (p1.translation.vector - p0.translation.vector).norm();
    let yaw = (p1.rotation * p0.rotation.inverse()).scaled_axis().z;
    (d, yaw, peak)
}

#[test]
fn pushes_move_boxes_and_heavy_boxes_resist() {
    for cfg in BoxConfig::ALL {
        let (d, yaw, f) = push(cfg, 0.02, 4.0);
        println!("{:?}: moved {:.3} m, yaw {:.3} rad, peak grip force {:.2} N", cfg, d, yaw, f);
    }
    let (d1, _, f1) = push(BoxConfig::Box1, 0.02, 4.0);
    let (d3, _, f3) = push(BoxConfig::Box3, 0.02, 4.0);
    assert!(d1 > 0.03 && d3 > 0.03, "the push moved the boxes: {d1} {d3}");
    assert!(f1 > 1.3 * f3, "box 1 (320 g) resists more than box 3 (120 g): {f1} vs {f3}");
}
