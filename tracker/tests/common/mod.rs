//! Shared by the bag-replay tests and the bench: a recorded episode's camera frames and ground
//! truth, and the error of tracked points against the ground truth's object motion.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use msgs::sensor_msgs::{CameraInfo, Image, PointCloud2};
use msgs::tf2_msgs::TFMessage;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use tracker::{camera_extrinsic, fuse, CameraInput, Frame, Topic};

pub struct CameraMsgs {
    pub depth: Image,
    pub info: CameraInfo,
    pub mask: Image,
    pub color: Image,
}

pub struct Recording {
    /// Per camera frame stamp: the four cameras' messages.
    pub frames: Vec<(u64, Vec<Option<CameraMsgs>>)>,
    /// Ground-truth particles per stamp, per object label.
    pub truth: BTreeMap<u64, BTreeMap<u32, Vec<Point3<f32>>>>,
    pub extrinsics: Vec<Isometry3<f32>>,
}

pub const TOPICS: [[&str; 4]; 4] = [
    ["/cam_0/aligned_depth_to_color/image_raw", "/cam_0/color/camera_info", "/cam_0/masks", "/cam_0/color/image_raw"],
    ["/cam_1/aligned_depth_to_color/image_raw", "/cam_1/color/camera_info", "/cam_1/masks", "/cam_1/color/image_raw"],
    ["/cam_2/aligned_depth_to_color/image_raw", "/cam_2/color/camera_info", "/cam_2/masks", "/cam_2/color/image_raw"],
    ["/cam_3/aligned_depth_to_color/image_raw", "/cam_3/color/camera_info", "/cam_3/masks", "/cam_3/color/image_raw"],
];

pub fn bag_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("bags").join(rel)
}

pub fn load(rel: &str) -> Recording {
    let bag = rosbag2::Bag::open(&bag_path(rel)).expect("bag opens");
    let mut frames: BTreeMap<u64, Vec<[Option<Vec<u8>>; 4]>> = BTreeMap::new();
    let mut truth = BTreeMap::new();
    let mut tf = None;
    for m in bag.messages().expect("messages") {
        if m.topic == "/tf_static" {
            tf = Some(msgs::cdr::decode::<TFMessage>(&m.data).expect("tf"));
        } else if m.topic == "/sim/particles" {
            let cloud = msgs::cdr::decode::<PointCloud2>(&m.data).expect("cloud");
            let xyz = cloud.read_xyz().expect("xyz");
            let obj = cloud.read_column::<u32>("object").expect("object");
            let mut per: BTreeMap<u32, Vec<Point3<f32>>> = BTreeMap::new();
            for (p, o) in xyz.iter().zip(obj) {
                per.entry(o).or_default().push(Point3::new(p[0], p[1], p[2]));
            }
            truth.insert(m.log_time_ns, per);
        } else {
            for (c, topics) in TOPICS.iter().enumerate() {
                if let Some(slot) = topics.iter().position(|t| *t == m.topic) {
                    let entry = frames.entry(m.log_time_ns).or_insert_with(|| vec![Default::default(); 4]);
                    entry[c][slot] = Some(m.data.clone());
                }
            }
        }
    }
    let tf = tf.expect("/tf_static in the bag");
    let extrinsics = (0..4).map(|i| camera_extrinsic(&tf, "panda_link0", &format!("cam_{i}_color_optical_frame")).expect("extrinsic")).collect();
    let frames = frames
        .into_iter()
        .map(|(t, cams)| {
            let cams = cams
                .into_iter()
                .map(|[d, i, m, c]| match (d, i, m, c) {
                    (Some(d), Some(i), Some(m), Some(c)) => Some(CameraMsgs {
                        depth: msgs::cdr::decode(&d).expect("depth"),
                        info: msgs::cdr::decode(&i).expect("info"),
                        mask: msgs::cdr::decode(&m).expect("mask"),
                        color: msgs::cdr::decode(&c).expect("color"),
                    }),
                    _ => None,
                })
                .collect();
            (t, cams)
        })
        .collect();
    Recording { frames, truth, extrinsics }
}

impl Recording {
    /// Fuses frame `i`, leaving out the cameras in `drop`.
    pub fn fused(&self, i: usize, drop: &[usize]) -> Frame {
        let cams: Vec<Option<CameraInput>> = self.frames[i]
            .1
            .iter()
            .enumerate()
            .map(|(c, m)| {
                let m = m.as_ref().filter(|_| !drop.contains(&c))?;
                Some(CameraInput {
                    depth: Topic { topic: TOPICS[c][0], msg: &m.depth },
                    info: Topic { topic: TOPICS[c][1], msg: &m.info },
                    mask: Topic { topic: TOPICS[c][2], msg: &m.mask },
                    color: Some(Topic { topic: TOPICS[c][3], msg: &m.color }),
                    features: None,
                    extrinsic: self.extrinsics[c],
                })
            })
            .collect();
        fuse(&cams).expect("recorded frames are well formed")
    }
}

/// Least-squares rigid transform taking `a` onto `b` (Kabsch).
pub fn kabsch(a: &[Point3<f32>], b: &[Point3<f32>]) -> Isometry3<f32> {
    let ca = a.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / a.len() as f32;
    let cb = b.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / b.len() as f32;
    let mut h = Matrix3::zeros();
    for (p, q) in a.iter().zip(b) {
        h += (p.coords - ca) * (q.coords - cb).transpose();
    }
    let svd = h.svd(true, true);
    let (u, vt) = (svd.u.expect("u"), svd.v_t.expect("v_t"));
    let d = (vt.transpose() * u.transpose()).determinant().signum();
    let r = vt.transpose() * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * u.transpose();
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Isometry3::from_parts(Translation3::from(cb - rot * ca), rot)
}

/// Errors (m) of every tracked point of every frame: distance from where the ground truth's
/// rigid motion of the object since the first frame puts the point's initial position.
pub struct Replay {
    /// Per frame, the per-point errors.
    pub errors: Vec<Vec<f32>>,
    /// The largest ground-truth displacement of a tracked point since the first frame (m), to
    /// show that there was motion to track.
    pub max_motion_m: f32,
}

impl Replay {
    pub fn all(&self) -> Vec<f32> {
        let mut v: Vec<f32> = self.errors.iter().flatten().copied().collect();
        v.sort_by(f32::total_cmp);
        v
    }
    pub fn mean_mm(&self) -> f32 {
        let v = self.all();
        1000.0 * v.iter().sum::<f32>() / v.len() as f32
    }
    pub fn p95_mm(&self) -> f32 {
        let v = self.all();
        1000.0 * v[((v.len() as f32 * 0.95) as usize).min(v.len() - 1)]
    }
    /// Mean (mm) over frames `[from, to)` as fractions of the episode.
    pub fn mean_mm_between(&self, from: f32, to: f32) -> f32 {
        let n = self.errors.len() as f32;
        let sel: Vec<f32> = self.errors[(from * n) as usize..(to * n) as usize].iter().flatten().copied().collect();
        1000.0 * sel.iter().sum::<f32>() / sel.len().max(1) as f32
    }
}

pub fn replay(rec: &Recording, config: tracker::TrackerConfig, drop: &[usize]) -> Replay {
    let mut tracker = tracker::Tracker::new(config, &rec.fused(0, drop)).expect("objects in the first frame");
    let initial: Vec<(u8, Vec<Point3<f32>>)> = tracker.objects().iter().map(|o| (o.label, o.points().to_vec())).collect();
    let gt0 = &rec.truth[&rec.frames[0].0];
    let mut errors = Vec::new();
    let mut max_motion_m = 0.0f32;
    for i in 1..rec.frames.len() {
        tracker.update(&rec.fused(i, drop));
        let gt = &rec.truth[&rec.frames[i].0];
        let mut e = Vec::new();
        for (obj, (label, p0)) in tracker.objects().iter().zip(&initial) {
            let (Some(a), Some(b)) = (gt0.get(&(*label as u32)), gt.get(&(*label as u32))) else { continue };
            let motion = kabsch(a, b);
            e.extend(obj.points().iter().zip(p0).map(|(p, q)| (p - motion * q).norm()));
            max_motion_m = p0.iter().map(|q| (motion * q - q).norm()).fold(max_motion_m, f32::max);
        }
        errors.push(e);
    }
    Replay { errors, max_motion_m }
}
