//! CDR and YAML round trips of every registered message type, on arbitrary values (proptest).

use proptest::prelude::*;

use crate::{cdr, registry, yaml, RosMessage};

/// Values compare by their Debug text so that NaN payloads (which CDR must carry unchanged)
/// count as equal to themselves; Debug prints floats exactly (shortest round-trip form).
fn same<M: RosMessage>(a: &M, b: &M) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

fn cdr_round_trip<M: RosMessage>(msg: &M) -> Result<(), TestCaseError> {
    let bytes = cdr::encode(msg).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let back: M = cdr::decode(&bytes).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert!(same(msg, &back), "{} changed in a CDR round trip", M::TYPE_NAME);
    // Encoding is deterministic: the decoded value encodes to the same bytes.
    prop_assert_eq!(cdr::encode(&back).unwrap(), bytes);
    Ok(())
}

/// YAML cannot hold NaN payloads bit for bit, so the YAML check skips values containing NaN.
fn yaml_round_trip<M: RosMessage>(msg: &M) -> Result<(), TestCaseError> {
    let text = yaml::to_yaml(msg).map_err(|e| TestCaseError::fail(e.to_string()))?;
    if text.contains(".nan") {
        return Ok(());
    }
    let back: M = yaml::from_yaml(&text).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
    prop_assert!(same(msg, &back), "{} changed in a YAML round trip:\n{}", M::TYPE_NAME, text);
    Ok(())
}

macro_rules! round_trips {
    ($($name:ident: $t:ty),* $(,)?) => {
        proptest! {
            #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]
            $(
                #[test]
                fn $name(msg in any::<$t>()) {
                    cdr_round_trip(&msg)?;
                    yaml_round_trip(&msg)?;
                }
            )*
        }

        /// The list above must cover the registry exactly, or a new type would go untested.
        #[test]
        fn every_registered_type_has_a_round_trip() {
            let tested: Vec<&str> = vec![$(<$t as RosMessage>::TYPE_NAME),*];
            assert_eq!(tested, registry::type_names());
        }
    };
}

round_trips!(
    time: crate::builtin_interfaces::Time,
    duration: crate::builtin_interfaces::Duration,
    header: crate::std_msgs::Header,
    string: crate::std_msgs::String,
    float32: crate::std_msgs::Float32,
    multi_array_dimension: crate::std_msgs::MultiArrayDimension,
    multi_array_layout: crate::std_msgs::MultiArrayLayout,
    float32_multi_array: crate::std_msgs::Float32MultiArray,
    point: crate::geometry_msgs::Point,
    vector3: crate::geometry_msgs::Vector3,
    quaternion: crate::geometry_msgs::Quaternion,
    pose: crate::geometry_msgs::Pose,
    pose_stamped: crate::geometry_msgs::PoseStamped,
    transform: crate::geometry_msgs::Transform,
    transform_stamped: crate::geometry_msgs::TransformStamped,
    image: crate::sensor_msgs::Image,
    region_of_interest: crate::sensor_msgs::RegionOfInterest,
    camera_info: crate::sensor_msgs::CameraInfo,
    point_field: crate::sensor_msgs::PointField,
    point_cloud2: crate::sensor_msgs::PointCloud2,
    tf_message: crate::tf2_msgs::TFMessage,
    clock: crate::rosgraph_msgs::Clock,
    log: crate::rcl_interfaces::Log,
    trigger_request: crate::std_srvs::Trigger_Request,
    trigger_response: crate::std_srvs::Trigger_Response,
    action_step: crate::robopack_msgs::ActionStep,
    executed_action: crate::robopack_msgs::ExecutedAction,
    state_estimate: crate::robopack_msgs::StateEstimate,
    goal: crate::robopack_msgs::Goal,
    action_plan: crate::robopack_msgs::ActionPlan,
    reset_world_request: crate::robopack_msgs::ResetWorld_Request,
    reset_world_response: crate::robopack_msgs::ResetWorld_Response,
);
