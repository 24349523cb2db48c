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
use sim::scripted::{drive_to, run_waypoints, wait, PackingPush, Push, PUSH_APPROACH_M};
use sim::world::SupportFriction;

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
    pub support_friction: SupportFriction,
    /// The run-up of each box push before contact (metres; `--approach-m`).
    pub approach_m: f32,
}

/// `--support-friction`: distributed or contact.
pub fn parse_support_friction(name: &str) -> Result<SupportFriction, CliError> {
    match name {
        "distributed" => Ok(SupportFriction::Distributed),
        "contact" => Ok(SupportFriction::Contact),
        other => Err(CliError::Usage(format!("--support-friction must be distributed or contact, got '{other}'"))),
    }
}

/// One push aimed at a face of the box: a face chosen at random, a push direction within 25
/// degrees of its normal, a contact point within 4 cm of the face's centre line, 2 to 6 cm long,
/// starting `approach_m` before the face.
fn random_push(rng: &mut Rng, box_pose: &nalgebra::Isometry3<f32>, approach_m: f32) -> Push {
    let yaw = box_pose.rotation.euler_angles().2;
    let face = (rng.next_u64() % 4) as f32 * std::f32::consts::FRAC_PI_2;
    Push { angle_rad: yaw + face + rng.range(-0.44, 0.44), contact_offset_m: rng.range(-0.04, 0.04), length_m: rng.range(0.02, 0.06), approach_m }
}

/// `--approach-m`: the run-up before contact, 0 to 10 cm.
pub fn check_approach(approach_m: f32) -> Result<f32, CliError> {
    match approach_m.is_finite() && (0.0..=0.10).contains(&approach_m) {
        true => Ok(approach_m),
        false => Err(CliError::Usage(format!("--approach-m must be in [0, 0.1] m, got {approach_m}"))),
    }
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
        collect_episode(&dir, scenario, seed, args, gt_rate)?;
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

/// One episode: settle, `args.pushes` random pushes, settle.
fn collect_episode(dir: &Path, scenario: Scenario, seed: u64, args: &CollectArgs, ground_truth_rate_hz: f64) -> Result<(), CliError> {
    let mut cfg = EpisodeConfig::new(scenario, seed);
    cfg.world.support_friction = args.support_friction;
    cfg.camera_every = (240.0 / args.camera_rate_hz).round().max(1.0) as u64;
    cfg.ground_truth_every = (240.0 / ground_truth_rate_hz).round().max(1.0) as u64;
    let mut ep = Episode::new(cfg);
    let mut writer = BagWriter::create(dir, WriterOptions::default()).map_err(|e| CliError::Usage(e.to_string()))?;
    let mut rng = Rng::new(seed ^ 0x5eed);
    {
        let mut sink = BagSink { writer: &mut writer, error: None };
        wait(&mut ep, 24, &mut sink);
        for _ in 0..args.pushes {
            let waypoints = match scenario {
                Scenario::BoxPushing(_) => {
                    let box_pose = ep.world().box_pose();
                    random_push(&mut rng, &box_pose, args.approach_m).waypoints(&box_pose)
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

/// How one box moved under a push: translation (mm) and yaw change (degrees), and what the grip
/// felt while the end effector pushed (the grip spring's force in the table plane, which the
/// bubbles report as shear: its mean and peak, N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushResponse {
    pub translation_mm: [f64; 2],
    pub yaw_deg: f64,
    pub mean_force_n: f64,
    pub peak_force_n: f64,
}

/// The box's planar pose change over the first scripted push of episode `seed` (the same push
/// for every box: the initial pose and the push depend on the seed only), settled for 0.5 s
/// after it, and the grip force over the push itself (the waypoint from the push's start to its
/// end, every physics step). Sensors are simulated as in `collect` but nothing is written.
pub fn push_response(box_config: BoxConfig, seed: u64, support_friction: SupportFriction) -> PushResponse {
    let scenario = Scenario::BoxPushing(box_config);
    let mut cfg = EpisodeConfig::new(scenario, seed);
    cfg.world.support_friction = support_friction;
    cfg.camera_every = u64::MAX;
    cfg.ground_truth_every = u64::MAX;
    let mut ep = Episode::new(cfg);
    let mut rng = Rng::new(seed ^ 0x5eed);
    let mut sink = crate::sim_tools::Discard;
    wait(&mut ep, 24, &mut sink);
    let before = ep.world().box_pose();
    let waypoints = random_push(&mut rng, &before, PUSH_APPROACH_M).waypoints(&before);
    // Waypoints: above the start, the start, the push's end, above the end.
    run_waypoints(&mut ep, &waypoints[..2], 1200, &mut sink);
    let (mut sum, mut peak, mut n) = (0.0f64, 0.0f64, 0usize);
    drive_to(&mut ep, waypoints[2], 1200, &mut sink, |ep| {
        let f = ep.world().grip_force_ee();
        let planar = f.x.hypot(f.y) as f64;
        sum += planar;
        peak = peak.max(planar);
        n += 1;
    });
    run_waypoints(&mut ep, &waypoints[3..], 1200, &mut sink);
    wait(&mut ep, 120, &mut sink);
    let after = ep.world().box_pose();
    let d = after.translation.vector - before.translation.vector;
    let yaw = (before.rotation.inverse() * after.rotation).euler_angles().2 as f64;
    PushResponse { translation_mm: [d.x as f64 * 1e3, d.y as f64 * 1e3], yaw_deg: yaw.to_degrees(), mean_force_n: sum / n.max(1) as f64, peak_force_n: peak }
}

/// `robopack sim push-response`: each box under the same first push of `seeds` episodes; one
/// line per box with its mean response and how far it is from the first box's, push by push.
pub fn push_response_table(boxes: &[BoxConfig], seed: u64, seeds: usize, support_friction: SupportFriction) -> Result<String, CliError> {
    if boxes.is_empty() || seeds == 0 {
        return Err(CliError::Usage("nothing to run (--seeds 0 or no --boxes)".into()));
    }
    let mut by_box: Vec<Vec<PushResponse>> = Vec::new();
    for (i, b) in boxes.iter().enumerate() {
        let mut runs = Vec::with_capacity(seeds);
        for k in 0..seeds {
            progress(i * seeds + k, boxes.len() * seeds, b.name());
            runs.push(push_response(*b, seed + k as u64, support_friction));
        }
        by_box.push(runs);
    }
    progress(boxes.len() * seeds, boxes.len() * seeds, "done");
    let mean = |v: &mut dyn Iterator<Item = f64>| {
        let all: Vec<f64> = v.collect();
        all.iter().sum::<f64>() / all.len().max(1) as f64
    };
    let norm = |t: [f64; 2]| (t[0] * t[0] + t[1] * t[1]).sqrt();
    let mut out = format!(
        "first push of {seeds} episode(s) from seed {seed}, the same push for every box; support friction {support_friction:?}\n{:<8} {:>14} {:>12} {:>22} {:>18} {:>14} {:>14}\n",
        "box", "|move| (mm)", "|yaw| (deg)", format!("|move - {}| (mm)", boxes[0].name()), format!("|yaw - {}| (deg)", boxes[0].name()), "mean |F| (N)", "peak |F| (N)"
    );
    for (b, runs) in boxes.iter().zip(&by_box) {
        let reference = &by_box[0];
        out += &format!(
            "{:<8} {:>14.2} {:>12.2} {:>22.2} {:>18.2} {:>14.3} {:>14.3}\n",
            b.name(),
            mean(&mut runs.iter().map(|r| norm(r.translation_mm))),
            mean(&mut runs.iter().map(|r| r.yaw_deg.abs())),
            mean(&mut runs.iter().zip(reference).map(|(r, q)| norm([r.translation_mm[0] - q.translation_mm[0], r.translation_mm[1] - q.translation_mm[1]]))),
            mean(&mut runs.iter().zip(reference).map(|(r, q)| (r.yaw_deg - q.yaw_deg).abs())),
            mean(&mut runs.iter().map(|r| r.mean_force_n)),
            mean(&mut runs.iter().map(|r| r.peak_force_n)),
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centre_weight_turns_the_box_more_than_corner_weights_only_with_distributed_support() {
        // Episode 7002's first push: off-centre, so the box turns as it slides.
        let corners = push_response(BoxConfig::Box1, 7002, SupportFriction::Contact);
        let centre = push_response(BoxConfig::Box2, 7002, SupportFriction::Contact);
        assert!((corners.yaw_deg - centre.yaw_deg).abs() < 0.5, "corner contacts: {corners:?} vs {centre:?}");
        assert!(corners.yaw_deg.abs() > 2.0, "the push turns the box: {corners:?}");
        let corners = push_response(BoxConfig::Box1, 7002, SupportFriction::Distributed);
        let centre = push_response(BoxConfig::Box2, 7002, SupportFriction::Distributed);
        // Friction under the corners resists turning; under the centre it hardly does.
        assert!(centre.yaw_deg.abs() > 2.0 * corners.yaw_deg.abs() && (centre.yaw_deg - corners.yaw_deg).abs() > 5.0, "distributed: {corners:?} vs {centre:?}");
        assert_eq!(push_response(BoxConfig::Box2, 7002, SupportFriction::Distributed), centre, "deterministic");
        // The grip feels the 320 g box's friction against the 120 g one's: 0.375 x 9.81 x
        // 0.32 = 1.18 N against 0.44 N (more while the box turns).
        let light = push_response(BoxConfig::Box3, 7002, SupportFriction::Distributed);
        assert!(corners.peak_force_n > 1.0 && light.peak_force_n < 0.8 && corners.mean_force_n > 1.5 * light.mean_force_n, "{corners:?} vs {light:?}");
    }

    #[test]
    fn the_run_up_sets_where_a_push_starts_and_bad_values_name_the_flag() {
        let pose = nalgebra::Isometry3::translation(0.5, 0.0, 0.019);
        let push = |approach_m| Push { angle_rad: 0.0, contact_offset_m: 0.0, length_m: 0.04, approach_m };
        // Along +x the rod's axis starts the run-up plus its radius before the face at x = 0.41,
        // and ends the push length past contact.
        for approach in [PUSH_APPROACH_M, 0.005] {
            let w = push(approach).waypoints(&pose);
            let start = w[1].position.x;
            assert!((0.41 - sim::scene::ROD_RADIUS_M - approach - start).abs() < 1e-6, "{approach}: start {start}");
            assert!((w[2].position.x - start - approach - 0.04).abs() < 1e-6);
        }
        assert_eq!(check_approach(0.005).unwrap(), 0.005);
        for bad in [-0.01, 0.2, f32::NAN] {
            match check_approach(bad) {
                Err(CliError::Usage(m)) => assert!(m.contains("--approach-m"), "{m}"),
                _ => panic!("{bad} accepted"),
            }
        }
    }

    #[test]
    fn a_cells_load_is_the_shell_share_plus_the_weights_standing_on_it() {
        let loads = sim::world::support_loads(BoxConfig::Box2);
        let total: f32 = loads.iter().map(|l| l.1).sum();
        assert!((total - BoxConfig::Box2.total_mass_kg()).abs() < 1e-5, "{total}");
        // 6 x 3 cells, x fastest: the box's centre lies on the line between columns 2 and 3 of
        // the middle row, so the 200 g weight's footprint splits evenly between cells 8 and 9.
        let shell = sim::scene::BOX_SHELL_MASS_KG / 18.0;
        let heavy: Vec<usize> = (0..18).filter(|&i| loads[i].1 > shell + 1e-6).collect();
        assert_eq!(heavy, vec![8, 9], "{loads:?}");
        assert!((loads[8].1 - shell - 0.1).abs() < 1e-5 && (loads[9].1 - shell - 0.1).abs() < 1e-5);
        let corners = sim::world::support_loads(BoxConfig::Box1);
        let heavy: Vec<usize> = (0..18).filter(|&i| corners[i].1 > shell + 1e-6).collect();
        assert_eq!(heavy, vec![0, 17], "opposite corners: {corners:?}");
    }
}
