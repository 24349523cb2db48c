//! `robopack bag info | record | play`, with ros2 bag's conventions. The bag format lives in the
//! `rosbag2` crate; this module only moves messages between DDS and it.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use anyhow::anyhow;
use futures::future::LocalBoxFuture;
use msgs::qos::{self, Qos};
use msgs::registry::{self, MessageVisitor};
use msgs::rosgraph_msgs::Clock;
use msgs::topics::{self, Topic};
use msgs::{cdr, RosMessage};
use node_runtime::ros2_client::dds::Publisher;
use node_runtime::RosNode;
use rosbag2::{Bag, BagWriter, WriterOptions};
use tokio::sync::mpsc;

use crate::CliError;

fn bag_err(e: rosbag2::BagError) -> CliError {
    CliError::Usage(e.to_string())
}

/// `robopack bag info BAG`.
pub fn info(path: &Path) -> Result<(), CliError> {
    let info = Bag::open(path).and_then(|b| b.info()).map_err(bag_err)?;
    print!("{}", info.report());
    Ok(())
}

/// One received message on its way to the bag.
struct Received {
    topic: String,
    log_time_ns: u64,
    payload: Vec<u8>,
}

/// Subscribes to one topic of the visited type and forwards every message, re-encoded as CDR.
struct RecordTopic<'a> {
    node: &'a mut RosNode,
    topic: String,
    qos: Qos,
    tx: mpsc::UnboundedSender<Received>,
}

impl MessageVisitor for RecordTopic<'_> {
    type Output = Result<(), CliError>;
    fn visit<M: RosMessage>(self) -> Self::Output {
        let sub = self.node.subscription_with_qos(&Topic::<M>::owned(self.topic.clone(), self.qos), &self.qos)?;
        let clock = self.node.clock();
        let (topic, tx) = (self.topic, self.tx);
        tokio::spawn(async move {
            let mut bad = 0u64;
            loop {
                match sub.async_take().await {
                    Ok((msg, _)) => {
                        let log_time_ns = clock.now().as_nanos().max(0) as u64;
                        match cdr::encode(&msg) {
                            Ok(payload) => {
                                if tx.send(Received { topic: topic.clone(), log_time_ns, payload }).is_err() {
                                    return;
                                }
                            }
                            Err(e) => tracing::warn!(topic = %topic, "cannot encode: {e}"),
                        }
                    }
                    Err(e) => {
                        bad += 1;
                        tracing::warn!(topic = %topic, bad_messages = bad, "undecodable message: {e:?}");
                    }
                }
            }
        });
        Ok(())
    }
}

/// What to record.
pub struct RecordArgs {
    pub output: std::path::PathBuf,
    pub topics: Vec<String>,
    pub all: bool,
    pub duration: Option<Duration>,
    pub compress: bool,
}

/// `robopack bag record`: subscribes to the named topics (or every topic discovered, with
/// `--all`) as they appear, writes until `stop` or the duration ends, then finishes the bag.
pub async fn record(mut node: RosNode, args: RecordArgs, stop: impl std::future::Future<Output = ()>) -> Result<(), CliError> {
    let mut writer = BagWriter::create(&args.output, WriterOptions { compress: args.compress, ..Default::default() }).map_err(bag_err)?;
    let (tx, mut rx) = mpsc::unbounded_channel::<Received>();
    let mut subscribed: BTreeMap<String, String> = BTreeMap::new();
    let mut warned: Vec<String> = Vec::new();
    let wanted: Vec<String> = args.topics.iter().map(|t| node.names().resolve(t).map_err(|e| CliError::Usage(e.to_string()))).collect::<Result<_, _>>()?;
    let deadline = args.duration.map(|d| tokio::time::Instant::now() + d);
    let mut discover = tokio::time::interval(Duration::from_millis(250));
    tokio::pin!(stop);
    eprintln!("[record] writing {}", args.output.display());
    loop {
        tokio::select! {
            _ = &mut stop => break,
            _ = async { match deadline { Some(d) => tokio::time::sleep_until(d).await, None => std::future::pending().await } } => break,
            _ = discover.tick() => {
                for t in node.discovered_topics() {
                    if subscribed.contains_key(&t.name) || !(args.all || wanted.contains(&t.name)) {
                        continue;
                    }
                    if registry::dds_type_name(&t.type_name).is_err() {
                        if !warned.contains(&t.name) {
                            eprintln!("[record] skipping {} of unknown type {}", t.name, t.type_name);
                            warned.push(t.name.clone());
                        }
                        continue;
                    }
                    let q = topics::qos_for(&t.name);
                    writer.add_topic(&t.name, &t.type_name, &q).map_err(bag_err)?;
                    registry::visit(&t.type_name, RecordTopic { node: &mut node, topic: t.name.clone(), qos: q, tx: tx.clone() })??;
                    eprintln!("[record] subscribed to {} [{}]", t.name, t.type_name);
                    subscribed.insert(t.name, t.type_name);
                }
            }
            Some(m) = rx.recv() => writer.write_raw(&m.topic, m.log_time_ns, &m.payload).map_err(bag_err)?,
        }
    }
    drop(tx);
    while let Ok(m) = rx.try_recv() {
        writer.write_raw(&m.topic, m.log_time_ns, &m.payload).map_err(bag_err)?;
    }
    for t in &wanted {
        if !subscribed.contains_key(t) {
            eprintln!("[record] {t} was never seen");
        }
    }
    let info = writer.finish().map_err(bag_err)?;
    eprintln!("[record] {} messages on {} topics in {}", info.message_count, info.topics.len(), args.output.display());
    Ok(())
}

/// Publishes stored payloads of one type.
trait Player {
    fn publish(&self, payload: &[u8]) -> Result<(), String>;
}

struct TypedPlayer<M: RosMessage>(Publisher<M>);

impl<M: RosMessage> Player for TypedPlayer<M> {
    fn publish(&self, payload: &[u8]) -> Result<(), String> {
        let msg: M = cdr::decode(payload).map_err(|e| e.to_string())?;
        self.0.publish(msg).map_err(|e| format!("{e:?}"))
    }
}

struct MakePlayer<'a> {
    node: &'a mut RosNode,
    topic: String,
    qos: Qos,
}

impl MessageVisitor for MakePlayer<'_> {
    type Output = Result<Box<dyn Player>, CliError>;
    fn visit<M: RosMessage>(self) -> Self::Output {
        let p = self.node.publisher_with_qos(&Topic::<M>::owned(self.topic, self.qos), &self.qos)?;
        Ok(Box::new(TypedPlayer(p)))
    }
}

/// How to play.
pub struct PlayArgs {
    pub bag: std::path::PathBuf,
    pub rate: f64,
    pub looped: bool,
    pub topics: Vec<String>,
    pub clock_hz: Option<f64>,
    pub delay: Duration,
}

/// `robopack bag play`: publishes every message at its recorded time offset divided by `rate`,
/// and the bag time on `/clock` at `clock_hz` when asked.
pub fn play(mut node: RosNode, args: PlayArgs) -> LocalBoxFuture<'static, Result<(), CliError>> {
    Box::pin(async move {
        let bag = Bag::open(&args.bag).map_err(bag_err)?;
        let info = bag.info().map_err(bag_err)?;
        let mut messages = bag.messages().map_err(bag_err)?;
        if !args.topics.is_empty() {
            messages.retain(|m| args.topics.contains(&m.topic));
        }
        let mut players: BTreeMap<String, Box<dyn Player>> = BTreeMap::new();
        for t in &info.topics {
            if !(args.topics.is_empty() || args.topics.contains(&t.name)) {
                continue;
            }
            let q = Qos::from_rosbag2_yaml(&t.offered_qos_profiles).unwrap_or(qos::RELIABLE);
            match registry::visit(&t.type_name, MakePlayer { node: &mut node, topic: t.name.clone(), qos: q }) {
                Ok(p) => {
                    players.insert(t.name.clone(), p?);
                }
                Err(_) => eprintln!("[play] skipping {} of unknown type {}", t.name, t.type_name),
            }
        }
        let clock = match args.clock_hz {
            Some(_) => Some(node.publisher(&topics::CLOCK)?),
            None => None,
        };
        let Some(first) = messages.first().map(|m| m.log_time_ns) else {
            eprintln!("[play] the bag has no messages to play");
            return Ok(());
        };
        // Give subscribers a moment to match before the first message.
        tokio::time::sleep(args.delay).await;
        let mut failures = 0u64;
        loop {
            let start = tokio::time::Instant::now();
            let bag_time = |wall: tokio::time::Instant| first + ((wall - start).as_secs_f64() * args.rate * 1e9) as u64;
            let mut next_clock = start;
            let clock_period = args.clock_hz.map(|hz| Duration::from_secs_f64(1.0 / hz));
            for m in &messages {
                let due = start + Duration::from_secs_f64((m.log_time_ns - first) as f64 / 1e9 / args.rate);
                // Publish /clock while waiting for the message's time.
                if let (Some(pub_clock), Some(period)) = (&clock, clock_period) {
                    while next_clock < due {
                        tokio::time::sleep_until(next_clock).await;
                        let t = msgs::builtin_interfaces::Time::from_nanos(bag_time(next_clock) as i64);
                        let _ = pub_clock.publish(Clock { clock: t });
                        next_clock += period;
                    }
                }
                tokio::time::sleep_until(due).await;
                if let Some(p) = players.get(&m.topic) {
                    if let Err(e) = p.publish(&m.data) {
                        failures += 1;
                        tracing::warn!(topic = %m.topic, failures, "cannot play a message: {e}");
                    }
                }
            }
            eprintln!("[play] played {} messages in {:.2} s", messages.len(), start.elapsed().as_secs_f64());
            if !args.looped {
                break;
            }
        }
        // Reliable samples still in flight are lost if the participant goes away at once.
        tokio::time::sleep(Duration::from_millis(500)).await;
        if failures > 0 {
            return Err(CliError::Runtime(anyhow!("{failures} messages could not be played")));
        }
        Ok(())
    })
}
