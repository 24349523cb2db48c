//! The `tactile_encoder` node (paper section 3.B.2-3; DESIGN.md sections 2-3).
//!
//! Subscribes to each bubble's depth image, camera_info, flow field and force, pairs depth and
//! flow by stamp, and for each bubble frame computes 20 membrane particles (fixed pixels, chosen at
//! the first frame by farthest point sampling, moved into the output frame through `/tf_static`
//! and the end-effector pose) and their signals `<q_x, q_y, Q_x, Q_y, |Q|>`; the tactile
//! autoencoder turns each signal into a 5-D code. Frames of the two bubbles with the same stamp go
//! out together as one `/robopack/tactile` PointCloud2 (fields x y z sensor q_x q_y Q_x Q_y Q_norm
//! z0..z4; 20 points per bubble, bubble 1 first).
//!
//! - [`core`]: all of that, pure (no DDS, no clock): messages in, clouds out.
//! - [`ros`]: the subscriptions, the publisher and the `~/reset_reference` service.
//! - [`config`]: the node's parameters.
//!
//! Left out: the force message (`[fx, fy, 0, 0, 0, 0, max_flow]`) carries no header, so it cannot
//! be paired by stamp, and the paper's signal is built from the flow alone; the node checks it
//! and reports the latest shear per bubble in its status line, nothing more.

pub mod config;
pub mod core;
pub mod ros;
