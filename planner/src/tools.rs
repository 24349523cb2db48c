//! Planned end-effector motion to the model's tool input: where the tool (bubble) particles are
//! at the start of a push and after each of its steps, pure geometry.
//!
//! The gripper points down and turns about the base z axis only (the paper's OSC_POSITION +
//! OSC_YAW, franka_bridge's targets), so an end-effector pose is a position and a yaw, and a
//! tool particle rigidly held by the gripper is `p_base = Rz(yaw) p_ee + position`. This is the
//! rigid-grasp assumption of planning: the rod slips and turns in the bubbles in reality, which is
//! what the learned model accounts for from the object side; the tool input is the commanded path.

use crate::PlannerError;

/// An end-effector pose in the robot base frame with the gripper pointing down: `position` in
/// metres, `yaw_rad` the rotation about the base z axis (0: the EE frame's axes are the base's).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EePose {
    pub position: [f32; 3],
    pub yaw_rad: f32,
}

/// One planned step, what `robopack_msgs/ActionStep` carries: `displacement_m` is the change of
/// the EE position in the base frame, `yaw_change_rad` the change of its yaw (about the EE's own
/// vertical axis, so the EE position is not moved by it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeStep {
    pub displacement_m: [f32; 3],
    pub yaw_change_rad: f32,
}

impl EePose {
    /// The pose after `step`: position + displacement, yaw + yaw change. This is how
    /// franka_bridge integrates steps into its target, so a planned path and an executed one
    /// agree; rotation and translation commute here because the rotation is about the EE itself.
    pub fn after(&self, step: &EeStep) -> EePose {
        let [x, y, z] = self.position;
        let [dx, dy, dz] = step.displacement_m;
        EePose { position: [x + dx, y + dy, z + dz], yaw_rad: self.yaw_rad + step.yaw_change_rad }
    }

    /// A point given in this pose's EE frame, in the base frame: `Rz(yaw) p + position`.
    pub fn to_base(&self, p_ee: [f32; 3]) -> [f32; 3] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [x, y, z] = self.position;
        [x + c * p_ee[0] - s * p_ee[1], y + s * p_ee[0] + c * p_ee[1], z + p_ee[2]]
    }

    /// A base-frame point in this pose's EE frame, the inverse of [`EePose::to_base`]:
    /// `Rz(-yaw) (p - position)`.
    pub fn to_ee(&self, p_base: [f32; 3]) -> [f32; 3] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [dx, dy, dz] = [p_base[0] - self.position[0], p_base[1] - self.position[1], p_base[2] - self.position[2]];
        [c * dx + s * dy, -s * dx + c * dy, dz]
    }
}

/// Base-frame tool particles (`[T*P]` points: every tool's particles, as the model's layout
/// orders them) in the frame of the EE at `ee`, where they stay while the tool is held rigidly.
pub fn tools_in_ee(tools: &[[f32; 3]], ee: &EePose) -> Vec<[f32; 3]> {
    tools.iter().map(|&p| ee.to_ee(p)).collect()
}

/// The tool particles along B candidate paths, flat `[B, H+1, T*P, 3]` (the predictor's
/// `rollout` input): for path b, the particles `tools_in_ee` (from [`tools_in_ee`]) carried by
/// the EE at `starts[b]` and after each of its `horizon` steps `steps[b * horizon..][..horizon]`
/// (`steps` is `[B, H]`, row-major). Each step turns the EE by its yaw change about the EE's own
/// vertical axis, then adds its displacement in the base frame ([`EePose::after`]).
pub fn tool_paths(tools_in_ee: &[[f32; 3]], starts: &[EePose], steps: &[EeStep], horizon: usize) -> Result<Vec<f32>, PlannerError> {
    if steps.len() != starts.len() * horizon {
        return Err(PlannerError::Shape { what: "steps [B, H]", expected: starts.len() * horizon, got: steps.len() });
    }
    let mut out = Vec::with_capacity(starts.len() * (horizon + 1) * tools_in_ee.len() * 3);
    for (b, start) in starts.iter().enumerate() {
        let mut pose = *start;
        for t in 0..=horizon {
            if t > 0 {
                pose = pose.after(&steps[b * horizon + t - 1]);
            }
            out.extend(tools_in_ee.iter().flat_map(|&p| pose.to_base(p)));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_2;

    fn close(got: &[f32], want: &[f32]) {
        assert_eq!(got.len(), want.len());
        assert!(got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-6), "{got:?} vs {want:?}");
    }

    const TOOLS: [[f32; 3]; 2] = [[0.6, 0.0, 0.1], [0.5, -0.02, 0.12]];

    #[test]
    fn identity_pose_and_zero_steps_keep_the_tools_where_they_are() {
        let origin = EePose { position: [0.0; 3], yaw_rad: 0.0 };
        assert_eq!(tools_in_ee(&TOOLS, &origin), TOOLS.to_vec());
        let zero = EeStep { displacement_m: [0.0; 3], yaw_change_rad: 0.0 };
        let ee = EePose { position: [0.5, 0.0, 0.2], yaw_rad: 0.7 };
        let paths = tool_paths(&tools_in_ee(&TOOLS, &ee), &[ee], &[zero; 2], 2).expect("2 steps for 1 path");
        // [B = 1, H + 1 = 3, 2 particles, 3]: the original particles in every frame.
        close(&paths, &TOOLS.concat().repeat(3));
    }

    #[test]
    fn pure_translation_shifts_every_frame_by_the_summed_displacements() {
        let ee = EePose { position: [0.5, 0.0, 0.2], yaw_rad: 0.3 };
        let step = EeStep { displacement_m: [0.01, -0.005, 0.0], yaw_change_rad: 0.0 };
        let paths = tool_paths(&tools_in_ee(&TOOLS, &ee), &[ee, ee], &[step; 4], 2).expect("2 x 2 steps");
        // Frame t of either path: every particle + t (0.01, -0.005, 0); the yaw plays no part.
        let frame = |t: f32| TOOLS.iter().flat_map(|p| [p[0] + 0.01 * t, p[1] - 0.005 * t, p[2]]).collect::<Vec<f32>>();
        let one = [frame(0.0), frame(1.0), frame(2.0)].concat();
        close(&paths, &[one.clone(), one].concat());
    }

    #[test]
    fn yaw_turns_the_tools_about_the_ee_not_the_base_origin() {
        // EE at (0.5, 0, 0.2), yaw 0; a tool particle 0.1 m ahead (+x) and 0.1 m below it,
        // (0.6, 0, 0.1), is (0.1, 0, -0.1) in the EE frame. Turning the EE by +90 degrees moves
        // it to 0.1 m along +y of the EE: (0.5, 0.1, 0.1). Then a step of +1 cm in x with no
        // turn: (0.51, 0.1, 0.1). With the EE at yaw 90 degrees already, the EE-frame
        // coordinates of (0.5, 0.1, 0.1) are again (0.1, 0, -0.1).
        let ee = EePose { position: [0.5, 0.0, 0.2], yaw_rad: 0.0 };
        let held = tools_in_ee(&TOOLS[..1], &ee);
        close(&held.concat(), &[0.1, 0.0, -0.1]);
        let steps = [EeStep { displacement_m: [0.0; 3], yaw_change_rad: FRAC_PI_2 }, EeStep { displacement_m: [0.01, 0.0, 0.0], yaw_change_rad: 0.0 }];
        let paths = tool_paths(&held, &[ee], &steps, 2).expect("2 steps");
        close(&paths, &[0.6, 0.0, 0.1, 0.5, 0.1, 0.1, 0.51, 0.1, 0.1]);
        let turned = EePose { position: [0.5, 0.0, 0.2], yaw_rad: FRAC_PI_2 };
        close(&tools_in_ee(&[[0.5, 0.1, 0.1]], &turned).concat(), &[0.1, 0.0, -0.1]);
    }

    #[test]
    fn composed_steps_equal_one_combined_pose() {
        let ee = EePose { position: [0.45, 0.05, 0.18], yaw_rad: -0.4 };
        let held = tools_in_ee(&TOOLS, &ee);
        let steps = [EeStep { displacement_m: [0.004, 0.003, -0.001], yaw_change_rad: 0.2 }, EeStep { displacement_m: [-0.002, 0.006, 0.0], yaw_change_rad: -0.5 }];
        let paths = tool_paths(&held, &[ee], &steps, 2).expect("2 steps");
        // The EE after both steps: position + 0.002, 0.009, -0.001 and yaw -0.4 + 0.2 - 0.5 = -0.7.
        let combined = EePose { position: [0.452, 0.059, 0.179], yaw_rad: -0.7 };
        let last = &paths[2 * TOOLS.len() * 3..];
        close(last, &held.iter().flat_map(|&p| combined.to_base(p)).collect::<Vec<f32>>());
        // Frame 0 is the particles as given: to_ee and to_base are inverses.
        close(&paths[..TOOLS.len() * 3], &TOOLS.concat());
    }

    #[test]
    fn a_step_count_that_is_not_b_times_h_is_rejected() {
        let ee = EePose { position: [0.0; 3], yaw_rad: 0.0 };
        let step = EeStep { displacement_m: [0.0; 3], yaw_change_rad: 0.0 };
        let err = tool_paths(&TOOLS, &[ee, ee], &[step; 3], 2);
        assert!(matches!(err, Err(PlannerError::Shape { expected: 4, got: 3, .. })), "{err:?}");
    }
}
