//! The objects of the paper's setup (section 4, appendix): their sizes, masses and layouts.

use serde::{Deserialize, Serialize};

/// The box of the pushing task: 18 x 9.5 x 3.8 cm (half extents in metres).
pub const BOX_HALF_EXTENTS: [f32; 3] = [0.09, 0.0475, 0.019];
/// The box's own shell (cardboard, 4 mm walls).
pub const BOX_SHELL_MASS_KG: f32 = 0.12;
pub const BOX_WALL_M: f32 = 0.004;

/// The four box configurations of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Hash, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum BoxConfig {
    /// Two 100 g weights at opposite corners.
    Box1,
    /// One 200 g weight at the centre.
    Box2,
    /// Empty.
    Box3,
    /// Loose contents that shift inside when pushed (held out of training).
    Box4,
}

impl BoxConfig {
    pub const ALL: [BoxConfig; 4] = [BoxConfig::Box1, BoxConfig::Box2, BoxConfig::Box3, BoxConfig::Box4];

    /// Fixed weights inside the box: (centre in the box frame, half extent of a cube, mass).
    pub fn weights(&self) -> Vec<([f32; 3], f32, f32)> {
        let (hx, hy, hz) = (BOX_HALF_EXTENTS[0], BOX_HALF_EXTENTS[1], BOX_HALF_EXTENTS[2]);
        let c = 0.0125; // 2.5 cm cubes
        let floor = -hz + BOX_WALL_M + c;
        match self {
            BoxConfig::Box1 => vec![
                ([hx - BOX_WALL_M - c, hy - BOX_WALL_M - c, floor], c, 0.1),
                ([-(hx - BOX_WALL_M - c), -(hy - BOX_WALL_M - c), floor], c, 0.1),
            ],
            BoxConfig::Box2 => vec![([0.0, 0.0, floor], c, 0.2)],
            BoxConfig::Box3 | BoxConfig::Box4 => Vec::new(),
        }
    }

    /// Loose pieces of box 4: (half extent of a cube, mass), placed on a grid at reset.
    pub fn loose_contents(&self) -> Vec<(f32, f32)> {
        match self {
            BoxConfig::Box4 => vec![(0.011, 0.035); 6],
            _ => Vec::new(),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            BoxConfig::Box1 => "box_1",
            BoxConfig::Box2 => "box_2",
            BoxConfig::Box3 => "box_3",
            BoxConfig::Box4 => "box_4",
        }
    }

    pub fn from_name(name: &str) -> Option<BoxConfig> {
        BoxConfig::ALL.into_iter().find(|b| b.name() == name)
    }

    /// Total mass, shell included.
    pub fn total_mass_kg(&self) -> f32 {
        BOX_SHELL_MASS_KG
            + self.weights().iter().map(|w| w.2).sum::<f32>()
            + self.loose_contents().iter().map(|l| l.1).sum::<f32>()
    }
}

/// The rod held between the bubbles: a capsule along its z axis.
pub const ROD_RADIUS_M: f32 = 0.008;
pub const ROD_HALF_LENGTH_M: f32 = 0.08;
pub const ROD_MASS_KG: f32 = 0.05;
/// Where the bubbles hold the rod, measured from the rod's centre along its axis.
pub const ROD_GRIP_OFFSET_M: f32 = 0.03;
/// The end-effector (grip point) height that puts the rod tip 12 mm above the table.
pub const EE_PUSH_HEIGHT_M: f32 = 0.012 + ROD_HALF_LENGTH_M + ROD_RADIUS_M + ROD_GRIP_OFFSET_M;

/// The bubbles face each other across the rod, 50 mm from its axis (45 mm inflation + squeeze).
pub const BUBBLE_CAMERA_OFFSET_M: f32 = 0.05;

/// What the bubbles hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeldShape {
    /// Along the object's z axis.
    Capsule { half_length: f32, radius: f32 },
    Cuboid { half: [f32; 3] },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldObject {
    pub shape: HeldShape,
    pub mass_kg: f32,
    /// The object's centre sits this far below the grip point, along the end effector's -z.
    pub grip_offset_m: f32,
}

impl HeldObject {
    /// Half of the object's width across the grip (along the end effector's y).
    pub fn half_width_y(&self) -> f32 {
        match self.shape {
            HeldShape::Capsule { radius, .. } => radius,
            HeldShape::Cuboid { half } => half[1],
        }
    }

    /// How far each bubble camera sits from the grip axis: the membrane apex (45 mm) minus a
    /// 3 mm squeeze, beyond the held object's surface.
    pub fn bubble_camera_offset_m(&self) -> f32 {
        self.half_width_y() + BUBBLE_CAMERA_OFFSET_M - ROD_RADIUS_M
    }

    /// 20 particles on the object's surface in its own frame, for a model that has the held
    /// object as a tool: a capsule's two ends and six rings of three along its axis (each ring
    /// turned 60 degrees from the last); a cuboid's eight corners and twelve edge midpoints.
    pub fn particles(&self) -> [[f32; 3]; 20] {
        let mut out = [[0.0f32; 3]; 20];
        match self.shape {
            HeldShape::Capsule { half_length, radius } => {
                out[0] = [0.0, 0.0, -(half_length + radius)];
                out[1] = [0.0, 0.0, half_length + radius];
                for ring in 0..6 {
                    let z = -half_length + ring as f32 * 2.0 * half_length / 5.0;
                    for j in 0..3 {
                        let a = std::f32::consts::TAU * j as f32 / 3.0 + if ring % 2 == 1 { std::f32::consts::FRAC_PI_3 } else { 0.0 };
                        out[2 + ring * 3 + j] = [radius * a.cos(), radius * a.sin(), z];
                    }
                }
            }
            HeldShape::Cuboid { half } => {
                // Corners: every sign pattern; edge midpoints: one coordinate zero, the others at +-half.
                let mut k = 0;
                for code in 0..27usize {
                    let c: [i32; 3] = [(code % 3) as i32 - 1, ((code / 3) % 3) as i32 - 1, (code / 9) as i32 - 1];
                    let zeros = c.iter().filter(|&&v| v == 0).count();
                    if zeros <= 1 {
                        out[k] = std::array::from_fn(|i| c[i] as f32 * half[i]);
                        k += 1;
                    }
                }
            }
        }
        out
    }

    /// Distance from the grip point down to the object's lowest point.
    pub fn reach_below_grip_m(&self) -> f32 {
        self.grip_offset_m
            + match self.shape {
                HeldShape::Capsule { half_length, radius } => half_length + radius,
                HeldShape::Cuboid { half } => half[2],
            }
    }
}

/// The rod of the box-pushing task.
pub const ROD: HeldObject = HeldObject {
    shape: HeldShape::Capsule { half_length: ROD_HALF_LENGTH_M, radius: ROD_RADIUS_M },
    mass_kg: ROD_MASS_KG,
    grip_offset_m: ROD_GRIP_OFFSET_M,
};

/// The object to insert in the dense-packing task: 5 x 4 x 10 cm, held near its top.
pub const PACKING_HELD: HeldObject = HeldObject { shape: HeldShape::Cuboid { half: [0.025, 0.02, 0.05] }, mass_kg: 0.15, grip_offset_m: 0.035 };

/// The tray of the dense-packing task: inner extent (base frame), wall heights and thickness.
pub const TRAY_INNER_MIN: [f32; 2] = [0.40, -0.115];
pub const TRAY_INNER_MAX: [f32; 2] = [0.565, 0.115];
pub const TRAY_WALL_M: f32 = 0.01;
pub const TRAY_WALL_HEIGHT_M: f32 = 0.06;
/// The tray is open on the side facing the robot (no front wall), so the held object pushes the
/// front row at the objects' full height.
pub const TRAY_FRONT_WALL_HEIGHT_M: f32 = 0.0;
/// The tray's walls as (centre x y, half extents x y, height), the front one (height 0) left out;
/// the physics and the cameras both build the tray from this.
pub fn tray_walls() -> Vec<([f32; 2], [f32; 2], f32)> {
    let (lo, hi, t) = (TRAY_INNER_MIN, TRAY_INNER_MAX, TRAY_WALL_M);
    let (cx, cy) = ((lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0);
    let (hx, hy) = ((hi[0] - lo[0]) / 2.0 + t, (hi[1] - lo[1]) / 2.0 + t);
    [
        ([lo[0] - t / 2.0, cy], [t / 2.0, hy], TRAY_FRONT_WALL_HEIGHT_M),
        ([hi[0] + t / 2.0, cy], [t / 2.0, hy], TRAY_WALL_HEIGHT_M),
        ([cx, lo[1] - t / 2.0], [hx, t / 2.0], TRAY_WALL_HEIGHT_M),
        ([cx, hi[1] + t / 2.0], [hx, t / 2.0], TRAY_WALL_HEIGHT_M),
    ]
    .into_iter()
    .filter(|w| w.2 > 0.0)
    .collect()
}

/// End-effector height for pushing in the tray: the held object's bottom 6 mm above the table.
pub const EE_PACKING_HEIGHT_M: f32 = 0.006 + 0.035 + 0.05;

/// One object in the tray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrayObject {
    /// A rigid carton with these half extents and mass.
    Rigid { half: [f32; 3], mass_kg: f32 },
    /// A soft block: a grid of balls joined by springs, which compresses and recovers.
    Soft { nodes: [usize; 3], spacing_m: f32, node_radius_m: f32, mass_kg: f32, stiffness_n_m: f32 },
}

impl TrayObject {
    pub fn half_extents(&self) -> [f32; 3] {
        match *self {
            TrayObject::Rigid { half, .. } => half,
            TrayObject::Soft { nodes, spacing_m, node_radius_m, .. } => {
                let h = |n: usize| (n as f32 - 1.0) * spacing_m / 2.0 + node_radius_m;
                [h(nodes[0]), h(nodes[1]), h(nodes[2])]
            }
        }
    }

    pub fn is_soft(&self) -> bool {
        matches!(self, TrayObject::Soft { .. })
    }
}

/// A packed tray: objects and their centres on the table (x, y).
#[derive(Debug, Clone, PartialEq)]
pub struct PackingLayout {
    pub objects: Vec<(TrayObject, [f32; 2])>,
}

impl PackingLayout {
    /// Two rows of three packed front to back with 2 mm to spare: the front row (nearer the
    /// robot) at x = 0.445, the back row at x = 0.523 against the tray's back wall. Which are soft
    /// (at least one soft and one rigid), their sizes and masses come from `rng`.
    pub fn rows_2x3(rng: &mut crate::rng::Rng) -> PackingLayout {
        let mut soft: Vec<bool> = (0..6).map(|_| rng.unit() < 0.5).collect();
        if soft.iter().all(|s| *s) {
            soft[(rng.next_u64() % 6) as usize] = false;
        }
        if !soft.iter().any(|s| *s) {
            soft[(rng.next_u64() % 3) as usize] = true;
        }
        let mut objects = Vec::new();
        for (i, s) in soft.into_iter().enumerate() {
            let (row, col) = (i / 3, i % 3);
            let centre = [0.445 + 0.078 * row as f32, -0.075 + 0.075 * col as f32];
            let obj = if s {
                TrayObject::Soft { nodes: [3, 2, 2], spacing_m: 0.026, node_radius_m: 0.0125, mass_kg: rng.range(0.08, 0.15), stiffness_n_m: rng.range(20.0, 45.0) }
            } else {
                TrayObject::Rigid { half: [rng.range(0.034, 0.038), rng.range(0.030, 0.034), rng.range(0.022, 0.03)], mass_kg: rng.range(0.1, 0.3) }
            };
            objects.push((obj, centre));
        }
        PackingLayout { objects }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distinct(points: &[[f32; 3]]) -> bool {
        points.iter().enumerate().all(|(i, a)| points[..i].iter().all(|b| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>() > 1e-8))
    }

    #[test]
    fn held_object_particles_lie_on_its_surface_and_span_it() {
        // The rod: each point at the radius from the axis segment, both ends reached.
        let HeldShape::Capsule { half_length, radius } = ROD.shape else { panic!("the rod is a capsule") };
        let rod = ROD.particles();
        for p in &rod {
            let z = p[2].clamp(-half_length, half_length);
            let d = (p[0].powi(2) + p[1].powi(2) + (p[2] - z).powi(2)).sqrt();
            assert!((d - radius).abs() < 1e-6, "{p:?} is {d} m from the axis");
        }
        let zs: Vec<f32> = rod.iter().map(|p| p[2]).collect();
        assert_eq!(zs.iter().copied().fold(f32::INFINITY, f32::min), -(half_length + radius));
        assert_eq!(zs.iter().copied().fold(f32::NEG_INFINITY, f32::max), half_length + radius);
        assert!(distinct(&rod));
        // The object to pack: corners and edge midpoints, every point on two or three faces.
        let HeldShape::Cuboid { half } = PACKING_HELD.shape else { panic!("a cuboid") };
        let cuboid = PACKING_HELD.particles();
        for p in &cuboid {
            let on_faces = (0..3).filter(|&k| (p[k].abs() - half[k]).abs() < 1e-7).count();
            let inside = (0..3).all(|k| p[k].abs() <= half[k] + 1e-7);
            assert!(inside && on_faces >= 2, "{p:?}");
        }
        assert_eq!(cuboid.iter().filter(|p| (0..3).all(|k| (p[k].abs() - half[k]).abs() < 1e-7)).count(), 8);
        assert!(distinct(&cuboid));
    }
}
