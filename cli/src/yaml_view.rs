//! How `robopack echo` shows a message: long arrays and strings cut as `ros2 topic echo` does.

use serde_yaml::Value;

/// Display options (`--no-arr`, `--no-str`, `--truncate-length`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct YamlView {
    /// Arrays and strings longer than this are cut, with `'...'` marking the cut.
    pub truncate_length: Option<usize>,
    /// Arrays are replaced by `<array of N elements>`.
    pub no_arr: bool,
    /// Strings are replaced by `<string of N characters>`.
    pub no_str: bool,
}

impl YamlView {
    pub fn apply(&self, v: Value) -> Value {
        match v {
            Value::Sequence(seq) if self.no_arr => Value::from(format!("<array of {} elements>", seq.len())),
            Value::Sequence(seq) => {
                let n = seq.len();
                let limit = self.truncate_length.unwrap_or(usize::MAX);
                let mut out: Vec<Value> = seq.into_iter().take(limit).map(|e| self.apply(e)).collect();
                if n > limit {
                    out.push(Value::from("..."));
                }
                Value::Sequence(out)
            }
            Value::String(s) if self.no_str => Value::from(format!("<string of {} characters>", s.chars().count())),
            Value::String(s) => match self.truncate_length {
                Some(limit) if s.chars().count() > limit => Value::from(format!("{}...", s.chars().take(limit).collect::<String>())),
                _ => Value::String(s),
            },
            Value::Mapping(m) => Value::Mapping(m.into_iter().map(|(k, v)| (k, self.apply(v))).collect()),
            other => other,
        }
    }
}

/// Replaces `stamp: now` (as `ros2 topic pub` accepts) with the current time.
pub fn substitute_now(v: &mut Value, sec: i32, nanosec: u32) {
    match v {
        Value::Mapping(m) => {
            for (k, val) in m.iter_mut() {
                if k.as_str() == Some("stamp") && val.as_str() == Some("now") {
                    let mut t = serde_yaml::Mapping::new();
                    t.insert("sec".into(), sec.into());
                    t.insert("nanosec".into(), nanosec.into());
                    *val = Value::Mapping(t);
                } else {
                    substitute_now(val, sec, nanosec);
                }
            }
        }
        Value::Sequence(s) => s.iter_mut().for_each(|e| substitute_now(e, sec, nanosec)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_arrays_are_cut_after_the_limit() {
        // 5 elements with a limit of 3: the first 3 plus the '...' marker.
        let v: Value = serde_yaml::from_str("{data: [1, 2, 3, 4, 5], name: abcdef}").unwrap();
        let view = YamlView { truncate_length: Some(3), no_arr: false, no_str: false };
        let out = view.apply(v.clone());
        assert_eq!(out["data"].as_sequence().unwrap().len(), 4);
        assert_eq!(out["data"][3].as_str(), Some("..."));
        assert_eq!(out["name"].as_str(), Some("abc..."));
        let no_arr = YamlView { truncate_length: None, no_arr: true, no_str: false }.apply(v);
        assert_eq!(no_arr["data"].as_str(), Some("<array of 5 elements>"));
    }

    #[test]
    fn now_is_substituted_in_nested_headers() {
        let mut v: Value = serde_yaml::from_str("{header: {stamp: now, frame_id: base}}").unwrap();
        substitute_now(&mut v, 3, 4);
        assert_eq!(v["header"]["stamp"]["sec"].as_i64(), Some(3));
        assert_eq!(v["header"]["frame_id"].as_str(), Some("base"));
    }
}
