//! tf2_msgs: TFMessage, the payload of `/tf` and `/tf_static`.

use crate::geometry_msgs::TransformStamped;

ros_message! {
    #[derive(Default)]
    pub struct TFMessage in "tf2_msgs"/"msg",
        definition = include_str!("../interfaces/tf2_msgs/msg/TFMessage.msg"), {
        pub transforms: Vec<TransformStamped>,
    }
}
