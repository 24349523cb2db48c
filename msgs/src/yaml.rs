//! YAML forms of messages, as `ros2 topic echo` prints them and `ros2 topic pub` reads them.

use crate::{MsgError, RosMessage};

/// The message as a YAML document (no leading `---`).
pub fn to_yaml<M: RosMessage>(msg: &M) -> Result<String, MsgError> {
    serde_yaml::to_string(msg).map_err(|e| MsgError::Yaml { type_name: M::TYPE_NAME.into(), reason: e.to_string() })
}

/// The message as a YAML value (for post-processing such as array truncation).
pub fn to_value<M: RosMessage>(msg: &M) -> Result<serde_yaml::Value, MsgError> {
    serde_yaml::to_value(msg).map_err(|e| MsgError::Yaml { type_name: M::TYPE_NAME.into(), reason: e.to_string() })
}

/// Parses YAML into a message. Missing fields take their defaults (as `ros2 topic pub` allows);
/// an unknown field or a wrong value type is an error naming the path (`pose.position.x`).
/// An empty document gives the default message.
pub fn from_yaml<M: RosMessage>(text: &str) -> Result<M, MsgError> {
    let value: serde_yaml::Value = serde_yaml::from_str(text)
        .map_err(|e| MsgError::Yaml { type_name: M::TYPE_NAME.into(), reason: e.to_string() })?;
    from_value(value)
}

/// As [`from_yaml`], from an already parsed value.
pub fn from_value<M: RosMessage>(value: serde_yaml::Value) -> Result<M, MsgError> {
    let err = |reason: String| MsgError::Yaml { type_name: M::TYPE_NAME.into(), reason };
    let value = match value {
        serde_yaml::Value::Null => serde_yaml::Value::Mapping(Default::default()),
        v => v,
    };
    serde_path_to_error::deserialize(value).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        if path == "." || path.is_empty() {
            err(inner)
        } else {
            err(format!("at '{path}': {inner}"))
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry_msgs::PoseStamped;

    #[test]
    fn partial_yaml_fills_defaults() {
        // Orientation is left out, so it takes the .msg default: the identity (w = 1).
        let p: PoseStamped = from_yaml("{header: {frame_id: base}, pose: {position: {x: 0.5}}}").unwrap();
        assert_eq!(p.header.frame_id, "base");
        assert_eq!(p.pose.position.x, 0.5);
        assert_eq!(p.pose.orientation.w, 1.0);
    }

    #[test]
    fn unknown_field_and_wrong_type_name_the_path() {
        let e = from_yaml::<PoseStamped>("{pose: {positon: {x: 1}}}").unwrap_err().to_string();
        assert!(e.contains("pose") && e.contains("positon"), "{e}");
        let e = from_yaml::<PoseStamped>("{pose: {position: {x: hello}}}").unwrap_err().to_string();
        assert!(e.contains("pose.position.x"), "{e}");
    }

    #[test]
    fn yaml_round_trip() {
        let mut p = PoseStamped::default();
        p.header.stamp.sec = 7;
        p.pose.position.z = -0.25;
        let back: PoseStamped = from_yaml(&to_yaml(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }
}
