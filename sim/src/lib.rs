//! The simulated world of RoboPack in Rust (DESIGN.md section 6): physics with rapier, and the
//! sensors the real drivers provide, rendered from it. Pure: no DDS, no clock, no files; the
//! `sim_world` node wraps it.
//!
//! - [`world`]: table, box of unknown mass distribution (the paper's four configurations), rod held
//!   compliantly between the bubbles (spring-damper grip that slips), simulated impedance control;
//! - [`scene`]: sizes and masses of the paper's objects.
//!
//! Not yet here: dense packing, the cameras and bubbles (next in this crate).

pub mod scene;
pub mod world;
