//! Node parameters: ROS 2 parameter files (`node: {ros__parameters: {...}}`, `/**` wildcards),
//! then `-p name:=value` overrides, merged into one tree and deserialised into the node's config
//! struct. Dotted names (`planner.samples`) are nested keys. Errors name the key and its source.

use std::path::Path;

use serde::de::DeserializeOwned;
use serde_yaml::{Mapping, Value};

use crate::args::RosArgs;
use crate::names::Names;

/// Why parameters or a config could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("parameters file {file}: {reason}")]
    File { file: String, reason: String },
    #[error("node {node}: parameter '{key}': {reason}")]
    BadParameter { node: String, key: String, reason: String },
    #[error("node {node}: {reason}")]
    Invalid { node: String, reason: String },
}

/// A node's config struct. Use `#[serde(default, deny_unknown_fields)]` and put units in field
/// names; `validate` checks ranges and names the bad field.
pub trait NodeConfig: DeserializeOwned {
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// The config of a node that takes no parameters: any parameter given is an error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoConfig {}

impl NodeConfig for NoConfig {}

/// The merged parameter tree of one node.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Params {
    node: String,
    tree: Mapping,
}

/// Inserts `value` at the dotted `key`, creating maps on the way.
fn insert_dotted(tree: &mut Mapping, key: &str, value: Value) {
    match key.split_once('.') {
        None => merge_into(tree, key, value),
        Some((head, rest)) => {
            let entry = tree.entry(Value::from(head)).or_insert_with(|| Value::Mapping(Mapping::new()));
            if !entry.is_mapping() {
                *entry = Value::Mapping(Mapping::new());
            }
            if let Value::Mapping(m) = entry {
                insert_dotted(m, rest, value);
            }
        }
    }
}

/// Sets `key` to `value`; maps merge key by key, anything else replaces.
fn merge_into(tree: &mut Mapping, key: &str, value: Value) {
    match (tree.get_mut(key), value) {
        (Some(Value::Mapping(old)), Value::Mapping(new)) => {
            for (k, v) in new {
                if let Some(k) = k.as_str() {
                    insert_dotted(old, k, v);
                }
            }
        }
        (_, value) => {
            let value = match value {
                Value::Mapping(m) => {
                    let mut nested = Mapping::new();
                    for (k, v) in m {
                        if let Some(k) = k.as_str() {
                            insert_dotted(&mut nested, k, v);
                        }
                    }
                    Value::Mapping(nested)
                }
                v => v,
            };
            tree.insert(Value::from(key), value);
        }
    }
}

/// Whether a params-file section key applies to this node.
fn section_matches(key: &str, names: &Names) -> bool {
    let fq = names.fully_qualified_node_name();
    let name = names.node_name();
    key == "/**"
        || key == "**"
        || key == name
        || key == fq
        || key.strip_prefix('/') == Some(fq.trim_start_matches('/'))
        || key == format!("/**/{name}")
        || key == format!("{}/*", names.namespace().trim_end_matches('/'))
}

impl Params {
    /// Reads the `--params-file`s in order, then applies the `-p` overrides.
    pub fn collect(names: &Names, args: &RosArgs) -> Result<Params, ConfigError> {
        let mut params = Params { node: names.fully_qualified_node_name(), tree: Mapping::new() };
        for file in &args.params_files {
            params.merge_file(file, names)?;
        }
        for (k, v) in &args.params {
            insert_dotted(&mut params.tree, k, v.clone());
        }
        Ok(params)
    }

    fn merge_file(&mut self, file: &Path, names: &Names) -> Result<(), ConfigError> {
        let err = |reason: String| ConfigError::File { file: file.display().to_string(), reason };
        let text = std::fs::read_to_string(file).map_err(|e| err(e.to_string()))?;
        self.merge_text(&text, names).map_err(err)
    }

    /// Merges the sections of a parameters-file text that apply to this node.
    pub fn merge_text(&mut self, text: &str, names: &Names) -> Result<(), String> {
        let doc: Value = serde_yaml::from_str(text).map_err(|e| e.to_string())?;
        let Value::Mapping(sections) = doc else {
            return Err("expected a mapping of node names to {ros__parameters: ...}".into());
        };
        for (key, section) in sections {
            let key = key.as_str().ok_or("section keys must be node names")?.to_string();
            if !section_matches(&key, names) {
                continue;
            }
            let p = section
                .get("ros__parameters")
                .ok_or_else(|| format!("section '{key}' has no 'ros__parameters'"))?;
            let Value::Mapping(p) = p else {
                return Err(format!("'{key}.ros__parameters' is not a mapping"));
            };
            for (k, v) in p {
                let k = k.as_str().ok_or_else(|| format!("a parameter name in '{key}' is not text"))?;
                insert_dotted(&mut self.tree, k, v.clone());
            }
        }
        Ok(())
    }

    /// Removes and returns a boolean parameter handled by the runtime itself (`use_sim_time`).
    pub fn take_bool(&mut self, key: &str) -> Result<Option<bool>, ConfigError> {
        match self.tree.remove(key) {
            None => Ok(None),
            Some(Value::Bool(b)) => Ok(Some(b)),
            Some(other) => Err(ConfigError::BadParameter {
                node: self.node.clone(),
                key: key.into(),
                reason: format!("expected true or false, got {}", serde_yaml::to_string(&other).unwrap_or_default().trim()),
            }),
        }
    }

    /// The raw tree (for tools that print parameters).
    pub fn tree(&self) -> &Mapping {
        &self.tree
    }

    /// Deserialises the tree into the node's config and validates it.
    pub fn to_config<C: NodeConfig>(&self) -> Result<C, ConfigError> {
        let config: C = serde_path_to_error::deserialize(Value::Mapping(self.tree.clone())).map_err(|e| {
            let path = e.path().to_string();
            let reason = e.into_inner().to_string();
            // For an unknown field, serde's path is the parent; the message names the field itself.
            let key = if path == "." { String::new() } else { path };
            ConfigError::BadParameter { node: self.node.clone(), key, reason }
        })?;
        config.validate().map_err(|reason| ConfigError::Invalid { node: self.node.clone(), reason })?;
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Planner {
        samples: u32,
        horizon: u32,
        push_length_m: f64,
        mppi: Mppi,
    }
    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Mppi {
        gamma: f64,
        beta: f64,
    }
    impl Default for Planner {
        fn default() -> Self {
            Planner { samples: 400, horizon: 20, push_length_m: 0.1, mppi: Mppi::default() }
        }
    }
    impl Default for Mppi {
        fn default() -> Self {
            Mppi { gamma: 100.0, beta: 0.2 }
        }
    }
    impl NodeConfig for Planner {
        fn validate(&self) -> Result<(), String> {
            if self.samples == 0 {
                return Err("samples must be at least 1".into());
            }
            Ok(())
        }
    }

    /// Parameters from `line` plus a parameters file holding `file` (written under `tag`).
    fn params(line: &str, file: &str, tag: &str) -> Result<Params, String> {
        let path = std::env::temp_dir().join(format!("robopack_params_{tag}_{}.yaml", std::process::id()));
        std::fs::write(&path, file).unwrap();
        let mut words: Vec<String> = line.split_whitespace().map(String::from).collect();
        words.extend(["--ros-args".into(), "--params-file".into(), path.display().to_string()]);
        let (args, _) = RosArgs::parse(words).unwrap();
        let names = Names::new("planner", &args).unwrap();
        let p = Params::collect(&names, &args).map_err(|e| e.to_string());
        std::fs::remove_file(&path).ok();
        p
    }

    #[test]
    fn file_sections_then_overrides() {
        let file = "/**:\n  ros__parameters:\n    use_sim_time: true\n    horizon: 30\n\
                    planner:\n  ros__parameters:\n    samples: 150\n    mppi.gamma: 50.0\n\
                    other:\n  ros__parameters:\n    samples: 1\n";
        let mut p = params("--ros-args -p mppi.beta:=0.5 -p horizon:=80", file, "merge").unwrap();
        assert_eq!(p.take_bool("use_sim_time").unwrap(), Some(true));
        let c: Planner = p.to_config().unwrap();
        // samples from the planner section (not `other`), horizon from -p over the wildcard,
        // gamma from the dotted key in the file, beta from -p, push_length_m the default.
        assert_eq!(c, Planner { samples: 150, horizon: 80, push_length_m: 0.1, mppi: Mppi { gamma: 50.0, beta: 0.5 } });
    }

    #[test]
    fn unknown_key_and_bad_type_are_named() {
        let e = params("--ros-args -p mppi.gama:=1.0", "{}", "unknown").unwrap().to_config::<Planner>().unwrap_err().to_string();
        assert!(e.contains("gama") && e.contains("mppi"), "{e}");
        let e = params("--ros-args -p samples:=many", "{}", "type").unwrap().to_config::<Planner>().unwrap_err().to_string();
        assert!(e.contains("'samples'") && e.contains("/planner"), "{e}");
        let e = params("--ros-args -p samples:=0", "{}", "range").unwrap().to_config::<Planner>().unwrap_err().to_string();
        assert!(e.contains("samples must be at least 1"), "{e}");
    }

    #[test]
    fn malformed_files_are_errors() {
        assert!(params("", "planner: {samples: 1}", "nosection").unwrap_err().contains("ros__parameters"));
        assert!(params("", "- a\n- b", "seq").unwrap_err().contains("mapping"));
        let mut p = params("--ros-args -p use_sim_time:=yes_please", "{}", "simtime").unwrap();
        assert!(p.take_bool("use_sim_time").is_err());
    }
}

/// Checks for `NodeConfig::validate`: every `(name, value)` is a finite number >= 0 (durations,
/// tolerances); the error names the first that is not.
pub fn check_non_negative(fields: &[(&str, f64)]) -> Result<(), String> {
    match fields.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some((name, v)) => Err(format!("{name} must be a number >= 0, got {v}")),
        None => Ok(()),
    }
}

/// Checks for `NodeConfig::validate`: a source is waited for (`max_wait_s`) before it can be
/// declared stopped (`stale_after_s`), so the second must not be shorter.
pub fn check_stale_after(stale_after_s: f64, max_wait_s: f64) -> Result<(), String> {
    if stale_after_s < max_wait_s {
        return Err(format!("stale_after_s ({stale_after_s}) must be >= max_wait_s ({max_wait_s})"));
    }
    Ok(())
}

/// Checks for `NodeConfig::validate`: a map of frame -> `[x, y, z, qx, qy, qz, qw]` extrinsics,
/// each 7 finite numbers with a unit quaternion; the error names `extrinsics.<frame>`.
pub fn check_extrinsics(extrinsics: &std::collections::BTreeMap<String, Vec<f64>>) -> Result<(), String> {
    for (frame, v) in extrinsics {
        if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
            return Err(format!("extrinsics.{frame} must be 7 finite numbers [x, y, z, qx, qy, qz, qw], got {v:?}"));
        }
        let n = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
        if (n - 1.0).abs() > 1e-3 {
            return Err(format!("extrinsics.{frame}: quaternion norm {n}, expected 1"));
        }
    }
    Ok(())
}
