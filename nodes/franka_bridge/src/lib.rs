//! The `franka_bridge` node (DESIGN.md sections 2 and 5): plans from `/robopack/plan` to
//! Cartesian targets for the robot's impedance controller, and each executed step, measured from
//! the robot's pose, to `/robopack/action`.
//!
//! A plan's approach poses are visited first, then its first K steps, each integrated into an
//! absolute base-frame target (gripper pointing down, yaw only, as the paper's OSC_POSITION +
//! OSC_YAW). The bridge waits until the robot is within a tolerance of a step's end, or a
//! timeout, then reports the step with the displacement and yaw change measured over it beside
//! what was commanded.
//!
//! Safety first: the workspace is a box; each step is bounded in translation and yaw; the target
//! moves at a bounded speed and never further than a bound from the measured pose. A plan with a
//! NaN or infinite value, a step above the bounds, too many steps, the wrong frame, or planned from
//! a stale estimate is rejected whole, logged and counted, and the robot holds. With no pose for
//! `pose_timeout_s` no target is published and the plan is dropped; the bridge goes on when poses
//! come back and a new plan arrives. `~/stop` and `~/resume` (std_srvs/Trigger).
//!
//! - [`core`]: all of that, pure (time is an argument).
//! - [`convert`]: wire <-> domain, checked (plans, measured poses, targets, executed steps).
//! - [`ros`]: the subscriptions, publishers, services and the control tick.
//! - [`config`]: the parameters, with the profile (`franka_ros2`, `crisp`, `dry_run`).
//!
//! Left out: orientation other than yaw (the gripper always points down), the gripper's fingers,
//! franka_msgs' error recovery, and a step cut short by a new plan (plans are taken between
//! plans; a plan that arrives while one runs is rejected as busy).

pub mod config;
pub mod convert;
pub mod core;
pub mod ros;
