//! ROS name resolution: node namespace, relative and private (`~/x`) names, and remapping.

use crate::args::{Remap, RosArgs};

/// Why a name is not a valid ROS name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid ROS name '{name}': {reason}")]
pub struct NameError {
    pub name: String,
    pub reason: &'static str,
}

fn check(name: &str) -> Result<(), NameError> {
    let bad = |reason| Err(NameError { name: name.to_string(), reason });
    if name.is_empty() {
        return bad("empty");
    }
    if !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '/' || c == '~') {
        return bad("only letters, digits, '_', '/' and a leading '~' are allowed");
    }
    if name.contains("//") || name.contains("__") {
        return bad("repeated '/' or '_'");
    }
    if name.len() > 1 && name.ends_with('/') {
        return bad("ends with '/'");
    }
    if name.split('/').any(|t| t.starts_with(|c: char| c.is_ascii_digit())) {
        return bad("a token starts with a digit");
    }
    Ok(())
}

/// A node's name, namespace and remapping rules.
#[derive(Debug, Clone, PartialEq)]
pub struct Names {
    node_name: String,
    namespace: String,
    remaps: Vec<Remap>,
}

impl Names {
    /// The node's names after `__node` / `__ns` remapping.
    pub fn new(default_node_name: &str, args: &RosArgs) -> Result<Names, NameError> {
        let node_name = args.node_name.clone().unwrap_or_else(|| default_node_name.to_string());
        check(&node_name)?;
        if node_name.contains('/') || node_name.contains('~') {
            return Err(NameError { name: node_name, reason: "a node name is a single token" });
        }
        let namespace = match args.namespace.as_deref() {
            None | Some("") | Some("/") => "/".to_string(),
            Some(ns) if ns.starts_with('/') => ns.to_string(),
            Some(ns) => format!("/{ns}"),
        };
        check(&namespace)?;
        let remaps = args
            .remaps
            .iter()
            .filter(|r| r.node.as_deref().is_none_or(|n| n == node_name))
            .cloned()
            .collect();
        Ok(Names { node_name, namespace, remaps })
    }

    pub fn node_name(&self) -> &str {
        &self.node_name
    }

    /// `/` or `/robot1`.
    pub fn namespace(&self) -> &str {
        &self.namespace
    }

    /// `/robot1/planner`.
    pub fn fully_qualified_node_name(&self) -> String {
        if self.namespace == "/" {
            format!("/{}", self.node_name)
        } else {
            format!("{}/{}", self.namespace, self.node_name)
        }
    }

    /// Makes `name` absolute: relative names go under the namespace, `~/x` under the node.
    pub fn expand(&self, name: &str) -> Result<String, NameError> {
        check(name)?;
        let out = if name.starts_with('/') {
            name.to_string()
        } else if name == "~" {
            self.fully_qualified_node_name()
        } else if let Some(rest) = name.strip_prefix("~/") {
            format!("{}/{rest}", self.fully_qualified_node_name())
        } else if name.contains('~') {
            return Err(NameError { name: name.into(), reason: "'~' must stand alone at the start" });
        } else if self.namespace == "/" {
            format!("/{name}")
        } else {
            format!("{}/{name}", self.namespace)
        };
        Ok(out)
    }

    /// The name a topic or service is used under: expanded, then the first matching remap rule.
    pub fn resolve(&self, name: &str) -> Result<String, NameError> {
        let expanded = self.expand(name)?;
        for r in &self.remaps {
            if self.expand(&r.from)? == expanded {
                return self.expand(&r.to);
            }
        }
        Ok(expanded)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(line: &str) -> Names {
        let (args, _) = RosArgs::parse(line.split_whitespace()).unwrap();
        Names::new("tracker", &args).unwrap()
    }

    #[test]
    fn relative_private_and_absolute_names() {
        let n = names("--ros-args -r __ns:=/robot1");
        assert_eq!(n.fully_qualified_node_name(), "/robot1/tracker");
        assert_eq!(n.expand("particles").unwrap(), "/robot1/particles");
        assert_eq!(n.expand("~/init").unwrap(), "/robot1/tracker/init");
        assert_eq!(n.expand("/robopack/particles").unwrap(), "/robopack/particles");
    }

    #[test]
    fn remaps_match_after_expansion_and_respect_node_scope() {
        let n = names("--ros-args -r __ns:=/r -r particles:=/p -r other:x:=/y -r tracker:/a:=b");
        assert_eq!(n.resolve("/r/particles").unwrap(), "/p");
        assert_eq!(n.resolve("x").unwrap(), "/r/x");
        assert_eq!(n.resolve("/a").unwrap(), "/r/b");
    }

    #[test]
    fn bad_names_are_rejected() {
        let n = names("");
        assert!(n.expand("a//b").is_err());
        assert!(n.expand("a b").is_err());
        assert!(n.expand("/2d").is_err());
        let (args, _) = RosArgs::parse(["--ros-args", "-r", "__node:=a/b"]).unwrap();
        assert!(Names::new("x", &args).is_err());
    }
}
