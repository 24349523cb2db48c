//! `run_node`: the whole life of a node process in one call, so a node's `main.rs` is a few lines:
//! parse ROS arguments, start logging, build the runtime, create the node, run its loop until it
//! returns or Ctrl-C / SIGTERM arrives, and exit with a meaningful status.

use std::future::Future;
use std::process::ExitCode;

use crate::args::RosArgs;
use crate::logging;
use crate::node::RosNode;
use crate::params::NodeConfig;

/// Resolves when the process is asked to stop (Ctrl-C or SIGTERM).
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// Runs a node: `body` gets the node, its validated config (from parameter files and `-p`
/// overrides) and the non-ROS arguments. Exit status 0 on a clean stop, 2 for bad arguments or
/// configuration (the message names the key), 1 when the body fails.
pub fn run_node<C, F, Fut, E>(default_name: &str, body: F) -> ExitCode
where
    C: NodeConfig,
    F: FnOnce(RosNode, C, Vec<String>) -> Fut,
    Fut: Future<Output = Result<(), E>>,
    E: std::fmt::Display,
{
    let (args, rest) = match RosArgs::from_env() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{default_name}: {e}");
            return ExitCode::from(2);
        }
    };
    let sink = logging::init(args.log_level.as_deref());
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("{default_name}: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    runtime.block_on(async move {
        let node = match RosNode::new(default_name, &args) {
            Ok(n) => n,
            Err(e) => {
                tracing::error!("{default_name}: {e}");
                return ExitCode::from(2);
            }
        };
        sink.connect(node.logging_handle(), node.clock(), node.logger_name());
        let name = node.fully_qualified_name();
        let config: C = match node.config() {
            Ok(c) => c,
            Err(e) => {
                tracing::error!("{e}");
                return ExitCode::from(2);
            }
        };
        tracing::info!(node = %name, "started");
        tokio::select! {
            r = body(node, config, rest) => match r {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    tracing::error!(node = %name, "{e}");
                    ExitCode::FAILURE
                }
            },
            _ = shutdown_signal() => {
                tracing::info!(node = %name, "shutting down");
                ExitCode::SUCCESS
            }
        }
    })
}
