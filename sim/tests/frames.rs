//! The published frames agree with the world: a bubble camera's pose in the base frame is the
//! reported end-effector pose composed with the bubble's extrinsic on /tf_static, as a consumer
//! (the tactile encoder) will compute it.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use msgs::builtin_interfaces::Time;
use msgs::geometry_msgs::{Pose, PoseStamped};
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

fn iso(p: &Pose) -> Isometry3<f32> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(p.orientation.w as f32, p.orientation.x as f32, p.orientation.y as f32, p.orientation.z as f32));
    Isometry3::from_parts(Translation3::new(p.position.x as f32, p.position.y as f32, p.position.z as f32), q)
}

#[test]
fn bubble_camera_pose_from_published_frames_matches_the_world() {
    for cfg in [EpisodeConfig::box_pushing(BoxConfig::Box2, 4), EpisodeConfig::dense_packing(4)] {
        let mut ep = Episode::new(cfg);
        let mut f = Frames::default();
        while f.pose.is_none() {
            ep.step(&mut f);
        }
        let ee = iso(&f.pose.unwrap().pose);
        let tf = f.tf.unwrap();
        for b in [1u8, 2] {
            let t = tf.transforms.iter().find(|t| t.child_frame_id == format!("bubble_{b}_depth_optical_frame")).unwrap();
            assert_eq!(t.header.frame_id, "panda_hand_tcp");
            let tr = &t.transform;
            let extrinsic = iso(&Pose {
                position: msgs::geometry_msgs::Point { x: tr.translation.x, y: tr.translation.y, z: tr.translation.z },
                orientation: tr.rotation,
            });
            let published = ee * extrinsic;
            let truth = ep.world().ee_pose() * BubbleModel::camera_in_ee(b, ep.world().held_object());
            assert!((published.translation.vector - truth.translation.vector).norm() < 1e-5, "bubble {b} position");
            assert!(published.rotation.angle_to(&truth.rotation) < 1e-4, "bubble {b} orientation");
        }
    }
}
