//! Dense packing: pushing into a soft object compresses it and it recovers when released; a
//! rigid object keeps its shape; the bubbles feel the contact.

use msgs::builtin_interfaces::Time;
use msgs::topics::Topic;
use msgs::RosMessage;
use sim::episode::{Episode, EpisodeConfig, Sink};
use sim::scripted::{run_waypoints, wait, PackingPush};
use sim::world::SimObject;

struct Peak(f32);
impl Sink for Peak {
    fn emit<M: RosMessage>(&mut self, topic: &Topic<M>, _: Time, msg: M) {
        if topic.name == "/bubble_1/force" {
            if let Some(f) = (&msg as &dyn std::any::Any).downcast_ref::<msgs::std_msgs::Float32MultiArray>() {
                self.0 = self.0.max(f.data[6]);
            }
        }
    }
}

/// The object's extent along x (from its particles).
fn extent_x(ep: &Episode, k: usize) -> f32 {
    let p = &ep.particles_now()[k];
    let (lo, hi) = p.iter().fold((f32::MAX, f32::MIN), |(lo, hi), q| (lo.min(q.x), hi.max(q.x)));
    hi - lo
}

/// Pushes 3 cm into front-row object `k`; returns (extent at rest, smallest extent during the
/// push, extent 1 s after release, peak bubble flow).
fn push_into(seed: u64, k: usize) -> (f32, f32, f32, f32) {
    let mut ep = Episode::new(EpisodeConfig::dense_packing(seed));
    let c = ep.world().object_pose(k).translation;
    let half_x = ep.world().objects()[k].half_extents().x;
    let rest = extent_x(&ep, k);
    let wps = PackingPush { object_centre: [c.x, c.y], object_half_x: half_x, lateral_offset_m: 0.0, length_m: 0.03 }.waypoints();
    let mut peak = Peak(0.0);
    run_waypoints(&mut ep, &wps[..2], 2400, &mut peak);
    ep.command(wps[2]);
    let mut smallest = rest;
    for _ in 0..2400 {
        ep.step(&mut peak);
        smallest = smallest.min(extent_x(&ep, k));
        if (ep.world().ee_pose().translation.vector - wps[2].position).norm() < 1e-3 {
            break;
        }
    }
    run_waypoints(&mut ep, &wps[3..], 2400, &mut peak);
    wait(&mut ep, 240, &mut peak);
    (rest, smallest, extent_x(&ep, k), peak.0)
}

#[test]
fn soft_objects_compress_and_recover_rigid_ones_do_not() {
    // Find a layout whose front row (objects 0..3) has a soft and a rigid object.
    let (seed, soft, rigid) = (0..50u64)
        .find_map(|seed| {
            let ep = Episode::new(EpisodeConfig::dense_packing(seed));
            let kinds: Vec<bool> = ep.world().objects()[..3].iter().map(|o| matches!(o, SimObject::Soft { .. })).collect();
            Some((seed, kinds.iter().position(|s| *s)?, kinds.iter().position(|s| !*s)?))
        })
        .expect("some seed mixes soft and rigid in the front row");
    let (rest_s, min_s, after_s, flow_s) = push_into(seed, soft);
    let (rest_r, min_r, after_r, flow_r) = push_into(seed, rigid);
    println!("seed {seed}: soft object {soft}: extent {:.1} mm at rest, {:.1} mm pressed, {:.1} mm released; peak flow {flow_s:.2} px", rest_s * 1e3, min_s * 1e3, after_s * 1e3);
    println!("seed {seed}: rigid object {rigid}: extent {:.1} mm at rest, {:.1} mm pressed, {:.1} mm released; peak flow {flow_r:.2} px", rest_r * 1e3, min_r * 1e3, after_r * 1e3);
    // Soft: at least 3 mm of compression (the springs give under the ~1-2 N push), and back within
    // 2 mm of its rest extent a second after release. Rigid: within 0.5 mm throughout (it can
    // only move, not deform). Contact shows in the bubbles either way.
    assert!(rest_s - min_s > 0.003, "soft object compressed only {:.2} mm", (rest_s - min_s) * 1e3);
    assert!((after_s - rest_s).abs() < 0.002, "soft object did not recover: {after_s} vs {rest_s}");
    assert!((rest_r - min_r).abs() < 0.0005 && (after_r - rest_r).abs() < 0.0005, "rigid object deformed");
    assert!(flow_s > 0.5 && flow_r > 0.5, "the bubbles felt the pushes: {flow_s} {flow_r}");
}
