//! The published frames agree with the world: a bubble camera's pose in the base frame is the
//! reported end-effector pose composed with the bubble's extrinsic on /tf_static, as a consumer
//! (the tactile encoder) will compute it.

use nalgebra::Isometry3;

use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::PoseStamped;
use msgs::tf2_msgs::TFMessage;
use msgs::topics::Topic;
use msgs::RosMessage;
use sim::bubble::BubbleModel;
use sim::episode::{Episode, EpisodeConfig, Sink};
use sim::scene::BoxConfig;

#[derive(Default)]
struct Frames {
    pose: Option<PoseStamped>,
    tf: Option<TFMessage>,
}

impl Sink for Frames {
    fn emit<M: RosMessage>(&mut self, topic: &Topic<M>, _: Time, msg: M) {
        let any = &msg as &dyn std::any::Any;
        if topic.name == "/franka_robot_state_broadcaster/current_pose" && self.pose.is_none() {
            self.pose = any.downcast_ref::<PoseStamped>().cloned();
        }
        if topic.name == "/tf_static" {
            self.tf = any.downcast_ref::<TFMessage>().cloned();
        }
    }
}

#[test]
fn bubble_camera_pose_from_published_frames_matches_the_world() {
    for cfg in [EpisodeConfig::box_pushing(BoxConfig::Box2, 4), EpisodeConfig::dense_packing(4)] {
        let mut ep = Episode::new(cfg);
        let mut f = Frames::default();
        while f.pose.is_none() {
            ep.step(&mut f);
        }
        let ee: Isometry3<f32> = f.pose.unwrap().pose.try_into().expect("the world publishes unit quaternions");
        let tf = f.tf.unwrap();
        for b in [1u8, 2] {
            let t = tf.transforms.iter().find(|t| t.child_frame_id == format!("bubble_{b}_depth_optical_frame")).unwrap();
            assert_eq!(t.header.frame_id, "panda_hand_tcp");
            let extrinsic: Isometry3<f32> = t.transform.try_into().expect("the world publishes unit quaternions");
            let published = ee * extrinsic;
            let truth = ep.world().ee_pose() * BubbleModel::camera_in_ee(b, ep.world().held_object());
            assert!((published.translation.vector - truth.translation.vector).norm() < 1e-5, "bubble {b} position");
            assert!(published.rotation.angle_to(&truth.rotation) < 1e-4, "bubble {b} orientation");
        }
    }
}

#[test]
fn camera_info_projects_world_points_onto_their_pixels() {
    // Project the box's top-face corners (4 mm inside) with the published K and extrinsic: where
    // nothing nearer hides the point (the gripper may), the rendered mask says "object 1" at that
    // pixel and the depth there is the point's z (within the rounding to a pixel).
    let ep = Episode::new(EpisodeConfig::box_pushing(BoxConfig::Box1, 2));
    let scene = ep.scene();
    let pose = ep.world().box_pose();
    let h = sim::scene::BOX_HALF_EXTENTS;
    let mut checked = 0;
    for cam in &ep.config().cameras {
        let info = cam.pinhole.camera_info(Default::default());
        let frame = cam.render(&scene);
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let p_world = pose * nalgebra::Point3::new(sx * (h[0] - 0.004), sy * (h[1] - 0.004), h[2] - 0.001);
            let p = cam.pose.inverse_transform_point(&p_world);
            let (u, v) = (info.k[0] * (p.x / p.z) as f64 + info.k[2], info.k[4] * (p.y / p.z) as f64 + info.k[5]);
            let (ui, vi) = (u.round() as u32, v.round() as u32);
            let i = (vi * info.width + ui) as usize;
            let depth_m = frame.depth_mm[i] as f32 / 1000.0;
            if depth_m < p.z - 0.01 && frame.labels[i] == 0 {
                continue; // occluded by the robot
            }
            assert_eq!(frame.labels[i], 1, "{} pixel ({u:.2}, {v:.2}) of a box corner", cam.name);
            assert!((depth_m - p.z).abs() < 0.006, "{}: depth {depth_m} vs {}", cam.name, p.z);
            checked += 1;
        }
    }
    assert!(checked >= 12, "only {checked} of 16 corner views were unoccluded");
}
