//! geometry_msgs: points, vectors, quaternions, poses and transforms.

use crate::std_msgs::Header;

ros_message! {
    #[derive(Default, Copy)]
    pub struct Point in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/Point.msg"), {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
}

ros_message! {
    #[derive(Default, Copy)]
    pub struct Vector3 in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/Vector3.msg"), {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
}

ros_message! {
    /// A rotation. The wire type carries any four numbers; domain conversions (in the nodes)
    /// reject a non-unit quaternion instead of normalising it silently.
    #[derive(Copy)]
    pub struct Quaternion in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/Quaternion.msg"), {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }
}

/// The `.msg` default is the identity rotation (w = 1), not all zeros.
impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

ros_message! {
    #[derive(Default, Copy)]
    pub struct Pose in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/Pose.msg"), {
        pub position: Point,
        pub orientation: Quaternion,
    }
}

ros_message! {
    #[derive(Default)]
    pub struct PoseStamped in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/PoseStamped.msg"), {
        pub header: Header,
        pub pose: Pose,
    }
}

ros_message! {
    #[derive(Default, Copy)]
    pub struct Transform in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/Transform.msg"), {
        pub translation: Vector3,
        pub rotation: Quaternion,
    }
}

ros_message! {
    #[derive(Default)]
    pub struct TransformStamped in "geometry_msgs"/"msg",
        definition = include_str!("../interfaces/geometry_msgs/msg/TransformStamped.msg"), {
        pub header: Header,
        pub child_frame_id: String,
        pub transform: Transform,
    }
}
