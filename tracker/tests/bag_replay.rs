//! Replays committed simulated bags through the tracker: initialise at the first camera frame,
//! track every later one, and compare each tracked point's position with where the ground
//! truth's rigid motion of its object (Kabsch fit of /sim/particles since the first frame) puts
//! the point's initial position. Tracked point k is not ground-truth point k (init samples its
//! own points), so the motion, not the points, is compared.
//!
//! Bounds: depth is quantised to 1 mm and one pixel covers about 2.5 mm at the rig's 0.7 m
//! (fx = 280), so a tracker that follows the object to about a pixel's footprint has a mean
//! error under 2 mm; not tracking at all would leave errors up to the object's whole motion
//! (asserted to be over 10 mm, so that the test can fail).

mod common;

use tracker::TrackerConfig;

fn check(name: &str, r: &common::Replay, mean_bound_mm: f32, p95_bound_mm: f32) {
    let (mean, p95) = (r.mean_mm(), r.p95_mm());
    let (first, last) = (r.mean_mm_between(0.0, 0.25), r.mean_mm_between(0.75, 1.0));
    println!(
        "{name}: {} frames, mean {mean:.2} mm, p95 {p95:.2} mm, first quarter {first:.2} mm, last quarter {last:.2} mm; largest true motion {:.1} mm",
        r.errors.len(),
        1000.0 * r.max_motion_m
    );
    assert!(r.max_motion_m > 0.010, "{name}: the objects hardly moved; nothing was tested");
    assert!(mean < mean_bound_mm && p95 < p95_bound_mm, "{name}: mean {mean} mm, p95 {p95} mm");
    // No drift: errors must not grow with time. The last quarter may be worse than the first
    // (the object has moved, and moved out of the views it was initialised in) but by no more
    // than twice plus a millimetre, or stay under the mean bound.
    assert!(last < (2.0 * first + 1.0).max(mean_bound_mm), "{name}: drift from {first} mm to {last} mm");
}

#[test]
fn box_pushing_replay_tracks_the_box() {
    let rec = common::load("box_pushing/box_pushing_box_1_seed0");
    let r = common::replay(&rec, TrackerConfig::box_pushing(), &[]);
    check("box pushing, 4 cameras", &r, 2.0, 4.0);
}

#[test]
fn box_pushing_replay_without_one_camera_degrades_gracefully() {
    // cam_0 dropped from every frame, including the first (init sees only three views).
    let rec = common::load("box_pushing/box_pushing_box_1_seed0");
    let r = common::replay(&rec, TrackerConfig::box_pushing(), &[0]);
    check("box pushing, cam_0 dropped", &r, 3.0, 6.0);
}

#[test]
fn dense_packing_replay_tracks_every_object() {
    // Six objects, soft or rigid; the ground truth of a soft object is not rigid, so its Kabsch
    // fit itself is off by its deformation: a looser bound.
    let rec = common::load("dense_packing/dense_packing_rows_2x3_seed1");
    let r = common::replay(&rec, TrackerConfig::dense_packing(), &[]);
    check("dense packing, 4 cameras", &r, 3.0, 8.0);
}
