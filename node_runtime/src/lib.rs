//! The small library every RoboPack node stands on.
//!
//! ros2-client 0.12 leaves out what ROS users rely on: it does not parse `--ros-args`, remapping,
//! parameter files or `ROS_DOMAIN_ID`, its `/clock` reader has the wrong type and its default
//! subscription QoS is best effort. This crate fills those gaps: [`args`] parses the ROS command
//! line, [`names`] resolves and remaps names, [`params`] merges parameter files and overrides into
//! a node's config struct with errors naming the bad key, [`clock`] follows `/clock` when
//! `use_sim_time` is set, [`logging`] sends `tracing` records to stderr and `/rosout`, and
//! [`node::RosNode`] creates typed publishers and subscriptions from `msgs::topics` constants with
//! their QoS. [`run::run_node`] wraps it all, with clean shutdown on Ctrl-C and SIGTERM.
//!
//! Left out: parameter services (`ros2 param set` at run time), node-scoped `-p node:name:=v`,
//! and `*` wildcards other than `/**` in parameter files.

pub mod args;
pub mod clock;
pub mod logging;
pub mod names;
pub mod node;
pub mod params;
pub mod run;

pub use args::RosArgs;
pub use clock::Clock;
pub use node::RosNode;
pub use params::{ConfigError, NoConfig, NodeConfig};
pub use run::{run_node, shutdown_signal};

/// Re-exported so nodes use the same ros2-client version without naming it in their manifest.
pub use ros2_client;

/// Errors of the runtime.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    #[error(transparent)]
    Args(#[from] args::ArgsError),
    #[error(transparent)]
    Name(#[from] names::NameError),
    #[error(transparent)]
    Config(#[from] params::ConfigError),
    #[error("ROS_DOMAIN_ID='{0}' is not a domain id (0 to 232)")]
    DomainId(String),
    #[error("a RosNode must be created inside a tokio runtime")]
    NoRuntime,
    #[error("DDS: {0}")]
    Dds(String),
}
