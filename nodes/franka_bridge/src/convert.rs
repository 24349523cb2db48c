//! Wire <-> domain, checked: measured poses and plans in (every number finite, the base frame,
//! unit quaternions pointing the gripper down; `msgs::geometry` rejects a NaN or non-unit
//! quaternion, never normalising it), targets and executed steps out. Pure, no DDS.

use msgs::builtin_interfaces::Time;
use msgs::geometry::GeometryError;
use msgs::geometry_msgs::{Pose, PoseStamped, Vector3 as RosVector3};
use msgs::robopack_msgs::{ActionPlan, ActionStep, ExecutedAction};
use msgs::std_msgs::Header;
use nalgebra::{Isometry3, Translation3, Vector3};

use crate::config::FrankaBridgeConfig;
use crate::core::{
    down_orientation, yaw_if_down, EePose, Executed, Plan, RejectKind, Rejection, Step,
};

/// A gripper-down pose from a wire pose; `what` names it in the error (`approach[2]`).
fn ee_pose(pose: &Pose, what: &str, max_tilt_rad: f64) -> Result<EePose, (RejectKind, String)> {
    let iso: Isometry3<f64> = Isometry3::try_from(*pose).map_err(|e: GeometryError| {
        let kind = if matches!(e, GeometryError::NotFinite { .. }) {
            RejectKind::NotFinite
        } else {
            RejectKind::BadApproach
        };
        (kind, e.within(what).to_string())
    })?;
    let yaw_rad = yaw_if_down(&iso.rotation, max_tilt_rad).map_err(|tilt| {
        (
            RejectKind::BadApproach,
            format!("{what} tilts {tilt:.3} rad from pointing down (max_tilt_rad {max_tilt_rad})"),
        )
    })?;
    Ok(EePose {
        position: iso.translation.vector,
        yaw_rad,
    })
}

/// The robot's measured pose: in `base_frame`, finite, a unit quaternion, gripper down.
pub fn measured_from_msg(
    msg: &PoseStamped,
    base_frame: &str,
    max_tilt_rad: f64,
) -> Result<EePose, String> {
    if msg.header.frame_id != base_frame {
        return Err(format!(
            "header.frame_id '{}' is not the base frame {base_frame}",
            msg.header.frame_id
        ));
    }
    ee_pose(&msg.pose, "pose", max_tilt_rad).map_err(|(_, reason)| reason)
}

fn finite(what: impl FnOnce() -> String, v: f64) -> Result<(), Rejection> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Rejection::new(
            RejectKind::NotFinite,
            format!("{} is {v}", what()),
        ))
    }
}

fn step_from_msg(s: &ActionStep, k: usize, config: &FrankaBridgeConfig) -> Result<Step, Rejection> {
    let d = &s.displacement_m;
    for (axis, v) in [("x", d.x), ("y", d.y), ("z", d.z)] {
        finite(|| format!("steps[{k}].displacement_m.{axis}"), v)?;
    }
    finite(|| format!("steps[{k}].yaw_change_rad"), s.yaw_change_rad)?;
    let step = Step {
        displacement_m: Vector3::new(d.x, d.y, d.z),
        yaw_change_rad: s.yaw_change_rad,
    };
    let norm = step.displacement_m.norm();
    if norm > config.max_step_m {
        return Err(Rejection::new(
            RejectKind::StepTooLarge,
            format!(
                "steps[{k}] moves {norm:.4} m (max_step_m {})",
                config.max_step_m
            ),
        ));
    }
    if step.yaw_change_rad.abs() > config.max_step_yaw_rad {
        return Err(Rejection::new(
            RejectKind::StepTooLarge,
            format!(
                "steps[{k}] turns {:.4} rad (max_step_yaw_rad {})",
                step.yaw_change_rad, config.max_step_yaw_rad
            ),
        ));
    }
    Ok(step)
}

/// The checks a plan must pass whatever the robot does: its frame, its sizes, every number
/// finite (the predicted particles included), each step within the bounds, each approach pose a
/// gripper-down pose. The first failure is the reason.
pub fn plan_from_msg(msg: &ActionPlan, config: &FrankaBridgeConfig) -> Result<Plan, Rejection> {
    if msg.header.frame_id != config.base_frame {
        return Err(Rejection::new(
            RejectKind::WrongFrame,
            format!(
                "header.frame_id '{}' is not the base frame {}",
                msg.header.frame_id, config.base_frame
            ),
        ));
    }
    if msg.steps.len() > config.max_plan_steps {
        return Err(Rejection::new(
            RejectKind::TooManySteps,
            format!(
                "{} steps (max_plan_steps {})",
                msg.steps.len(),
                config.max_plan_steps
            ),
        ));
    }
    if msg.approach.len() > config.max_approach_poses {
        return Err(Rejection::new(
            RejectKind::TooManySteps,
            format!(
                "{} approach poses (max_approach_poses {})",
                msg.approach.len(),
                config.max_approach_poses
            ),
        ));
    }
    let k = msg.steps_to_execute as usize;
    if k == 0 || k > msg.steps.len() {
        return Err(Rejection::new(
            RejectKind::StepsToExecute,
            format!(
                "steps_to_execute is {k} with {} steps (must be 1 to the number of steps)",
                msg.steps.len()
            ),
        ));
    }
    finite(|| "predicted_cost".into(), msg.predicted_cost as f64)?;
    let cloud = &msg.predicted_particles;
    if !cloud.is_empty() {
        let points = cloud.read_xyz().map_err(|e| {
            Rejection::new(
                RejectKind::BadParticles,
                format!("predicted_particles: {e}"),
            )
        })?;
        if let Some(i) = points.iter().position(|p| !p.iter().all(|v| v.is_finite())) {
            return Err(Rejection::new(
                RejectKind::NotFinite,
                format!("predicted_particles point {i} is {:?}", points[i]),
            ));
        }
    }
    let steps = msg
        .steps
        .iter()
        .enumerate()
        .map(|(k, s)| step_from_msg(s, k, config))
        .collect::<Result<Vec<_>, _>>()?;
    let approach = msg
        .approach
        .iter()
        .enumerate()
        .map(|(i, p)| {
            ee_pose(p, &format!("approach[{i}]"), config.max_tilt_rad)
                .map_err(|(kind, reason)| Rejection::new(kind, reason))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Plan {
        estimate_step: msg.estimate_step,
        approach,
        steps,
        steps_to_execute: k,
    })
}

/// A target as the controllers take it: the pose in the base frame, gripper down.
pub fn target_to_msg(target: &EePose, base_frame: &str, stamp: Time) -> PoseStamped {
    let iso = Isometry3::from_parts(
        Translation3::from(target.position),
        down_orientation(target.yaw_rad),
    );
    PoseStamped {
        header: Header {
            stamp,
            frame_id: base_frame.to_string(),
        },
        pose: Pose::from(iso),
    }
}

fn step_to_msg(s: &Step) -> ActionStep {
    let d = &s.displacement_m;
    ActionStep {
        displacement_m: RosVector3 {
            x: d.x,
            y: d.y,
            z: d.z,
        },
        yaw_change_rad: s.yaw_change_rad,
    }
}

pub fn executed_to_msg(e: &Executed, base_frame: &str) -> ExecutedAction {
    ExecutedAction {
        header: Header {
            stamp: Time::from_nanos(e.stamp_ns),
            frame_id: base_frame.to_string(),
        },
        step: e.step,
        executed: step_to_msg(&e.executed),
        commanded: step_to_msg(&e.commanded),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::geometry_msgs::{Point, Quaternion};
    use nalgebra::UnitQuaternion;

    fn down_pose(x: f64, y: f64, z: f64, yaw: f64) -> Pose {
        let q = down_orientation(yaw);
        Pose {
            position: Point { x, y, z },
            orientation: q.into(),
        }
    }

    fn plan(steps: &[(f64, f64, f64, f64)]) -> ActionPlan {
        let mut p = ActionPlan::default();
        p.header.frame_id = "panda_link0".into();
        p.steps = steps
            .iter()
            .map(|&(x, y, z, yaw)| ActionStep {
                displacement_m: RosVector3 { x, y, z },
                yaw_change_rad: yaw,
            })
            .collect();
        p.steps_to_execute = steps.len() as u32;
        p
    }

    #[test]
    fn measured_poses_are_checked_and_their_yaw_read() {
        let mut m = PoseStamped {
            pose: down_pose(0.5, 0.1, 0.2, 0.4),
            ..Default::default()
        };
        m.header.frame_id = "panda_link0".into();
        let p = measured_from_msg(&m, "panda_link0", 0.15).unwrap();
        assert!(
            (p.yaw_rad - 0.4).abs() < 1e-12
                && (p.position - Vector3::new(0.5, 0.1, 0.2)).norm() < 1e-15
        );
        assert!(measured_from_msg(&m, "fr3_link0", 0.15)
            .unwrap_err()
            .contains("frame_id"));
        // Identity points the gripper up: a tilt of pi.
        let mut up = m.clone();
        up.pose.orientation = Quaternion::default();
        assert!(measured_from_msg(&up, "panda_link0", 0.15)
            .unwrap_err()
            .contains("tilts 3.142"));
        // Doubled quaternion: norm 2, rejected, not normalised.
        let mut doubled = m.clone();
        let o = &mut doubled.pose.orientation;
        (o.x, o.y, o.z, o.w) = (2.0 * o.x, 2.0 * o.y, 2.0 * o.z, 2.0 * o.w);
        assert!(measured_from_msg(&doubled, "panda_link0", 0.15)
            .unwrap_err()
            .contains("not a unit quaternion"));
        let mut nan = m;
        nan.pose.position.y = f64::NAN;
        assert_eq!(
            measured_from_msg(&nan, "panda_link0", 0.15).unwrap_err(),
            "pose.position.y is NaN"
        );
    }

    #[test]
    fn a_plan_is_rejected_at_its_first_bad_value() {
        let c = FrankaBridgeConfig::default();
        assert!(plan_from_msg(&plan(&[(0.006, 0.0, 0.0, 0.01)]), &c).is_ok());
        let kind = |p: &ActionPlan| plan_from_msg(p, &c).unwrap_err();
        let e = kind(&plan(&[(0.006, 0.0, 0.0, 0.0), (0.0, f64::NAN, 0.0, 0.0)]));
        assert_eq!(
            (e.kind, e.reason.as_str()),
            (RejectKind::NotFinite, "steps[1].displacement_m.y is NaN")
        );
        assert_eq!(
            kind(&plan(&[(0.0, 0.0, 0.0, f64::INFINITY)])).kind,
            RejectKind::NotFinite
        );
        // 0.008 m in x and y: 0.0113 m > 0.01.
        let e = kind(&plan(&[(0.008, 0.008, 0.0, 0.0)]));
        assert_eq!(e.kind, RejectKind::StepTooLarge);
        assert!(e.reason.contains("0.0113 m"), "{e}");
        assert_eq!(
            kind(&plan(&[(0.0, 0.0, 0.0, 0.2)])).kind,
            RejectKind::StepTooLarge
        );
        assert_eq!(
            kind(&plan(&vec![(0.001, 0.0, 0.0, 0.0); 101])).kind,
            RejectKind::TooManySteps
        );
        let mut k0 = plan(&[(0.001, 0.0, 0.0, 0.0)]);
        k0.steps_to_execute = 0;
        assert_eq!(kind(&k0).kind, RejectKind::StepsToExecute);
        let mut frame = plan(&[(0.001, 0.0, 0.0, 0.0)]);
        frame.header.frame_id = "world".into();
        assert_eq!(kind(&frame).kind, RejectKind::WrongFrame);
        let mut cost = plan(&[(0.001, 0.0, 0.0, 0.0)]);
        cost.predicted_cost = f32::NAN;
        assert_eq!(kind(&cost).reason, "predicted_cost is NaN");
    }

    #[test]
    fn approach_poses_must_point_down_with_unit_quaternions() {
        let c = FrankaBridgeConfig::default();
        let mut p = plan(&[(0.001, 0.0, 0.0, 0.0)]);
        p.approach = vec![down_pose(0.5, 0.0, 0.2, 1.0)];
        let got = plan_from_msg(&p, &c).unwrap();
        assert!((got.approach[0].yaw_rad - 1.0).abs() < 1e-12);
        let tilted =
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3) * down_orientation(0.0);
        p.approach[0].orientation = tilted.into();
        let e = plan_from_msg(&p, &c).unwrap_err();
        assert_eq!(e.kind, RejectKind::BadApproach);
        assert!(e.reason.starts_with("approach[0] tilts 0.300 rad"), "{e}");
        p.approach[0].orientation.w = f64::NAN;
        assert_eq!(
            plan_from_msg(&p, &c).unwrap_err().reason,
            "approach[0].orientation.w is NaN"
        );
    }

    #[test]
    fn targets_go_out_gripper_down() {
        let m = target_to_msg(
            &EePose {
                position: Vector3::new(0.4, -0.1, 0.2),
                yaw_rad: 0.5,
            },
            "panda_link0",
            Time::default(),
        );
        let back = measured_from_msg(&m, "panda_link0", 1e-9).unwrap();
        assert!((back.yaw_rad - 0.5).abs() < 1e-12);
        let q = m.pose.orientation;
        assert!(((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt() - 1.0).abs() < 1e-12);
    }
}
