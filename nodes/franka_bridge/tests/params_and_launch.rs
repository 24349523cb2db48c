//! The bridge's params file says what the defaults say, and the real-robot launch description
//! starts the bridge with it, in a dry run unless FRANKA_PROFILE says otherwise.

use std::path::Path;

use franka_bridge::config::{FrankaBridgeConfig, Profile};
use node_runtime::NodeConfig;

fn workspace() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .and_then(Path::parent)
        .unwrap()
}

fn yaml(path: &str) -> serde_yaml::Value {
    let text = std::fs::read_to_string(workspace().join(path)).unwrap();
    serde_yaml::from_str(&text).unwrap()
}

#[test]
fn the_params_file_holds_the_defaults() {
    let v = yaml("nodes/franka_bridge/config/franka_bridge.yaml");
    let params = v["franka_bridge"]["ros__parameters"].clone();
    let config: FrankaBridgeConfig = serde_yaml::from_value(params).unwrap();
    assert_eq!(config, FrankaBridgeConfig::default());
    assert_eq!(config.validate(), Ok(()));
}

#[test]
fn the_launch_file_runs_the_bridge_dry_by_default() {
    let v = yaml("launch_scripts/franka.launch.yaml");
    let processes = v["processes"].as_sequence().unwrap();
    let names: Vec<&str> = processes
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "point_tracker",
            "tactile_encoder",
            "state_estimator",
            "mppi_planner",
            "franka_bridge"
        ]
    );
    let bridge = processes
        .iter()
        .find(|p| p["name"] == "franka_bridge")
        .unwrap();
    let args: Vec<&str> = bridge["args"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap())
        .collect();
    assert_eq!(
        args,
        [
            "--ros-args",
            "--params-file",
            "nodes/franka_bridge/config/franka_bridge.yaml",
            "-p",
            "profile:=${FRANKA_PROFILE:-dry_run}"
        ]
    );
    // The default of the substitution is a profile the node reads.
    let profile: Profile = serde_yaml::from_str("dry_run").unwrap();
    assert_eq!(profile, Profile::DryRun);
    // Every params file the launch names for a node that exists is there.
    for p in processes {
        let args = p["args"].as_sequence().unwrap();
        let file = args
            .iter()
            .skip_while(|a| a.as_str() != Some("--params-file"))
            .nth(1)
            .and_then(|a| a.as_str())
            .unwrap();
        let node_dir = workspace().join("nodes").join(p["exec"].as_str().unwrap());
        if node_dir.is_dir() {
            assert!(workspace().join(file).is_file(), "{file} is missing");
        }
    }
}
