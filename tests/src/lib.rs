//! Shared pieces of the workspace-level tests: the fixture messages both sides of a cross-process
//! test agree on, their JSON form for the Python peers, and process helpers; and the decoders'
//! fuzz targets ([`fuzz`]).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use msgs::builtin_interfaces::Time;
use msgs::pointcloud::CloudBuilder;
use msgs::robopack_msgs::StateEstimate;
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use serde::{Deserialize, Serialize};

pub mod fuzz;

/// The values of the fixture messages, in a form Python can rebuild them from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fixture {
    pub stamp_sec: i32,
    pub stamp_nanosec: u32,
    pub frame_id: String,
    /// `[x, y, z, object]` per particle, object-major: 2 objects x 20 points.
    pub points: Vec<(f32, f32, f32, u32)>,
    pub step: u32,
    pub num_objects: u32,
    pub physics_dim: u32,
    pub physics: Vec<f32>,
}

impl Fixture {
    /// Deterministic, non-trivial values: every point and latent differs, signs vary.
    pub fn standard() -> Fixture {
        let points = (0..40u32)
            .map(|i| {
                let (obj, k) = (i / 20, (i % 20) as f32);
                (0.3 + 0.01 * k, -0.1 + 0.002 * k * k, 0.019 + 0.001 * obj as f32, obj)
            })
            .collect();
        let physics = (0..32).map(|i| ((i as f32) * 0.37).sin() * 0.1).collect();
        Fixture { stamp_sec: 1_734_000_123, stamp_nanosec: 456_789_000, frame_id: "panda_link0".into(), points, step: 17, num_objects: 2, physics_dim: 16, physics }
    }

    pub fn header(&self) -> Header {
        Header { stamp: Time { sec: self.stamp_sec, nanosec: self.stamp_nanosec }, frame_id: self.frame_id.clone() }
    }

    /// `/robopack/particles`: fields x y z (float32) object (uint32).
    pub fn particles(&self) -> PointCloud2 {
        let x: Vec<f32> = self.points.iter().map(|p| p.0).collect();
        let y: Vec<f32> = self.points.iter().map(|p| p.1).collect();
        let z: Vec<f32> = self.points.iter().map(|p| p.2).collect();
        let o: Vec<u32> = self.points.iter().map(|p| p.3).collect();
        CloudBuilder::new(self.points.len())
            .column("x", &x)
            .and_then(|b| b.column("y", &y))
            .and_then(|b| b.column("z", &z))
            .and_then(|b| b.column("object", &o))
            .expect("fixture columns have one value per point")
            .build(self.header())
    }

    pub fn estimate(&self) -> StateEstimate {
        StateEstimate { header: self.header(), step: self.step, particles: self.particles(), num_objects: self.num_objects, physics_dim: self.physics_dim, physics: self.physics.clone() }
    }

    /// Checks a received cloud against the fixture, column by column.
    pub fn check_particles(&self, c: &PointCloud2) -> Result<(), String> {
        if c.header != self.header() {
            return Err(format!("header {:?} != {:?}", c.header, self.header()));
        }
        let xyz = c.read_xyz().map_err(|e| e.to_string())?;
        let obj = c.read_column::<u32>("object").map_err(|e| e.to_string())?;
        let got: Vec<(f32, f32, f32, u32)> = xyz.iter().zip(&obj).map(|(p, o)| (p[0], p[1], p[2], *o)).collect();
        if got != self.points {
            return Err(format!("points differ: {got:?}"));
        }
        Ok(())
    }

    pub fn check_estimate(&self, e: &StateEstimate) -> Result<(), String> {
        self.check_particles(&e.particles)?;
        if (e.step, e.num_objects, e.physics_dim) != (self.step, self.num_objects, self.physics_dim) {
            return Err(format!("step/num_objects/physics_dim {} {} {}", e.step, e.num_objects, e.physics_dim));
        }
        if e.physics != self.physics {
            return Err(format!("physics {:?} != {:?}", e.physics, self.physics));
        }
        Ok(())
    }
}

/// The workspace root (for scripts and the virtual environment).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is inside the workspace").to_path_buf()
}

/// The project's Python (set by launch_scripts/setup.sh), with the peers installed.
pub fn python() -> PathBuf {
    if let Ok(p) = std::env::var("ROBOPACK_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = workspace_root().join(".venv/bin/python");
    assert!(venv.exists(), "no Python environment at {}: run launch_scripts/setup.sh", venv.display());
    venv
}

/// Waits for a child with a deadline, killing it when the deadline passes.
pub fn wait_with_deadline(mut child: Child, deadline: Duration) -> (Output, bool) {
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if start.elapsed() > deadline => {
                let _ = child.kill();
                let out = child.wait_with_output().expect("collecting a killed child's output");
                return (out, true);
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("waiting for child: {e}"),
        }
    }
    (child.wait_with_output().expect("collecting child output"), false)
}

/// A command with piped stdout/stderr on DDS domain `domain`.
pub fn command(program: impl AsRef<std::ffi::OsStr>, domain: u16) -> Command {
    let mut c = Command::new(program);
    c.env("ROS_DOMAIN_ID", domain.to_string()).stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
    c
}

/// One message of every registered message type (service halves excepted: they never travel on
/// topics), as (topic, type, YAML), with non-default values in
/// every field kind (nested types, sequences, fixed arrays, byte blobs, constants' values).
pub fn sample_messages_yaml() -> Vec<(&'static str, &'static str, &'static str)> {
    vec![
        ("/sample/time", "builtin_interfaces/msg/Time", "{sec: 1734000000, nanosec: 999999999}"),
        ("/sample/duration", "builtin_interfaces/msg/Duration", "{sec: -3, nanosec: 250000000}"),
        ("/sample/header", "std_msgs/msg/Header", "{stamp: {sec: 5, nanosec: 6}, frame_id: panda_link0}"),
        ("/sample/string", "std_msgs/msg/String", "{data: 'touch tells what vision cannot'}"),
        ("/sample/float32", "std_msgs/msg/Float32", "{data: -0.125}"),
        ("/sample/dimension", "std_msgs/msg/MultiArrayDimension", "{label: rows, size: 3, stride: 6}"),
        ("/sample/layout", "std_msgs/msg/MultiArrayLayout", "{dim: [{label: rows, size: 2, stride: 6}, {label: cols, size: 3, stride: 3}], data_offset: 1}"),
        ("/bubble_1/force", "std_msgs/msg/Float32MultiArray", "{layout: {dim: [{label: force, size: 7, stride: 7}]}, data: [0.5, -1.25, 0, 0, 0, 0, 3.5]}"),
        ("/sample/point", "geometry_msgs/msg/Point", "{x: 0.1, y: -0.2, z: 0.3}"),
        ("/sample/vector3", "geometry_msgs/msg/Vector3", "{x: 1.5, y: 0, z: -2.5}"),
        ("/sample/quaternion", "geometry_msgs/msg/Quaternion", "{x: 0, y: 0, z: 0.7071067811865476, w: 0.7071067811865476}"),
        ("/sample/pose", "geometry_msgs/msg/Pose", "{position: {x: 0.45, y: 0.05, z: 0.2}, orientation: {x: 1.0, w: 0.0}}"),
        ("/franka_robot_state_broadcaster/current_pose", "geometry_msgs/msg/PoseStamped", "{header: {stamp: {sec: 7, nanosec: 8}, frame_id: panda_link0}, pose: {position: {x: 0.5, y: -0.1, z: 0.25}, orientation: {x: 1.0, w: 0.0}}}"),
        ("/sample/transform", "geometry_msgs/msg/Transform", "{translation: {x: 0.3, y: 0.4}, rotation: {z: 1.0, w: 0.0}}"),
        ("/sample/transform_stamped", "geometry_msgs/msg/TransformStamped", "{header: {frame_id: panda_link0}, child_frame_id: cam_0_color_optical_frame, transform: {translation: {x: 1.0}}}"),
        ("/cam_0/color/image_raw", "sensor_msgs/msg/Image", "{header: {stamp: {sec: 9}, frame_id: cam_0}, height: 2, width: 2, encoding: rgb8, step: 6, data: [255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30]}"),
        ("/sample/roi", "sensor_msgs/msg/RegionOfInterest", "{x_offset: 10, y_offset: 20, height: 30, width: 40, do_rectify: true}"),
        ("/cam_0/color/camera_info", "sensor_msgs/msg/CameraInfo", "{header: {frame_id: cam_0}, height: 240, width: 320, distortion_model: plumb_bob, d: [0.1, -0.05, 0, 0, 0], k: [300, 0, 160, 0, 300, 120, 0, 0, 1], r: [1, 0, 0, 0, 1, 0, 0, 0, 1], p: [300, 0, 160, 0, 0, 300, 120, 0, 0, 0, 1, 0], roi: {width: 320, height: 240}}"),
        ("/sample/point_field", "sensor_msgs/msg/PointField", "{name: object, offset: 12, datatype: 6, count: 1}"),
        ("/sample/cloud", "sensor_msgs/msg/PointCloud2", "{header: {frame_id: panda_link0}, height: 1, width: 2, fields: [{name: x, offset: 0, datatype: 7, count: 1}], point_step: 4, row_step: 8, data: [0, 0, 128, 63, 0, 0, 0, 64], is_dense: true}"),
        ("/tf_static", "tf2_msgs/msg/TFMessage", "{transforms: [{header: {frame_id: panda_link0}, child_frame_id: cam_0, transform: {translation: {x: 1.0, y: 0.0, z: 0.5}}}, {header: {frame_id: panda_link0}, child_frame_id: cam_1, transform: {translation: {x: -1.0}, rotation: {z: 1.0, w: 0.0}}}]}"),
        ("/clock", "rosgraph_msgs/msg/Clock", "{clock: {sec: 100, nanosec: 5}}"),
        ("/rosout", "rcl_interfaces/msg/Log", "{stamp: {sec: 3}, level: 30, name: tactile_encoder, msg: 'bubble 2 stopped publishing', file: ros.rs, function: run, line: 42}"),
        ("/sample/action_step", "robopack_msgs/msg/ActionStep", "{displacement_m: {x: 0.004, y: -0.003}, yaw_change_rad: 0.01}"),
        ("/robopack/action", "robopack_msgs/msg/ExecutedAction", "{header: {stamp: {sec: 11}, frame_id: panda_link0}, step: 4, executed: {displacement_m: {x: 0.0059}}, commanded: {displacement_m: {x: 0.006}, yaw_change_rad: 0.0}}"),
        ("/robopack/state_estimate", "robopack_msgs/msg/StateEstimate", "{header: {frame_id: panda_link0}, step: 4, particles: {height: 1, width: 1, fields: [{name: x, offset: 0, datatype: 7, count: 1}], point_step: 4, row_step: 4, data: [0, 0, 0, 63]}, num_objects: 1, physics_dim: 2, physics: [0.25, -0.75]}"),
        ("/robopack/goal", "robopack_msgs/msg/Goal", "{task: 1, region_min: {x: 0.4, y: -0.1}, region_max: {x: 0.6, y: 0.1, z: 0.1}}"),
        ("/robopack/plan", "robopack_msgs/msg/ActionPlan", "{estimate_step: 4, steps: [{displacement_m: {x: 0.006}}, {displacement_m: {y: 0.006}, yaw_change_rad: -0.02}], steps_to_execute: 1, predicted_cost: 0.0125}"),
    ]
}

/// A child process whose stderr a thread collects: `ready` receives once a line contains the
/// `ready_line` given at the start, and [`LoggedChild::stop`] returns the whole log.
pub struct LoggedChild {
    pub child: Child,
    pub ready: std::sync::mpsc::Receiver<()>,
    log: Option<std::thread::JoinHandle<String>>,
}

impl LoggedChild {
    /// Starts `command` (made with [`command`], stderr piped).
    pub fn spawn(command: &mut Command, ready_line: &'static str) -> LoggedChild {
        use std::io::{BufRead, BufReader};
        let mut child = command.spawn().unwrap_or_else(|e| panic!("starting {command:?}: {e}"));
        let stderr = child.stderr.take().expect("stderr is piped");
        let (tx, ready) = std::sync::mpsc::channel();
        let log = std::thread::spawn(move || {
            let mut all = String::new();
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if line.contains(ready_line) {
                    let _ = tx.send(());
                }
                all.push_str(&line);
                all.push('\n');
            }
            all
        });
        LoggedChild { child, ready, log: Some(log) }
    }

    /// Starts `program` with `args` on DDS domain `domain` in the workspace root (where the
    /// nodes' parameter files and checkpoints are named from).
    pub fn start(program: impl AsRef<std::ffi::OsStr>, domain: u16, args: &[&str], ready_line: &'static str) -> LoggedChild {
        LoggedChild::spawn(command(program, domain).current_dir(workspace_root()).args(args), ready_line)
    }

    /// Kills the process and returns its log.
    pub fn stop(mut self) -> String {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.log.take().and_then(|l| l.join().ok()).unwrap_or_default()
    }
}

/// The workspace binary `name` beside `exe` (a crate's `CARGO_BIN_EXE_*`: `target/<profile>/`),
/// built by `cargo build --workspace --bins` (launch_scripts/test.sh does).
pub fn sibling_binary(exe: &str, name: &str) -> PathBuf {
    let p = Path::new(exe).with_file_name(name);
    assert!(p.exists(), "{} is missing: build it first (`cargo build --workspace --bins`; launch_scripts/test.sh does)", p.display());
    p
}
