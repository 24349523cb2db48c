//! ROS 2 wire types of RoboPack in Rust, field for field with the `.msg` files they mirror.
//!
//! One module per ROS package (`std_msgs`, `sensor_msgs`, ..., and the project's own
//! `robopack_msgs`, whose interface package lives in `msgs/robopack_msgs/` so that a ROS 2 Jazzy
//! user can build it with colcon and `ros2 topic echo` our topics). Each struct is declared once
//! with [`ros_message!`], which also derives the ROS field description that a test compares with
//! the `.msg` file, so Rust and ROS cannot drift apart silently.
//!
//! Also here: CDR encoding with the encapsulation header ([`cdr`]), typed topic constants and QoS
//! profiles ([`topics`], [`qos`]), PointCloud2 column helpers ([`pointcloud`]), the `.msg` parser
//! ([`msg_spec`]), the registry from type names to CDR <-> YAML conversion ([`registry`]), and the
//! checked conversions between geometry_msgs and nalgebra ([`geometry`]).
//!
//! Left out: wide strings, bounded sequences and the other IDL features no message here uses.

pub mod cdr;
pub mod geometry;
pub mod msg_spec;
pub mod pointcloud;
pub mod qos;
pub mod registry;
pub mod topics;
pub mod type_hash;
pub mod yaml;
mod uint8_array;

#[macro_use]
mod macros;

pub mod builtin_interfaces;
pub mod geometry_msgs;
pub mod rcl_interfaces;
pub mod robopack_msgs;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod std_srvs;
pub mod tf2_msgs;

#[cfg(test)]
mod roundtrip_tests;

/// Errors of this crate.
#[derive(Debug, thiserror::Error)]
pub enum MsgError {
    #[error("CDR payload of {type_name}: {reason}")]
    Cdr { type_name: String, reason: String },
    #[error("YAML for {type_name}: {reason}")]
    Yaml { type_name: String, reason: String },
    #[error("unknown message type '{0}' (expected pkg/msg/Type, e.g. geometry_msgs/msg/PoseStamped; `robopack interfaces` lists them)")]
    UnknownType(String),
    #[error("PointCloud2: {0}")]
    Cloud(#[from] pointcloud::CloudError),
    #[error("{0}")]
    Geometry(#[from] geometry::GeometryError),
    #[error("{0}")]
    Spec(String),
}

/// One field of a message as ROS describes it: `float64[9] k` is `{ name: "k", ros_type: "float64[9]" }`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldSpec {
    pub name: String,
    pub ros_type: String,
}

/// One constant of a message: `uint8 FLOAT32=7`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConstantSpec {
    pub name: String,
    pub ros_type: String,
    pub value: String,
}

/// Types are identified by name (comparing the function pointers would mean nothing).
impl PartialEq for MessageType {
    fn eq(&self, other: &Self) -> bool {
        self.type_name == other.type_name
    }
}

/// A type as it is spelled in a `.msg` file. Messages spell themselves `pkg/Type`.
pub trait RosType {
    fn ros_type() -> String;
    /// Appends every message type this type contains (itself included, once) in first-use order.
    fn collect_message_types(_out: &mut Vec<MessageType>) {}
}

/// A message type known at run time: its name, its `.msg` text and its fields.
#[derive(Debug, Clone, Copy)]
pub struct MessageType {
    /// `pkg/msg/Type`.
    pub type_name: &'static str,
    /// The `.msg` (or `.srv` part) text this struct mirrors.
    pub definition: &'static str,
    /// Its fields, as [`RosMessage::fields`] gives them.
    pub fields: fn() -> Vec<FieldSpec>,
}

/// A ROS 2 message: a serde struct whose field order is its CDR layout.
pub trait RosMessage:
    RosType + serde::Serialize + serde::de::DeserializeOwned + Clone + std::fmt::Debug + Default + Send + Sync + 'static
{
    /// `pkg/msg/Type` (services: `pkg/srv/Type_Request`).
    const TYPE_NAME: &'static str;
    /// ROS package name.
    const PACKAGE: &'static str;
    /// `msg` or `srv`.
    const KIND: &'static str;
    /// Type name without the package.
    const NAME: &'static str;
    /// The fields in wire order.
    fn fields() -> Vec<FieldSpec>;
    /// The constants the `.msg` declares (not sent on the wire).
    fn constants() -> Vec<ConstantSpec>;
    /// The `.msg` text.
    fn definition() -> &'static str;
    /// DDS type name, as rmw implementations register it: `pkg::msg::dds_::Type_`.
    fn dds_type_name() -> String {
        format!("{}::{}::dds_::{}_", Self::PACKAGE, Self::KIND, Self::NAME)
    }
    /// The REP-2016 type hash (`RIHS01_...`), as Jazzy puts it in bags and discovery data.
    fn type_hash() -> String {
        type_hash::rihs01::<Self>()
    }
    /// The definition with every nested type appended, as rosbag2 stores it in MCAP schemas.
    fn full_definition() -> String {
        let mut types = Vec::new();
        Self::collect_message_types(&mut types);
        let mut out = Self::definition().to_string();
        for t in types.iter().filter(|t| t.type_name != Self::TYPE_NAME) {
            if !out.ends_with('\n') {
                out.push('\n');
            }
            out.push_str(&"=".repeat(80));
            out.push('\n');
            out.push_str("MSG: ");
            out.push_str(&t.type_name.replacen("/msg/", "/", 1));
            out.push('\n');
            out.push_str(t.definition);
        }
        out
    }
}

macro_rules! primitive {
    ($($t:ty => $name:literal),* $(,)?) => {
        $(impl RosType for $t { fn ros_type() -> String { $name.to_string() } })*
    };
}
primitive!(bool => "bool", i8 => "int8", u8 => "uint8", i16 => "int16", u16 => "uint16",
    i32 => "int32", u32 => "uint32", i64 => "int64", u64 => "uint64", f32 => "float32",
    f64 => "float64", String => "string");

impl<T: RosType> RosType for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
    fn collect_message_types(out: &mut Vec<MessageType>) {
        T::collect_message_types(out)
    }
}

impl<T: RosType, const N: usize> RosType for [T; N] {
    fn ros_type() -> String {
        format!("{}[{}]", T::ros_type(), N)
    }
    fn collect_message_types(out: &mut Vec<MessageType>) {
        T::collect_message_types(out)
    }
}

/// A received message that could not be used, with the topic it came on: what node cores return
/// for bad input, so the ROS shell can log and count it under the topic's name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{topic}: {reason}")]
pub struct InputError {
    pub topic: String,
    pub reason: String,
}

impl InputError {
    pub fn new(topic: &str, reason: impl Into<String>) -> InputError {
        InputError { topic: topic.to_string(), reason: reason.into() }
    }
}
