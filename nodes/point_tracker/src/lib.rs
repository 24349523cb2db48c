//! The `point_tracker` node (paper section 3.B.1 "Visual Perception"; DESIGN.md section 2).
//!
//! Subscribes to each camera's colour image, aligned depth, instance masks and camera_info, and to
//! /tf_static for the extrinsics; gathers the views with the same stamp into a frame set, fuses
//! them into per-object point clouds in the base frame and tracks 20 points per object with the
//! `tracker` crate (initialised at the first complete frame set, then one optimisation per set).
//! Each tracked set goes out as one `/robopack/particles` PointCloud2 (fields x y z float32,
//! object uint32; object by object; stamp = the frame set's stamp, frame = the base frame).
//!
//! - [`core`]: all of that, pure (no DDS, no clock): messages in, particle frames out; also what
//!   `robopack track` runs over a recorded bag.
//! - [`ros`]: the subscriptions, the publisher, the `~/init` service and the status line.
//! - [`config`]: the node's parameters.
//! - [`metric`]: the tracking error against simulated ground truth (`/sim/particles`).
//!
//! Left out: DINOv2 features (the colour image is the appearance feature, see the `tracker`
//! crate); extrinsics are one direct base -> camera transform (no TF chaining); an object that
//! appears after initialisation is picked up only by `~/init`.

pub mod config;
pub mod core;
pub mod metric;
pub mod ros;
