//! Fails when a Rust wire struct drifts from its `.msg` file: same field names, same ROS types,
//! same order, same constants; and every `.msg` file on disk has a Rust struct.

use std::path::{Path, PathBuf};

use msgs::msg_spec::{parse_msg, srv_part};
use msgs::registry::{self, MessageVisitor};
use msgs::RosMessage;

struct Check;
impl MessageVisitor for Check {
    type Output = Result<(), String>;
    fn visit<M: RosMessage>(self) -> Self::Output {
        let spec = parse_msg(M::PACKAGE, M::definition()).map_err(|e| format!("{}: {e}", M::TYPE_NAME))?;
        if spec.wire_fields() != M::fields() {
            return Err(format!(
                "{}: .msg fields {:?}\n  differ from the Rust struct's {:?}",
                M::TYPE_NAME,
                spec.wire_fields(),
                M::fields()
            ));
        }
        if spec.constants != M::constants() {
            return Err(format!("{}: .msg constants {:?} differ from Rust {:?}", M::TYPE_NAME, spec.constants, M::constants()));
        }
        Ok(())
    }
}

#[test]
fn every_struct_matches_its_msg_file() {
    let problems: Vec<String> = registry::type_names()
        .into_iter()
        .filter_map(|t| registry::visit(t, Check).unwrap().err())
        .collect();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// `(package, kind, type, path)` of every `.msg` and `.srv` file of the package at `dir`.
fn interface_files(package: &str, dir: &Path) -> Vec<(String, &'static str, String, PathBuf)> {
    let mut out = Vec::new();
    for kind in ["msg", "srv"] {
        let Ok(entries) = std::fs::read_dir(dir.join(kind)) else { continue };
        for p in entries.flatten().map(|e| e.path()) {
            if p.extension().and_then(|e| e.to_str()) == Some(kind) {
                let name = p.file_stem().unwrap().to_string_lossy().to_string();
                out.push((package.to_string(), kind, name, p));
            }
        }
    }
    out
}

struct Definition;
impl MessageVisitor for Definition {
    type Output = &'static str;
    fn visit<M: RosMessage>(self) -> &'static str {
        M::definition()
    }
}

#[test]
fn every_interface_file_has_a_rust_struct_with_its_text() {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = interface_files("robopack_msgs", &manifest.join("robopack_msgs"));
    for pkg in std::fs::read_dir(manifest.join("interfaces")).unwrap().flatten() {
        files.extend(interface_files(&pkg.file_name().to_string_lossy(), &pkg.path()));
    }
    // 27 .msg files and one .srv (two types) at the time of writing.
    assert!(files.len() >= 28, "found only {} interface files", files.len());
    let known = registry::type_names();
    for (pkg, kind, name, path) in files {
        let text: &'static str = Box::leak(std::fs::read_to_string(&path).unwrap().into_boxed_str());
        let types = if kind == "srv" {
            vec![(format!("{pkg}/srv/{name}_Request"), srv_part(text, 0)), (format!("{pkg}/srv/{name}_Response"), srv_part(text, 1))]
        } else {
            vec![(format!("{pkg}/msg/{name}"), text)]
        };
        for (t, part) in types {
            assert!(known.contains(&t.as_str()), "{t} has an interface file but no Rust struct");
            assert_eq!(registry::visit(&t, Definition).unwrap(), part, "{t}: embedded definition differs from {}", path.display());
        }
    }
}
