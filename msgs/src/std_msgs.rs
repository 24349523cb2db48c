//! std_msgs: Header, String, Float32 and Float32MultiArray with its layout types.

use crate::builtin_interfaces::Time;

ros_message! {
    /// Stamp and frame of the data that follows.
    #[derive(Default)]
    pub struct Header in "std_msgs"/"msg",
        definition = include_str!("../interfaces/std_msgs/msg/Header.msg"), {
        pub stamp: Time,
        pub frame_id: std::string::String,
    }
}

ros_message! {
    #[derive(Default)]
    pub struct String in "std_msgs"/"msg",
        definition = include_str!("../interfaces/std_msgs/msg/String.msg"), {
        pub data: std::string::String,
    }
}

ros_message! {
    #[derive(Default)]
    pub struct Float32 in "std_msgs"/"msg",
        definition = include_str!("../interfaces/std_msgs/msg/Float32.msg"), {
        pub data: f32,
    }
}

ros_message! {
    #[derive(Default)]
    pub struct MultiArrayDimension in "std_msgs"/"msg",
        definition = include_str!("../interfaces/std_msgs/msg/MultiArrayDimension.msg"), {
        pub label: std::string::String,
        pub size: u32,
        pub stride: u32,
    }
}

ros_message! {
    #[derive(Default)]
    pub struct MultiArrayLayout in "std_msgs"/"msg",
        definition = include_str!("../interfaces/std_msgs/msg/MultiArrayLayout.msg"), {
        pub dim: Vec<MultiArrayDimension>,
        pub data_offset: u32,
    }
}

ros_message! {
    /// The bubbles' force message uses this: `[fx, fy, 0, 0, 0, 0, max_flow]`.
    #[derive(Default)]
    pub struct Float32MultiArray in "std_msgs"/"msg",
        definition = include_str!("../interfaces/std_msgs/msg/Float32MultiArray.msg"), {
        pub layout: MultiArrayLayout,
        pub data: Vec<f32>,
    }
}

impl Float32MultiArray {
    /// A one-dimensional array with its layout filled in.
    pub fn vector(label: &str, data: Vec<f32>) -> Self {
        let n = data.len() as u32;
        Float32MultiArray {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension { label: label.to_string(), size: n, stride: n }],
                data_offset: 0,
            },
            data,
        }
    }
}
