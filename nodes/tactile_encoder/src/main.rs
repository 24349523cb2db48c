//! `tactile_encoder`: both Soft-Bubbles' depth and flow -> `/robopack/tactile`. See the crate docs.

fn main() -> std::process::ExitCode {
    node_runtime::run_node("tactile_encoder", tactile_encoder::ros::run)
}
