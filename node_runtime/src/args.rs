//! ROS arguments as users type them:
//! `--ros-args -p name:=value -r from:=to -r __ns:=/x -r __node:=name --params-file f.yaml
//! --log-level debug --` (the ros2 CLI conventions; several `--ros-args` sections may appear).

use std::path::PathBuf;

/// Why the command line could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArgsError {
    #[error("'{flag}' needs a value")]
    MissingValue { flag: String },
    #[error("'{arg}' after {flag} is not of the form name:=value")]
    NotAssignment { flag: String, arg: String },
    #[error("bad value for parameter '{name}': {reason}")]
    BadValue { name: String, reason: String },
    #[error("unknown ROS argument '{0}' (known: -p/--param, -r/--remap, --params-file, --log-level, -e/--enclave)")]
    Unknown(String),
}

/// One `-r from:=to` rule, optionally scoped to one node (`node:from:=to`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// The ROS part of a command line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// `-r __node:=name` (or `__name`).
    pub node_name: Option<String>,
    /// `-r __ns:=/namespace`.
    pub namespace: Option<String>,
    pub remaps: Vec<Remap>,
    /// `-p name:=value`, values parsed as YAML (`1` int, `1.0` float, `true`, `[1, 2]`, text).
    pub params: Vec<(String, serde_yaml::Value)>,
    pub params_files: Vec<PathBuf>,
    /// `--log-level debug` (a tracing filter directive also works).
    pub log_level: Option<String>,
}

fn split_assignment(flag: &str, arg: &str) -> Result<(String, String), ArgsError> {
    arg.split_once(":=")
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .filter(|(a, _)| !a.is_empty())
        .ok_or_else(|| ArgsError::NotAssignment { flag: flag.into(), arg: arg.into() })
}

impl RosArgs {
    /// Splits `args` (without the program name) into ROS arguments and the program's own ones.
    pub fn parse<I, S>(args: I) -> Result<(RosArgs, Vec<String>), ArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut ros = RosArgs::default();
        let mut rest = Vec::new();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if arg == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                rest.push(arg);
                continue;
            }
            let mut value = |flag: &str| it.next().ok_or_else(|| ArgsError::MissingValue { flag: flag.into() });
            match arg.as_str() {
                "--" => in_ros = false,
                "-p" | "--param" => {
                    let (name, v) = split_assignment(&arg, &value(&arg)?)?;
                    let parsed = serde_yaml::from_str(&v)
                        .map_err(|e| ArgsError::BadValue { name: name.clone(), reason: e.to_string() })?;
                    ros.params.push((name, parsed));
                }
                "-r" | "--remap" => {
                    let (from, to) = split_assignment(&arg, &value(&arg)?)?;
                    let (node, from) = match from.split_once(':') {
                        Some((node, from)) => (Some(node.to_string()), from.to_string()),
                        None => (None, from),
                    };
                    match from.as_str() {
                        "__ns" => ros.namespace = Some(to),
                        "__node" | "__name" => ros.node_name = Some(to),
                        _ => ros.remaps.push(Remap { node, from, to }),
                    }
                }
                "--params-file" => ros.params_files.push(PathBuf::from(value(&arg)?)),
                "--log-level" => ros.log_level = Some(value(&arg)?),
                "-e" | "--enclave" => {
                    value(&arg)?;
                }
                "--disable-rosout-logs" | "--disable-stdout-logs" | "--disable-external-lib-logs"
                | "--enable-rosout-logs" | "--enable-stdout-logs" => {}
                _ => return Err(ArgsError::Unknown(arg)),
            }
        }
        Ok((ros, rest))
    }

    /// Parses this process's own command line.
    pub fn from_env() -> Result<(RosArgs, Vec<String>), ArgsError> {
        Self::parse(std::env::args().skip(1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_yaml::Value;

    #[test]
    fn parses_what_ros_users_type() {
        let line = "input.bag --rate 2 --ros-args -p samples:=400 -p name:=box -p gains:=[1.0,2.0] \
            -r /robopack/plan:=/plan -r __ns:=/robot1 -r __node:=planner --params-file p.yaml \
            --log-level debug -- --verbose";
        let (ros, rest) = RosArgs::parse(line.split_whitespace()).unwrap();
        assert_eq!(rest, ["input.bag", "--rate", "2", "--verbose"]);
        assert_eq!(ros.params[0], ("samples".to_string(), Value::from(400)));
        assert_eq!(ros.params[1].1, Value::from("box"));
        assert_eq!(ros.params[2].1, serde_yaml::from_str::<Value>("[1.0, 2.0]").unwrap());
        assert_eq!(ros.remaps, [Remap { node: None, from: "/robopack/plan".into(), to: "/plan".into() }]);
        assert_eq!(ros.namespace.as_deref(), Some("/robot1"));
        assert_eq!(ros.node_name.as_deref(), Some("planner"));
        assert_eq!(ros.params_files, [PathBuf::from("p.yaml")]);
        assert_eq!(ros.log_level.as_deref(), Some("debug"));
    }

    #[test]
    fn node_scoped_remaps_keep_their_node() {
        let (ros, _) = RosArgs::parse(["--ros-args", "-r", "tracker:particles:=p"]).unwrap();
        assert_eq!(ros.remaps[0].node.as_deref(), Some("tracker"));
        assert_eq!(ros.remaps[0].from, "particles");
    }

    #[test]
    fn mistakes_are_named() {
        assert_eq!(RosArgs::parse(["--ros-args", "-p"]).unwrap_err(), ArgsError::MissingValue { flag: "-p".into() });
        assert!(matches!(RosArgs::parse(["--ros-args", "-p", "x=1"]), Err(ArgsError::NotAssignment { .. })));
        assert!(matches!(RosArgs::parse(["--ros-args", "--bogus"]), Err(ArgsError::Unknown(_))));
        let e = RosArgs::parse(["--ros-args", "-p", "x:=[1,"]).unwrap_err();
        assert!(matches!(e, ArgsError::BadValue { ref name, .. } if name == "x"), "{e}");
    }
}
