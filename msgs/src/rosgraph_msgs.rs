//! rosgraph_msgs: Clock, the payload of `/clock`.

use crate::builtin_interfaces::Time;

ros_message! {
    #[derive(Default, Copy)]
    pub struct Clock in "rosgraph_msgs"/"msg",
        definition = include_str!("../interfaces/rosgraph_msgs/msg/Clock.msg"), {
        pub clock: Time,
    }
}
