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
use sim::world::{GripConfig, SupportFriction};

use crate::mlp_probe::MlpProbe;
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

/// The largest angle of a random push off its face's normal (25 degrees).
const PUSH_ANGLE_OFF_NORMAL_RAD: f32 = 0.44;
/// The largest offset of a random push's contact from the face's centre line.
const PUSH_CONTACT_OFFSET_M: f32 = 0.04;
/// The range of a random push's length past contact.
const PUSH_LENGTH_M: (f32, f32) = (0.02, 0.06);

/// One push aimed at a face of the box: a face chosen at random, a push direction within 25
/// degrees of its normal, a contact point within 4 cm of the face's centre line, 2 to 6 cm long,
/// starting `approach_m` before the face.
fn random_push(rng: &mut Rng, box_pose: &nalgebra::Isometry3<f32>, approach_m: f32) -> Push {
    let yaw = box_pose.rotation.euler_angles().2;
    let face = (rng.next_u64() % 4) as f32 * std::f32::consts::FRAC_PI_2;
    Push {
        angle_rad: yaw + face + rng.range(-PUSH_ANGLE_OFF_NORMAL_RAD, PUSH_ANGLE_OFF_NORMAL_RAD),
        contact_offset_m: rng.range(-PUSH_CONTACT_OFFSET_M, PUSH_CONTACT_OFFSET_M),
        length_m: rng.range(PUSH_LENGTH_M.0, PUSH_LENGTH_M.1),
        approach_m,
    }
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
#[derive(Debug, Clone, PartialEq)]
pub struct PushResponse {
    pub translation_mm: [f64; 2],
    pub yaw_deg: f64,
    pub mean_force_n: f64,
    pub peak_force_n: f64,
    /// What a perfect touch sensor reads of the push: [`touch_features`] of the grip's deflection
    /// over it (the bubbles' flow is rendered from the rod's motion in the grip, so the rendered
    /// readings hold nothing beyond that motion).
    pub touch: Vec<f64>,
    /// The push itself, each over its range: the contact offset from the box's centre line (in
    /// [-1, 1] for +-4 cm), the push direction's angle off the face normal (in [-1, 1] for
    /// +-0.44 rad), the face (-1 for the box's short faces at +-x, 1 for its long ones at +-y)
    /// and the push's length past contact (in [-1, 1] for 2 to 6 cm).
    pub geometry: [f64; 4],
}

impl PushResponse {
    /// How far the box moved over the push, in the table plane (mm).
    pub fn moved_mm(&self) -> f64 {
        self.translation_mm[0].hypot(self.translation_mm[1])
    }
}

/// The simulated world's settings `robopack sim push-response` may change.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushWorld {
    pub support_friction: SupportFriction,
    pub grip: GripConfig,
}

impl Default for PushWorld {
    fn default() -> Self {
        PushWorld { support_friction: SupportFriction::Distributed, grip: GripConfig::default() }
    }
}

/// The box's planar pose change over the first scripted push of episode `seed` (the same push
/// for every box: the initial pose and the push depend on the seed only), settled for 0.5 s
/// after it, and the grip force over the push itself (the waypoint from the push's start to its
/// end, every physics step). Sensors are simulated as in `collect` but nothing is written.
pub fn push_response(box_config: BoxConfig, seed: u64, world: PushWorld) -> PushResponse {
    let scenario = Scenario::BoxPushing(box_config);
    let mut cfg = EpisodeConfig::new(scenario, seed);
    cfg.world.support_friction = world.support_friction;
    cfg.world.grip = world.grip;
    cfg.camera_every = u64::MAX;
    cfg.ground_truth_every = u64::MAX;
    let mut ep = Episode::new(cfg);
    let mut rng = Rng::new(seed ^ 0x5eed);
    let mut sink = crate::sim_tools::Discard;
    wait(&mut ep, 24, &mut sink);
    let before = ep.world().box_pose();
    let push = random_push(&mut rng, &before, PUSH_APPROACH_M);
    let waypoints = push.waypoints(&before);
    // Waypoints: above the start, the start, the push's end, above the end.
    run_waypoints(&mut ep, &waypoints[..2], 1200, &mut sink);
    let (mut sum, mut peak, mut n) = (0.0f64, 0.0f64, 0usize);
    let mut deflections: Vec<[f64; 6]> = Vec::new();
    drive_to(&mut ep, waypoints[2], 1200, &mut sink, |ep| {
        let f = ep.world().grip_force_ee();
        let planar = f.x.hypot(f.y) as f64;
        sum += planar;
        peak = peak.max(planar);
        n += 1;
        let d = ep.world().grip_deflection();
        let (t, r) = (d.translation.vector, d.rotation.scaled_axis());
        deflections.push([t.x, t.y, t.z, r.x, r.y, r.z].map(|v| v as f64));
    });
    run_waypoints(&mut ep, &waypoints[3..], 1200, &mut sink);
    wait(&mut ep, 120, &mut sink);
    let after = ep.world().box_pose();
    let d = after.translation.vector - before.translation.vector;
    let yaw = (before.rotation.inverse() * after.rotation).euler_angles().2 as f64;
    // The push's angle off the normal of the face it aims at (faces are a quarter turn apart).
    let quarter = std::f32::consts::FRAC_PI_2;
    let from_x = push.angle_rad - before.rotation.euler_angles().2;
    let off = (from_x + quarter / 2.0).rem_euclid(quarter) - quarter / 2.0;
    let long_face = ((from_x - off) / quarter).round().rem_euclid(2.0) == 1.0;
    PushResponse {
        translation_mm: [d.x as f64 * 1e3, d.y as f64 * 1e3],
        yaw_deg: yaw.to_degrees(),
        mean_force_n: sum / n.max(1) as f64,
        peak_force_n: peak,
        touch: touch_features(&deflections),
        geometry: [
            (push.contact_offset_m / PUSH_CONTACT_OFFSET_M) as f64,
            (off / PUSH_ANGLE_OFF_NORMAL_RAD) as f64,
            if long_face { 1.0 } else { -1.0 },
            ((push.length_m - PUSH_LENGTH_M.0) / (PUSH_LENGTH_M.1 - PUSH_LENGTH_M.0) * 2.0 - 1.0) as f64,
        ],
    }
}

/// Statistics of the grip's deflection over a push (end-effector frame, which the push
/// direction sets: translation x, y, z in metres, rotation as a scaled axis x, y, z in
/// radians): for each component, and for the planar translation's and the rotation's norms, the
/// mean, the mean magnitude and the peak magnitude (24 values).
pub fn touch_features(deflections: &[[f64; 6]]) -> Vec<f64> {
    let n = deflections.len().max(1) as f64;
    let mut series: Vec<Vec<f64>> = (0..6).map(|k| deflections.iter().map(|d| d[k]).collect()).collect();
    series.push(deflections.iter().map(|d| d[0].hypot(d[1])).collect());
    series.push(deflections.iter().map(|d| (d[3] * d[3] + d[4] * d[4] + d[5] * d[5]).sqrt()).collect());
    series
        .iter()
        .flat_map(|s| {
            let mean = s.iter().sum::<f64>() / n;
            let mean_abs = s.iter().map(|v| v.abs()).sum::<f64>() / n;
            let peak = s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            [mean, mean_abs, peak]
        })
        .collect()
}

/// How well a perfect touch sensor tells the boxes apart over one push, each as the
/// cross-validated accuracy and its label-shuffled mean and 95th percentile. The `k`-th push of
/// every box is the same push (the same seed), and the folds keep those together: a classifier
/// must not meet, in testing, a push it was trained on with another box (on features that hardly
/// depend on the box, that scores below chance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchProbe {
    /// Linear ([`crate::eval_latents::cv_accuracy`]) on [`touch_features`].
    pub touch: [f64; 3],
    /// Linear on the touch features times a quadratic in the push's contact offset and angle
    /// (1, offset, angle, their squares and product), and those terms.
    pub given_push: [f64; 3],
    /// Nonlinear ([`MlpProbe`]) on the touch features and the push's geometry together: whether
    /// the touch tells the boxes apart once the classifier knows where and how the box was pushed
    /// (the estimator does: it sees the particles and the actions). The fourth value is the same
    /// probe on the geometry alone, the control (the same pushes for every box: chance).
    pub mlp: [f64; 4],
    /// As `mlp`, on the pushes that moved the box at least [`MOVED_MM`] (a graze feels alike
    /// whatever the box), and how many those were.
    pub mlp_moved: [f64; 4],
    pub moved: usize,
}

/// Ridge of the linear probe's pooled covariance, on standardised features: `eval-latents`' on
/// the 24 touch features, more on the 149 of the probe given the push.
const TOUCH_PROBE_RIDGE: [f64; 2] = [1.0, 10.0];
/// Label shuffles behind the linear probes' chance level, and the (slower) MLP's.
const TOUCH_PROBE_SHUFFLES: usize = 40;
const MLP_PROBE_SHUFFLES: usize = 10;
/// A push that moved the box less than this grazed it.
pub const MOVED_MM: f64 = 5.0;

/// [`TouchProbe`] of the pushes `by_box[b]` of each box `b` (`by_box[b][k]` the same push for
/// every `b`).
pub fn touch_probe(by_box: &[Vec<PushResponse>], seed: u64) -> TouchProbe {
    let classes = by_box.len();
    let rows: Vec<(usize, usize, &PushResponse)> = by_box.iter().enumerate().flat_map(|(b, runs)| runs.iter().enumerate().map(move |(k, r)| (b, k, r))).collect();
    let y: Vec<usize> = rows.iter().map(|r| r.0).collect();
    let folds: Vec<usize> = rows.iter().map(|r| r.1 % 5).collect();
    let plain: Vec<Vec<f64>> = rows.iter().map(|r| r.2.touch.clone()).collect();
    let given: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let [a, b, ..] = r.2.geometry;
            let basis = [1.0, a, b, a * a, b * b, a * b];
            r.2.touch.iter().flat_map(|t| basis.map(|g| t * g)).chain(basis[1..].iter().copied()).collect()
        })
        .collect();
    let linear = |x: &[Vec<f64>], ridge: f64| {
        let acc = crate::eval_latents::cv_accuracy(x, &y, classes, &folds, ridge);
        let (mean, p95) = crate::eval_latents::shuffled_chance_of(&y, TOUCH_PROBE_SHUFFLES, seed, |perm| crate::eval_latents::cv_accuracy(x, perm, classes, &folds, ridge));
        [acc, mean, p95]
    };
    let mlp = MlpProbe::default();
    let nonlinear = |keep: &dyn Fn(&PushResponse) -> bool| {
        let kept: Vec<&(usize, usize, &PushResponse)> = rows.iter().filter(|r| keep(r.2)).collect();
        let y: Vec<usize> = kept.iter().map(|r| r.0).collect();
        let folds: Vec<usize> = kept.iter().map(|r| r.1 % 5).collect();
        let both: Vec<Vec<f64>> = kept.iter().map(|r| r.2.touch.iter().chain(&r.2.geometry).copied().collect()).collect();
        let push: Vec<Vec<f64>> = kept.iter().map(|r| r.2.geometry.to_vec()).collect();
        let acc = mlp.cv_accuracy(&both, &y, classes, &folds, seed);
        let (mean, p95) = crate::eval_latents::shuffled_chance_of(&y, MLP_PROBE_SHUFFLES, seed, |perm| mlp.cv_accuracy(&both, perm, classes, &folds, seed));
        ([acc, mean, p95, mlp.cv_accuracy(&push, &y, classes, &folds, seed)], kept.len())
    };
    let (all, _) = nonlinear(&|_| true);
    let (moved_probe, moved) = nonlinear(&|r| r.moved_mm() >= MOVED_MM);
    TouchProbe { touch: linear(&plain, TOUCH_PROBE_RIDGE[0]), given_push: linear(&given, TOUCH_PROBE_RIDGE[1]), mlp: all, mlp_moved: moved_probe, moved }
}

/// `robopack sim push-response`: each box under the same first push of `seeds` episodes; one
/// line per box with its mean response and how far it is from the first box's, push by push.
pub fn push_response_table(boxes: &[BoxConfig], seed: u64, seeds: usize, world: PushWorld) -> Result<String, CliError> {
    if boxes.is_empty() || seeds == 0 {
        return Err(CliError::Usage("nothing to run (--seeds 0 or no --boxes)".into()));
    }
    let mut by_box: Vec<Vec<PushResponse>> = Vec::new();
    for (i, b) in boxes.iter().enumerate() {
        let mut runs = Vec::with_capacity(seeds);
        for k in 0..seeds {
            progress(i * seeds + k, boxes.len() * seeds, b.name());
            runs.push(push_response(*b, seed + k as u64, world));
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
        "first push of {seeds} episode(s) from seed {seed}, the same push for every box; support friction {:?}, grip {} N/m and {} N m/rad\n{:<8} {:>14} {:>12} {:>22} {:>18} {:>14} {:>14}\n",
        world.support_friction,
        world.grip.linear_stiffness_n_m,
        world.grip.angular_stiffness_nm_rad,
        "box",
        "|move| (mm)", "|yaw| (deg)", format!("|move - {}| (mm)", boxes[0].name()), format!("|yaw - {}| (deg)", boxes[0].name()), "mean |F| (N)", "peak |F| (N)"
    );
    for (b, runs) in boxes.iter().zip(&by_box) {
        let reference = &by_box[0];
        out += &format!(
            "{:<8} {:>14.2} {:>12.2} {:>22.2} {:>18.2} {:>14.3} {:>14.3}\n",
            b.name(),
            mean(&mut runs.iter().map(|r| r.moved_mm())),
            mean(&mut runs.iter().map(|r| r.yaw_deg.abs())),
            mean(&mut runs.iter().zip(reference).map(|(r, q)| norm([r.translation_mm[0] - q.translation_mm[0], r.translation_mm[1] - q.translation_mm[1]]))),
            mean(&mut runs.iter().zip(reference).map(|(r, q)| (r.yaw_deg - q.yaw_deg).abs())),
            mean(&mut runs.iter().map(|r| r.mean_force_n)),
            mean(&mut runs.iter().map(|r| r.peak_force_n)),
        );
    }
    if boxes.len() > 1 && seeds >= 5 {
        eprintln!("[push-response] fitting the perfect-touch probes");
        let p = touch_probe(&by_box, seed);
        let chance = 1.0 / boxes.len() as f64;
        let total = boxes.len() * seeds;
        out += &format!(
            "perfect-touch probe (classifier of the box on the grip's 6-DoF deflection over one push, 5-fold, each push's boxes in one fold; chance {chance:.3}):\n\
             \x20 linear, touch alone               {:.3} (labels shuffled: mean {:.3}, p95 {:.3})\n\
             \x20 linear, touch given the push      {:.3} (labels shuffled: mean {:.3}, p95 {:.3})\n\
             \x20 MLP, touch and the push           {:.3} (labels shuffled: mean {:.3}, p95 {:.3}; the push alone {:.3})\n\
             \x20 MLP, pushes that moved the box    {:.3} (labels shuffled: mean {:.3}, p95 {:.3}; the push alone {:.3}; {} of {total} pushes moved it >= {MOVED_MM} mm)\n",
            p.touch[0], p.touch[1], p.touch[2], p.given_push[0], p.given_push[1], p.given_push[2],
            p.mlp[0], p.mlp[1], p.mlp[2], p.mlp[3], p.mlp_moved[0], p.mlp_moved[1], p.mlp_moved[2], p.mlp_moved[3], p.moved
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centre_weight_turns_the_box_more_than_corner_weights_only_with_distributed_support() {
        let with = |support_friction| PushWorld { support_friction, ..Default::default() };
        // Episode 7002's first push: off-centre, so the box turns as it slides.
        let corners = push_response(BoxConfig::Box1, 7002, with(SupportFriction::Contact));
        let centre = push_response(BoxConfig::Box2, 7002, with(SupportFriction::Contact));
        assert!((corners.yaw_deg - centre.yaw_deg).abs() < 0.5, "corner contacts: {corners:?} vs {centre:?}");
        assert!(corners.yaw_deg.abs() > 2.0, "the push turns the box: {corners:?}");
        let corners = push_response(BoxConfig::Box1, 7002, with(SupportFriction::Distributed));
        let centre = push_response(BoxConfig::Box2, 7002, with(SupportFriction::Distributed));
        // Friction under the corners resists turning; under the centre it hardly does.
        assert!(centre.yaw_deg.abs() > 2.0 * corners.yaw_deg.abs() && (centre.yaw_deg - corners.yaw_deg).abs() > 5.0, "distributed: {corners:?} vs {centre:?}");
        assert_eq!(push_response(BoxConfig::Box2, 7002, with(SupportFriction::Distributed)), centre, "deterministic");
        // The grip feels the 320 g box's friction against the 120 g one's: 0.375 x 9.81 x
        // 0.32 = 1.18 N against 0.44 N (more while the box turns).
        let light = push_response(BoxConfig::Box3, 7002, with(SupportFriction::Distributed));
        assert!(corners.peak_force_n > 1.0 && light.peak_force_n < 0.8 && corners.mean_force_n > 1.5 * light.mean_force_n, "{corners:?} vs {light:?}");
    }

    #[test]
    fn touch_features_are_each_components_mean_mean_magnitude_and_peak() {
        // Two steps: pushed 2 mm along x and back to -1 mm, turned 0.03 rad about z then none.
        let f = touch_features(&[[0.002, 0.0, 0.0, 0.0, 0.0, 0.03], [-0.001, 0.0, 0.0, 0.0, 0.0, 0.0]]);
        assert_eq!(f.len(), 24);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(f[0], 0.0005) && close(f[1], 0.0015) && close(f[2], 0.002), "x: {:?}", &f[0..3]);
        assert!(f[3..15].iter().all(|v| *v == 0.0), "y, z, rotation x, y: {:?}", &f[3..15]);
        assert!(close(f[15], 0.015) && close(f[16], 0.015) && close(f[17], 0.03), "rotation z: {:?}", &f[15..18]);
        assert!(close(f[18], 0.0015) && close(f[20], 0.002), "planar norm: {:?}", &f[18..21]);
        assert!(close(f[21], 0.015) && close(f[23], 0.03), "rotation norm: {:?}", &f[21..24]);
        assert!(touch_features(&[]).iter().all(|v| *v == 0.0), "no step, no reading");
    }

    #[test]
    fn a_perfect_touch_sensor_tells_the_light_box_from_a_weighted_one() {
        // Box 3 (120 g) against box 2 (320 g) over the same pushes: the grip feels the friction
        // of 0.2 kg more (see the test above). Some random pushes graze the box and move it
        // nowhere, and feel alike whatever the box: the first 12 that move box 2 are kept.
        let world = PushWorld::default();
        let pairs: Vec<(PushResponse, PushResponse)> = (7000..7030)
            .map(|seed| (push_response(BoxConfig::Box2, seed, world), seed))
            .filter(|(heavy, _)| heavy.moved_mm() > 2.0)
            .take(12)
            .map(|(heavy, seed)| (heavy, push_response(BoxConfig::Box3, seed, world)))
            .collect();
        assert_eq!(pairs.len(), 12);
        let by_box: Vec<Vec<PushResponse>> = vec![pairs.iter().map(|p| p.0.clone()).collect(), pairs.iter().map(|p| p.1.clone()).collect()];
        assert!(by_box.iter().flatten().all(|r| r.touch.len() == 24 && r.geometry.iter().all(|g| g.abs() <= 1.0)), "{:?}", by_box[0][0]);
        let p = touch_probe(&by_box, 7000);
        // Chance is 0.5; with 24 pushes the shuffled labels' 95th percentile is near 0.75.
        assert!(p.touch[0] >= 0.9 && p.touch[0] > p.touch[2], "{p:?}");
        assert!(p.touch[1] < 0.65, "shuffled labels are near chance: {p:?}");
        assert_eq!(touch_probe(&by_box, 7000), p, "deterministic");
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
