//! Shared pieces of the workspace-level tests: the fixture messages both sides of a cross-process
//! test agree on, their JSON form for the Python peers, and process helpers.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use msgs::builtin_interfaces::Time;
use msgs::pointcloud::CloudBuilder;
use msgs::robopack_msgs::StateEstimate;
use msgs::sensor_msgs::PointCloud2;
use msgs::std_msgs::Header;
use serde::{Deserialize, Serialize};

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
        Fixture {
            stamp_sec: 1_734_000_123,
            stamp_nanosec: 456_789_000,
            frame_id: "panda_link0".into(),
            points,
            step: 17,
            num_objects: 2,
            physics_dim: 16,
            physics,
        }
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
        StateEstimate {
            header: self.header(),
            step: self.step,
            particles: self.particles(),
            num_objects: self.num_objects,
            physics_dim: self.physics_dim,
            physics: self.physics.clone(),
        }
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
