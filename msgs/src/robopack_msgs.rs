//! robopack_msgs: the project's own messages (interface package in `msgs/robopack_msgs/`).

use crate::geometry_msgs::{Point, Pose, Vector3};
use crate::msg_spec::srv_part;
use crate::sensor_msgs::PointCloud2;
use crate::std_msgs::Header;

ros_message! {
    /// One small end-effector motion in the robot base frame.
    #[derive(Default, Copy)]
    pub struct ActionStep in "robopack_msgs"/"msg",
        definition = include_str!("../robopack_msgs/msg/ActionStep.msg"), {
        pub displacement_m: Vector3,
        pub yaw_change_rad: f64,
    }
}

ros_message! {
    /// What the robot did over one step (franka_bridge -> state_estimator).
    #[derive(Default)]
    pub struct ExecutedAction in "robopack_msgs"/"msg",
        definition = include_str!("../robopack_msgs/msg/ExecutedAction.msg"), {
        pub header: Header,
        pub step: u32,
        pub executed: ActionStep,
        pub commanded: ActionStep,
    }
}

ros_message! {
    /// Particles and per-object physics vectors after a step (state_estimator -> mppi_planner).
    #[derive(Default)]
    pub struct StateEstimate in "robopack_msgs"/"msg",
        definition = include_str!("../robopack_msgs/msg/StateEstimate.msg"), {
        pub header: Header,
        pub step: u32,
        pub particles: PointCloud2,
        pub num_objects: u32,
        pub physics_dim: u32,
        pub physics: Vec<f32>,
    }
}

ros_message! {
    /// The task's goal (user -> mppi_planner).
    #[derive(Default)]
    pub struct Goal in "robopack_msgs"/"msg",
        definition = include_str!("../robopack_msgs/msg/Goal.msg"), {
        pub header: Header,
        pub task: u8,
        pub target_particles: PointCloud2,
        pub region_min: Point,
        pub region_max: Point,
    }
    consts {
        pub const TASK_BOX_PUSHING: u8 = 0;
        pub const TASK_DENSE_PACKING: u8 = 1;
    }
}

ros_message! {
    /// The planned steps (mppi_planner -> franka_bridge).
    #[derive(Default)]
    pub struct ActionPlan in "robopack_msgs"/"msg",
        definition = include_str!("../robopack_msgs/msg/ActionPlan.msg"), {
        pub header: Header,
        pub estimate_step: u32,
        /// End-effector poses to visit before the first step (the approach the model does not
        /// predict: lift, move above the push's start, descend).
        pub approach: Vec<Pose>,
        pub steps: Vec<ActionStep>,
        pub steps_to_execute: u32,
        pub predicted_cost: f32,
        pub predicted_particles: PointCloud2,
    }
}

impl StateEstimate {
    /// The physics vector of object `j`, or `None` when `j` is out of range or the flat array is
    /// shorter than `num_objects * physics_dim`.
    pub fn physics_of(&self, j: usize) -> Option<&[f32]> {
        let d = self.physics_dim as usize;
        if j >= self.num_objects as usize {
            return None;
        }
        self.physics.get(j * d..(j + 1) * d)
    }
}

/// The service's type name as ROS spells it.
pub const RESET_WORLD: &str = "robopack_msgs/srv/ResetWorld";

ros_message! {
    /// Request of `robopack_msgs/srv/ResetWorld` (the sim world's reset service).
    #[derive(Default)]
    #[allow(non_camel_case_types)]
    pub struct ResetWorld_Request in "robopack_msgs"/"srv",
        definition = srv_part(include_str!("../robopack_msgs/srv/ResetWorld.srv"), 0), {
        pub task: String,
        pub scenario: String,
        pub seed: u64,
    }
}

ros_message! {
    #[derive(Default)]
    #[allow(non_camel_case_types)]
    pub struct ResetWorld_Response in "robopack_msgs"/"srv",
        definition = srv_part(include_str!("../robopack_msgs/srv/ResetWorld.srv"), 1), {
        pub success: bool,
        pub message: String,
    }
}
