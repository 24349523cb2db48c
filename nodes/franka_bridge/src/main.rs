//! `franka_bridge`: `/robopack/plan` -> bounded Cartesian targets, executed steps ->
//! `/robopack/action`. See the crate docs.

fn main() -> std::process::ExitCode {
    node_runtime::run_node("franka_bridge", franka_bridge::ros::run)
}
