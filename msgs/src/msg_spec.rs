//! A parser for ROS 2 `.msg` and `.srv` files, enough to check our structs against them and to
//! know what a type contains. Handles fields, defaults, constants, arrays and bounded strings.

use crate::{ConstantSpec, FieldSpec, MsgError};

/// The fields and constants of one message (or one half of a service).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MsgSpec {
    pub fields: Vec<FieldSpec>,
    pub constants: Vec<ConstantSpec>,
}

impl MsgSpec {
    /// The fields as they travel: rosidl gives a struct with no fields one `uint8` placeholder.
    pub fn wire_fields(&self) -> Vec<FieldSpec> {
        if self.fields.is_empty() {
            vec![FieldSpec { name: "structure_needs_at_least_one_member".into(), ros_type: "uint8".into() }]
        } else {
            self.fields.clone()
        }
    }
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
    "float32", "float64", "string", "wstring",
];

/// Splits a `.srv` text into its request (part 0) and response (part 1) at the `---` line.
pub fn srv_part(text: &'static str, part: usize) -> &'static str {
    let (mut starts, mut ends, mut offset) = (vec![0], vec![], 0);
    for line in text.split_inclusive('\n') {
        if line.trim() == "---" {
            ends.push(offset);
            starts.push(offset + line.len());
        }
        offset += line.len();
    }
    ends.push(text.len());
    match (starts.get(part), ends.get(part)) {
        (Some(&s), Some(&e)) => &text[s..e],
        _ => "",
    }
}

/// Normalises a field type as written in package `package`: bare message names get the package,
/// `byte` and `char` become `uint8` (CDR lays them out identically; Rust has one type for them).
fn normalise_type(package: &str, raw: &str) -> Result<String, MsgError> {
    let (base, suffix) = match raw.find('[') {
        Some(i) => (&raw[..i], &raw[i..]),
        None => (raw, ""),
    };
    if !suffix.is_empty() && !suffix.ends_with(']') {
        return Err(MsgError::Spec(format!("bad array type '{raw}'")));
    }
    let base = if base.starts_with("string<=") {
        base.to_string()
    } else if base == "byte" || base == "char" {
        "uint8".to_string()
    } else if PRIMITIVES.contains(&base) {
        base.to_string()
    } else if base.contains('/') {
        base.to_string()
    } else if base.chars().next().is_some_and(|c| c.is_ascii_uppercase()) {
        format!("{package}/{base}")
    } else {
        return Err(MsgError::Spec(format!("unknown field type '{raw}'")));
    };
    Ok(format!("{base}{suffix}"))
}

/// Parses one `.msg` text of package `package`.
pub fn parse_msg(package: &str, text: &str) -> Result<MsgSpec, MsgError> {
    let mut spec = MsgSpec::default();
    for (lineno, raw_line) in text.lines().enumerate() {
        let line = match raw_line.find('#') {
            Some(i) => &raw_line[..i],
            None => raw_line,
        }
        .trim();
        if line.is_empty() {
            continue;
        }
        let bad = |what: &str| MsgError::Spec(format!("line {}: {what}: '{raw_line}'", lineno + 1));
        let (ty, rest) = line.split_once(char::is_whitespace).ok_or_else(|| bad("expected 'type name'"))?;
        let rest = rest.trim();
        let ros_type = normalise_type(package, ty).map_err(|e| bad(&e.to_string()))?;
        if let Some((name, value)) = rest.split_once('=') {
            let name = name.trim();
            if name.chars().all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_') {
                spec.constants.push(ConstantSpec {
                    name: name.to_string(),
                    ros_type,
                    value: value.trim().to_string(),
                });
                continue;
            }
        }
        let name = rest.split_whitespace().next().ok_or_else(|| bad("missing field name"))?;
        if !name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_') {
            return Err(bad("field names are lower_snake_case"));
        }
        spec.fields.push(FieldSpec { name: name.to_string(), ros_type });
    }
    Ok(spec)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_defaults_constants_and_arrays() {
        let text = "# comment\nuint8 FLOAT32 = 7\nfloat64 w 1\nfloat64[9] k  # row-major\nPointField[] fields\nstd_msgs/Header header\nbyte level\n";
        let spec = parse_msg("sensor_msgs", text).unwrap();
        let f: Vec<(&str, &str)> =
            spec.fields.iter().map(|f| (f.name.as_str(), f.ros_type.as_str())).collect();
        assert_eq!(
            f,
            [
                ("w", "float64"),
                ("k", "float64[9]"),
                ("fields", "sensor_msgs/PointField[]"),
                ("header", "std_msgs/Header"),
                ("level", "uint8")
            ]
        );
        assert_eq!(spec.constants, [ConstantSpec { name: "FLOAT32".into(), ros_type: "uint8".into(), value: "7".into() }]);
    }

    #[test]
    fn srv_splits_at_the_dashes_and_empty_request_gets_placeholder() {
        let srv = "# asks\n---\nbool success\n";
        assert_eq!(srv_part(srv, 0), "# asks\n");
        assert_eq!(srv_part(srv, 1), "bool success\n");
        let req = parse_msg("std_srvs", srv_part(srv, 0)).unwrap();
        assert_eq!(req.wire_fields()[0].name, "structure_needs_at_least_one_member");
    }

    #[test]
    fn rejects_lines_it_cannot_read() {
        assert!(parse_msg("p", "float64\n").is_err());
        assert!(parse_msg("p", "flot64 x\n").is_err());
        assert!(parse_msg("p", "float64 BadName\n").is_err());
    }
}
