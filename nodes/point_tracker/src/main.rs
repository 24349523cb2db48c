//! `point_tracker`: the cameras' RGB-D views and masks -> `/robopack/particles`. See the crate docs.

fn main() -> std::process::ExitCode {
    node_runtime::run_node("point_tracker", point_tracker::ros::run)
}
