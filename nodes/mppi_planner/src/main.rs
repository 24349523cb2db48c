//! `mppi_planner`: state estimates and a goal -> `/robopack/plan`. See the crate docs.

fn main() -> std::process::ExitCode {
    node_runtime::run_node("mppi_planner", mppi_planner::ros::run)
}
