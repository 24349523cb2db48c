//! Logging: `tracing` to stderr and to `/rosout` (rcl_interfaces/Log), with the `log` records of
//! ros2-client and RustDDS bridged in. The rosout sink is connected once the node exists.

use std::fmt::Write as _;
use std::sync::{Arc, OnceLock};

use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use ros2_client::ros2::LogLevel;
use tracing::field::{Field, Visit};
use tracing_log::NormalizeEvent;
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::layer::{Context, SubscriberExt};
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

use crate::clock::Clock;

/// Where `/rosout` records go once the node is up.
#[derive(Clone, Default)]
pub struct RosoutSink {
    target: Arc<OnceLock<(NodeLoggingHandle, Clock, String)>>,
}

impl RosoutSink {
    /// Connects the sink to a node; records before this go to stderr only.
    pub fn connect(&self, handle: NodeLoggingHandle, clock: Clock, logger_name: String) {
        let _ = self.target.set((handle, clock, logger_name));
    }
}

struct RosoutLayer(RosoutSink);

#[derive(Default)]
struct MessageText(String);

impl Visit for MessageText {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0.push_str(value);
        } else {
            let _ = write!(self.0, " {}={value}", field.name());
        }
    }
}

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        // Records bridged from the `log` crate carry their real target in normalised metadata.
        let normalized = event.normalized_metadata();
        let meta = normalized.as_ref().unwrap_or_else(|| event.metadata());
        // The middleware's own chatter stays off /rosout, and ros2-client echoes every rosout
        // record back through tracing under its own target, which must not loop.
        let target = meta.target();
        if target.starts_with("ros2_client") || target.starts_with("rustdds") || target.starts_with("mio") {
            return;
        }
        let Some((handle, clock, name)) = self.0.target.get() else { return };
        let level = match *meta.level() {
            Level::ERROR => LogLevel::Error,
            Level::WARN => LogLevel::Warn,
            Level::INFO => LogLevel::Info,
            _ => LogLevel::Debug,
        };
        let mut text = MessageText::default();
        event.record(&mut text);
        let stamp = clock.now();
        let ros_stamp = ros2_client::builtin_interfaces::Time::from_nanos(stamp.as_nanos());
        handle.rosout_raw(
            ros_stamp,
            level,
            name,
            text.0.trim(),
            meta.file().unwrap_or(""),
            meta.module_path().unwrap_or(""),
            meta.line().unwrap_or(0),
        );
    }
}

/// Installs the process's logger: `level` is `--log-level` (`debug`, or a filter such as
/// `info,node_runtime=debug`), else `RUST_LOG`, else `info`. The DDS stack logs at `warn`.
/// Returns the sink to connect to the node. Calling it twice keeps the first logger.
/// Colour codes in the console log, as ROS 2's `RCUTILS_COLORIZED_OUTPUT` decides: `1` forces
/// them, `0` turns them off, unset (or anything else) colours only a terminal, so logs piped to a
/// file or through `robopack launch` carry no escape codes.
pub fn colourised(env: Option<&str>, terminal: bool) -> bool {
    match env {
        Some("1") => true,
        Some("0") => false,
        _ => terminal,
    }
}

pub fn init(level: Option<&str>) -> RosoutSink {
    let sink = RosoutSink::default();
    let base = level.map(str::to_string).or_else(|| std::env::var("RUST_LOG").ok()).unwrap_or_else(|| "info".into());
    // Known-harmless records are silenced: ros2-client warns when ROS_DISTRO is unset (we are not
    // in a sourced ROS environment, by design); RustDDS logs an error for each built-in reader and
    // writer that ros2-client's context drops after the participant, at every exit; ros2-client
    // echoes each /rosout record back through tracing (a duplicate line); and RustDDS's discovery
    // reports "inconsistent topic" whenever a real rosgraph_msgs/Clock appears on /clock, because
    // ros2-client itself declares /clock with the wrong type (builtin_interfaces/Time).
    let quiet = "rustdds=warn,rustdds::dds::pubsub=off,rustdds::discovery::discovery_db=off,\
                 ros2_client=warn,ros2_client::distributions=error,ros2_client::rosout=off,mio=warn";
    let filter = EnvFilter::try_new(format!("{base},{quiet}")).unwrap_or_else(|_| EnvFilter::new(format!("info,{quiet}")));
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(tracing_subscriber::fmt::layer().with_writer(std::io::stderr).with_target(false).with_ansi(colourised(std::env::var("RCUTILS_COLORIZED_OUTPUT").ok().as_deref(), std::io::IsTerminal::is_terminal(&std::io::stderr()))))
        .with(RosoutLayer(sink.clone()))
        .try_init();
    sink
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_follows_rcutils_colorized_output_then_the_terminal() {
        assert!(colourised(Some("1"), false));
        assert!(!colourised(Some("0"), true));
        assert!(colourised(None, true) && !colourised(None, false));
        assert!(!colourised(Some("yes"), false));
    }
}
