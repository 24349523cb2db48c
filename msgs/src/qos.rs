//! QoS profiles, described without any DDS crate so that `msgs` stays a plain data crate; the
//! node runtime turns them into ros2-client profiles.

/// Whether lost samples are resent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    BestEffort,
    Reliable,
}

/// Whether a late subscriber gets samples published before it joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    Volatile,
    TransientLocal,
}

/// A QoS profile: reliability, durability and a keep-last history depth.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    pub reliability: Reliability,
    pub durability: Durability,
    pub depth: u32,
}

/// Cameras, bubbles, robot state: a fresh sample beats a resent stale one (ROS `SensorDataQoS`).
pub const SENSOR_DATA: Qos = Qos { reliability: Reliability::BestEffort, durability: Durability::Volatile, depth: 5 };
/// Estimates, plans, actions, commands: every sample matters (ROS default QoS, depth 10).
pub const RELIABLE: Qos = Qos { reliability: Reliability::Reliable, durability: Durability::Volatile, depth: 10 };
/// Calibration on `/tf_static`, goals: the last value is kept for late joiners.
pub const LATCHED: Qos = Qos { reliability: Reliability::Reliable, durability: Durability::TransientLocal, depth: 1 };
/// `/clock`, as rclcpp's `ClockQoS`: best effort, keep last 1.
pub const CLOCK: Qos = Qos { reliability: Reliability::BestEffort, durability: Durability::Volatile, depth: 1 };

impl Qos {
    /// Parses the names the CLI accepts: `sensor`, `reliable`, `latched`, `clock`.
    pub fn from_name(name: &str) -> Option<Qos> {
        match name {
            "sensor" | "sensor_data" | "best_effort" => Some(SENSOR_DATA),
            "reliable" | "default" => Some(RELIABLE),
            "latched" | "transient_local" => Some(LATCHED),
            "clock" => Some(CLOCK),
            _ => None,
        }
    }

    /// The profile as rosbag2 writes it in `offered_qos_profiles` (YAML, Jazzy string form).
    pub fn to_rosbag2_yaml(&self) -> String {
        let reliability = match self.reliability {
            Reliability::BestEffort => "best_effort",
            Reliability::Reliable => "reliable",
        };
        let durability = match self.durability {
            Durability::Volatile => "volatile",
            Durability::TransientLocal => "transient_local",
        };
        let infinite = "\n    sec: 9223372036\n    nsec: 854775807";
        format!(
            "- history: keep_last\n  depth: {}\n  reliability: {reliability}\n  durability: {durability}\n  deadline:{infinite}\n  lifespan:{infinite}\n  liveliness: automatic\n  liveliness_lease_duration:{infinite}\n  avoid_ros_namespace_conventions: false",
            self.depth
        )
    }
}
