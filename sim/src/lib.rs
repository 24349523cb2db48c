//! The simulated world of RoboPack in Rust (DESIGN.md section 6): physics with rapier, and the
//! sensors the real drivers provide, rendered from it. Pure: no DDS, no clock, no files; the
//! `sim_world` node wraps it.
//!
//! - [`world`]: table, box of unknown mass distribution (the paper's four configurations), rod held
//!   compliantly between the bubbles (spring-damper grip that slips), simulated impedance control;
//! - [`scene`]: sizes and masses of the paper's objects;
//! - [`bubble`]: the Soft-Bubbles' depth, flow and force, from the rod's pose in the grip;
//! - [`camera`]: the RGB-D cameras (depth, colour, label masks), ray-cast;
//! - [`shapes`]: the ray intersections both renderers use;
//! - [`particles`]: ground-truth surface particles with fixed correspondence;
//! - [`episode`]: an episode with every sensor on its topic and rate, emitted into a [`episode::Sink`].
//!
//! Not yet here: dense packing.

pub mod bubble;
pub mod camera;
pub mod episode;
pub mod particles;
pub mod picture;
pub mod rng;
pub mod scripted;
pub mod scene;
pub mod shapes;
pub mod world;
