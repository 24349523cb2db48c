//! Parameters of the state_estimator node (ROS parameter file or `-p name:=value`).

use node_runtime::NodeConfig;
use serde::Deserialize;

/// What advances the estimator by one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum StepSource {
    /// One step per `/robopack/action` (ExecutedAction from franka_bridge), with the tactile frame
    /// nearest the step's end: the closed loop.
    #[serde(rename = "actions")]
    Actions,
    /// One step per `/robopack/particles` frame, with the tactile frame nearest it and the tool
    /// motion between frames as the action: how the models were trained, for recordings made
    /// without the bridge (the committed bags, any bag of the perception topics).
    #[serde(rename = "frames")]
    Frames,
}

/// When a tracked frame replaces the estimator's own object particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Vision {
    /// Box pushing: `between_pushes`; dense packing: `start_only` (the paper's settings).
    #[serde(rename = "task_default")]
    TaskDefault,
    /// Every tracked frame.
    #[serde(rename = "every_frame")]
    EveryFrame,
    /// Tracked frames taken while the robot is not pushing: at least `push_gap_s` after the last
    /// executed step (or, stepping on frames, the last step whose bubbles moved more than
    /// `still_motion_m`).
    #[serde(rename = "between_pushes")]
    BetweenPushes,
    /// Only the first tracked frame after the start or a `~/reset`.
    #[serde(rename = "start_only")]
    StartOnly,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateEstimatorConfig {
    /// The dynamics checkpoint: path stem of `<stem>.safetensors` + `<stem>.json` (`robopack
    /// train -o` writes one), relative to the working directory.
    pub checkpoint: String,
    /// `cpu` or `cuda[:N]`.
    pub device: String,
    /// libtorch intra-op threads; 1 suits batch 1.
    pub torch_threads: i32,
    /// `actions` or `frames`.
    pub step_source: StepSource,
    /// `task_default`, `every_frame`, `between_pushes` or `start_only`.
    pub vision: Vision,
    /// A step (an action's end, or a particle frame) is paired with the nearest tactile frame
    /// within this (training paired within 20 ms); without one the step is skipped.
    pub tactile_tolerance_s: f64,
    /// A step waits at most this long (wall time) for a tactile frame after its stamp before it
    /// is paired with what has arrived.
    pub max_wait_s: f64,
    /// `between_pushes`: a tracked frame counts as between pushes when the last step of motion is
    /// at least this much older.
    pub push_gap_s: f64,
    /// Stepping on frames: a step whose bubble particles moved less than this (mean, metres) is
    /// not motion, for `between_pushes`.
    pub still_motion_m: f64,
    /// Stepping on actions: a step that does not directly follow the previous one (the first of
    /// a push) starts from the tactile frame nearest its end minus the last step's duration, or
    /// minus this before any step has been timed.
    pub first_step_duration_s: f64,
    /// Seed of the initial physics vectors `xi_0 ~ N(0, physics_init_std^2)` drawn at each start
    /// (the same at every start and reset; `eval-latents` seeds its first episode with 9000000).
    pub seed: u64,
    /// Seconds between status lines (steps, pairing skew, dropped and bad messages); 0 turns
    /// them off.
    pub status_period_s: f64,
}

impl Default for StateEstimatorConfig {
    fn default() -> Self {
        StateEstimatorConfig {
            checkpoint: "model/checkpoints/dynamics/box_pushing".into(),
            device: "cpu".into(),
            torch_threads: 1,
            step_source: StepSource::Actions,
            vision: Vision::TaskDefault,
            tactile_tolerance_s: 0.02,
            max_wait_s: 0.2,
            push_gap_s: 0.5,
            still_motion_m: 0.0005,
            first_step_duration_s: 0.15,
            seed: 9_000_000,
            status_period_s: 10.0,
        }
    }
}

impl NodeConfig for StateEstimatorConfig {
    fn validate(&self) -> Result<(), String> {
        if self.checkpoint.is_empty() {
            return Err("checkpoint must name a checkpoint stem".into());
        }
        if self.torch_threads < 1 {
            return Err(format!("torch_threads must be >= 1, got {}", self.torch_threads));
        }
        node_runtime::params::check_non_negative(&[
            ("tactile_tolerance_s", self.tactile_tolerance_s),
            ("max_wait_s", self.max_wait_s),
            ("push_gap_s", self.push_gap_s),
            ("still_motion_m", self.still_motion_m),
            ("first_step_duration_s", self.first_step_duration_s),
            ("status_period_s", self.status_period_s),
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(StateEstimatorConfig::default().validate(), Ok(()));
        let bad = |c: StateEstimatorConfig| c.validate().unwrap_err();
        assert!(bad(StateEstimatorConfig { tactile_tolerance_s: f64::NAN, ..Default::default() }).contains("tactile_tolerance_s"));
        assert!(bad(StateEstimatorConfig { push_gap_s: -1.0, ..Default::default() }).contains("push_gap_s"));
        assert!(bad(StateEstimatorConfig { checkpoint: String::new(), ..Default::default() }).contains("checkpoint"));
    }

    #[test]
    fn modes_parse_from_their_ros_names() {
        let c: StateEstimatorConfig = serde_yaml::from_str("step_source: frames\nvision: start_only\n").unwrap();
        assert_eq!((c.step_source, c.vision), (StepSource::Frames, Vision::StartOnly));
        assert!(serde_yaml::from_str::<StateEstimatorConfig>("vision: sometimes\n").is_err());
    }
}
