//! `robopack`: the project's command line, with the conventions of the `ros2` CLI.
//!
//! - `robopack topic list [-t]`, `echo TOPIC`, `pub TOPIC TYPE 'YAML'`, `interfaces list | show`;
//! - `robopack launch FILE`: start a launch description's processes and stop them together;
//! - `robopack bag info | reindex | record | play`: rosbag2-compatible bags;
//! - `robopack track BAG -o OUT`: the point_tracker's core over a bag, particles added;
//! - `robopack collect`, `sim snapshot | push-response`: the simulated world's tools;
//! - `robopack train-tactile`, `train`, `eval-dynamics`, `eval-latents`: the learned models.
//!
//! Each subcommand is a module of [`commands`]; the libraries hold the logic. Usage errors (a
//! wrong type name, bad YAML, an unknown field) print one line and exit with 2.

mod bag;
mod collect;
mod commands;
mod error;
mod launch;
mod sim_tools;
mod topic;
mod track;
mod train_tactile;
mod yaml_view;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser};
use node_runtime::RosArgs;

pub use error::CliError;

#[derive(Parser)]
#[command(name = "robopack", version, about = "RoboPack in Rust: topics, messages and tools (ros2 CLI conventions)")]
struct Cli {
    #[command(subcommand)]
    command: commands::Command,
}

fn main() -> ExitCode {
    let (ros, rest) = match RosArgs::from_env() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("robopack: error: {e}");
            return ExitCode::from(2);
        }
    };
    let matches = Cli::command().get_matches_from(std::iter::once("robopack".to_string()).chain(rest));
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    let sub = matches.subcommand().map(|(_, m)| m.clone());
    // The CLI's stdout is data; only warnings and errors go to stderr unless asked.
    node_runtime::logging::init(Some(ros.log_level.as_deref().unwrap_or("warn")));
    let rt = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("robopack: error: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    // The model commands allocate and free tensor buffers of a few MiB per layer and step: keep
    // them on malloc's heap instead of a fresh mmap each time (2x faster rollouts measured).
    if cli.command.uses_models() {
        robopack_model::alloc::keep_freed_memory();
    }
    let command = cli.command;
    let result = rt.block_on(async {
        if command.handles_signals() || command.is_offline() {
            commands::run(command, sub.as_ref(), ros).await
        } else {
            tokio::select! {
                r = commands::run(command, sub.as_ref(), ros) => r,
                _ = node_runtime::shutdown_signal() => Ok(()),
            }
        }
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(CliError::Usage(m)) => {
            eprintln!("robopack: error: {}", m.replace('\n', " "));
            ExitCode::from(2)
        }
        Err(CliError::Runtime(e)) => {
            eprintln!("robopack: error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
