//! `state_estimator`: particles, touch and executed actions -> `/robopack/state_estimate`. See
//! the crate docs.

fn main() -> std::process::ExitCode {
    node_runtime::run_node("state_estimator", state_estimator::ros::run)
}
