//! Touch carries what vision lacks: box 1 (two 100 g weights in opposite corners, 320 g) and box 3
//! (empty, 120 g) look the same, so the same scripted push starts from identical camera frames,
//! but the bubbles feel the difference and the boxes move differently.

use msgs::builtin_interfaces::Time;
use msgs::topics::Topic;
use msgs::RosMessage;
use sim::episode::{Episode, EpisodeConfig, Sink};
use sim::scene::BoxConfig;
use sim::scripted::{run_waypoints, wait, Push, PUSH_APPROACH_M};

/// Keeps what the test compares: the first colour frame of camera 0, every force message of
/// bubble 1 (`[fx, fy, 0, 0, 0, 0, max_flow]`), every flow image's mean magnitude.
#[derive(Default)]
struct Record {
    first_frame: Option<Vec<u8>>,
    max_flow: Vec<f32>,
    shear_n: Vec<f32>,
}

impl Sink for Record {
    fn emit<M: RosMessage>(&mut self, topic: &Topic<M>, _stamp: Time, msg: M) {
        let any = &msg as &dyn std::any::Any;
        if topic.name == "/cam_0/color/image_raw" && self.first_frame.is_none() {
            if let Some(img) = any.downcast_ref::<msgs::sensor_msgs::Image>() {
                self.first_frame = Some(img.data.clone());
            }
        }
        if topic.name == "/bubble_1/force" {
            if let Some(f) = any.downcast_ref::<msgs::std_msgs::Float32MultiArray>() {
                self.max_flow.push(f.data[6]);
                self.shear_n.push((f.data[0] * f.data[0] + f.data[1] * f.data[1]).sqrt());
            }
        }
    }
}

fn run(cfg: BoxConfig) -> (Record, nalgebra::Isometry3<f32>, nalgebra::Isometry3<f32>) {
    let mut ep = Episode::new(EpisodeConfig::box_pushing(cfg, 11));
    let mut rec = Record::default();
    let before = ep.world().box_pose();
    // Push along the box's long axis into its short face, 3 cm off the centre line (so that the
    // push also turns the box), for 10 cm.
    let yaw = before.rotation.euler_angles().2;
    let push = Push { angle_rad: yaw, contact_offset_m: 0.03, length_m: 0.10, approach_m: PUSH_APPROACH_M };
    let wps = push.waypoints(&before);
    run_waypoints(&mut ep, &wps, 2400, &mut rec);
    wait(&mut ep, 120, &mut rec);
    (rec, before, ep.world().box_pose())
}

fn mean(v: &[f32]) -> f32 {
    v.iter().sum::<f32>() / v.len().max(1) as f32
}

#[test]
fn same_look_different_feel_different_motion() {
    let (r1, b1, a1) = run(BoxConfig::Box1);
    let (r3, b3, a3) = run(BoxConfig::Box3);

    // Vision: the first frames before the push. The weights are inside the box, so the frames are
    // identical pixel for pixel (mean absolute difference 0 of 255).
    let (f1, f3) = (r1.first_frame.unwrap(), r3.first_frame.unwrap());
    let frame_diff = f1.iter().zip(&f3).map(|(a, b)| (*a as f32 - *b as f32).abs()).sum::<f32>() / f1.len() as f32;

    // Touch: over the push, the peak flow and shear bubble 1 reports.
    let (flow1, flow3) = (r1.max_flow.iter().cloned().fold(0.0, f32::max), r3.max_flow.iter().cloned().fold(0.0, f32::max));
    let peak = |v: &[f32]| v.iter().cloned().fold(0.0, f32::max);
    let (shear1, shear3) = (peak(&r1.shear_n), peak(&r3.shear_n));

    // Motion: how far and how much each box turned.
    let moved = |b: &nalgebra::Isometry3<f32>, a: &nalgebra::Isometry3<f32>| (a.translation.vector - b.translation.vector).norm();
    let turned = |b: &nalgebra::Isometry3<f32>, a: &nalgebra::Isometry3<f32>| (a.rotation * b.rotation.inverse()).angle();
    let (m1, m3, t1, t3) = (moved(&b1, &a1), moved(&b3, &a3), turned(&b1, &a1), turned(&b3, &a3));
    println!("first camera frame, mean |difference|: {frame_diff:.3} (of 255)");
    println!("bubble 1 peak flow: box 1 {flow1:.2} px, box 3 {flow3:.2} px");
    println!("bubble 1 peak shear: box 1 {shear1:.3} N, box 3 {shear3:.3} N (mean over the episode {:.3} / {:.3})", mean(&r1.shear_n), mean(&r3.shear_n));
    println!("box motion: box 1 moved {:.1} mm turned {:.1} deg; box 3 moved {:.1} mm turned {:.1} deg", m1 * 1e3, t1.to_degrees(), m3 * 1e3, t3.to_degrees());

    // Thresholds: frames within 1 grey level on average (the only difference is the heavier box
    // settling a fraction of a millimetre deeper into the table during the first 0.1 s, which
    // moves a few edge pixels). Touch: box 1 is 2.7x heavier, so the friction the rod works
    // against, and with it the rod's deflection in the grip, is larger; require 1.5x in peak flow
    // and peak shear (the sim is deterministic, so there is no run-to-run noise to allow for).
    // Motion: the boxes must end at least 3 mm or 1 degree apart.
    assert!(frame_diff < 1.0, "camera frames differ by {frame_diff}");
    assert!(flow1 > 1.5 * flow3, "peak flow {flow1} vs {flow3}");
    assert!(shear1 > 1.5 * shear3, "peak shear {shear1} vs {shear3}");
    assert!((a1.translation.vector - a3.translation.vector).norm() > 0.003 || (t1 - t3).abs() > 1f32.to_radians(), "the boxes ended in the same place");
}
