//! `robopack bag info | reindex | record | play`: rosbag2-compatible bags.

use clap::Subcommand;
use node_runtime::RosArgs;

use super::topic::{cli_node, resolve_topic, seconds};
use crate::bag;
use crate::CliError;

#[derive(Subcommand)]
pub enum BagCommand {
    /// Topics, types, message counts and duration of a bag (directory or .mcap file).
    Info {
        bag: std::path::PathBuf,
        /// Also read every message (chunks decompressed, CRCs checked) and report damaged
        /// chunks by offset; exits with 1 when something is damaged.
        #[arg(long)]
        verify: bool,
    },
    /// Rebuild a readable bag (summary and metadata.yaml) from the .mcap files of a bag
    /// directory, such as a killed recording; a damaged file is kept as <name>.damaged.
    Reindex { bag: std::path::PathBuf },
    /// Record topics into a new bag directory.
    Record {
        /// Output bag directory (must not exist).
        #[arg(short, long)]
        output: std::path::PathBuf,
        /// Topics to record.
        topics: Vec<String>,
        /// Record every topic discovered.
        #[arg(short, long)]
        all: bool,
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long)]
        duration_s: Option<f64>,
        /// Write uncompressed chunks.
        #[arg(long)]
        no_compression: bool,
    },
    /// Play a bag back at its recorded timing.
    Play {
        bag: std::path::PathBuf,
        /// Playback speed factor.
        #[arg(short, long, default_value_t = 1.0)]
        rate: f64,
        /// Start again at the end.
        #[arg(short, long = "loop")]
        looped: bool,
        /// Play only these topics.
        #[arg(long, num_args = 1..)]
        topics: Vec<String>,
        /// Publish the bag time on /clock at this rate, Hz (40 when given without a value).
        #[arg(long, num_args = 0..=1, default_missing_value = "40")]
        clock: Option<f64>,
        /// Wait this long after start-up before the first message, seconds (lets subscribers match).
        #[arg(long, default_value_t = 1.0)]
        delay_s: f64,
    },
}

/// Runs a bag command; record finishes its bag on a signal itself.
pub async fn run(command: BagCommand, ros: &RosArgs) -> Result<(), CliError> {
    match command {
        BagCommand::Info { bag, verify } => bag::info(&bag, verify),
        BagCommand::Reindex { bag } => bag::reindex(&bag),
        BagCommand::Record { output, topics, all, duration_s, no_compression } => record(output, topics, all, duration_s, no_compression, ros, node_runtime::shutdown_signal()).await,
        BagCommand::Play { bag, rate, looped, topics, clock, delay_s } => {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(CliError::Usage(format!("--rate must be positive, got {rate}")));
            }
            if let Some(hz) = clock {
                if !(hz.is_finite() && hz > 0.0) {
                    return Err(CliError::Usage(format!("--clock must be a positive rate in Hz, got {hz}")));
                }
            }
            let delay = seconds("delay-s", delay_s)?;
            let args = bag::PlayArgs { bag, rate, looped, topics, clock_hz: clock, delay };
            bag::play(cli_node(ros)?, args).await
        }
    }
}

pub async fn record(
    output: std::path::PathBuf,
    topics: Vec<String>,
    all: bool,
    duration_s: Option<f64>,
    no_compression: bool,
    ros: &RosArgs,
    stop: impl std::future::Future<Output = ()>,
) -> Result<(), CliError> {
    if topics.is_empty() && !all {
        return Err(CliError::Usage("name the topics to record, or pass --all".into()));
    }
    let duration = duration_s.map(|d| seconds("duration-s", d)).transpose()?;
    for t in &topics {
        resolve_topic(t, ros)?;
    }
    let args = bag::RecordArgs { output, topics, all, duration, compress: !no_compression };
    bag::record(cli_node(ros)?, args, stop).await
}
