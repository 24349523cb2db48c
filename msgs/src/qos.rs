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

    /// Reads the first profile of rosbag2's `offered_qos_profiles` YAML, in the Jazzy string form
    /// (`reliability: reliable`) or the older integer form (`reliability: 1`). `None` when the
    /// text holds no profile.
    pub fn from_rosbag2_yaml(text: &str) -> Option<Qos> {
        let v: serde_yaml::Value = serde_yaml::from_str(text).ok()?;
        let p = v.as_sequence()?.first()?;
        let field = |k: &str| p.get(k).cloned().unwrap_or(serde_yaml::Value::Null);
        // Integer forms follow rmw's enums: reliability 1 reliable, 2 best effort; durability
        // 1 transient local, 2 volatile; 0 is "system default" (reliable, volatile).
        let reliability = match field("reliability") {
            serde_yaml::Value::String(s) if s == "best_effort" => Reliability::BestEffort,
            serde_yaml::Value::Number(n) if n.as_u64() == Some(2) => Reliability::BestEffort,
            _ => Reliability::Reliable,
        };
        let durability = match field("durability") {
            serde_yaml::Value::String(s) if s == "transient_local" => Durability::TransientLocal,
            serde_yaml::Value::Number(n) if n.as_u64() == Some(1) => Durability::TransientLocal,
            _ => Durability::Volatile,
        };
        let depth = field("depth").as_u64().filter(|d| *d > 0).unwrap_or(10) as u32;
        Some(Qos { reliability, durability, depth })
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rosbag2_qos_round_trip_and_integer_form() {
        for q in [SENSOR_DATA, RELIABLE, LATCHED] {
            assert_eq!(Qos::from_rosbag2_yaml(&q.to_rosbag2_yaml()), Some(q));
        }
        // From a Humble-era bag: reliability 1 (reliable), durability 1 (transient local), depth 0.
        let old = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n";
        assert_eq!(Qos::from_rosbag2_yaml(old), Some(Qos { depth: 10, ..LATCHED }));
        assert_eq!(Qos::from_rosbag2_yaml(""), None);
    }
}
