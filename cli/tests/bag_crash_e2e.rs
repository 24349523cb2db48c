//! A recorder killed with SIGKILL loses at most the last second: this test publishes numbered
//! actions at 50 Hz, kills `robopack bag record` with SIGKILL while they flow, runs
//! `robopack bag reindex` on what it left, and finds every action published more than a second
//! before the kill.

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

use msgs::robopack_msgs::ExecutedAction;
use msgs::{cdr, topics};
use node_runtime::{RosArgs, RosNode};
use rosbag2::Bag;

const ROBOPACK: &str = env!("CARGO_BIN_EXE_robopack");
/// Unused by the other tests, which run in parallel.
const DOMAIN: u16 = 57;
const RATE_HZ: f64 = 50.0;

fn robopack(args: &[&str]) -> Command {
    let mut c = Command::new(ROBOPACK);
    c.args(args).env("ROS_DOMAIN_ID", DOMAIN.to_string()).stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped());
    c
}

fn temp(name: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("robopack_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    p
}

#[test]
fn a_killed_recording_reindexes_to_every_message_older_than_a_second() {
    let out = temp("killed_recording");
    let mut record = robopack(&["bag", "record", "-o", out.to_str().unwrap(), &topics::ACTION.name]).spawn().unwrap();
    let (subscribed_tx, subscribed) = std::sync::mpsc::channel();
    let stderr = record.stderr.take().unwrap();
    let log = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("subscribed to /robopack/action") {
                let _ = subscribed_tx.send(());
            }
            all.push_str(&line);
            all.push('\n');
        }
        all
    });

    // Publish step 0, 1, 2, ... every 20 ms; kill the recorder 4 s after it subscribed.
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let (sent_at, killed_at) = rt.block_on(async {
        let mut node = RosNode::with_domain("bag_crash_e2e", &RosArgs::default(), DOMAIN).unwrap();
        let publisher = node.publisher(&topics::ACTION).unwrap();
        let mut sent_at: Vec<SystemTime> = Vec::new();
        let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / RATE_HZ));
        let started = Instant::now();
        let mut kill_at: Option<Instant> = None;
        loop {
            tick.tick().await;
            if kill_at.is_none() && subscribed.try_recv().is_ok() {
                kill_at = Some(Instant::now() + Duration::from_secs(4));
            }
            assert!(started.elapsed() < Duration::from_secs(40), "the recorder never subscribed");
            if kill_at.is_some_and(|k| Instant::now() >= k) {
                // Child::kill is SIGKILL: the recorder gets no chance to finish its bag.
                let killed_at = SystemTime::now();
                record.kill().unwrap();
                return (sent_at, killed_at);
            }
            let step = sent_at.len() as u32;
            sent_at.push(SystemTime::now());
            publisher.publish(ExecutedAction { step, ..Default::default() }).unwrap();
        }
    });
    let _ = record.wait();
    let record_log = log.join().unwrap();
    assert!(!out.join("metadata.yaml").exists(), "a killed recorder wrote no metadata.yaml");

    // Before reindex: `bag info` cannot read it and points at reindex; `--verify` names the cut.
    let info = robopack(&["bag", "info", out.to_str().unwrap()]).output().unwrap();
    assert!(!info.status.success() && String::from_utf8_lossy(&info.stderr).contains("reindex"), "{}", String::from_utf8_lossy(&info.stderr));
    let verify = robopack(&["bag", "info", "--verify", out.to_str().unwrap()]).output().unwrap();
    assert_eq!(verify.status.code(), Some(1), "{}", String::from_utf8_lossy(&verify.stdout));

    let reindex = robopack(&["bag", "reindex", out.to_str().unwrap()]).output().unwrap();
    let report = String::from_utf8_lossy(&reindex.stdout).to_string();
    assert!(reindex.status.success(), "{report}\n{}", String::from_utf8_lossy(&reindex.stderr));
    let steps: Vec<u32> = Bag::open(&out).unwrap().messages().unwrap().iter().map(|m| cdr::decode::<ExecutedAction>(&m.data).unwrap().step).collect();
    assert!(!steps.is_empty(), "nothing recovered\n{report}\n{record_log}");

    // Steps published before the recorder's subscription matched were never received; from the
    // first recorded step on, every step sent more than 1 s before the kill must be there.
    let first = steps[0] as usize;
    let deadline = killed_at - Duration::from_secs(1);
    let expected: Vec<u32> = (first..sent_at.len()).filter(|&i| sent_at[i] < deadline).map(|i| i as u32).collect();
    let missing: Vec<u32> = expected.iter().copied().filter(|s| !steps.contains(s)).collect();
    println!("published {}, first recorded {first}, published from then to 1 s before the kill {}, recovered {} (up to step {})", sent_at.len(), expected.len(), steps.len(), steps.last().unwrap());
    // 4 s at 50 Hz after the subscription, less the last second: about 150 steps.
    assert!(expected.len() >= 100, "only {} steps to check", expected.len());
    assert!(missing.is_empty(), "missing steps {missing:?}\n{report}\n{record_log}");
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "steps out of order or repeated");

    // After reindex the bag verifies clean (the cut original is kept beside it).
    let verify = robopack(&["bag", "info", "--verify", out.to_str().unwrap()]).output().unwrap();
    assert!(verify.status.success(), "{}\n{}", String::from_utf8_lossy(&verify.stdout), String::from_utf8_lossy(&verify.stderr));
    assert!(std::fs::read_dir(&out).unwrap().flatten().any(|e| e.file_name().to_string_lossy().ends_with(".mcap.damaged")));
    let _ = std::fs::remove_dir_all(&out);
}
