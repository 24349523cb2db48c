//! Scripted interactions: pushes described the way the paper's macro-actions are (a direction, a
//! contact point, a length), turned into end-effector waypoints and driven to completion.

use nalgebra::{Isometry3, Vector3};

use crate::episode::{Episode, Sink};
use crate::scene::{BOX_HALF_EXTENTS, EE_PUSH_HEIGHT_M, ROD_RADIUS_M};
use crate::world::{ControllerConfig, EeTarget};

/// A straight push of the box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Direction of the push in the base frame, radians from +x.
    pub angle_rad: f32,
    /// Offset of the contact line from the box centre, perpendicular to the push (metres).
    pub contact_offset_m: f32,
    /// How far the end effector travels once in contact (metres).
    pub length_m: f32,
    /// The run-up at push height before the rod reaches the box's face (metres):
    /// [`PUSH_APPROACH_M`] by default.
    pub approach_m: f32,
}

/// The default run-up of a push: the rod starts 1 cm before the box's face, so that a push
/// phase's first contact comes a few steps in (from 3 cm the first contact comes at history
/// step 19, and 20 history steps hold only a step or two of contact).
pub const PUSH_APPROACH_M: f32 = 0.01;

impl Push {
    /// Waypoints: above the start, down to push height, through the push, and back up.
    pub fn waypoints(&self, box_pose: &Isometry3<f32>) -> Vec<EeTarget> {
        let u = Vector3::new(self.angle_rad.cos(), self.angle_rad.sin(), 0.0);
        let perp = Vector3::new(-u.y, u.x, 0.0);
        let (bx, by) = (box_pose.rotation * Vector3::x(), box_pose.rotation * Vector3::y());
        // The box's extent along the push direction (support distance of the OBB).
        let reach = BOX_HALF_EXTENTS[0] * u.dot(&bx).abs() + BOX_HALF_EXTENTS[1] * u.dot(&by).abs();
        let centre = Vector3::new(box_pose.translation.x, box_pose.translation.y, EE_PUSH_HEIGHT_M);
        let start = centre - u * (reach + ROD_RADIUS_M + self.approach_m) + perp * self.contact_offset_m;
        let end = start + u * (self.approach_m + self.length_m);
        let up = Vector3::new(0.0, 0.0, 0.06);
        let at = |p: Vector3<f32>| EeTarget { position: p, yaw_rad: self.angle_rad };
        vec![at(start + up), at(start), at(end), at(end + up)]
    }
}

/// Drives the end effector through `waypoints`, each until it is within 1 mm and 0.01 rad of it
/// (see [`drive_to`] for `slack_steps`). Returns the number of steps taken.
pub fn run_waypoints<S: Sink>(episode: &mut Episode, waypoints: &[EeTarget], slack_steps: u64, sink: &mut S) -> u64 {
    waypoints.iter().map(|w| drive_to(episode, *w, slack_steps, sink, |_| {})).sum()
}

/// Physics steps the simulated controller needs to bring the end effector from `from` (position,
/// yaw) to `to` at its speed limits: position and yaw move together, so the slower of the two.
pub fn steps_to_reach(controller: &ControllerConfig, dt_s: f32, from: (Vector3<f32>, f32), to: &EeTarget) -> u64 {
    let distance = (to.position - from.0).norm();
    let turn = crate::world::wrap_angle(to.yaw_rad - from.1).abs();
    let seconds = (distance / controller.max_speed_m_s).max(turn / controller.max_yaw_rate_rad_s);
    (seconds / dt_s).ceil() as u64
}

/// Drives the end effector to one waypoint, until it is within 1 mm and 0.01 rad of it, calling
/// `each_step` after every physics step. Returns the steps taken. It gives up after the steps the
/// controller needs at its speed limits ([`steps_to_reach`]) plus `slack_steps`. (The yaw turns
/// at most 0.5 rad/s and the position at most 5 cm/s. A waypoint reached in position only could
/// leave the gripper turning through the push that followed; a fixed budget cut long transits
/// short, so the next waypoint's descent began early and dragged the rod onto the box, where it
/// slid up in the grip for the rest of the episode.)
pub fn drive_to<S: Sink>(episode: &mut Episode, waypoint: EeTarget, slack_steps: u64, sink: &mut S, mut each_step: impl FnMut(&Episode)) -> u64 {
    episode.command(waypoint);
    let target = episode.world().target();
    let world = episode.world();
    let budget = steps_to_reach(&episode.config().world.controller, world.dt_s(), (world.ee_pose().translation.vector, world.ee_yaw()), &target) + slack_steps;
    let mut steps = 0;
    for _ in 0..budget {
        episode.step(sink);
        steps += 1;
        each_step(episode);
        let yaw_left = crate::world::wrap_angle(episode.world().ee_yaw() - target.yaw_rad).abs();
        if (episode.world().ee_pose().translation.vector - target.position).norm() < 1e-3 && yaw_left < 0.01 {
            break;
        }
    }
    steps
}

/// Lets the world run `steps` physics steps with the current target.
pub fn wait<S: Sink>(episode: &mut Episode, steps: u64, sink: &mut S) {
    for _ in 0..steps {
        episode.step(sink);
    }
}

/// A push in the dense-packing tray: from the robot's side (-x), the held object moves along +x
/// toward an object's centre, over the tray's low front wall, then backs out and lifts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackingPush {
    /// Centre (x, y) of the object pushed toward.
    pub object_centre: [f32; 2],
    /// The object's half extent along x.
    pub object_half_x: f32,
    /// Sideways offset of the contact from the object's centre line (metres).
    pub lateral_offset_m: f32,
    /// How far the held object travels past first contact (metres).
    pub length_m: f32,
}

impl PackingPush {
    pub fn waypoints(&self) -> Vec<EeTarget> {
        use crate::scene::{EE_PACKING_HEIGHT_M, PACKING_HELD};
        let held_half_x = match PACKING_HELD.shape {
            crate::scene::HeldShape::Cuboid { half } => half[0],
            crate::scene::HeldShape::Capsule { radius, .. } => radius,
        };
        let x0 = self.object_centre[0] - self.object_half_x - held_half_x - 0.02;
        let y = self.object_centre[1] + self.lateral_offset_m;
        let start = Vector3::new(x0, y, EE_PACKING_HEIGHT_M);
        let end = start + Vector3::new(0.02 + self.length_m, 0.0, 0.0);
        let up = Vector3::new(0.0, 0.0, 0.06);
        let at = |p: Vector3<f32>| EeTarget { position: p, yaw_rad: 0.0 };
        vec![at(start + up), at(start), at(end), at(start), at(start + up)]
    }
}

/// The authors' insertion, run once the end effector has passed their y threshold: lower,
/// open the gripper, lift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Insertion {
    /// How far the end effector goes down before opening (4 cm in the authors' script; the
    /// workspace's floor may stop it sooner: in dense packing 5 mm below the push height, the
    /// held object's bottom 1 mm above the tray's floor).
    pub lower_m: f32,
    /// Steps between opening and lifting (0.1 s: the gripper opening).
    pub open_steps: u64,
    /// How far the end effector goes up after opening (10 cm: the bubbles clear of the tray).
    pub lift_m: f32,
    /// Steps to let the tray settle after the lift (1 s).
    pub settle_steps: u64,
}

impl Default for Insertion {
    fn default() -> Self {
        Insertion { lower_m: 0.04, open_steps: 24, lift_m: 0.10, settle_steps: 240 }
    }
}

/// Runs `insertion` from where the end effector is now: lowers it straight down (yaw kept),
/// opens the grip ([`Episode::release_held`]), lifts it, lets the world settle; each move as
/// [`drive_to`] with `slack_steps`. Returns the steps taken.
pub fn insert_held<S: Sink>(episode: &mut Episode, insertion: &Insertion, slack_steps: u64, sink: &mut S) -> u64 {
    let (at, yaw_rad) = (episode.world().ee_pose().translation.vector, episode.world().ee_yaw());
    let mut steps = drive_to(episode, EeTarget { position: at - Vector3::z() * insertion.lower_m, yaw_rad }, slack_steps, sink, |_| {});
    episode.release_held();
    wait(episode, insertion.open_steps, sink);
    let low = episode.world().ee_pose().translation.vector;
    steps += insertion.open_steps;
    steps += drive_to(episode, EeTarget { position: low + Vector3::z() * insertion.lift_m, yaw_rad }, slack_steps, sink, |_| {});
    wait(episode, insertion.settle_steps, sink);
    steps + insertion.settle_steps
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::EpisodeConfig;
    use crate::scene::BoxConfig;

    struct Nothing;
    impl Sink for Nothing {
        fn emit<M: msgs::RosMessage>(&mut self, _: &msgs::topics::Topic<M>, _: msgs::builtin_interfaces::Time, _: M) {}
    }

    #[test]
    fn a_waypoint_is_reached_in_position_and_yaw_however_far_it_is() {
        let c = ControllerConfig::default();
        // 40 cm at 5 cm/s is 8 s, 1920 steps at 240 Hz; turning 1 rad at 0.5 rad/s takes 2 s.
        let to = EeTarget { position: Vector3::new(0.4, 0.0, 0.0), yaw_rad: 1.0 };
        assert_eq!(steps_to_reach(&c, 1.0 / 240.0, (Vector3::zeros(), 0.0), &to), 1920);
        let turn = EeTarget { position: Vector3::new(0.01, 0.0, 0.0), yaw_rad: -1.0 };
        assert_eq!(steps_to_reach(&c, 1.0 / 240.0, (Vector3::zeros(), 0.0), &turn), 480);
        // Across the box, high above it, and turning: more than the fixed 1200 steps a waypoint
        // was given before, which stopped short and started the next waypoint early.
        let mut ep = Episode::new(EpisodeConfig::box_pushing(BoxConfig::Box3, 3));
        let start = ep.world().ee_pose().translation.vector;
        let far = EeTarget { position: Vector3::new(1.0 - start.x, -start.y, 0.2), yaw_rad: 2.5 };
        let steps = drive_to(&mut ep, far, 100, &mut Nothing, |_| {});
        assert!(steps > 1200, "{steps}");
        assert!((ep.world().ee_pose().translation.vector - ep.world().target().position).norm() < 1e-3);
        assert!(crate::world::wrap_angle(ep.world().ee_yaw() - 2.5).abs() < 0.01, "yaw {}", ep.world().ee_yaw());
    }
}
