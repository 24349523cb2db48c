//! `robopack bag info | reindex | record | play`, with ros2 bag's conventions. The bag format lives in the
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

/// `robopack bag info BAG [--verify]`. With `--verify` an unreadable summary is printed as an
/// error and the chunk-by-chunk check still runs.
pub fn info(path: &Path, verify: bool) -> Result<(), CliError> {
    let bag = Bag::open(path).map_err(bag_err)?;
    if !verify {
        print!("{}", bag.info().map_err(bag_err)?.report());
        return Ok(());
    }
    match bag.info() {
        Ok(info) => print!("{}", info.report()),
        Err(e) => println!("Summary:           unreadable: {e}"),
    }
    let checks = bag.verify().map_err(bag_err)?;
    println!("Verify:");
    for c in &checks {
        print!("{}", c.report());
    }
    let damaged = checks.iter().filter(|c| !c.is_intact()).count();
    if damaged > 0 {
        return Err(CliError::Runtime(anyhow!("{damaged} of {} files damaged; `robopack bag reindex {}` rebuilds what is readable", checks.len(), path.display())));
    }
    Ok(())
}

/// `robopack bag reindex BAG`.
pub fn reindex(path: &Path) -> Result<(), CliError> {
    let r = rosbag2::reindex(path).map_err(bag_err)?;
    print!("{}", r.report());
    print!("{}", r.info.report());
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

/// How often the recorder closes its chunk and writes it out: a recorder killed without a
/// chance to finish (SIGKILL, a crash) loses at most this much plus the time a write takes, and
/// `bag reindex` recovers the rest. Half a second keeps the loss under the one second promised
/// while the chunks stay large enough to compress (about 200 KB for the simulated world's
/// topics). The writes are not `fsync`ed: a power cut can lose what the kernel still holds.
const FLUSH_EVERY: Duration = Duration::from_millis(500);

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
    let mut flush = tokio::time::interval(FLUSH_EVERY);
    flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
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
            _ = flush.tick() => writer.flush().map_err(bag_err)?,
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
