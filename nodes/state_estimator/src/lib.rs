//! The `state_estimator` node (paper sections 3.C and 4.E; DESIGN.md sections 2-3): the recurrent
//! state estimator online, between the perception nodes and the planner.
//!
//! It holds the estimator's state across messages: the object particles, the physics vector of
//! each object and the LSTM memory that turns the touch history into it. Each step (one
//! `/robopack/action` from franka_bridge, or with `step_source: frames` one tracked frame, as
//! in training) pairs with the `/robopack/tactile` frame nearest its end and advances the
//! estimator; `/robopack/state_estimate` carries the particles, the physics vectors and the
//! step index. Tracked frames (`/robopack/particles`) start the estimate and, as the vision
//! policy says, replace the estimator's own particles (the memory is kept): box pushing between
//! pushes, dense packing at the start only (the paper's settings).
//!
//! - [`core`]: all of that, pure (arrival times are arguments): messages in, estimates out.
//! - [`ros`]: the subscriptions, the publisher, `~/reset` and the status line.
//! - [`config`]: the node's parameters.
//!
//! Left out: checkpoints with the held object among the tools (`held_object_particles`, such
//! as `box_pushing_rod`) are refused at start-up, since no topic carries the held object's
//! pose (the simulator's ground truth does, the real rig does not); and the authors' replay of
//! the whole history from a reset LSTM at every plan (the node keeps the memory instead, which
//! gives the same numbers for the same steps).

pub mod config;
pub mod core;
pub mod ros;
