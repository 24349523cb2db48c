//! From a type name to its Rust type, at run time: `geometry_msgs/msg/PoseStamped` (or the short
//! `geometry_msgs/PoseStamped`) -> CDR <-> YAML conversion, definitions, DDS names.
//!
//! Code that needs the concrete type (a CLI subscribing to a topic of a type given on the command
//! line) implements [`MessageVisitor`] and is called back with the type as a generic parameter.

use crate::{cdr, yaml, MsgError, RosMessage};

/// Called back with the message type a name stands for.
pub trait MessageVisitor {
    type Output;
    fn visit<M: RosMessage>(self) -> Self::Output;
}

macro_rules! registry {
    ($($t:ty),* $(,)?) => {
        /// Every type name the registry knows, `pkg/msg/Type` form.
        pub fn type_names() -> Vec<&'static str> {
            vec![$(<$t as RosMessage>::TYPE_NAME),*]
        }

        /// Calls `visitor` with the type named `type_name`.
        pub fn visit<V: MessageVisitor>(type_name: &str, visitor: V) -> Result<V::Output, MsgError> {
            let full = canonical_name(type_name);
            $(
                if full == <$t as RosMessage>::TYPE_NAME {
                    return Ok(visitor.visit::<$t>());
                }
            )*
            Err(MsgError::UnknownType(type_name.to_string()))
        }
    };
}

registry!(
    crate::builtin_interfaces::Time,
    crate::builtin_interfaces::Duration,
    crate::std_msgs::Header,
    crate::std_msgs::String,
    crate::std_msgs::Float32,
    crate::std_msgs::MultiArrayDimension,
    crate::std_msgs::MultiArrayLayout,
    crate::std_msgs::Float32MultiArray,
    crate::geometry_msgs::Point,
    crate::geometry_msgs::Vector3,
    crate::geometry_msgs::Quaternion,
    crate::geometry_msgs::Pose,
    crate::geometry_msgs::PoseStamped,
    crate::geometry_msgs::Transform,
    crate::geometry_msgs::TransformStamped,
    crate::sensor_msgs::Image,
    crate::sensor_msgs::RegionOfInterest,
    crate::sensor_msgs::CameraInfo,
    crate::sensor_msgs::PointField,
    crate::sensor_msgs::PointCloud2,
    crate::tf2_msgs::TFMessage,
    crate::rosgraph_msgs::Clock,
    crate::rcl_interfaces::Log,
    crate::std_srvs::Trigger_Request,
    crate::std_srvs::Trigger_Response,
    crate::robopack_msgs::ActionStep,
    crate::robopack_msgs::ExecutedAction,
    crate::robopack_msgs::StateEstimate,
    crate::robopack_msgs::Goal,
    crate::robopack_msgs::ActionPlan,
    crate::robopack_msgs::ResetWorld_Request,
    crate::robopack_msgs::ResetWorld_Response,
);

/// `pkg/Type` -> `pkg/msg/Type`; `pkg/msg/Type` and `pkg/srv/Type_Request` unchanged.
pub fn canonical_name(type_name: &str) -> String {
    let parts: Vec<&str> = type_name.split('/').collect();
    match parts.as_slice() {
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => type_name.to_string(),
    }
}

/// The type name for a DDS type name: `sensor_msgs::msg::dds_::PointCloud2_` ->
/// `sensor_msgs/msg/PointCloud2`. `None` for names that do not follow the ROS 2 convention.
pub fn from_dds_type_name(dds: &str) -> Option<String> {
    let parts: Vec<&str> = dds.split("::").collect();
    match parts.as_slice() {
        [pkg, kind, "dds_", name] if name.ends_with('_') => {
            Some(format!("{pkg}/{kind}/{}", &name[..name.len() - 1]))
        }
        _ => None,
    }
}

struct CdrToYaml<'a>(&'a [u8]);
impl MessageVisitor for CdrToYaml<'_> {
    type Output = Result<serde_yaml::Value, MsgError>;
    fn visit<M: RosMessage>(self) -> Self::Output {
        yaml::to_value(&cdr::decode::<M>(self.0)?)
    }
}

struct YamlToCdr<'a>(&'a str);
impl MessageVisitor for YamlToCdr<'_> {
    type Output = Result<Vec<u8>, MsgError>;
    fn visit<M: RosMessage>(self) -> Self::Output {
        cdr::encode(&yaml::from_yaml::<M>(self.0)?)
    }
}

struct FullDefinition;
impl MessageVisitor for FullDefinition {
    type Output = String;
    fn visit<M: RosMessage>(self) -> String {
        M::full_definition()
    }
}

struct DdsName;
impl MessageVisitor for DdsName {
    type Output = String;
    fn visit<M: RosMessage>(self) -> String {
        M::dds_type_name()
    }
}

struct TypeHash;
impl MessageVisitor for TypeHash {
    type Output = String;
    fn visit<M: RosMessage>(self) -> String {
        M::type_hash()
    }
}

/// The REP-2016 type hash (`RIHS01_...`).
pub fn type_hash(type_name: &str) -> Result<String, MsgError> {
    visit(type_name, TypeHash)
}

/// Decodes a CDR payload (with encapsulation header) of the named type into a YAML value.
pub fn cdr_to_yaml(type_name: &str, payload: &[u8]) -> Result<serde_yaml::Value, MsgError> {
    visit(type_name, CdrToYaml(payload))?
}

/// Parses YAML as the named type and encodes it as a CDR payload.
pub fn yaml_to_cdr(type_name: &str, text: &str) -> Result<Vec<u8>, MsgError> {
    visit(type_name, YamlToCdr(text))?
}

/// The `.msg` text with nested definitions appended, as MCAP `ros2msg` schemas hold it.
pub fn full_definition(type_name: &str) -> Result<String, MsgError> {
    visit(type_name, FullDefinition)
}

/// The DDS type name (`pkg::msg::dds_::Type_`).
pub fn dds_type_name(type_name: &str) -> Result<String, MsgError> {
    visit(type_name, DdsName)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_and_long_names_resolve_to_the_same_type() {
        assert_eq!(dds_type_name("geometry_msgs/PoseStamped").unwrap(), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!(dds_type_name("geometry_msgs/msg/PoseStamped").unwrap(), "geometry_msgs::msg::dds_::PoseStamped_");
        assert!(matches!(dds_type_name("geometry_msgs/msg/Posestamped"), Err(MsgError::UnknownType(_))));
    }

    #[test]
    fn dds_names_map_back() {
        assert_eq!(from_dds_type_name("sensor_msgs::msg::dds_::PointCloud2_").as_deref(), Some("sensor_msgs/msg/PointCloud2"));
        assert_eq!(from_dds_type_name("DCPSParticipant"), None);
    }

    #[test]
    fn yaml_cdr_yaml() {
        let bytes = yaml_to_cdr("std_msgs/msg/String", "{data: hello}").unwrap();
        let v = cdr_to_yaml("std_msgs/msg/String", &bytes).unwrap();
        assert_eq!(v["data"].as_str(), Some("hello"));
    }

    #[test]
    fn full_definition_appends_nested_types_once() {
        // PoseStamped -> Header -> Time, Pose -> Point, Quaternion: five nested types, each once.
        let d = full_definition("geometry_msgs/msg/PoseStamped").unwrap();
        for t in ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion"] {
            assert_eq!(d.matches(&format!("MSG: {t}\n")).count(), 1, "{t} in\n{d}");
        }
        assert_eq!(d.matches("MSG: ").count(), 5);
    }
}
