//! Recorded episodes: rosbag2 bags -> the episodes the learned models are trained and evaluated on.
//!
//! Each particle observation (`/robopack/particles` from the point tracker, or the simulator's
//! `/sim/particles`) is a step, paired with the tactile frame of the nearest stamp. Tactile frames
//! are made by the tactile_encoder node's core over the bag's bubble topics (the same code the node
//! runs), so training sees exactly what the node would publish. Topics are `msgs::topics`
//! constants. [`tactile_signals`] gives the autoencoder's training rows of a bag.
//!
//! Left out: bags whose particle clouds change their number of objects mid-episode are refused, not
//! split; a step without a two-bubble tactile frame within 20 ms is dropped.

use std::path::{Path, PathBuf};

use msgs::cdr;
use msgs::sensor_msgs::PointCloud2;
use msgs::topics::{self, Topic};
use nalgebra::{Isometry3, Point3};
use robopack_model::config::SceneLayout;
use robopack_model::data::{EpisodeData, HeldStep, StepData};
use robopack_model::tactile_ae::TactileEncoder;
use robopack_model::task::Task;
use rosbag2::Bag;
use sim::scene::HeldObject;
use tactile_encoder::config::TactileEncoderConfig;
use tactile_encoder::core::{CoreConfig, EncoderCore, TactileFrame};

mod signals;

pub use signals::tactile_signals;

/// What can go wrong reading episodes; each names the bag (and the topic where one is at fault).
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    #[error("{}: {message}", bag.display())]
    Bag { bag: PathBuf, message: String },
    #[error("no bags (directories with metadata.yaml) under {0:?}")]
    NoBags(Vec<PathBuf>),
}

/// An error about `bag`.
fn bag_error(bag: &Path) -> impl Fn(String) -> EpisodeError + '_ {
    move |message| EpisodeError::Bag { bag: bag.to_path_buf(), message }
}

/// Where the object particles come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParticleSource {
    /// `/robopack/particles`, what the point tracker publishes (and `robopack track` writes).
    Tracked,
    /// `/sim/particles`, the simulator's ground truth.
    GroundTruth,
}

impl ParticleSource {
    /// `GroundTruth` when `ground_truth`, else `Tracked`.
    pub fn of(ground_truth: bool) -> ParticleSource {
        if ground_truth {
            ParticleSource::GroundTruth
        } else {
            ParticleSource::Tracked
        }
    }

    pub fn topic(&self) -> Topic<PointCloud2> {
        match self {
            ParticleSource::Tracked => topics::PARTICLES,
            ParticleSource::GroundTruth => topics::SIM_PARTICLES,
        }
    }
}

/// How bags become episodes: the tactile autoencoder that encodes the bubbles, where the object
/// particles come from, and the held object to add as the scene's last tool, if any.
#[derive(Debug, Clone, Copy)]
pub struct EpisodeSource<'a> {
    pub tactile_checkpoint: &'a Path,
    pub particles: ParticleSource,
    pub held: Option<HeldObject>,
}

/// The push-phase selection in words (see `EpisodeData::push_phase`), for messages and tables.
pub fn push_band_text(band_m: f32) -> String {
    format!("tools within {:.0} mm of their lowest height in the episode", band_m * 1000.0)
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
fn tactile_frames(msgs: &[rosbag2::RawMessage], encoder: TactileEncoder, bag: &Path) -> Result<Vec<TactileFrame>, EpisodeError> {
    let err = bag_error(bag);
    let mut core = EncoderCore::new(CoreConfig::from_params(&TactileEncoderConfig::default()), encoder);
    let mut frames = Vec::new();
    for m in msgs {
        let bubble = |name: fn(u8) -> String| topics::BUBBLES.iter().copied().find(|&b| m.topic == name(b));
        let out = if let Some(b) = bubble(|b| topics::bubble_depth(b).name.to_string()) {
            core.on_depth(b, cdr::decode(&m.data).map_err(|e| err(e.to_string()))?)
        } else if let Some(b) = bubble(|b| topics::bubble_flow(b).name.to_string()) {
            core.on_flow(b, cdr::decode(&m.data).map_err(|e| err(e.to_string()))?)
        } else if let Some(b) = bubble(|b| topics::bubble_depth_info(b).name.to_string()) {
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
    fn of(msgs: &[rosbag2::RawMessage], bag: &Path) -> Result<Option<ForceReadings>, EpisodeError> {
        let err = bag_error(bag);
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

/// The held object of a task (the rod; the object to pack), for `held_object_particles`.
pub fn held_object_of(task: Task) -> HeldObject {
    match task {
        Task::BoxPushing => sim::scene::ROD,
        Task::DensePacking => sim::scene::PACKING_HELD,
    }
}

/// Time-sorted poses `(stamp ns, pose)`.
struct PoseTrack(Vec<(i64, Isometry3<f32>)>);

impl PoseTrack {
    /// The end effector's poses (`/franka_robot_state_broadcaster/current_pose`) and the held
    /// object's (the `held_object` transform of `/sim/object_poses`, the simulator's ground truth).
    fn of(msgs: &[rosbag2::RawMessage], bag: &Path) -> Result<(PoseTrack, PoseTrack), EpisodeError> {
        let err = |topic: &str, e: String| EpisodeError::Bag { bag: bag.to_path_buf(), message: format!("{topic}: {e}") };
        let (ee_topic, held_topic) = (topics::CURRENT_POSE.name.to_string(), topics::SIM_OBJECT_POSES.name.to_string());
        let (mut ee, mut held) = (Vec::new(), Vec::new());
        for m in msgs {
            if m.topic == ee_topic {
                let p: msgs::geometry_msgs::PoseStamped = cdr::decode(&m.data).map_err(|e| err(&ee_topic, e.to_string()))?;
                let pose = Isometry3::try_from(p.pose).map_err(|e| err(&ee_topic, e.to_string()))?;
                ee.push((p.header.stamp.as_nanos(), pose));
            } else if m.topic == held_topic {
                let tf: msgs::tf2_msgs::TFMessage = cdr::decode(&m.data).map_err(|e| err(&held_topic, e.to_string()))?;
                if let Some(h) = tf.transforms.into_iter().find(|t| t.child_frame_id == "held_object") {
                    let pose = Isometry3::try_from(h.transform).map_err(|e| err(&held_topic, format!("held_object: {e}")))?;
                    held.push((h.header.stamp.as_nanos(), pose));
                }
            }
        }
        if ee.is_empty() {
            return Err(err(&ee_topic, "no end-effector pose; the held object's particles need it".into()));
        }
        if held.is_empty() {
            return Err(err(&held_topic, "no held_object transform; the held object's particles need the simulator's ground truth".into()));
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
        .find(|m| m.topic == topics::SIM_SCENARIO.name.as_ref())
        .and_then(|m| cdr::decode::<msgs::std_msgs::String>(&m.data).ok())
        .and_then(|s| s.data.lines().find_map(|l| l.strip_prefix("scenario: ").map(|v| v.trim().to_string())))
        .unwrap_or_else(|| bag.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default())
}

/// A bag's messages.
fn read_bag(bag: &Path) -> Result<Vec<rosbag2::RawMessage>, EpisodeError> {
    Bag::open(bag).and_then(|b| b.messages()).map_err(|e| EpisodeError::Bag { bag: bag.to_path_buf(), message: e.to_string() })
}

/// One bag as an episode; with a held object, it is the scene's last tool (see
/// [`StepData::held`]).
pub fn load_episode(bag: &Path, source: &EpisodeSource) -> Result<EpisodeData, EpisodeError> {
    episode_of(&read_bag(bag)?, bag, source)
}

/// One bag as an episode and its force readings, from one read of the bag.
pub fn load_episode_and_forces(bag: &Path, source: &EpisodeSource) -> Result<(EpisodeData, Option<ForceReadings>), EpisodeError> {
    let msgs = read_bag(bag)?;
    Ok((episode_of(&msgs, bag, source)?, ForceReadings::of(&msgs, bag)?))
}

/// The episode in a bag's messages.
fn episode_of(msgs: &[rosbag2::RawMessage], bag: &Path, source: &EpisodeSource) -> Result<EpisodeData, EpisodeError> {
    let err = bag_error(bag);
    let encoder = TactileEncoder::load(source.tactile_checkpoint, tch::Device::Cpu).map_err(|e| err(format!("tactile checkpoint: {e}")))?;
    let tactile = tactile_frames(msgs, encoder, bag)?;
    let poses = source.held.map(|h| PoseTrack::of(msgs, bag).map(|p| (p, h.particles()))).transpose()?;
    let particles = source.particles.topic();
    let topic = particles.name.as_ref();
    let mut steps = Vec::new();
    let mut layout: Option<SceneLayout> = None;
    for m in msgs.iter().filter(|m| m.topic == topic) {
        let cloud: PointCloud2 = cdr::decode(&m.data).map_err(|e| err(format!("{topic}: {e}")))?;
        let xyz = cloud.read_xyz().map_err(|e| err(format!("{topic}: {e}")))?;
        let object = cloud.read_column::<u32>("object").map_err(|e| err(format!("{topic}: {e}")))?;
        let objects = object.iter().copied().max().unwrap_or(0) as i64;
        if objects == 0 || xyz.len() as i64 != objects * 20 {
            return Err(err(format!("{topic}: {} points for {objects} objects; 20 per object expected", xyz.len())));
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
        return Err(err(format!("no {topic} message paired with a two-bubble tactile frame")));
    };
    let name = bag.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let ep = EpisodeData { name, scenario: scenario_of(msgs, bag), layout, steps };
    ep.validate().map_err(|e| err(e.to_string()))?;
    Ok(ep)
}

/// Every bag under `paths` as an episode; `progress(done, total)` after each bag.
pub fn load_episodes(paths: &[PathBuf], source: &EpisodeSource, progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<EpisodeData>, EpisodeError> {
    load_each(paths, progress, |b| load_episode(b, source))
}

/// [`load_episodes`] with each bag's force readings.
pub fn load_episodes_and_forces(paths: &[PathBuf], source: &EpisodeSource, progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<(EpisodeData, Option<ForceReadings>)>, EpisodeError> {
    load_each(paths, progress, |b| load_episode_and_forces(b, source))
}

/// `load` on every bag under `paths`, in path order.
fn load_each<T>(paths: &[PathBuf], progress: &mut dyn FnMut(usize, usize), load: impl Fn(&Path) -> Result<T, EpisodeError>) -> Result<Vec<T>, EpisodeError> {
    let bags = find_bags(paths);
    if bags.is_empty() {
        return Err(EpisodeError::NoBags(paths.to_vec()));
    }
    let mut out = Vec::with_capacity(bags.len());
    for (i, b) in bags.iter().enumerate() {
        out.push(load(b)?);
        progress(i + 1, bags.len());
    }
    Ok(out)
}
