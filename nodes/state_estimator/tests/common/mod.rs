#![allow(dead_code)] // each test binary uses a part of it
//! Shared by the state_estimator's tests: the committed checkpoints, and clouds and actions as
//! the perception nodes and the bridge publish them.

use std::path::{Path, PathBuf};

use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::Vector3;
use msgs::pointcloud::CloudBuilder;
use msgs::robopack_msgs::{ActionStep, ExecutedAction};
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use robopack_model::checkpoint::{self, CheckpointMeta, Dynamics};
use state_estimator::config::StateEstimatorConfig;
use state_estimator::core::{CoreConfig, EstimatorCore};
use tactile_encoder::core::{TactileFrame, TactilePoint};

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").canonicalize().unwrap()
}

/// A committed dynamics checkpoint (`box_pushing`, `dense_packing`, ...), with the tactile
/// checkpoint's path in its meta made absolute.
pub fn load(name: &str) -> (Dynamics, CheckpointMeta) {
    let (model, mut meta) = checkpoint::load(&root().join("model/checkpoints/dynamics").join(name), tch::Device::Cpu).unwrap();
    meta.tactile_checkpoint = root().join(&meta.tactile_checkpoint).display().to_string();
    (model, meta)
}

pub fn core(name: &str, params: StateEstimatorConfig) -> EstimatorCore {
    let (model, meta) = load(name);
    EstimatorCore::new(CoreConfig::from_params(&StateEstimatorConfig { checkpoint: name.into(), ..params }, meta.config.task), model, &meta).unwrap()
}

pub fn header(stamp_ns: i64) -> Header {
    Header { stamp: Time::from_nanos(stamp_ns), frame_id: "panda_link0".into() }
}

/// A `/robopack/particles` cloud: 20 points per object, object-major, objects from 1.
pub fn particles(stamp_ns: i64, points: &[[f32; 3]]) -> PointCloud2 {
    let col = |k: usize| points.iter().map(|p| p[k]).collect::<Vec<f32>>();
    let (x, y, z) = (col(0), col(1), col(2));
    let ids: Vec<u32> = (0..points.len()).map(|i| 1 + (i / 20) as u32).collect();
    CloudBuilder::new(points.len()).column("x", &x).unwrap().column("y", &y).unwrap().column("z", &z).unwrap().column("object", &ids).unwrap().build(header(stamp_ns))
}

/// A `/robopack/tactile` cloud as the tactile_encoder writes it: 20 points per bubble, bubble 1
/// first.
pub fn tactile(stamp_ns: i64, tools: &[[f32; 3]], codes: &[[f32; 5]]) -> PointCloud2 {
    let points = tools.iter().zip(codes).enumerate().map(|(i, (p, c))| TactilePoint { sensor: 1 + (i / 20) as u32, position: *p, signal: [0.0; 5], code: c.to_vec() }).collect();
    TactileFrame { stamp: Time::from_nanos(stamp_ns), frame_id: "panda_link0".into(), points }.to_cloud().unwrap()
}

pub fn action(step: u32, end_ns: i64, dx: f64) -> ExecutedAction {
    let s = ActionStep { displacement_m: Vector3 { x: dx, y: 0.0, z: 0.0 }, yaw_change_rad: 0.0 };
    ExecutedAction { header: header(end_ns), step, executed: s, commanded: s }
}

/// A box of 20 points at `x`, and two bubbles of 20 points beside it, each moved by `dx`.
pub fn scene(x: f32, dx: f32) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let objects = (0..20).map(|i| [x + 0.01 * (i % 5) as f32, 0.01 * (i / 5) as f32, 0.02]).collect();
    let tools = (0..40).map(|i| [x - 0.05 + dx + 0.002 * (i % 20) as f32, if i < 20 { -0.02 } else { 0.05 }, 0.03]).collect();
    (objects, tools)
}

pub fn codes(value: f32) -> Vec<[f32; 5]> {
    vec![[value; 5]; 40]
}
