//! The state_estimator's core on hand-made messages: stepping on actions, the vision policies,
//! pairing, and bad input (logged, counted, skipped; never a panic).

mod common;

use common::{action, codes, core, particles, scene, tactile};
use state_estimator::config::{StateEstimatorConfig, StepSource, Vision};
use state_estimator::core::{CoreConfig, EstimateKind, EstimatorCore, InputErrorKind, Notice};

const MS: i64 = 1_000_000;

fn actions_core(vision: Vision) -> EstimatorCore {
    core("box_pushing", StateEstimatorConfig { step_source: StepSource::Actions, vision, ..Default::default() })
}

/// Starts `c` from a tracked frame at t = 1 s with its touch.
fn start(c: &mut EstimatorCore) {
    let (objects, tools) = scene(0.5, 0.0);
    c.on_tactile(&tactile(1000 * MS, &tools, &codes(0.0)), 0).unwrap();
    let e = c.on_particles(&particles(1000 * MS, &objects), 0).unwrap();
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].kind, EstimateKind::Start);
}

#[test]
fn each_executed_action_gives_one_estimate_with_its_step_after_its_tactile_frame() {
    let mut c = actions_core(Vision::StartOnly);
    start(&mut c);
    for k in 0..5u32 {
        let t = 1100 * MS + k as i64 * 100 * MS;
        let (_, tools) = scene(0.5, 0.006 * (k + 1) as f32);
        // The action's end comes before its tactile frame: it waits for it.
        assert!(c.on_action(&action(k, t, 0.006), 0).unwrap().is_empty(), "step {k} waits for the frame at its end");
        let e = c.on_tactile(&tactile(t + 5 * MS, &tools, &codes(0.1 * k as f32)), 0).unwrap();
        assert_eq!(e.len(), 1, "step {k}");
        assert_eq!((e[0].kind, e[0].step, e[0].stamp.as_nanos()), (EstimateKind::Step, k, t));
        assert_eq!(e[0].objects.len(), 20);
        assert_eq!(e[0].physics.len(), 16);
        let msg = e[0].to_msg().unwrap();
        assert_eq!((msg.num_objects, msg.physics_dim, msg.particles.len()), (1, 16, 20));
        assert_eq!(msg.particles.field_names(), ["x", "y", "z", "object"]);
    }
    assert_eq!(c.stats.steps, 5);
    assert!(c.stats.skew_max_ns <= 5 * MS as u64);
}

#[test]
fn a_step_waits_at_most_max_wait_then_is_skipped_without_a_frame() {
    let mut c = actions_core(Vision::StartOnly);
    start(&mut c);
    assert!(c.on_action(&action(0, 1100 * MS, 0.006), 0).unwrap().is_empty());
    // 0.2 s of wall time later, with no tactile frame after 1.1 s: skipped, counted.
    assert!(c.tick(199 * MS).is_empty());
    assert_eq!(c.stats.skipped_no_tactile, 0);
    assert!(c.tick(200 * MS).is_empty());
    assert_eq!(c.stats.skipped_no_tactile, 1);
    assert!(c.take_notices().iter().any(|n| matches!(n, Notice::Skipped { .. })));
    // The next step pairs and goes on.
    let (_, tools) = scene(0.5, 0.012);
    c.on_action(&action(1, 1200 * MS, 0.006), 300 * MS).unwrap();
    assert_eq!(c.on_tactile(&tactile(1200 * MS, &tools, &codes(0.0)), 300 * MS).unwrap().len(), 1);
}

#[test]
fn a_frame_with_one_bubble_is_not_paired_and_a_far_frame_is_not_either() {
    let mut c = actions_core(Vision::StartOnly);
    start(&mut c);
    let (_, tools) = scene(0.5, 0.006);
    c.on_tactile(&tactile(1100 * MS, &tools[..20], &codes(0.0)[..20]), 0).unwrap();
    c.on_action(&action(0, 1100 * MS, 0.006), 0).unwrap();
    assert!(c.finish().is_empty());
    assert_eq!(c.stats.skipped_partial_tactile, 1);
    c.on_tactile(&tactile(1300 * MS, &tools, &codes(0.0)), 0).unwrap();
    c.on_action(&action(1, 1250 * MS, 0.006), 0).unwrap();
    assert!(c.finish().is_empty(), "the nearest frame is 50 ms away; tolerance 20 ms");
    assert_eq!(c.stats.skipped_no_tactile, 1);
}

#[test]
fn between_pushes_takes_tracked_frames_only_while_the_robot_pauses() {
    let mut c = actions_core(Vision::BetweenPushes);
    start(&mut c);
    let (_, tools) = scene(0.5, 0.006);
    c.on_tactile(&tactile(1100 * MS, &tools, &codes(0.2)), 0).unwrap();
    assert_eq!(c.on_action(&action(0, 1100 * MS, 0.006), 0).unwrap().len(), 1);
    // 0.2 s after the step: still pushing (push_gap_s 0.5), ignored.
    let (moved, _) = scene(0.6, 0.0);
    assert!(c.on_particles(&particles(1300 * MS, &moved), 0).unwrap().is_empty());
    assert_eq!(c.stats.observations_ignored, 1);
    // 0.6 s after: between pushes; the particles become the tracked ones.
    let e = c.on_particles(&particles(1700 * MS, &moved), 0).unwrap();
    assert_eq!(e.len(), 1);
    assert_eq!((e[0].kind, e[0].step), (EstimateKind::Observation, 0));
    assert_eq!(e[0].objects, moved);
    // start_only ignores the same frame.
    let mut s = actions_core(Vision::StartOnly);
    start(&mut s);
    assert!(s.on_particles(&particles(1700 * MS, &moved), 0).unwrap().is_empty());
}

#[test]
fn the_first_step_of_a_push_starts_from_the_touch_at_its_start() {
    // The tools travel (the approach, no reported steps) from the start frame's place; the
    // first step of the push starts from the frame nearest its start (its end minus
    // first_step_duration_s, 0.15 s): a frame seen earlier on the way changes nothing, another
    // frame at the start changes the estimate.
    let (_, far) = scene(0.3, 0.0);
    let (_, pushed) = scene(0.5, 0.006);
    let run = |approach: bool, at_start: f32| {
        let mut c = actions_core(Vision::StartOnly);
        start(&mut c);
        if approach {
            c.on_tactile(&tactile(1500 * MS, &far, &codes(0.0)), 0).unwrap();
        }
        c.on_tactile(&tactile(1850 * MS, &scene(at_start, 0.0).1, &codes(0.0)), 0).unwrap();
        c.on_tactile(&tactile(2000 * MS, &pushed, &codes(0.3)), 0).unwrap();
        c.on_action(&action(0, 2000 * MS, 0.006), 0).unwrap().remove(0)
    };
    assert_eq!(run(true, 0.5).physics, run(false, 0.5).physics);
    assert_ne!(run(false, 0.5).physics, run(false, 0.47).physics);
}

#[test]
fn bad_messages_are_rejected_with_the_field_or_topic_named_and_counted() {
    let mut c = actions_core(Vision::StartOnly);
    let (objects, tools) = scene(0.5, 0.0);
    // Another object count: names the checkpoint and the topic.
    let two: Vec<[f32; 3]> = objects.iter().chain(&objects).copied().collect();
    let e = c.on_particles(&particles(900 * MS, &two), 0).unwrap_err();
    assert_eq!(e.kind, InputErrorKind::Layout);
    assert!(e.to_string().contains("/robopack/particles") && e.to_string().contains("box_pushing") && e.reason.contains("2 objects"), "{e}");
    // Wrong point count, NaN positions, NaN codes, missing fields.
    assert_eq!(c.on_particles(&particles(900 * MS, &objects[..15]), 0).unwrap_err().kind, InputErrorKind::Layout);
    let mut nan = objects.clone();
    nan[3][1] = f32::NAN;
    let e = c.on_particles(&particles(900 * MS, &nan), 0).unwrap_err();
    assert_eq!(e.kind, InputErrorKind::NotFinite);
    assert!(e.reason.contains("point 3"), "{e}");
    let mut bad_codes = codes(0.0);
    bad_codes[7][2] = f32::INFINITY;
    assert_eq!(c.on_tactile(&tactile(900 * MS, &tools, &bad_codes), 0).unwrap_err().kind, InputErrorKind::NotFinite);
    let e = c.on_tactile(&particles(900 * MS, &objects), 0).unwrap_err();
    assert!(e.to_string().contains("/robopack/tactile") && e.reason.contains("sensor"), "{e}");
    assert_eq!(c.on_tactile(&tactile(900 * MS, &tools[..30], &codes(0.0)[..30]), 0).unwrap_err().kind, InputErrorKind::Malformed);
    // Actions before the first tracked frame: dropped, counted.
    assert!(c.on_action(&action(0, 950 * MS, 0.0), 0).unwrap().is_empty());
    assert!(c.finish().is_empty());
    assert_eq!(c.stats.dropped_not_started, 1);
    start(&mut c);
    // A repeated action, one out of order, a NaN displacement.
    let e = c.on_action(&action(0, 1100 * MS, 0.0), 0).unwrap_err();
    assert!(e.kind == InputErrorKind::OutOfOrder && e.reason.contains("repeated"), "{e}");
    c.on_action(&action(3, 1200 * MS, 0.0), 0).unwrap();
    assert!(c.on_action(&action(2, 1300 * MS, 0.0), 0).unwrap_err().reason.contains("out of order"));
    assert_eq!(c.on_action(&action(4, 1400 * MS, f64::NAN), 0).unwrap_err().kind, InputErrorKind::NotFinite);
    assert_eq!(c.stats.action_gaps, 1, "steps 1 and 2 never came");
    assert_eq!((c.stats.rejected_layout, c.stats.rejected_not_finite, c.stats.rejected_malformed, c.stats.rejected_out_of_order), (2, 3, 2, 2));
    // It keeps going: a good step after all that.
    c.on_tactile(&tactile(1500 * MS, &tools, &codes(0.0)), 0).unwrap();
    assert_eq!(c.on_action(&action(5, 1500 * MS, 0.0), 0).unwrap().len(), 1);
}

#[test]
fn a_checkpoint_with_the_held_object_among_its_tools_is_refused_by_name() {
    let (model, meta) = common::load("box_pushing_rod");
    let params = StateEstimatorConfig { checkpoint: "box_pushing_rod".into(), ..Default::default() };
    let e = EstimatorCore::new(CoreConfig::from_params(&params, meta.config.task), model, &meta).err().unwrap();
    assert!(e.contains("box_pushing_rod") && e.contains("3 tools") && e.contains("held object"), "{e}");
}

#[test]
fn stepping_on_frames_ignores_actions_and_steps_on_each_paired_frame() {
    let mut c = core("box_pushing", StateEstimatorConfig { step_source: StepSource::Frames, vision: Vision::EveryFrame, ..Default::default() });
    start(&mut c);
    assert!(c.on_action(&action(0, 1100 * MS, 0.006), 0).unwrap().is_empty());
    let (objects, tools) = scene(0.51, 0.006);
    c.on_tactile(&tactile(1200 * MS, &tools, &codes(0.1)), 0).unwrap();
    let e = c.on_particles(&particles(1200 * MS, &objects), 0).unwrap();
    assert_eq!(e.len(), 1);
    assert_eq!((e[0].kind, e[0].step), (EstimateKind::Step, 1));
    assert_eq!(e[0].objects, objects, "every_frame: the tracked particles");
    // Out of order frames are refused.
    assert_eq!(c.on_particles(&particles(1100 * MS, &objects), 0).unwrap_err().kind, InputErrorKind::OutOfOrder);
}
