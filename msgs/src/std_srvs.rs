//! std_srvs: Trigger (used for the flow-reference reset, tracker init and similar requests).

use crate::msg_spec::srv_part;

/// The service's type name as ROS spells it.
pub const TRIGGER: &str = "std_srvs/srv/Trigger";

ros_message! {
    /// The request is empty; rosidl gives every empty struct this one placeholder byte so that it
    /// has a wire form.
    #[derive(Default)]
    #[allow(non_camel_case_types)]
    pub struct Trigger_Request in "std_srvs"/"srv",
        definition = srv_part(include_str!("../interfaces/std_srvs/srv/Trigger.srv"), 0), {
        pub structure_needs_at_least_one_member: u8,
    }
}

ros_message! {
    #[derive(Default)]
    #[allow(non_camel_case_types)]
    pub struct Trigger_Response in "std_srvs"/"srv",
        definition = srv_part(include_str!("../interfaces/std_srvs/srv/Trigger.srv"), 1), {
        pub success: bool,
        pub message: String,
    }
}
