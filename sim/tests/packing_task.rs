//! The dense-packing task's insertion and success check: the held object lowered into room at a
//! row's end, let go and left there is packed; lowered onto a packed row it is not; a tray object
//! outside the tray fails the task however well the object went in.

use nalgebra::Vector3;
use sim::episode::{Discard, Episode, EpisodeConfig};
use sim::packing::{packing_success, row_end_slots, PackingCriteria, PackingOutcome, TrayEnd};
use sim::rng::Rng;
use sim::scene::{PackingLayout, EE_PACKING_HEIGHT_M, PACKING_HELD};
use sim::scripted::{drive_to, insert_held, Insertion};
use sim::world::EeTarget;

/// The front row's outer object at the +y end in `rows_2x3` (row 0, third column).
const FRONT_PLUS_Y: usize = 2;

/// An episode of `layout` without cameras, bubbles or ground truth (nothing reads them).
fn episode(seed: u64, layout: &PackingLayout, ee: EeTarget) -> Episode {
    let mut cfg = EpisodeConfig::dense_packing(seed);
    (cfg.camera_every, cfg.bubble_every, cfg.ground_truth_every) = (u64::MAX, u64::MAX, u64::MAX);
    Episode::dense_packing_with_layout(cfg, layout, ee)
}

/// Brings the held object over the +y slot of the front row (the row of object 1, the front
/// row's middle one) of `layout`, lowers it to 4 cm above push height (its bottom 4.6 cm up)
/// and runs the authors' insertion: 4 cm down, open, 10 cm up, settle. Returns the outcome
/// before opening and after settling.
fn insert_at_front_row_end(seed: u64, layout: &PackingLayout) -> (PackingOutcome, PackingOutcome, Episode) {
    let rows = layout.rows();
    let front = rows.iter().position(|r| r.objects.contains(&1)).expect("object 1 is in a row");
    let slot = row_end_slots(&rows, TrayEnd::PositiveY, &PACKING_HELD)[front];
    let (x, y) = ((slot.min[0] + slot.max[0]) / 2.0, (slot.min[1] + slot.max[1]) / 2.0);
    let mut ep = episode(seed, layout, EeTarget { position: Vector3::new(x, y, EE_PACKING_HEIGHT_M + 0.06), yaw_rad: 0.0 });
    drive_to(&mut ep, EeTarget { position: Vector3::new(x, y, EE_PACKING_HEIGHT_M + 0.04), yaw_rad: 0.0 }, 240, &mut Discard, |_| {});
    let held = packing_success(ep.world(), &PackingCriteria::default());
    insert_held(&mut ep, &Insertion::default(), 240, &mut Discard);
    (held, packing_success(ep.world(), &PackingCriteria::default()), ep)
}

/// `rows_2x3` of `seed` without the front row's outer object at +y: 8 cm free between the
/// middle object and the wall.
fn shortened(seed: u64) -> PackingLayout {
    let mut layout = PackingLayout::rows_2x3(&mut Rng::new(seed));
    layout.objects.remove(FRONT_PLUS_Y);
    layout
}

#[test]
fn the_held_object_let_go_in_room_at_a_row_end_is_packed() {
    let (held, o, ep) = insert_at_front_row_end(1, &shortened(1));
    println!("{o:?}");
    // Still in the grip it is not packed, however well placed.
    assert!(!held.released && !held.success, "{held:?}");
    // Lowered 4 cm and let go 6 mm above the floor (4.6 cm - 4 cm), it stands where it was
    // lowered: bottom on the floor (within the engine's ~1 mm contact give), upright, at rest,
    // and nothing pushed out.
    assert!(o.success, "{o:?}");
    assert!(o.held_bottom_z_m.abs() < 0.002 && o.held_tilt_rad < 0.02 && o.held_speed_m_s < 1e-3, "{o:?}");
    assert!((o.held_centre_m[0] - 0.445).abs() < 0.002 && (o.held_centre_m[1] - 0.09).abs() < 0.002, "{o:?}");
    assert!(o.objects_out.is_empty() && o.object_overhang_m.iter().all(|d| *d == 0.0), "{o:?}");
    // The end effector went 4 cm down to push height and 10 cm up (each move from where the
    // last one stopped, within 1 mm of its target), leaving the object behind; the bubbles read
    // open: no force.
    let ee = ep.world().ee_pose().translation.vector;
    assert!((ee.z - (EE_PACKING_HEIGHT_M + 0.10)).abs() < 2e-3, "{ee:?}");
    assert!(ep.bubble_readings().iter().all(|r| r.force == [0.0; 7]));
}

#[test]
fn the_held_object_let_go_on_a_packed_row_is_not_packed() {
    // Seed 2's front row ends at +y in a carton 5.0 cm tall: the object stands on it, its
    // bottom on the carton's top, upright but not in the tray.
    let carton = PackingLayout::rows_2x3(&mut Rng::new(2));
    assert!(!carton.objects[FRONT_PLUS_Y].0.is_soft());
    let (_, o, _) = insert_at_front_row_end(2, &carton);
    println!("on a carton: {o:?}");
    assert!(!o.success && !o.seated && o.upright, "{o:?}");
    let top = 2.0 * carton.objects[FRONT_PLUS_Y].0.half_extents()[2];
    assert!((o.held_bottom_z_m - top).abs() < 0.004, "bottom {} on a {top} m carton", o.held_bottom_z_m);
    // Seed 1's ends in a soft block: pressed into it the object sinks in, and let go it
    // topples off it.
    let soft = PackingLayout::rows_2x3(&mut Rng::new(1));
    assert!(soft.objects[FRONT_PLUS_Y].0.is_soft());
    let (_, o, _) = insert_at_front_row_end(1, &soft);
    println!("on a soft block: {o:?}");
    assert!(!o.success && !o.upright && o.held_tilt_rad > 0.5, "{o:?}");
    // Neither pushed anything out of the tray.
    assert!(o.objects_out.is_empty());
}

#[test]
fn a_tray_object_outside_the_tray_fails_the_task() {
    // The shortened row of the first test, its -y object moved onto the table 4 cm in front of
    // the tray's open front: the held object goes in as well as before, the object is out.
    let mut layout = shortened(1);
    layout.objects[0].1[0] = 0.40 - 0.04 - layout.objects[0].0.half_extents()[0];
    let (_, o, _) = insert_at_front_row_end(1, &layout);
    println!("{o:?}");
    assert!(o.released && o.in_tray && o.seated && o.upright && o.at_rest, "{o:?}");
    assert_eq!(o.objects_out, [0]);
    assert!((o.object_overhang_m[0] - 0.04 - 2.0 * layout.objects[0].0.half_extents()[0]).abs() < 0.003, "{o:?}");
    assert!(!o.success);
}

#[test]
fn the_same_insertion_twice_ends_the_same() {
    let (_, a, _) = insert_at_front_row_end(1, &PackingLayout::rows_2x3(&mut Rng::new(1)));
    let (_, b, _) = insert_at_front_row_end(1, &PackingLayout::rows_2x3(&mut Rng::new(1)));
    assert_eq!(a, b);
}
