//! Every topic of the graph, typed: a node names `topics::PARTICLES`, never a string.
//!
//! Names follow the drivers users already run (realsense2_camera, franka_ros2) and DESIGN.md
//! section 2. All are absolute; the node runtime applies `-r from:=to` remapping to them.

use std::borrow::Cow;
use std::marker::PhantomData;

use crate::geometry_msgs::PoseStamped;
use crate::qos::{self, Qos};
use crate::rcl_interfaces::Log;
use crate::robopack_msgs::{ActionPlan, ExecutedAction, Goal, StateEstimate};
use crate::rosgraph_msgs::Clock;
use crate::sensor_msgs::{CameraInfo, Image, PointCloud2};
use crate::std_msgs::Float32MultiArray;
use crate::tf2_msgs::TFMessage;
use crate::RosMessage;

/// A topic: its default name, message type `M` and QoS.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic<M> {
    pub name: Cow<'static, str>,
    pub qos: Qos,
    _message: PhantomData<fn() -> M>,
}

impl<M: RosMessage> Topic<M> {
    pub const fn new(name: &'static str, qos: Qos) -> Self {
        Topic { name: Cow::Borrowed(name), qos, _message: PhantomData }
    }

    /// A topic whose name is computed (per camera, per bubble).
    pub fn owned(name: String, qos: Qos) -> Self {
        Topic { name: Cow::Owned(name), qos, _message: PhantomData }
    }

    /// The same topic under another name (after remapping).
    pub fn renamed(&self, name: String) -> Self {
        Topic::owned(name, self.qos)
    }

    pub fn type_name(&self) -> &'static str {
        M::TYPE_NAME
    }
}

/// Number of cameras the default rig has.
pub const NUM_CAMERAS: usize = 4;
/// The two Soft-Bubbles are numbered 1 and 2, as their drivers name them.
pub const BUBBLES: [u8; 2] = [1, 2];

pub fn camera_color(cam: usize) -> Topic<Image> {
    Topic::owned(format!("/cam_{cam}/color/image_raw"), qos::SENSOR_DATA)
}
pub fn camera_depth(cam: usize) -> Topic<Image> {
    Topic::owned(format!("/cam_{cam}/aligned_depth_to_color/image_raw"), qos::SENSOR_DATA)
}
pub fn camera_info(cam: usize) -> Topic<CameraInfo> {
    Topic::owned(format!("/cam_{cam}/color/camera_info"), qos::SENSOR_DATA)
}
pub fn camera_masks(cam: usize) -> Topic<Image> {
    Topic::owned(format!("/cam_{cam}/masks"), qos::SENSOR_DATA)
}
pub fn bubble_depth(bubble: u8) -> Topic<Image> {
    Topic::owned(format!("/bubble_{bubble}/depth/image_rect_raw"), qos::SENSOR_DATA)
}
pub fn bubble_depth_info(bubble: u8) -> Topic<CameraInfo> {
    Topic::owned(format!("/bubble_{bubble}/depth/camera_info"), qos::SENSOR_DATA)
}
pub fn bubble_flow(bubble: u8) -> Topic<Image> {
    Topic::owned(format!("/bubble_{bubble}/flow"), qos::SENSOR_DATA)
}
pub fn bubble_force(bubble: u8) -> Topic<Float32MultiArray> {
    Topic::owned(format!("/bubble_{bubble}/force"), qos::SENSOR_DATA)
}

pub const TF_STATIC: Topic<TFMessage> = Topic::new("/tf_static", qos::LATCHED);
pub const CLOCK: Topic<Clock> = Topic::new("/clock", qos::CLOCK);
/// Every node's log records (written by ros2-client; read by tools and tests).
pub const ROSOUT: Topic<Log> = Topic::new("/rosout", qos::RELIABLE);
pub const PARTICLES: Topic<PointCloud2> = Topic::new("/robopack/particles", qos::RELIABLE);
pub const TACTILE: Topic<PointCloud2> = Topic::new("/robopack/tactile", qos::SENSOR_DATA);
pub const ACTION: Topic<ExecutedAction> = Topic::new("/robopack/action", qos::RELIABLE);
pub const STATE_ESTIMATE: Topic<StateEstimate> = Topic::new("/robopack/state_estimate", qos::RELIABLE);
pub const GOAL: Topic<Goal> = Topic::new("/robopack/goal", qos::LATCHED);
pub const PLAN: Topic<ActionPlan> = Topic::new("/robopack/plan", qos::RELIABLE);
/// The latest plan's predicted object particles after every step (x y z object step), for RViz
/// or Foxglove.
pub const PLAN_PARTICLES: Topic<PointCloud2> = Topic::new("/robopack/plan/predicted_particles", qos::RELIABLE);
/// franka_ros2's Cartesian impedance controller target.
pub const EQUILIBRIUM_POSE: Topic<PoseStamped> = Topic::new("/cartesian_impedance_example_controller/equilibrium_pose", qos::RELIABLE);
/// franka_ros2's measured end-effector pose.
pub const CURRENT_POSE: Topic<PoseStamped> = Topic::new("/franka_robot_state_broadcaster/current_pose", qos::SENSOR_DATA);
/// crisp_controllers' Cartesian controller target (the controller in the root namespace; it
/// ignores the topic while it has more than one publisher).
pub const CRISP_TARGET_POSE: Topic<PoseStamped> = Topic::new("/target_pose", qos::RELIABLE);
/// crisp_controllers' pose broadcaster. Best effort, so that it matches a publisher of either
/// reliability.
pub const CRISP_CURRENT_POSE: Topic<PoseStamped> = Topic::new("/current_pose", qos::SENSOR_DATA);

/// Ground truth of the simulated world, for evaluation only (no node but evaluation reads it):
/// the objects' true surface particles (x y z object, fixed correspondence), their poses
/// (child frames `object_<k>`), and the scenario (YAML text: task, box, seed).
pub const SIM_PARTICLES: Topic<PointCloud2> = Topic::new("/sim/particles", qos::RELIABLE);
pub const SIM_OBJECT_POSES: Topic<TFMessage> = Topic::new("/sim/object_poses", qos::RELIABLE);
pub const SIM_SCENARIO: Topic<crate::std_msgs::String> = Topic::new("/sim/scenario", qos::LATCHED);

/// The QoS a topic of the graph is published with, by name: what recorders and players use for
/// topics they know only by name. Unknown topics get best effort, which matches any publisher.
pub fn qos_for(name: &str) -> Qos {
    let known: [(&str, Qos); 17] = [
        ("/sim/particles", SIM_PARTICLES.qos),
        ("/sim/object_poses", SIM_OBJECT_POSES.qos),
        ("/sim/scenario", SIM_SCENARIO.qos),
        ("/tf_static", TF_STATIC.qos),
        ("/clock", CLOCK.qos),
        ("/rosout", ROSOUT.qos),
        ("/robopack/particles", PARTICLES.qos),
        ("/robopack/tactile", TACTILE.qos),
        ("/robopack/action", ACTION.qos),
        ("/robopack/state_estimate", STATE_ESTIMATE.qos),
        ("/robopack/goal", GOAL.qos),
        ("/robopack/plan", PLAN.qos),
        ("/robopack/plan/predicted_particles", PLAN_PARTICLES.qos),
        ("/cartesian_impedance_example_controller/equilibrium_pose", EQUILIBRIUM_POSE.qos),
        ("/franka_robot_state_broadcaster/current_pose", CURRENT_POSE.qos),
        ("/target_pose", CRISP_TARGET_POSE.qos),
        ("/current_pose", CRISP_CURRENT_POSE.qos),
    ];
    if let Some((_, q)) = known.iter().find(|(n, _)| *n == name) {
        return *q;
    }
    // Cameras, bubbles and ground truth are sensor streams.
    qos::SENSOR_DATA
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_device_topics_follow_driver_names() {
        assert_eq!(camera_depth(2).name, "/cam_2/aligned_depth_to_color/image_raw");
        assert_eq!(bubble_force(1).name, "/bubble_1/force");
        assert_eq!(PARTICLES.type_name(), "sensor_msgs/msg/PointCloud2");
    }

    #[test]
    fn qos_by_name() {
        assert_eq!(qos_for("/tf_static"), qos::LATCHED);
        assert_eq!(qos_for("/robopack/plan"), qos::RELIABLE);
        assert_eq!(qos_for("/cam_3/masks"), qos::SENSOR_DATA);
        // The table spells the constants' names; every one must agree with its constant.
        let constants = [
            (TF_STATIC.name.to_string(), TF_STATIC.qos),
            (CLOCK.name.to_string(), CLOCK.qos),
            (ROSOUT.name.to_string(), ROSOUT.qos),
            (PARTICLES.name.to_string(), PARTICLES.qos),
            (TACTILE.name.to_string(), TACTILE.qos),
            (ACTION.name.to_string(), ACTION.qos),
            (STATE_ESTIMATE.name.to_string(), STATE_ESTIMATE.qos),
            (GOAL.name.to_string(), GOAL.qos),
            (PLAN.name.to_string(), PLAN.qos),
            (EQUILIBRIUM_POSE.name.to_string(), EQUILIBRIUM_POSE.qos),
            (CURRENT_POSE.name.to_string(), CURRENT_POSE.qos),
            (CRISP_TARGET_POSE.name.to_string(), CRISP_TARGET_POSE.qos),
            (CRISP_CURRENT_POSE.name.to_string(), CRISP_CURRENT_POSE.qos),
            (SIM_PARTICLES.name.to_string(), SIM_PARTICLES.qos),
            (SIM_OBJECT_POSES.name.to_string(), SIM_OBJECT_POSES.qos),
            (SIM_SCENARIO.name.to_string(), SIM_SCENARIO.qos),
        ];
        for (name, q) in constants {
            assert_eq!(qos_for(&name), q, "{name}");
        }
    }
}
