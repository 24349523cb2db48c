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
