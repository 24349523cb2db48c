//! The `mppi_planner` node (paper sections 3.E, 4.E-F, appendix C; DESIGN.md section 4): MPPI
//! over the learned dynamics predictor, from the state estimator's estimates to plans for
//! franka_bridge, with no human in the loop.
//!
//! Box pushing: each plan is one macro push (contact particle, angle, fraction before contact;
//! the `planner` crate's `plan_box_push`), sampled and re-weighted over `iterations` rounds of
//! `samples` pushes, each round one batched rollout of the predictor from the current estimate
//! with its physics vectors fixed; cost: the mean distance of corresponding particles to the
//! goal, discounted 0.8 per step back from the horizon. The plan carries the approach (lift,
//! above the start, descend) separately from the push's steps, and K = the whole push.
//!
//! Dense packing: each plan is one straight push into a row of the tray from in front of its
//! outer object (the `planner` crate's `plan_dense_packing`); the rows are found from the
//! objects' positions and the cost chooses the row; cost: the paper's (the predicted object
//! points' distance to the goal points, minus the goal points' distance to the objects, plus the
//! bonus r for a plan that continues the current row).
//!
//! - [`core`]: when to plan and the plan itself, pure (time is an argument).
//! - [`model`]: the predictor behind the planner.
//! - [`goal`]: goals a user gives (`robopack goal`).
//! - [`ros`]: the subscriptions, the publishers, the status line.
//! - [`config`]: the parameters.
//!
//! Left out: the insertion of the held object (the closed loop's, with the simulator's
//! `sim::packing` success check), and collision checks of the approach.

pub mod config;
pub mod core;
pub mod goal;
pub mod model;
pub mod ros;
