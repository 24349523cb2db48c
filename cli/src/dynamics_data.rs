//! Episodes for the dynamics from recorded bags: each particle observation is a step, paired
//! with the tactile frame of the nearest stamp. Tactile frames are made by the tactile_encoder
//! node's core over the bag's bubble topics (the same code the node runs), so training sees
//! exactly what the node would publish.

use std::path::{Path, PathBuf};

use msgs::sensor_msgs::PointCloud2;
use msgs::{cdr, topics};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use robopack_model::data::{EpisodeData, HeldStep, StepData};
use robopack_model::dynamics::SceneLayout;
use robopack_model::tactile_ae::TactileEncoder;
use rosbag2::Bag;
use sim::scene::HeldObject;
use tactile_encoder::config::TactileEncoderConfig;
use tactile_encoder::core::{CoreConfig, EncoderCore, TactileFrame};

use crate::CliError;

/// Where the object particles come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParticleSource {
    /// `/robopack/particles`, what the point tracker publishes (and `robopack track` writes).
    Tracked,
    /// `/sim/particles`, the simulator's ground truth.
    GroundTruth,
}

impl ParticleSource {
    pub fn topic(&self) -> &'static str {
        match self {
            ParticleSource::Tracked => "/robopack/particles",
            ParticleSource::GroundTruth => "/sim/particles",
        }
    }
}

/// The push-phase selection in words (see `EpisodeData::push_phase`), for messages and tables.
pub fn push_band_text(band_m: f32) -> String {
    format!("tools within {:.0} mm of their lowest height in the episode", band_m * 1000.0)
}

/// `--push-band-m`: a positive height in metres.
pub fn check_push_band(band_m: f32) -> Result<f32, CliError> {
    if band_m.is_finite() && band_m > 0.0 {
        Ok(band_m)
    } else {
        Err(CliError::Usage(format!("--push-band-m must be a positive height in metres, got {band_m}")))
    }
}

/// A step is paired with a tactile frame at most this far from its stamp.
const PAIR_NS: i64 = 20_000_000;

/// Every bag directory at or below each path, sorted.
pub fn find_bags(paths: &[PathBuf]) -> Vec<PathBuf> {
    fn walk(path: &Path, out: &mut Vec<PathBuf>) {
        if path.join("metadata.yaml").is_file() {
            out.push(path.to_path_buf());
            return;
        }
        if let Ok(entries) = std::fs::read_dir(path) {
            let mut dirs: Vec<PathBuf> = entries.flatten().map(|e| e.path()).filter(|p| p.is_dir()).collect();
            dirs.sort();
            for d in dirs {
                walk(&d, out);
            }
        }
    }
    let mut out = Vec::new();
    for p in paths {
        walk(p, &mut out);
    }
    out
}

/// The tactile frames of a bag, in stamp order.
fn tactile_frames(msgs: &[rosbag2::RawMessage], encoder: TactileEncoder, bag: &Path) -> Result<Vec<TactileFrame>, CliError> {
    let err = |e: String| CliError::Usage(format!("{}: {e}", bag.display()));
    let mut core = EncoderCore::new(CoreConfig::from_params(&TactileEncoderConfig::default()), encoder);
    let mut frames = Vec::new();
    for m in msgs {
        let bubble = |suffix: &str| topics::BUBBLES.iter().copied().find(|b| m.topic == format!("/bubble_{b}/{suffix}"));
        let out = if let Some(b) = bubble("depth/image_rect_raw") {
            core.on_depth(b, cdr::decode(&m.data).map_err(|e| err(e.to_string()))?)
        } else if let Some(b) = bubble("flow") {
            core.on_flow(b, cdr::decode(&m.data).map_err(|e| err(e.to_string()))?)
        } else if let Some(b) = bubble("depth/camera_info") {
            core.on_camera_info(b, &cdr::decode(&m.data).map_err(|e| err(e.to_string()))?).map(|_| Vec::new())
        } else if m.topic == topics::TF_STATIC.name.as_ref() {
            core.on_tf_static(&cdr::decode(&m.data).map_err(|e| err(e.to_string()))?).map(|_| Vec::new())
        } else if m.topic == topics::CURRENT_POSE.name.as_ref() {
            core.on_pose(&cdr::decode(&m.data).map_err(|e| err(e.to_string()))?, &m.topic)
        } else {
            continue;
        };
        frames.extend(out.map_err(|e| err(e.to_string()))?);
    }
    Ok(frames)
}

/// A bag's bubble force readings (`/bubble_N/force`: `[fx, fy, 0, 0, 0, 0, max_flow]`), as
/// time-sorted `(stamp ns, [fx, fy, max_flow])` per bubble. They are not an input of the models:
/// this is for model-free probes.
pub struct ForceReadings(Vec<Vec<(i64, [f32; 3])>>);

impl ForceReadings {
    /// From a bag's messages; `None` where a bubble has no force messages.
    fn of(msgs: &[rosbag2::RawMessage], bag: &Path) -> Result<Option<ForceReadings>, CliError> {
        let err = |e: String| CliError::Usage(format!("{}: {e}", bag.display()));
        let mut per_bubble = Vec::new();
        for b in topics::BUBBLES {
            let topic = topics::bubble_force(b).name.to_string();
            let mut readings: Vec<(i64, [f32; 3])> = Vec::new();
            for m in msgs.iter().filter(|m| m.topic == topic) {
                let f: msgs::std_msgs::Float32MultiArray = cdr::decode(&m.data).map_err(|e| err(format!("{topic}: {e}")))?;
                match f.data.as_slice() {
                    [fx, fy, _, _, _, _, flow, ..] => readings.push((m.log_time_ns as i64, [*fx, *fy, *flow])),
                    d => return Err(err(format!("{topic}: {} numbers, 7 expected ([fx, fy, 0, 0, 0, 0, max_flow])", d.len()))),
                }
            }
            if readings.is_empty() {
                return Ok(None);
            }
            readings.sort_by_key(|r| r.0);
            per_bubble.push(readings);
        }
        Ok(Some(ForceReadings(per_bubble)))
    }

    /// Each bubble's reading nearest each of `stamps` (ns), per step and bubble.
    pub fn at(&self, stamps: &[i64]) -> Vec<Vec<[f32; 3]>> {
        stamps.iter().map(|&t| self.0.iter().map(|r| nearest(r, t).map_or([0.0; 3], |k| r[k].1)).collect()).collect()
    }
}

/// The held object of a task, for `--held-object-particles`.
pub fn held_object_of(task: &str) -> Result<HeldObject, CliError> {
    match task {
        "box_pushing" => Ok(sim::scene::ROD),
        "dense_packing" => Ok(sim::scene::PACKING_HELD),
        other => Err(CliError::Usage(format!("--task must be box_pushing or dense_packing, got '{other}'"))),
    }
}

fn isometry(t: &msgs::geometry_msgs::Vector3, q: &msgs::geometry_msgs::Quaternion) -> Isometry3<f32> {
    let rotation = UnitQuaternion::new_normalize(Quaternion::new(q.w as f32, q.x as f32, q.y as f32, q.z as f32));
    Isometry3::from_parts(Translation3::new(t.x as f32, t.y as f32, t.z as f32), rotation)
}

/// Time-sorted poses `(stamp ns, pose)`.
struct PoseTrack(Vec<(i64, Isometry3<f32>)>);

impl PoseTrack {
    /// The end effector's poses (`/franka_robot_state_broadcaster/current_pose`) and the held
    /// object's (the `held_object` transform of `/sim/object_poses`, the simulator's ground truth).
    fn of(msgs: &[rosbag2::RawMessage], bag: &Path) -> Result<(PoseTrack, PoseTrack), CliError> {
        let err = |topic: &str, e: String| CliError::Usage(format!("{}: {topic}: {e}", bag.display()));
        let (ee_topic, held_topic) = (topics::CURRENT_POSE.name.to_string(), topics::SIM_OBJECT_POSES.name.to_string());
        let (mut ee, mut held) = (Vec::new(), Vec::new());
        for m in msgs {
            if m.topic == ee_topic {
                let p: msgs::geometry_msgs::PoseStamped = cdr::decode(&m.data).map_err(|e| err(&ee_topic, e.to_string()))?;
                let t = msgs::geometry_msgs::Vector3 { x: p.pose.position.x, y: p.pose.position.y, z: p.pose.position.z };
                ee.push((p.header.stamp.as_nanos(), isometry(&t, &p.pose.orientation)));
            } else if m.topic == held_topic {
                let tf: msgs::tf2_msgs::TFMessage = cdr::decode(&m.data).map_err(|e| err(&held_topic, e.to_string()))?;
                if let Some(h) = tf.transforms.iter().find(|t| t.child_frame_id == "held_object") {
                    held.push((h.header.stamp.as_nanos(), isometry(&h.transform.translation, &h.transform.rotation)));
                }
            }
        }
        if ee.is_empty() {
            return Err(err(&ee_topic, "no end-effector pose; --held-object-particles needs it".into()));
        }
        if held.is_empty() {
            return Err(err(&held_topic, "no held_object transform; --held-object-particles needs the simulator's ground truth".into()));
        }
        ee.sort_by_key(|p| p.0);
        held.sort_by_key(|p| p.0);
        Ok((PoseTrack(ee), PoseTrack(held)))
    }

    /// The pose nearest `t`, if one is within [`PAIR_NS`].
    fn near(&self, t: i64) -> Option<Isometry3<f32>> {
        nearest(&self.0, t).map(|k| self.0[k]).filter(|p| (p.0 - t).abs() <= PAIR_NS).map(|p| p.1)
    }
}

/// The held object at a step: its particles in the base frame (the tool's points) and a
/// [`HeldStep`] (its particles in the end-effector frame and the end effector's pose).
fn held_at(ee: &Isometry3<f32>, held: &Isometry3<f32>, local: &[[f32; 3]; 20]) -> (Vec<[f32; 3]>, HeldStep) {
    let in_ee = ee.inverse() * held;
    let base: Vec<[f32; 3]> = local.iter().map(|p| (held * Point3::from(*p)).coords.into()).collect();
    let r = ee.rotation.to_rotation_matrix();
    let step = HeldStep {
        ee_rotation: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
        ee_position: ee.translation.vector.into(),
        in_ee: local.iter().map(|p| (in_ee * Point3::from(*p)).coords.into()).collect(),
    };
    (base, step)
}

/// The index of the entry of time-sorted `(stamp ns, value)` nearest `t`, if any.
fn nearest<T>(sorted: &[(i64, T)], t: i64) -> Option<usize> {
    let i = sorted.partition_point(|r| r.0 < t);
    [i.checked_sub(1), (i < sorted.len()).then_some(i)].into_iter().flatten().min_by_key(|&k| (sorted[k].0 - t).abs())
}

/// The scenario label from `/sim/scenario` (`scenario: box_1`), or the bag's name.
fn scenario_of(msgs: &[rosbag2::RawMessage], bag: &Path) -> String {
    msgs.iter()
        .find(|m| m.topic == "/sim/scenario")
        .and_then(|m| cdr::decode::<msgs::std_msgs::String>(&m.data).ok())
        .and_then(|s| s.data.lines().find_map(|l| l.strip_prefix("scenario: ").map(|v| v.trim().to_string())))
        .unwrap_or_else(|| bag.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default())
}

/// A bag's messages.
fn read_bag(bag: &Path) -> Result<Vec<rosbag2::RawMessage>, CliError> {
    Bag::open(bag).and_then(|b| b.messages()).map_err(|e| CliError::Usage(format!("{}: {e}", bag.display())))
}

/// One bag as an episode; with `held`, the held object is the scene's last tool (see
/// [`StepData::held`]).
pub fn load_episode(bag: &Path, tactile_checkpoint: &Path, source: ParticleSource, held: Option<HeldObject>) -> Result<EpisodeData, CliError> {
    episode_of(&read_bag(bag)?, bag, tactile_checkpoint, source, held)
}

/// One bag as an episode and its force readings, from one read of the bag.
pub fn load_episode_and_forces(bag: &Path, tactile_checkpoint: &Path, source: ParticleSource, held: Option<HeldObject>) -> Result<(EpisodeData, Option<ForceReadings>), CliError> {
    let msgs = read_bag(bag)?;
    Ok((episode_of(&msgs, bag, tactile_checkpoint, source, held)?, ForceReadings::of(&msgs, bag)?))
}

/// The episode in a bag's messages.
fn episode_of(msgs: &[rosbag2::RawMessage], bag: &Path, tactile_checkpoint: &Path, source: ParticleSource, held: Option<HeldObject>) -> Result<EpisodeData, CliError> {
    let err = |e: String| CliError::Usage(format!("{}: {e}", bag.display()));
    let encoder = TactileEncoder::load(tactile_checkpoint, tch::Device::Cpu).map_err(|e| err(format!("tactile checkpoint: {e}")))?;
    let tactile = tactile_frames(msgs, encoder, bag)?;
    let poses = held.map(|h| PoseTrack::of(msgs, bag).map(|p| (p, h.particles()))).transpose()?;
    let mut steps = Vec::new();
    let mut layout: Option<SceneLayout> = None;
    for m in msgs.iter().filter(|m| m.topic == source.topic()) {
        let cloud: PointCloud2 = cdr::decode(&m.data).map_err(|e| err(e.to_string()))?;
        let xyz = cloud.read_xyz().map_err(|e| err(format!("{}: {e}", source.topic())))?;
        let object = cloud.read_column::<u32>("object").map_err(|e| err(format!("{}: {e}", source.topic())))?;
        let objects = object.iter().copied().max().unwrap_or(0) as i64;
        if objects == 0 || xyz.len() as i64 != objects * 20 {
            return Err(err(format!("{}: {} points for {objects} objects; 20 per object expected", source.topic(), xyz.len())));
        }
        let t = cloud.header.stamp.as_nanos();
        let Some(frame) = tactile.iter().min_by_key(|f| (f.stamp.as_nanos() - t).abs()) else { continue };
        if (frame.stamp.as_nanos() - t).abs() > PAIR_NS || frame.points.len() != 40 {
            continue;
        }
        // The held object, where asked for: its particles as the last tool, no tactile code.
        let held_step = match &poses {
            Some(((ee, rod), local)) => match (ee.near(t), rod.near(t)) {
                (Some(e), Some(r)) => Some(held_at(&e, &r, local)),
                _ => continue,
            },
            None => None,
        };
        let this = SceneLayout { objects, tools: 2 + held_step.is_some() as i64, points: 20 };
        if *layout.get_or_insert(this) != this {
            return Err(err(format!("the number of objects changes within the episode ({objects} at {t} ns)")));
        }
        let mut tools: Vec<[f32; 3]> = frame.points.iter().map(|p| p.position).collect();
        let mut codes: Vec<[f32; 5]> = frame.points.iter().map(|p| std::array::from_fn(|k| p.code.get(k).copied().unwrap_or(0.0))).collect();
        let held = held_step.map(|(points, step)| {
            tools.extend(points);
            codes.extend([[0.0; 5]; 20]);
            step
        });
        steps.push(StepData { stamp_ns: t, objects: xyz, tools, codes, held });
    }
    let Some(layout) = layout else {
        return Err(err(format!("no {} message paired with a two-bubble tactile frame", source.topic())));
    };
    let name = bag.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let ep = EpisodeData { name, scenario: scenario_of(msgs, bag), layout, steps };
    ep.validate().map_err(|e| err(e.to_string()))?;
    Ok(ep)
}

/// Every bag under `paths` as an episode, with a progress line.
pub fn load_episodes(paths: &[PathBuf], tactile_checkpoint: &Path, source: ParticleSource, held: Option<HeldObject>, what: &str) -> Result<Vec<EpisodeData>, CliError> {
    load_each(paths, what, |b| load_episode(b, tactile_checkpoint, source, held))
}

/// [`load_episodes`] with each bag's force readings.
pub fn load_episodes_and_forces(paths: &[PathBuf], tactile_checkpoint: &Path, source: ParticleSource, held: Option<HeldObject>, what: &str) -> Result<Vec<(EpisodeData, Option<ForceReadings>)>, CliError> {
    load_each(paths, what, |b| load_episode_and_forces(b, tactile_checkpoint, source, held))
}

/// `load` on every bag under `paths`, with a progress line.
fn load_each<T>(paths: &[PathBuf], what: &str, load: impl Fn(&Path) -> Result<T, CliError>) -> Result<Vec<T>, CliError> {
    let bags = find_bags(paths);
    if bags.is_empty() {
        return Err(CliError::Usage(format!("no bags (directories with metadata.yaml) under {paths:?}")));
    }
    let mut out = Vec::new();
    for (i, b) in bags.iter().enumerate() {
        eprint!("\r[{what}] reading bags {}/{}   ", i + 1, bags.len());
        out.push(load(b)?);
    }
    eprintln!();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const BAG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../bags/box_pushing/box_pushing_box_1_seed0");
    const TACTILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../model/checkpoints/tactile/box_pushing");

    #[test]
    fn the_rod_is_the_third_tool_where_asked_for_and_its_pose_is_the_simulators() {
        let msgs = read_bag(Path::new(BAG)).unwrap();
        let (bag, tactile) = (Path::new(BAG), Path::new(TACTILE));
        let plain = episode_of(&msgs, bag, tactile, ParticleSource::GroundTruth, None).unwrap();
        let ep = episode_of(&msgs, bag, tactile, ParticleSource::GroundTruth, Some(sim::scene::ROD)).unwrap();
        assert_eq!((plain.layout.tools, ep.layout.tools), (2, 3));
        // The same steps, bubbles, codes and objects; the rod's 20 points come after, uncoded.
        assert_eq!(ep.steps.len(), plain.steps.len());
        let reach = sim::scene::ROD.reach_below_grip_m();
        let mut lowest_tip = f32::INFINITY;
        for (a, b) in ep.steps.iter().zip(&plain.steps) {
            assert_eq!((&a.objects, &a.tools[..40], &a.codes[..40]), (&b.objects, &b.tools[..], &b.codes[..]));
            assert!(a.codes[40..].iter().flatten().all(|&c| c == 0.0) && b.held.is_none());
            let held = a.held.as_ref().unwrap();
            // The points in the grip, carried by the end effector, are the recorded ones.
            for (p, q) in held.in_ee.iter().zip(&a.tools[40..]) {
                let back = held.to_base(p);
                assert!((0..3).all(|k| (back[k] - q[k]).abs() < 1e-5), "{back:?} vs {q:?}");
            }
            // The tip (the first particle) hangs the rod's reach below the grip point (the grip
            // is compliant: within 1 cm; pushing, the rod tilts by up to about 10 degrees), in the
            // base frame and, as a distance, in the grip.
            let (tip, ee) = (a.tools[40], held.ee_position);
            assert!((ee[2] - tip[2] - reach).abs() < 0.01 && (ee[0] - tip[0]).hypot(ee[1] - tip[1]) < 0.025, "tip {tip:?}, grip point {ee:?}, reach {reach}");
            let in_grip = held.in_ee[0].iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!((in_grip - reach).abs() < 0.01, "tip {in_grip} m from the grip point");
            lowest_tip = lowest_tip.min(a.tools[40][2]);
        }
        // Pushing, the tip is 12 mm above the table (EE_PUSH_HEIGHT_M), give or take the grip.
        assert!((0.0..0.025).contains(&lowest_tip), "lowest tip at {lowest_tip} m");
        // A bag without the simulator's poses cannot give the rod.
        let no_truth: Vec<rosbag2::RawMessage> = msgs.iter().filter(|m| m.topic != "/sim/object_poses").cloned().collect();
        let e = episode_of(&no_truth, bag, tactile, ParticleSource::GroundTruth, Some(sim::scene::ROD)).unwrap_err();
        let CliError::Usage(e) = e else { panic!("{e:?}") };
        assert!(e.contains("/sim/object_poses") && e.contains("held_object"), "{e}");
    }
}
