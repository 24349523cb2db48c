//! `robopack collect`: random but purposeful interactions in the simulated world, like the
//! paper's teleoperated data (box pushing: the end effector approaches the box from varied angles
//! and contact points and pushes it; dense packing: the held object pushes into the tray's front
//! row, deforming the soft objects), one bag per episode with every sensor and ground-truth topic.
//!
//! The episodes run in-process on sim time (no DDS), so a seed gives the same bags every time and
//! collection runs as fast as the machine allows.

use std::path::{Path, PathBuf};

use msgs::builtin_interfaces::Time;
use msgs::topics::{self, Topic};
use msgs::RosMessage;
use rosbag2::{BagWriter, WriterOptions};
use sim::episode::{Episode, EpisodeConfig, Scenario, Sink};
use sim::rng::Rng;
use sim::scene::BoxConfig;
use sim::scripted::{run_waypoints, wait, PackingPush, Push};

use crate::CliError;

/// Writes every emitted message into the bag at its sim-time stamp.
struct BagSink<'a> {
    writer: &'a mut BagWriter,
    error: Option<rosbag2::BagError>,
}

impl Sink for BagSink<'_> {
    fn emit<M: RosMessage>(&mut self, topic: &Topic<M>, stamp: Time, msg: M) {
        if self.error.is_some() {
            return;
        }
        let qos = topics::qos_for(&topic.name);
        if let Err(e) = self.writer.write(&topic.name, &qos, stamp.as_nanos().max(0) as u64, &msg) {
            self.error = Some(e);
        }
    }
}

pub struct CollectArgs {
    pub task: String,
    pub episodes: usize,
    pub seed: u64,
    pub output: PathBuf,
    pub pushes: usize,
    pub boxes: Vec<BoxConfig>,
    pub camera_rate_hz: f64,
    /// Rate of the ground-truth topics (/sim/particles, /sim/object_poses); the camera rate when
    /// `None`. Dynamics training data wants them at the step rate (10 Hz = 5 mm steps at the
    /// arm's 5 cm/s) without paying for camera images that often.
    pub ground_truth_rate_hz: Option<f64>,
}

/// One push aimed at a face of the box: a face chosen at random, a push direction within 25
/// degrees of its normal, a contact point within 4 cm of the face's centre line, 2 to 6 cm long.
fn random_push(rng: &mut Rng, box_pose: &nalgebra::Isometry3<f32>) -> Push {
    let yaw = box_pose.rotation.euler_angles().2;
    let face = (rng.next_u64() % 4) as f32 * std::f32::consts::FRAC_PI_2;
    Push { angle_rad: yaw + face + rng.range(-0.44, 0.44), contact_offset_m: rng.range(-0.04, 0.04), length_m: rng.range(0.02, 0.06) }
}

fn progress(done: usize, total: usize, what: &str) {
    let width = 30;
    let filled = done * width / total.max(1);
    eprint!("\r[collect] [{}{}] {done}/{total} {what:<40}", "#".repeat(filled), ".".repeat(width - filled));
    if done == total {
        eprintln!();
    }
}

/// Collects the episodes; returns the bag directories written.
pub fn collect(args: &CollectArgs) -> Result<Vec<PathBuf>, CliError> {
    if args.task != "box_pushing" && args.task != "dense_packing" {
        return Err(CliError::Usage(format!("--task {}: expected box_pushing or dense_packing", args.task)));
    }
    if args.boxes.is_empty() || args.episodes == 0 {
        return Err(CliError::Usage("nothing to collect (--episodes 0 or no --boxes)".into()));
    }
    if !(args.camera_rate_hz > 0.0 && args.camera_rate_hz <= 240.0) {
        return Err(CliError::Usage(format!("--camera-rate-hz must be in (0, 240], got {}", args.camera_rate_hz)));
    }
    let gt_rate = args.ground_truth_rate_hz.unwrap_or(args.camera_rate_hz);
    if !(gt_rate > 0.0 && gt_rate <= 240.0) {
        return Err(CliError::Usage(format!("--ground-truth-rate-hz must be in (0, 240], got {gt_rate}")));
    }
    std::fs::create_dir_all(&args.output).map_err(|e| CliError::Usage(format!("{}: {e}", args.output.display())))?;
    let mut written = Vec::new();
    for i in 0..args.episodes {
        let scenario = match args.task.as_str() {
            "dense_packing" => Scenario::DensePacking,
            _ => Scenario::BoxPushing(args.boxes[i % args.boxes.len()]),
        };
        let seed = args.seed + i as u64;
        let dir = args.output.join(format!("{}_{}_seed{seed}", scenario.task(), scenario.name()));
        progress(i, args.episodes, &dir.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default());
        collect_episode(&dir, scenario, seed, args.pushes, args.camera_rate_hz, gt_rate)?;
        written.push(dir);
    }
    progress(args.episodes, args.episodes, "done");
    Ok(written)
}

/// A push into the tray: toward a front-row object (the three nearest the robot), up to 2 cm
/// off its centre line, 1 to 4 cm past contact.
fn random_packing_push(rng: &mut Rng, ep: &Episode) -> PackingPush {
    let k = (rng.next_u64() % 3) as usize;
    let c = ep.world().object_pose(k).translation;
    let half_x = ep.world().objects()[k].half_extents().x;
    PackingPush { object_centre: [c.x, c.y], object_half_x: half_x, lateral_offset_m: rng.range(-0.02, 0.02), length_m: rng.range(0.01, 0.04) }
}

/// One episode: settle, `pushes` random pushes, settle.
pub fn collect_episode(dir: &Path, scenario: Scenario, seed: u64, pushes: usize, camera_rate_hz: f64, ground_truth_rate_hz: f64) -> Result<(), CliError> {
    let mut cfg = EpisodeConfig::new(scenario, seed);
    cfg.camera_every = (240.0 / camera_rate_hz).round().max(1.0) as u64;
    cfg.ground_truth_every = (240.0 / ground_truth_rate_hz).round().max(1.0) as u64;
    let mut ep = Episode::new(cfg);
    let mut writer = BagWriter::create(dir, WriterOptions::default()).map_err(|e| CliError::Usage(e.to_string()))?;
    let mut rng = Rng::new(seed ^ 0x5eed);
    {
        let mut sink = BagSink { writer: &mut writer, error: None };
        wait(&mut ep, 24, &mut sink);
        for _ in 0..pushes {
            let waypoints = match scenario {
                Scenario::BoxPushing(_) => {
                    let box_pose = ep.world().box_pose();
                    random_push(&mut rng, &box_pose).waypoints(&box_pose)
                }
                Scenario::DensePacking => random_packing_push(&mut rng, &ep).waypoints(),
            };
            run_waypoints(&mut ep, &waypoints, 1200, &mut sink);
        }
        wait(&mut ep, 120, &mut sink);
        if let Some(e) = sink.error {
            return Err(CliError::Runtime(anyhow::anyhow!("{}: {e}", dir.display())));
        }
    }
    writer.finish().map_err(|e| CliError::Runtime(anyhow::anyhow!("{}: {e}", dir.display())))?;
    Ok(())
}
