//! The dense-packing task's goal and verdict (paper section IV-A "Dense Packing", IV-F; the
//! caption of the table "Success rates on the dense packing task"): the free region to make for
//! the held object, the goal point cloud sampled uniformly from its area, and whether an
//! insertion packed the object without pushing anything out of the tray.
//!
//! Where the region goes, and why. The tray's rows run along y (front row at x = 0.445, back row
//! at x = 0.523), three objects each at y = -0.075, 0, 0.075, between side walls whose inner
//! faces are at y = +-0.115: a row is 23 cm long inside. Its objects take 15.3 cm (three soft
//! blocks, 5.1 cm each along y) to 20.4 cm (three of the largest cartons, 6.8 cm), with 0.7 to
//! 2.4 cm between neighbours and 0.6 to 1.5 cm between the outer ones and the walls. The held
//! object is 5 cm along x and 4 cm along y (the gripper at yaw 0, its thin side along the row),
//! so no gap fits it: room is made by pushing a row's objects along y, closing the gaps and
//! squeezing the soft ones, away from one side wall. The room then opens at that row end, so the
//! region lies there: the held object's footprint plus [`REGION_MARGIN_M`] on every side,
//! against the side wall (x: the row's centre line +- 3 cm; y: the 5 cm next to the wall; z: the
//! tray's floor to its rim). A row gives it when its objects, pushed together, fit in the other
//! 18 cm: three cartons take 18 to 20.4 cm, so a row of cartons hardly ever does; each soft
//! block in it takes 0.9 to 1.7 cm less than a carton, and less still squeezed. Telling the rows
//! apart by touch is the task.
//!
//! Which row is not chosen here: [`row_end_slots`] gives the slot at the chosen end of every row,
//! and [`free_region`] the box around all of them (one axis-aligned box, what
//! `robopack_msgs/Goal` carries), so that a cost over the region's points favours whichever row
//! can be cleared. [`tray_region`] is the paper's "area underneath the tray", where the objects
//! must stay.
//!
//! Simplified, and said so: the slots assume the gripper at yaw 0 (the held object's 4 cm side
//! along the row). And a limit of the tray, not of the region: in `rows_2x3` the outer objects
//! stand 0.6 to 1.5 cm from the side walls, too little for the 4 cm object to go down at a row's
//! end and push along the row from there; lowered over a slot it lands on the outer object. A
//! push along a row needs a row end with room to go down in (a row shortened, as the tests
//! do).

use nalgebra::Vector3;

use crate::scene::{HeldObject, HeldShape, PackingLayout, TRAY_INNER_MAX, TRAY_INNER_MIN, TRAY_WALL_HEIGHT_M};
use crate::world::{SimObject, World};

/// Room left around the held object's footprint in a slot, on every side: pushing with 1 to 2 N
/// the object sits 2 to 4 mm off the grip point (the grip spring's 500 N/m; it slips at 8 mm),
/// and lowered straight down it must not land on the edge of a neighbour.
pub const REGION_MARGIN_M: f32 = 0.005;

/// Objects whose centres lie within this of each other along x are in one row: rows are 7.8 cm
/// apart, and an object pushed along its row stays within a centimetre or so of its line.
pub const ROW_TOLERANCE_M: f32 = 0.02;

/// An axis-aligned box in the base frame (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingRegion {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

impl PackingRegion {
    pub fn contains(&self, p: [f32; 3]) -> bool {
        (0..3).all(|k| self.min[k] <= p[k] && p[k] <= self.max[k])
    }

    /// Whether `p`'s x and y lie within the region's footprint.
    pub fn contains_xy(&self, p: [f32; 2]) -> bool {
        (0..2).all(|k| self.min[k] <= p[k] && p[k] <= self.max[k])
    }

    /// Whether the two boxes share more than a face.
    pub fn overlaps(&self, other: &PackingRegion) -> bool {
        (0..3).all(|k| self.min[k] < other.max[k] && other.min[k] < self.max[k])
    }

    /// The smallest box holding all of `regions` (`None` for none).
    pub fn bounding(regions: &[PackingRegion]) -> Option<PackingRegion> {
        let first = *regions.first()?;
        Some(regions.iter().fold(first, |a, r| PackingRegion { min: std::array::from_fn(|k| a.min[k].min(r.min[k])), max: std::array::from_fn(|k| a.max[k].max(r.max[k])) }))
    }

    /// How far `p` lies outside the footprint in x or y (0 inside): the larger of the two
    /// per-axis distances.
    pub fn overhang_xy(&self, p: [f32; 2]) -> f32 {
        (0..2).map(|k| (self.min[k] - p[k]).max(p[k] - self.max[k])).fold(0.0, f32::max)
    }

    /// `n` points spread uniformly over the footprint at height `z` (the paper's goal point
    /// cloud, "uniformly sampling points in the area"), the same every call: the R2
    /// low-discrepancy sequence (Roberts' additive recurrence on the plastic number, offset by a
    /// half), which covers the area evenly for any `n`, where a grid needs `n` to factor to the
    /// area's shape and seeded random points clump.
    pub fn footprint_points(&self, n: usize, z: f32) -> Vec<[f32; 3]> {
        // The plastic number g solves g^3 = g + 1; the steps are 1/g and 1/g^2.
        const G: f64 = 1.324_717_957_244_746;
        let (a1, a2) = (1.0 / G, 1.0 / (G * G));
        let (x0, y0) = (self.min[0] as f64, self.min[1] as f64);
        let (w, h) = ((self.max[0] - self.min[0]) as f64, (self.max[1] - self.min[1]) as f64);
        (0..n)
            .map(|i| {
                let (u, v) = ((0.5 + a1 * i as f64).fract(), (0.5 + a2 * i as f64).fract());
                [(x0 + u * w) as f32, (y0 + v * h) as f32, z]
            })
            .collect()
    }
}

/// The tray's inner volume: its inner walls (the open front's edge at x = 0.40 in front), floor
/// to rim.
pub fn tray_region() -> PackingRegion {
    PackingRegion { min: [TRAY_INNER_MIN[0], TRAY_INNER_MIN[1], 0.0], max: [TRAY_INNER_MAX[0], TRAY_INNER_MAX[1], TRAY_WALL_HEIGHT_M] }
}

/// Which side wall of the tray a slot lies against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrayEnd {
    /// The wall at y = -0.115.
    NegativeY,
    /// The wall at y = +0.115.
    PositiveY,
}

/// A row of the tray: objects whose centres line up along y.
#[derive(Debug, Clone, PartialEq)]
pub struct PackingRow {
    /// The mean x of the row's object centres.
    pub x_m: f32,
    /// Indices of its objects (into the layout's or the world's objects), in order of y.
    pub objects: Vec<usize>,
}

/// Groups object centres (x, y) into rows ([`ROW_TOLERANCE_M`] along x), front row first.
pub fn rows_of(centres: &[[f32; 2]]) -> Vec<PackingRow> {
    let mut order: Vec<usize> = (0..centres.len()).collect();
    order.sort_by(|a, b| centres[*a][0].total_cmp(&centres[*b][0]));
    let mut rows: Vec<Vec<usize>> = Vec::new();
    for k in order {
        match rows.last_mut() {
            Some(row) if centres[k][0] - centres[row[0]][0] <= ROW_TOLERANCE_M => row.push(k),
            _ => rows.push(vec![k]),
        }
    }
    rows.into_iter()
        .map(|mut objects| {
            objects.sort_by(|a, b| centres[*a][1].total_cmp(&centres[*b][1]));
            let x_m = objects.iter().map(|k| centres[*k][0]).sum::<f32>() / objects.len() as f32;
            PackingRow { x_m, objects }
        })
        .collect()
}

impl PackingLayout {
    /// The layout's rows, front row first.
    pub fn rows(&self) -> Vec<PackingRow> {
        rows_of(&self.objects.iter().map(|o| o.1).collect::<Vec<_>>())
    }
}

/// The rows of the tray's objects where they are now in `world`.
pub fn world_rows(world: &World) -> Vec<PackingRow> {
    let centres: Vec<[f32; 2]> = (0..world.objects().len()).map(|k| world.object_pose(k).translation.vector).map(|c| [c.x, c.y]).collect();
    rows_of(&centres)
}

/// The held object's footprint half extents (x, y) at yaw 0.
fn footprint_half(held: &HeldObject) -> [f32; 2] {
    match held.shape {
        HeldShape::Cuboid { half } => [half[0], half[1]],
        HeldShape::Capsule { radius, .. } => [radius, radius],
    }
}

/// Where `held` goes at the `end` of a row whose centre line is at `row_x`: its footprint plus
/// [`REGION_MARGIN_M`] on every side, against that side wall, floor to rim, kept inside the
/// tray. For the packing object (5 x 4 cm) that is 6 cm along x by 5 cm along y.
pub fn row_end_slot(row_x: f32, end: TrayEnd, held: &HeldObject) -> PackingRegion {
    let [hx, hy] = footprint_half(held);
    let (half_x, depth) = (hx + REGION_MARGIN_M, 2.0 * (hy + REGION_MARGIN_M));
    let x = [(row_x - half_x).max(TRAY_INNER_MIN[0]), (row_x + half_x).min(TRAY_INNER_MAX[0])];
    let y = match end {
        TrayEnd::NegativeY => [TRAY_INNER_MIN[1], TRAY_INNER_MIN[1] + depth],
        TrayEnd::PositiveY => [TRAY_INNER_MAX[1] - depth, TRAY_INNER_MAX[1]],
    };
    PackingRegion { min: [x[0], y[0], 0.0], max: [x[1], y[1], TRAY_WALL_HEIGHT_M] }
}

/// The slot at `end` of every row, front row first.
pub fn row_end_slots(rows: &[PackingRow], end: TrayEnd, held: &HeldObject) -> Vec<PackingRegion> {
    rows.iter().map(|r| row_end_slot(r.x_m, end, held)).collect()
}

/// The free region to make: the box around every row's slot at `end` (`None` without rows).
/// For `rows_2x3` and the packing object at the +y end: x 0.415 to 0.553, y 0.065 to 0.115,
/// z 0 to 0.06.
pub fn free_region(rows: &[PackingRow], end: TrayEnd, held: &HeldObject) -> Option<PackingRegion> {
    PackingRegion::bounding(&row_end_slots(rows, end, held))
}

/// The thresholds of [`packing_success`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingCriteria {
    /// The held object stands on the tray's floor: its lowest point at most this high. On the
    /// floor it is 0 (a millimetre of contact give either way); resting on a tray object it is
    /// that object's height, 4.4 cm at the least. 2 cm lets it sit wedged on a squeezed soft
    /// block's edge but not on top of anything.
    pub max_bottom_z_m: f32,
    /// Its z axis at most this far from vertical (15 degrees): upright in its slot, where a
    /// 10 cm tall object leaning on a neighbour moves its top 2.6 cm; one fallen over or propped
    /// on an edge is tilted far more.
    pub max_tilt_rad: f32,
    /// How far its points below the rim may reach past the tray's inner footprint: the walls
    /// stop it within the engine's contact tolerance (about a millimetre), the open front does
    /// not, and 5 mm past the front edge is already hanging out.
    pub max_held_overhang_m: f32,
    /// A tray object reaching further than this past the inner footprint has been pushed out
    /// (through the open front; the walls hold the rest): at rest the front row's faces are
    /// 6.5 mm or more inside the front edge, and 1 cm past it is about a seventh of a carton's
    /// length.
    pub max_object_overhang_m: f32,
    /// The held object has come to rest: slower than this (m/s). After the drop and the lift it
    /// settles within a fraction of a second; faster, it is still falling or sliding.
    pub max_speed_m_s: f32,
}

impl Default for PackingCriteria {
    fn default() -> Self {
        PackingCriteria { max_bottom_z_m: 0.02, max_tilt_rad: 15f32.to_radians(), max_held_overhang_m: 0.005, max_object_overhang_m: 0.01, max_speed_m_s: 0.02 }
    }
}

/// Where the held object and the tray's objects ended up, each check, and the verdict.
#[derive(Debug, Clone, PartialEq)]
pub struct PackingOutcome {
    /// Released, in the tray, seated, upright, at rest, and no tray object out.
    pub success: bool,
    /// The grip has opened.
    pub released: bool,
    /// The held object's centre (base frame, metres).
    pub held_centre_m: [f32; 3],
    /// Its lowest point's height.
    pub held_bottom_z_m: f32,
    /// The angle of its z axis from vertical.
    pub held_tilt_rad: f32,
    /// How far its points below the rim reach past the tray's inner footprint (0 inside).
    pub held_overhang_m: f32,
    pub held_speed_m_s: f32,
    /// `held_overhang_m` within [`PackingCriteria::max_held_overhang_m`].
    pub in_tray: bool,
    /// `held_bottom_z_m` within [`PackingCriteria::max_bottom_z_m`].
    pub seated: bool,
    /// `held_tilt_rad` within [`PackingCriteria::max_tilt_rad`].
    pub upright: bool,
    /// `held_speed_m_s` within [`PackingCriteria::max_speed_m_s`].
    pub at_rest: bool,
    /// Per tray object: how far it reaches past the tray's inner footprint (0 inside).
    pub object_overhang_m: Vec<f32>,
    /// Per tray object: its lowest point's height.
    pub object_bottom_z_m: Vec<f32>,
    /// The tray objects out of the tray (indices into [`World::objects`]): reaching past the
    /// footprint by more than [`PackingCriteria::max_object_overhang_m`], or lifted with their
    /// lowest point above the rim.
    pub objects_out: Vec<usize>,
}

/// Whether the held object has been packed (the paper: the robot found a feasible location and
/// made enough space to pack the object): let go, resting on the tray's floor inside its walls,
/// upright, and no tray object pushed out. Read off `world` as it is now; run it once the
/// insertion has settled ([`crate::scripted::insert_held`]).
pub fn packing_success(world: &World, criteria: &PackingCriteria) -> PackingOutcome {
    let tray = tray_region();
    let held_pose = world.rod_pose();
    let held_points: Vec<Vector3<f32>> = world.held_object().particles().iter().map(|p| held_pose * nalgebra::Point3::from(*p)).map(|p| p.coords).collect();
    let held_bottom_z_m = held_points.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
    let held_overhang_m = held_points.iter().filter(|p| p.z <= TRAY_WALL_HEIGHT_M).map(|p| tray.overhang_xy([p.x, p.y])).fold(0.0, f32::max);
    let held_tilt_rad = (held_pose.rotation * Vector3::z()).z.clamp(-1.0, 1.0).acos();
    let held_speed_m_s = world.body_linear_velocity(world.held_body()).norm();
    let (mut object_overhang_m, mut object_bottom_z_m, mut objects_out) = (Vec::new(), Vec::new(), Vec::new());
    for (k, obj) in world.objects().iter().enumerate() {
        // Footprint points and the lowest height: a carton's corners; a soft block's balls'
        // extremes along x and y.
        let (points, bottom) = match obj {
            SimObject::Rigid { body, half } => {
                let pose = world.body_pose(*body);
                let corners: Vec<Vector3<f32>> = (0..8).map(|c| pose * nalgebra::Point3::new(sign(c, 0) * half.x, sign(c, 1) * half.y, sign(c, 2) * half.z)).map(|p| p.coords).collect();
                let bottom = corners.iter().map(|p| p.z).fold(f32::INFINITY, f32::min);
                (corners.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(), bottom)
            }
            SimObject::Soft { nodes, node_radius_m: r, .. } => {
                let centres: Vec<Vector3<f32>> = nodes.iter().map(|h| world.body_pose(*h).translation.vector).collect();
                let bottom = centres.iter().map(|c| c.z - r).fold(f32::INFINITY, f32::min);
                (centres.iter().flat_map(|c| [[c.x - r, c.y], [c.x + r, c.y], [c.x, c.y - r], [c.x, c.y + r]]).collect(), bottom)
            }
        };
        let overhang = points.iter().map(|p| tray.overhang_xy(*p)).fold(0.0, f32::max);
        if overhang > criteria.max_object_overhang_m || bottom > TRAY_WALL_HEIGHT_M {
            objects_out.push(k);
        }
        object_overhang_m.push(overhang);
        object_bottom_z_m.push(bottom);
    }
    let released = world.held_released();
    let in_tray = held_overhang_m <= criteria.max_held_overhang_m;
    let seated = held_bottom_z_m <= criteria.max_bottom_z_m;
    let upright = held_tilt_rad <= criteria.max_tilt_rad;
    let at_rest = held_speed_m_s <= criteria.max_speed_m_s;
    let c = held_pose.translation.vector;
    PackingOutcome {
        success: released && in_tray && seated && upright && at_rest && objects_out.is_empty(),
        released,
        held_centre_m: [c.x, c.y, c.z],
        held_bottom_z_m,
        held_tilt_rad,
        held_overhang_m,
        held_speed_m_s,
        in_tray,
        seated,
        upright,
        at_rest,
        object_overhang_m,
        object_bottom_z_m,
        objects_out,
    }
}

/// -1 or +1: bit `axis` of corner code `c`.
fn sign(c: usize, axis: usize) -> f32 {
    if c >> axis & 1 == 1 {
        1.0
    } else {
        -1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{Episode, EpisodeConfig};
    use crate::rng::Rng;
    use crate::scene::PACKING_HELD;

    /// The footprint (x, y) box of an object at rest in a layout.
    fn footprint(layout: &PackingLayout, k: usize) -> PackingRegion {
        let (obj, c) = layout.objects[k];
        let h = obj.half_extents();
        PackingRegion { min: [c[0] - h[0], c[1] - h[1], 0.0], max: [c[0] + h[0], c[1] + h[1], 2.0 * h[2]] }
    }

    #[test]
    fn the_free_region_lies_inside_the_tray_at_the_row_ends_where_room_is_to_be_made() {
        let tray = tray_region();
        for seed in 0..5u64 {
            let layout = PackingLayout::rows_2x3(&mut Rng::new(seed));
            // Two rows of three, front first, each in order of y.
            let rows = layout.rows();
            assert_eq!(rows.iter().map(|r| r.objects.clone()).collect::<Vec<_>>(), [vec![0, 1, 2], vec![3, 4, 5]]);
            assert!((rows[0].x_m - 0.445).abs() < 1e-6 && (rows[1].x_m - 0.523).abs() < 1e-6, "{rows:?}");
            for (end, wall_y, outer) in [(TrayEnd::PositiveY, 0.115f32, [2, 5]), (TrayEnd::NegativeY, -0.115, [0, 3])] {
                let slots = row_end_slots(&rows, end, &PACKING_HELD);
                let region = free_region(&rows, end, &PACKING_HELD).unwrap();
                // Slots: the 5 x 4 cm footprint plus 5 mm all round, 6 x 5 cm, centred on the
                // row's line, against the wall, floor to rim; the region is the box around them:
                // x from 0.445 - 0.03 to 0.523 + 0.03.
                for (slot, row) in slots.iter().zip(&rows) {
                    assert!((slot.max[0] - slot.min[0] - 0.06).abs() < 1e-6 && (slot.max[1] - slot.min[1] - 0.05).abs() < 1e-6, "{slot:?}");
                    assert!(((slot.min[0] + slot.max[0]) / 2.0 - row.x_m).abs() < 1e-6);
                    assert!(slot.min[1] == wall_y || slot.max[1] == wall_y, "{slot:?} against the wall at {wall_y}");
                    assert_eq!((slot.min[2], slot.max[2]), (0.0, TRAY_WALL_HEIGHT_M));
                    assert!(PackingRegion::bounding(&[region, *slot]) == Some(region));
                }
                assert!((region.min[0] - 0.415).abs() < 1e-6 && (region.max[0] - 0.553).abs() < 1e-6, "{region:?}");
                // Inside the tray.
                assert!((0..3).all(|k| tray.min[k] <= region.min[k] && region.max[k] <= tray.max[k]), "{region:?} in {tray:?}");
                // Not free yet: each row's outer object reaches into its slot (a free region
                // would give the planner nothing to do).
                for (slot, k) in slots.iter().zip(outer) {
                    assert!(slot.overlaps(&footprint(&layout, k)), "seed {seed}: object {k} clear of {slot:?}");
                }
                // Clear of the held object where the episode starts it (in front of the tray).
                let ep = Episode::new(EpisodeConfig::dense_packing(seed));
                let pose = ep.world().rod_pose();
                let points: Vec<_> = PACKING_HELD.particles().iter().map(|p| pose * nalgebra::Point3::from(*p)).collect();
                let held = PackingRegion {
                    min: std::array::from_fn(|k| points.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min)),
                    max: std::array::from_fn(|k| points.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max)),
                };
                assert!(!held.overlaps(&region), "seed {seed}: held {held:?} in {region:?}");
            }
        }
    }

    #[test]
    fn rows_follow_the_objects_where_they_are() {
        // Centres nudged off their lines by up to 1.5 cm still make two rows; a third line
        // 5 cm behind the second is a row of its own.
        let centres = [[0.523, 0.0], [0.445, 0.07], [0.458, -0.07], [0.509, -0.08], [0.573, 0.02]];
        let rows = rows_of(&centres);
        assert_eq!(rows.iter().map(|r| r.objects.clone()).collect::<Vec<_>>(), [vec![2, 1], vec![3, 0], vec![4]]);
        assert!((rows[0].x_m - 0.4515).abs() < 1e-6, "{rows:?}");
    }

    #[test]
    fn footprint_points_cover_the_region_evenly_at_the_given_height() {
        let region = PackingRegion { min: [0.415, 0.065, 0.0], max: [0.553, 0.115, 0.06] };
        let n = 150;
        let points = region.footprint_points(n, 0.02);
        assert_eq!(points.len(), n);
        assert_eq!(points, region.footprint_points(n, 0.02), "the same every call");
        assert!(points.iter().all(|p| region.contains_xy([p[0], p[1]]) && p[2] == 0.02));
        // Evenly: each quarter of the area holds a quarter of the points, 37.5, give or take
        // 3 (seeded random points would stray by about sqrt(150 * 3 / 16) = 5.3).
        let mid = [(region.min[0] + region.max[0]) / 2.0, (region.min[1] + region.max[1]) / 2.0];
        for q in 0..4 {
            let count = points.iter().filter(|p| (p[0] < mid[0]) == (q & 1 == 0) && (p[1] < mid[1]) == (q & 2 == 0)).count();
            assert!((count as f32 - 37.5).abs() <= 3.0, "quarter {q}: {count}");
        }
        // No two points closer than a third of the spacing of a grid of as many points
        // (sqrt(0.138 x 0.05 / 150) = 6.8 mm).
        let spacing = ((region.max[0] - region.min[0]) * (region.max[1] - region.min[1]) / n as f32).sqrt();
        for (i, a) in points.iter().enumerate() {
            for b in &points[..i] {
                assert!(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt() > spacing / 3.0, "{a:?} {b:?}");
            }
        }
        assert!(region.footprint_points(0, 0.0).is_empty());
    }

    #[test]
    fn overhang_is_the_distance_past_the_footprint() {
        let tray = tray_region();
        assert_eq!(tray.overhang_xy([0.5, 0.0]), 0.0);
        // 3 cm in front of the open front edge at x = 0.40; 1 cm past the side wall's face.
        assert!((tray.overhang_xy([0.37, 0.0]) - 0.03).abs() < 1e-6);
        assert!((tray.overhang_xy([0.5, 0.125]) - 0.01).abs() < 1e-6);
    }
}
