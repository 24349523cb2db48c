//! Parameters of the tactile_encoder node (ROS parameter file or `-p name:=value`).

use std::collections::{BTreeMap, HashMap};

use msgs::geometry::{isometry_from_xyz_qxyzw, GeometryError};
use nalgebra::Isometry3;
use node_runtime::NodeConfig;
use serde::Deserialize;

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TactileEncoderConfig {
    /// The autoencoder checkpoint: path stem of `<stem>.safetensors` + `<stem>.json`, relative to
    /// the working directory (`robopack train-tactile -o` writes one).
    pub checkpoint: String,
    /// `cpu` or `cuda[:N]`.
    pub device: String,
    /// libtorch intra-op threads; 1 suits 40 five-value rows per frame.
    pub torch_threads: i32,
    /// Which bubbles to encode (`/bubble_<j>/...`).
    pub bubbles: Vec<u8>,
    /// Frame of the output particles; the end-effector pose is needed unless this is the
    /// bubbles' parent frame on /tf_static.
    pub frame_id: String,
    /// The frame of `/franka_robot_state_broadcaster/current_pose`'s pose (its child frame).
    pub ee_frame: String,
    /// Particles per bubble.
    pub points_per_bubble: usize,
    /// A depth image and a flow field are one frame when their stamps differ by at most this.
    pub depth_flow_tolerance_s: f64,
    /// Frames of different bubbles go into one cloud when their stamps differ by at most this
    /// (half a frame at 30 Hz).
    pub bubble_sync_tolerance_s: f64,
    /// How long a frame waits for the other bubble before it goes out alone.
    pub max_wait_s: f64,
    /// A bubble without a frame for this long is reported stopped, and no longer waited for.
    pub stale_after_s: f64,
    /// Largest gap between a frame's stamp and the nearest end-effector pose.
    pub pose_tolerance_s: f64,
    /// Depth used for a particle whose pixel and neighbourhood have no depth this frame.
    pub fallback_depth_m: f64,
    /// Bubble camera extrinsics used when /tf_static has none: optical frame name ->
    /// `[x, y, z, qx, qy, qz, qw]` relative to `ee_frame`.
    pub extrinsics: BTreeMap<String, Vec<f64>>,
    /// Seconds between status lines (frames in and out, drops, latest shear); 0 turns them off.
    pub status_period_s: f64,
}

impl Default for TactileEncoderConfig {
    fn default() -> Self {
        TactileEncoderConfig {
            checkpoint: "model/checkpoints/tactile/box_pushing".into(),
            device: "cpu".into(),
            torch_threads: 1,
            bubbles: vec![1, 2],
            frame_id: "panda_link0".into(),
            ee_frame: "panda_hand_tcp".into(),
            points_per_bubble: 20,
            depth_flow_tolerance_s: 0.001,
            bubble_sync_tolerance_s: 0.017,
            max_wait_s: 0.1,
            stale_after_s: 0.5,
            pose_tolerance_s: 0.05,
            fallback_depth_m: 0.045,
            extrinsics: BTreeMap::new(),
            status_period_s: 10.0,
        }
    }
}

impl NodeConfig for TactileEncoderConfig {
    fn validate(&self) -> Result<(), String> {
        if self.checkpoint.is_empty() {
            return Err("checkpoint must name a checkpoint stem".into());
        }
        if self.bubbles.is_empty() || self.bubbles.contains(&0) {
            return Err(format!("bubbles must list bubble numbers >= 1, got {:?}", self.bubbles));
        }
        let mut sorted = self.bubbles.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != self.bubbles.len() {
            return Err(format!("bubbles lists a bubble twice: {:?}", self.bubbles));
        }
        if self.torch_threads < 1 {
            return Err(format!("torch_threads must be >= 1, got {}", self.torch_threads));
        }
        if self.points_per_bubble == 0 {
            return Err("points_per_bubble must be >= 1".into());
        }
        node_runtime::params::check_non_negative(&[
            ("depth_flow_tolerance_s", self.depth_flow_tolerance_s),
            ("bubble_sync_tolerance_s", self.bubble_sync_tolerance_s),
            ("max_wait_s", self.max_wait_s),
            ("stale_after_s", self.stale_after_s),
            ("pose_tolerance_s", self.pose_tolerance_s),
            ("status_period_s", self.status_period_s),
        ])?;
        if !(self.fallback_depth_m.is_finite() && self.fallback_depth_m > 0.0) {
            return Err(format!("fallback_depth_m must be > 0, got {}", self.fallback_depth_m));
        }
        node_runtime::params::check_stale_after(self.stale_after_s, self.max_wait_s)?;
        self.extrinsic_poses().map(|_| ()).map_err(|e| e.to_string())
    }
}

impl TactileEncoderConfig {
    /// The `extrinsics` as poses, each checked by [`isometry_from_xyz_qxyzw`] (finite, unit
    /// quaternion, never normalised); the error names the parameter
    /// (`extrinsics.bubble_1_depth_optical_frame.qw is NaN`).
    pub fn extrinsic_poses(&self) -> Result<HashMap<String, Isometry3<f32>>, GeometryError> {
        self.extrinsics
            .iter()
            .map(|(frame, v)| Ok((frame.clone(), isometry_from_xyz_qxyzw(v).map_err(|e| e.within(&format!("extrinsics.{frame}")))?)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(TactileEncoderConfig::default().validate(), Ok(()));
        let bad = |c: TactileEncoderConfig| c.validate().unwrap_err();
        assert!(bad(TactileEncoderConfig { bubbles: vec![1, 1], ..Default::default() }).contains("bubbles"));
        assert!(bad(TactileEncoderConfig { max_wait_s: f64::NAN, ..Default::default() }).contains("max_wait_s"));
        assert!(bad(TactileEncoderConfig { stale_after_s: 0.01, ..Default::default() }).contains("stale_after_s"));
        let mut ex = BTreeMap::new();
        ex.insert("bubble_1_depth_optical_frame".to_string(), vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        assert!(bad(TactileEncoderConfig { extrinsics: ex, ..Default::default() }).contains("extrinsics.bubble_1_depth_optical_frame"));
    }
}
