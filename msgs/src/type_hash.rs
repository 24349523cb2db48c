//! REP-2016 type hashes: `RIHS01_` + SHA-256 of the type's hashable description, a JSON text of
//! the type's fields (name, type id, capacities, nested type name; no comments, no defaults) and
//! of every type it references, sorted by name, written with `", "` and `": "` separators.
//! Jazzy stores these in bags (`topic_type_hash`, `type_description_hash`) and in discovery data.

use sha2::{Digest, Sha256};

use crate::{FieldSpec, MessageType, RosMessage};

// Field type ids of type_description_interfaces/msg/FieldType.
const NESTED_TYPE: u8 = 1;
const ARRAY_OFFSET: u8 = 48;
const BOUNDED_SEQUENCE_OFFSET: u8 = 96;
const UNBOUNDED_SEQUENCE_OFFSET: u8 = 144;
const BOUNDED_STRING: u8 = 21;

fn primitive_id(base: &str) -> Option<u8> {
    Some(match base {
        "int8" => 2,
        "uint8" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "char" => 13,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

/// `pkg/Type` -> `pkg/msg/Type` (names in hashes always carry the interface kind).
fn full_type_name(t: &str) -> String {
    match t.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => t.to_string(),
    }
}

fn json_string(s: &str, out: &mut String) {
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
}

/// One field as `{"name": .., "type": {"type_id": .., "capacity": .., "string_capacity": ..,
/// "nested_type_name": ..}}`.
fn field_json(f: &FieldSpec, out: &mut String) {
    let (base, suffix) = match f.ros_type.find('[') {
        Some(i) => (&f.ros_type[..i], &f.ros_type[i..]),
        None => (f.ros_type.as_str(), ""),
    };
    let (mut id, string_capacity, nested) = if let Some(bound) = base.strip_prefix("string<=") {
        (BOUNDED_STRING, bound.parse().unwrap_or(0u64), String::new())
    } else if let Some(p) = primitive_id(base) {
        (p, 0, String::new())
    } else {
        (NESTED_TYPE, 0, full_type_name(base))
    };
    let mut capacity = 0u64;
    if suffix == "[]" {
        id += UNBOUNDED_SEQUENCE_OFFSET;
    } else if let Some(n) = suffix.strip_prefix("[<=").and_then(|s| s.strip_suffix(']')) {
        id += BOUNDED_SEQUENCE_OFFSET;
        capacity = n.parse().unwrap_or(0);
    } else if let Some(n) = suffix.strip_prefix('[').and_then(|s| s.strip_suffix(']')) {
        id += ARRAY_OFFSET;
        capacity = n.parse().unwrap_or(0);
    }
    out.push_str("{\"name\": ");
    json_string(&f.name, out);
    out.push_str(&format!(", \"type\": {{\"type_id\": {id}, \"capacity\": {capacity}, \"string_capacity\": {string_capacity}, \"nested_type_name\": "));
    json_string(&nested, out);
    out.push_str("}}");
}

fn type_json(type_name: &str, fields: &[FieldSpec], out: &mut String) {
    out.push_str("{\"type_name\": ");
    json_string(type_name, out);
    out.push_str(", \"fields\": [");
    for (i, f) in fields.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        field_json(f, out);
    }
    out.push_str("]}");
}

/// The hashable JSON text of `M`'s type description.
pub fn hashable_description<M: RosMessage>() -> String {
    let mut referenced: Vec<MessageType> = Vec::new();
    M::collect_message_types(&mut referenced);
    referenced.retain(|t| t.type_name != M::TYPE_NAME);
    referenced.sort_by(|a, b| a.type_name.cmp(b.type_name));
    let mut out = String::from("{\"type_description\": ");
    type_json(M::TYPE_NAME, &M::fields(), &mut out);
    out.push_str(", \"referenced_type_descriptions\": [");
    for (i, t) in referenced.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        type_json(t.type_name, &(t.fields)(), &mut out);
    }
    out.push_str("]}");
    out
}

/// `RIHS01_<sha256 hex>` of `M`.
pub fn rihs01<M: RosMessage>() -> String {
    let digest = Sha256::digest(hashable_description::<M>().as_bytes());
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("RIHS01_{hex}")
}

#[cfg(test)]
mod tests {
    use super::*;

    // Hashes as published by ROS 2 Jazzy's rosidl for these types (their share/*/msg/*.json).
    #[test]
    fn hashes_match_jazzy() {
        assert_eq!(rihs01::<crate::std_msgs::String>(), "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18");
        // MultiArrayLayout references MultiArrayDimension: checks nested types and sequences.
        assert_eq!(
            rihs01::<crate::std_msgs::MultiArrayLayout>(),
            "RIHS01_4c66e6f78e740ac103a94cf63259f968e48c617e7699e829b63c21a5cb50dac6"
        );
        assert_eq!(rihs01::<crate::std_msgs::Header>(), "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01");
        // PoseStamped: three levels of nesting (Header -> Time, Pose -> Point, Quaternion).
        assert_eq!(
            rihs01::<crate::geometry_msgs::PoseStamped>(),
            "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
        );
    }
}
