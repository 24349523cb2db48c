//! Parameters of the point_tracker node (ROS parameter file or `-p name:=value`).

use std::collections::{BTreeMap, HashMap};

use msgs::geometry::{isometry_from_xyz_qxyzw, GeometryError};
use nalgebra::Isometry3;
use node_runtime::NodeConfig;
use serde::Deserialize;
use tracker::TrackerConfig;

/// The two tasks, each with its column of the appendix-F hyperparameter table.
pub const TASKS: [&str; 2] = ["box_pushing", "dense_packing"];

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PointTrackerConfig {
    /// `box_pushing` (rigid, no scale) or `dense_packing` (per-axis scale for soft objects):
    /// selects [`TrackerConfig::box_pushing`] or [`TrackerConfig::dense_packing`].
    pub task: String,
    /// Which cameras to fuse (`/cam_<i>/...`), in order.
    pub cameras: Vec<usize>,
    /// Frame of the output particles and the parent of the camera frames on /tf_static.
    pub base_frame: String,
    /// Use the colour image as the appearance feature of the alignment term; a view then also
    /// needs its colour image with the depth's stamp.
    pub use_color: bool,
    /// Messages of one camera frame set: stamps within this of each other (the simulator and a
    /// hardware-synchronised rig stamp all cameras alike).
    pub sync_tolerance_s: f64,
    /// How long (stamp time, measured by newer camera messages) a frame set waits for a camera
    /// that has not delivered before it is tracked with the cameras present.
    pub max_wait_s: f64,
    /// A camera without a depth image for this long is reported stopped and no longer waited for.
    pub stale_after_s: f64,
    /// Camera extrinsics used when /tf_static has none: optical frame name ->
    /// `[x, y, z, qx, qy, qz, qw]`, the frame's pose in `base_frame`.
    pub extrinsics: BTreeMap<String, Vec<f64>>,
    /// Seconds between status lines (frame sets in and out, drops, tracking time); 0 turns them off.
    pub status_period_s: f64,
}

impl Default for PointTrackerConfig {
    fn default() -> Self {
        PointTrackerConfig {
            task: "box_pushing".into(),
            cameras: vec![0, 1, 2, 3],
            base_frame: "panda_link0".into(),
            use_color: true,
            sync_tolerance_s: 0.005,
            max_wait_s: 0.1,
            stale_after_s: 1.0,
            extrinsics: BTreeMap::new(),
            status_period_s: 10.0,
        }
    }
}

impl PointTrackerConfig {
    /// The hyperparameters of the configured task (`validate` has checked the name).
    pub fn tracker_config(&self) -> TrackerConfig {
        tracker_config_for(&self.task).unwrap_or_default()
    }
}

/// The hyperparameters of a task by name; `None` for an unknown task.
pub fn tracker_config_for(task: &str) -> Option<TrackerConfig> {
    match task {
        "box_pushing" => Some(TrackerConfig::box_pushing()),
        "dense_packing" => Some(TrackerConfig::dense_packing()),
        _ => None,
    }
}

impl NodeConfig for PointTrackerConfig {
    fn validate(&self) -> Result<(), String> {
        if tracker_config_for(&self.task).is_none() {
            return Err(format!("task must be one of {TASKS:?}, got '{}'", self.task));
        }
        if self.cameras.is_empty() {
            return Err("cameras must list at least one camera index".into());
        }
        let mut sorted = self.cameras.clone();
        sorted.sort();
        sorted.dedup();
        if sorted.len() != self.cameras.len() {
            return Err(format!("cameras lists a camera twice: {:?}", self.cameras));
        }
        if self.base_frame.is_empty() {
            return Err("base_frame must name a frame".into());
        }
        node_runtime::params::check_non_negative(&[
            ("sync_tolerance_s", self.sync_tolerance_s),
            ("max_wait_s", self.max_wait_s),
            ("stale_after_s", self.stale_after_s),
            ("status_period_s", self.status_period_s),
        ])?;
        node_runtime::params::check_stale_after(self.stale_after_s, self.max_wait_s)?;
        self.extrinsic_poses().map(|_| ()).map_err(|e| e.to_string())
    }
}

impl PointTrackerConfig {
    /// The `extrinsics` as poses, each checked by [`isometry_from_xyz_qxyzw`] (finite, unit
    /// quaternion, never normalised); the error names the parameter
    /// (`extrinsics.cam_0_color_optical_frame.qw is NaN`).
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
        assert_eq!(PointTrackerConfig::default().validate(), Ok(()));
        let bad = |c: PointTrackerConfig| c.validate().unwrap_err();
        assert!(bad(PointTrackerConfig { task: "stacking".into(), ..Default::default() }).contains("task"));
        assert!(bad(PointTrackerConfig { cameras: vec![0, 0], ..Default::default() }).contains("cameras"));
        assert!(bad(PointTrackerConfig { cameras: vec![], ..Default::default() }).contains("cameras"));
        assert!(bad(PointTrackerConfig { max_wait_s: f64::NAN, ..Default::default() }).contains("max_wait_s"));
        assert!(bad(PointTrackerConfig { stale_after_s: 0.01, ..Default::default() }).contains("stale_after_s"));
        let mut ex = BTreeMap::new();
        ex.insert("cam_0_color_optical_frame".to_string(), vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        assert!(bad(PointTrackerConfig { extrinsics: ex, ..Default::default() }).contains("extrinsics.cam_0_color_optical_frame"));
    }

    #[test]
    fn the_task_selects_the_hyperparameter_column() {
        let c = PointTrackerConfig { task: "dense_packing".into(), ..Default::default() };
        assert!(c.tracker_config().use_scale);
        assert!(!PointTrackerConfig::default().tracker_config().use_scale);
    }
}
