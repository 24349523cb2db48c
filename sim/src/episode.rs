//! One episode of the simulated world with its sensors on the real drivers' topics and rates:
//! physics at 240 Hz, `/clock` and the end-effector pose at 60 Hz, the bubbles at 30 Hz, the
//! cameras and the ground truth at 10 Hz, `/tf_static` once. Time is the episode's own (sim time
//! from a fixed start), never the wall clock, so a seed reproduces an episode bit for bit.

use nalgebra::{Isometry3, Point3, Vector3};

use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::{Pose, PoseStamped, Quaternion, Transform, TransformStamped, Vector3 as RosVector3};
use msgs::pointcloud::CloudBuilder;
use msgs::rosgraph_msgs::Clock;
use msgs::sensor_msgs::{CameraInfo, Image, RegionOfInterest};
use msgs::std_msgs::{self, Float32MultiArray, Header};
use msgs::tf2_msgs::TFMessage;
use msgs::topics::{self, Topic};
use msgs::RosMessage;

use crate::bubble::{BubbleModel, BubbleReading};
use crate::camera::{CameraModel, Look, Primitive, Shape};
use crate::particles::{box_surface_grid, farthest_point_sampling};
use crate::rng::Rng;
use crate::scene::*;
use crate::world::{franka_orientation, EeTarget, World, WorldConfig};

/// Frame names, as franka_ros2 and realsense2_camera name theirs.
pub const BASE_FRAME: &str = "panda_link0";
pub const EE_FRAME: &str = "panda_hand_tcp";

/// Receives every message an episode produces, typed, with its topic.
pub trait Sink {
    fn emit<M: RosMessage>(&mut self, topic: &Topic<M>, stamp: Time, msg: M);
}

#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeConfig {
    pub box_config: BoxConfig,
    pub seed: u64,
    pub world: WorldConfig,
    pub cameras: Vec<CameraModel>,
    pub bubble: BubbleModel,
    /// Sim time of the first step, nanoseconds.
    pub start_time_ns: i64,
    /// Publish every n physics steps.
    pub clock_every: u64,
    pub pose_every: u64,
    pub bubble_every: u64,
    pub camera_every: u64,
}

impl EpisodeConfig {
    pub fn box_pushing(box_config: BoxConfig, seed: u64) -> EpisodeConfig {
        EpisodeConfig {
            box_config,
            seed,
            world: WorldConfig::default(),
            cameras: CameraModel::default_rig(),
            bubble: BubbleModel::default(),
            start_time_ns: 1_700_000_000_000_000_000,
            clock_every: 4,
            pose_every: 4,
            bubble_every: 8,
            camera_every: 24,
        }
    }
}

/// A running episode.
pub struct Episode {
    config: EpisodeConfig,
    world: World,
    rod_reference: Isometry3<f32>,
    box_particles: Vec<Point3<f32>>,
    step: u64,
    tf_sent: bool,
}

fn ros_pose(iso: &Isometry3<f32>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose {
        position: msgs::geometry_msgs::Point { x: iso.translation.x as f64, y: iso.translation.y as f64, z: iso.translation.z as f64 },
        orientation: Quaternion { x: q.i as f64, y: q.j as f64, z: q.k as f64, w: q.w as f64 },
    }
}

fn ros_transform(iso: &Isometry3<f32>) -> Transform {
    let p = ros_pose(iso);
    Transform { translation: RosVector3 { x: p.position.x, y: p.position.y, z: p.position.z }, rotation: p.orientation }
}

/// A pinhole CameraInfo (no distortion).
pub fn camera_info(header: Header, width: u32, height: u32, fx: f32, fy: f32, cx: f32, cy: f32) -> CameraInfo {
    let (fx, fy, cx, cy) = (fx as f64, fy as f64, cx as f64, cy as f64);
    CameraInfo {
        header,
        height,
        width,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: RegionOfInterest::default(),
    }
}

/// Builds an Image from row-major pixels of `channels` values of `bytes_per_value` each.
fn image(header: Header, width: u32, height: u32, encoding: &str, bytes_per_pixel: u32, data: Vec<u8>) -> Image {
    Image { header, height, width, encoding: encoding.into(), is_bigendian: 0, step: width * bytes_per_pixel, data }
}

impl Episode {
    /// Builds the episode: the seed places the box (±2 cm, ±30 degrees around (0.5, 0)) and the
    /// end effector (20 cm from the box on a random side), then the world settles for 0.5 s and
    /// the bubbles' flow reference is taken.
    pub fn new(config: EpisodeConfig) -> Episode {
        let mut rng = Rng::new(config.seed);
        let box_pose = [0.5 + rng.range(-0.02, 0.02), rng.range(-0.02, 0.02), rng.range(-0.52, 0.52)];
        let side = rng.range(0.0, std::f32::consts::TAU);
        let ee = EeTarget {
            position: Vector3::new(box_pose[0] + 0.2 * side.cos(), box_pose[1] + 0.2 * side.sin(), EE_PUSH_HEIGHT_M + 0.03),
            yaw_rad: 0.0,
        };
        let mut world = World::box_pushing(config.world, config.box_config, box_pose, ee);
        for _ in 0..120 {
            world.step();
        }
        let rod_reference = world.rod_in_ee();
        let h = Vector3::from(BOX_HALF_EXTENTS);
        let grid = box_surface_grid(&h, 0.005);
        let box_particles = farthest_point_sampling(&grid, 20).into_iter().map(|i| grid[i]).collect();
        Episode { config, world, rod_reference, box_particles, step: 0, tf_sent: false }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn config(&self) -> &EpisodeConfig {
        &self.config
    }

    /// Sim time now, nanoseconds.
    pub fn time_ns(&self) -> i64 {
        self.config.start_time_ns + (self.step as f64 * self.config.world.dt_s as f64 * 1e9).round() as i64
    }

    pub fn command(&mut self, target: EeTarget) {
        self.world.command(target);
    }

    /// Takes the current rod pose in the grip as the bubbles' no-shear reference (the real
    /// sensors' "reset reference frame").
    pub fn reset_flow_reference(&mut self) {
        self.rod_reference = self.world.rod_in_ee();
    }

    /// The box's ground-truth particles now, base frame.
    pub fn box_particles_now(&self) -> Vec<Point3<f32>> {
        let pose = self.world.box_pose();
        self.box_particles.iter().map(|p| pose * p).collect()
    }

    /// What the cameras see now.
    pub fn scene(&self) -> Vec<Primitive> {
        let w = &self.world;
        let rod = w.rod_pose();
        let ee = w.ee_pose();
        let mut s = vec![
            Primitive { shape: Shape::Table { centre: [0.5, 0.0], half: [0.6, 0.6] }, look: Look::Table, label: 0 },
            Primitive {
                shape: Shape::Cuboid { pose: w.box_pose(), half: Vector3::from(BOX_HALF_EXTENTS) },
                look: Look::Carton { colour: [190, 140, 85], pose: w.box_pose() },
                label: 1,
            },
            Primitive {
                shape: Shape::Capsule {
                    a: rod * Point3::new(0.0, 0.0, -ROD_HALF_LENGTH_M),
                    b: rod * Point3::new(0.0, 0.0, ROD_HALF_LENGTH_M),
                    radius: ROD_RADIUS_M,
                },
                look: Look::Plain([200, 200, 210]),
                label: 0,
            },
            // The gripper body above the bubbles.
            Primitive { shape: Shape::Cuboid { pose: ee * Isometry3::translation(0.0, 0.0, 0.06), half: Vector3::new(0.03, 0.1, 0.03) }, look: Look::Plain([60, 60, 70]), label: 0 },
        ];
        for b in [1u8, 2] {
            let c = ee * BubbleModel::camera_in_ee(b) * Point3::new(0.0, 0.0, 0.012);
            s.push(Primitive { shape: Shape::Sphere { centre: c, radius: 0.03 }, look: Look::Plain([150, 190, 230]), label: 0 });
        }
        s
    }

    /// The bubbles' readings now.
    pub fn bubble_readings(&self) -> [BubbleReading; 2] {
        let (rod, force) = (self.world.rod_in_ee(), self.world.grip_force_ee());
        let m = &self.config.bubble;
        [m.render(1, &rod, &self.rod_reference, &force), m.render(2, &rod, &self.rod_reference, &force)]
    }

    /// Advances one physics step and emits what is due at the new time.
    pub fn step<S: Sink>(&mut self, sink: &mut S) {
        self.world.step();
        self.step += 1;
        let stamp = Time::from_nanos(self.time_ns());
        let header = |frame: &str| Header { stamp, frame_id: frame.into() };
        let c = &self.config;
        if !self.tf_sent {
            let mut transforms: Vec<TransformStamped> = c
                .cameras
                .iter()
                .map(|cam| TransformStamped { header: header(BASE_FRAME), child_frame_id: format!("{}_color_optical_frame", cam.name), transform: ros_transform(&cam.pose) })
                .collect();
            for b in topics::BUBBLES {
                transforms.push(TransformStamped {
                    header: header(EE_FRAME),
                    child_frame_id: format!("bubble_{b}_depth_optical_frame"),
                    transform: ros_transform(&BubbleModel::camera_in_ee(b)),
                });
            }
            sink.emit(&topics::TF_STATIC, stamp, TFMessage { transforms });
            sink.emit(&topics::SIM_SCENARIO, stamp, std_msgs::String { data: format!("task: box_pushing\nbox: {}\nseed: {}\n", c.box_config.name(), c.seed) });
            self.tf_sent = true;
        }
        if self.step % c.clock_every == 0 {
            sink.emit(&topics::CLOCK, stamp, Clock { clock: stamp });
        }
        if self.step % c.pose_every == 0 {
            let ee = self.world.ee_pose();
            let reported = Isometry3::from_parts(ee.translation, franka_orientation(self.world.ee_yaw()));
            sink.emit(&topics::CURRENT_POSE, stamp, PoseStamped { header: header(BASE_FRAME), pose: ros_pose(&reported) });
        }
        if self.step % c.bubble_every == 0 {
            let m = c.bubble;
            for (b, r) in topics::BUBBLES.into_iter().zip(self.bubble_readings()) {
                let frame = format!("bubble_{b}_depth_optical_frame");
                let depth: Vec<u8> = r.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect();
                sink.emit(&topics::bubble_depth(b), stamp, image(header(&frame), m.width, m.height, "16UC1", 2, depth));
                sink.emit(&topics::bubble_depth_info(b), stamp, camera_info(header(&frame), m.width, m.height, m.fx, m.fy, m.cx, m.cy));
                let flow: Vec<u8> = r.flow_px.iter().flat_map(|f| f[0].to_le_bytes().into_iter().chain(f[1].to_le_bytes())).collect();
                sink.emit(&topics::bubble_flow(b), stamp, image(header(&frame), m.width, m.height, "32FC2", 8, flow));
                sink.emit(&topics::bubble_force(b), stamp, Float32MultiArray::vector("force", r.force.to_vec()));
            }
        }
        if self.step % c.camera_every == 0 {
            let scene = self.scene();
            for (i, cam) in c.cameras.iter().enumerate() {
                let f = cam.render(&scene);
                let frame = format!("{}_color_optical_frame", cam.name);
                let depth: Vec<u8> = f.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect();
                sink.emit(&topics::camera_color(i), stamp, image(header(&frame), cam.width, cam.height, "rgb8", 3, f.rgb));
                sink.emit(&topics::camera_depth(i), stamp, image(header(&frame), cam.width, cam.height, "16UC1", 2, depth));
                sink.emit(&topics::camera_masks(i), stamp, image(header(&frame), cam.width, cam.height, "mono8", 1, f.labels));
                sink.emit(&topics::camera_info(i), stamp, camera_info(header(&frame), cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy));
            }
            let pts = self.box_particles_now();
            let (x, y, z): (Vec<f32>, Vec<f32>, Vec<f32>) = (pts.iter().map(|p| p.x).collect(), pts.iter().map(|p| p.y).collect(), pts.iter().map(|p| p.z).collect());
            let object = vec![1u32; pts.len()];
            if let Ok(b) = CloudBuilder::new(pts.len()).column("x", &x).and_then(|b| b.column("y", &y)).and_then(|b| b.column("z", &z)).and_then(|b| b.column("object", &object)) {
                sink.emit(&topics::SIM_PARTICLES, stamp, b.build(header(BASE_FRAME)));
            }
            let mut poses = vec![TransformStamped { header: header(BASE_FRAME), child_frame_id: "object_1".into(), transform: ros_transform(&self.world.box_pose()) }];
            for (k, p) in self.world.loose_poses().iter().enumerate() {
                poses.push(TransformStamped { header: header(BASE_FRAME), child_frame_id: format!("object_1_loose_{k}"), transform: ros_transform(p) });
            }
            poses.push(TransformStamped { header: header(BASE_FRAME), child_frame_id: "rod".into(), transform: ros_transform(&self.world.rod_pose()) });
            sink.emit(&topics::SIM_OBJECT_POSES, stamp, TFMessage { transforms: poses });
        }
    }
}
