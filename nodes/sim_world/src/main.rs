//! `sim_world`: the simulated world as a ROS node. See the `sim` crate for what it simulates.

mod config;
mod core;
mod ros;

fn main() -> std::process::ExitCode {
    node_runtime::run_node("sim_world", ros::run)
}
