//! Parameters of the franka_bridge node (ROS parameter file or `-p name:=value`): which driver it
//! talks to, and the safety limits every published target obeys.

use node_runtime::NodeConfig;
use serde::Deserialize;

/// Which controller the bridge commands; each picks default topic names (all remappable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum Profile {
    /// franka_ros2's `cartesian_impedance_example_controller` (`~/equilibrium_pose`) and
    /// `franka_robot_state_broadcaster` (`~/current_pose`).
    #[serde(rename = "franka_ros2")]
    FrankaRos2,
    /// crisp_controllers: `target_pose` in, `current_pose` out.
    #[serde(rename = "crisp")]
    Crisp,
    /// Reads franka_ros2's pose, logs the targets and publishes none: a first run on hardware.
    /// The robot is taken to follow each target exactly (see `core`).
    #[serde(rename = "dry_run")]
    DryRun,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrankaBridgeConfig {
    /// `franka_ros2`, `crisp` or `dry_run`.
    pub profile: Profile,
    /// The robot base frame: plans and measured poses in any other frame are rejected
    /// (`fr3_link0` on an FR3).
    pub base_frame: String,
    /// The workspace, a box in the base frame: every target stays inside it. The floor keeps the
    /// held rod or object above the table.
    pub workspace_min_m: [f64; 3],
    pub workspace_max_m: [f64; 3],
    /// Largest translation of one planned step (the paper's steps: 6-7.5 mm pushing, 2.5 mm
    /// packing); a plan with a larger step is rejected whole.
    pub max_step_m: f64,
    /// Largest yaw change of one planned step.
    pub max_step_yaw_rad: f64,
    /// Most steps a plan may carry (packing: horizon 80).
    pub max_plan_steps: usize,
    /// Most approach poses a plan may carry (lift, above the start, descend).
    pub max_approach_poses: usize,
    /// Speed of the target (libfranka allows 3.0 m/s; the simulated controller 0.05 m/s).
    pub max_speed_m_s: f64,
    /// Yaw rate of the target (libfranka allows 2.5 rad/s).
    pub max_yaw_rate_rad_s: f64,
    /// A target is never further than this from the measured pose; a robot that falls further
    /// behind (held, collided, pushed away) stops the plan.
    pub max_target_offset_m: f64,
    pub max_target_yaw_offset_rad: f64,
    /// How far a measured pose or an approach pose may tilt from "gripper pointing down".
    pub max_tilt_rad: f64,
    /// A step (or approach pose) is reached when the measured pose is this close to its target.
    pub reach_tolerance_m: f64,
    pub reach_tolerance_yaw_rad: f64,
    /// A step not reached within this time is reported as it is and the plan goes on.
    pub step_timeout_s: f64,
    /// With no robot pose for this long the bridge publishes no target and drops its plan.
    pub pose_timeout_s: f64,
    /// Control ticks per second: each may move the target by `max_speed_m_s / rate_hz`.
    pub rate_hz: f64,
    /// Seconds between status lines (counters); 0 turns them off.
    pub status_period_s: f64,
}

impl Default for FrankaBridgeConfig {
    fn default() -> Self {
        FrankaBridgeConfig {
            profile: Profile::FrankaRos2,
            base_frame: "panda_link0".into(),
            workspace_min_m: [0.2, -0.4, 0.08],
            workspace_max_m: [0.8, 0.4, 0.5],
            max_step_m: 0.01,
            max_step_yaw_rad: 0.1,
            max_plan_steps: 100,
            max_approach_poses: 8,
            max_speed_m_s: 0.05,
            max_yaw_rate_rad_s: 0.5,
            max_target_offset_m: 0.02,
            max_target_yaw_offset_rad: 0.2,
            max_tilt_rad: 0.15,
            reach_tolerance_m: 0.002,
            reach_tolerance_yaw_rad: 0.02,
            step_timeout_s: 1.0,
            pose_timeout_s: 0.2,
            rate_hz: 50.0,
            status_period_s: 10.0,
        }
    }
}

fn positive(fields: &[(&str, f64)]) -> Result<(), String> {
    match fields.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
        Some((name, v)) => Err(format!("{name} must be a number > 0, got {v}")),
        None => Ok(()),
    }
}

impl NodeConfig for FrankaBridgeConfig {
    fn validate(&self) -> Result<(), String> {
        if self.base_frame.is_empty() {
            return Err("base_frame must name the robot base frame".into());
        }
        for (axis, (lo, hi)) in ["x", "y", "z"]
            .iter()
            .zip(self.workspace_min_m.iter().zip(&self.workspace_max_m))
        {
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(format!("workspace_min_m and workspace_max_m: {axis} must be finite with min < max, got [{lo}, {hi}]"));
            }
        }
        positive(&[
            ("max_step_m", self.max_step_m),
            ("max_step_yaw_rad", self.max_step_yaw_rad),
            ("max_speed_m_s", self.max_speed_m_s),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s),
            ("max_target_offset_m", self.max_target_offset_m),
            ("max_target_yaw_offset_rad", self.max_target_yaw_offset_rad),
            ("max_tilt_rad", self.max_tilt_rad),
            ("reach_tolerance_m", self.reach_tolerance_m),
            ("reach_tolerance_yaw_rad", self.reach_tolerance_yaw_rad),
            ("step_timeout_s", self.step_timeout_s),
            ("pose_timeout_s", self.pose_timeout_s),
            ("rate_hz", self.rate_hz),
        ])?;
        node_runtime::params::check_non_negative(&[("status_period_s", self.status_period_s)])?;
        if self.max_plan_steps == 0 {
            return Err("max_plan_steps must be >= 1".into());
        }
        // The robot must be able to come within the tolerance of a target the bound allows.
        if self.reach_tolerance_m >= self.max_target_offset_m {
            return Err(format!(
                "reach_tolerance_m ({}) must be < max_target_offset_m ({})",
                self.reach_tolerance_m, self.max_target_offset_m
            ));
        }
        if self.reach_tolerance_yaw_rad >= self.max_target_yaw_offset_rad {
            return Err(format!(
                "reach_tolerance_yaw_rad ({}) must be < max_target_yaw_offset_rad ({})",
                self.reach_tolerance_yaw_rad, self.max_target_yaw_offset_rad
            ));
        }
        if self.max_tilt_rad >= std::f64::consts::FRAC_PI_2 {
            return Err(format!(
                "max_tilt_rad must be < pi/2 (a gripper pointing down), got {}",
                self.max_tilt_rad
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(FrankaBridgeConfig::default().validate(), Ok(()));
        let bad = |c: FrankaBridgeConfig| c.validate().unwrap_err();
        assert!(bad(FrankaBridgeConfig {
            max_step_m: 0.0,
            ..Default::default()
        })
        .contains("max_step_m"));
        assert!(bad(FrankaBridgeConfig {
            pose_timeout_s: f64::NAN,
            ..Default::default()
        })
        .contains("pose_timeout_s"));
        assert!(bad(FrankaBridgeConfig {
            workspace_min_m: [0.2, 0.5, 0.08],
            ..Default::default()
        })
        .contains("y must be"));
        assert!(bad(FrankaBridgeConfig {
            reach_tolerance_m: 0.05,
            ..Default::default()
        })
        .contains("reach_tolerance_m"));
        assert!(bad(FrankaBridgeConfig {
            base_frame: String::new(),
            ..Default::default()
        })
        .contains("base_frame"));
    }

    #[test]
    fn profiles_are_read_by_their_ros_names() {
        let c: FrankaBridgeConfig = serde_yaml::from_str("profile: dry_run").unwrap();
        assert_eq!(c.profile, Profile::DryRun);
        let c: FrankaBridgeConfig = serde_yaml::from_str("profile: crisp").unwrap();
        assert_eq!(c.profile, Profile::Crisp);
        assert!(serde_yaml::from_str::<FrankaBridgeConfig>("profile: deoxys").is_err());
        assert!(
            serde_yaml::from_str::<FrankaBridgeConfig>("max_speed: 1.0").is_err(),
            "unknown keys are errors"
        );
    }
}
