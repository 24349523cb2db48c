//! A committed bag replayed through the state_estimator's core, stepping on frames as training
//! did: its estimates equal the library's offline loop along the same episode (the loop
//! `eval-latents` runs, [`EstimatorRun`] from the first paired frame with touch only), and the
//! memory it carries is what makes them.
//!
//! The particles are the simulator's (`/sim/particles`, what the committed checkpoints were
//! trained on); the touch is the tactile encoder's core over the bag's bubble topics, as
//! `/robopack/tactile` carries it, with the checkpoint's own tactile autoencoder.

mod common;

use std::path::Path;

use episodes::{load_episode, EpisodeSource, ParticleSource};
use msgs::topics;
use robopack_model::data::EpisodeData;
use robopack_model::estimator::{sample_physics0, EstimatorRun};
use rosbag2::Bag;
use state_estimator::config::{StateEstimatorConfig, StepSource, Vision};
use state_estimator::core::{Estimate, EstimateKind, EstimatorCore};
use tactile_encoder::config::TactileEncoderConfig;
use tactile_encoder::core::{CoreConfig as EncoderConfig, EncoderCore};
use tch::Device;

const SEED: u64 = 9_000_000;

/// The offline loop: objects and physics after each step, from the first step.
fn offline(name: &str, episode: &EpisodeData) -> Vec<(Vec<[f32; 3]>, Vec<f32>)> {
    let (model, meta) = common::load(name);
    let l = meta.layout;
    let physics0 = sample_physics0(1, l.objects, meta.config.model.physics_dim, meta.config.model.physics_init_std, SEED, Device::Cpu);
    let first = &episode.steps[0];
    let mut run = EstimatorRun::start(&model.estimator, &first.objects, &first.tools, &first.codes, &physics0, meta.config.no_tactile);
    let mut out = vec![(run.objects(), run.physics())];
    for s in &episode.steps[1..] {
        run.step(&model.estimator, &s.tools, &s.codes);
        out.push((run.objects(), run.physics()));
    }
    out
}

/// The bag's messages through the node's core in log order, every stamp moved by `shift_ns`:
/// ground-truth particles as `/robopack/particles`, the encoder's frames as `/robopack/tactile`.
fn replay(core: &mut EstimatorCore, bag: &Path, tactile_checkpoint: &str, shift_ns: i64) -> Vec<Estimate> {
    let encoder = tactile_encoder_core(tactile_checkpoint);
    let mut encoder = encoder;
    let mut out = Vec::new();
    for m in Bag::open(bag).unwrap().messages().unwrap() {
        let bubble = |name: fn(u8) -> String| topics::BUBBLES.iter().copied().find(|&b| m.topic == name(b));
        let frames = if let Some(b) = bubble(|b| topics::bubble_depth(b).name.to_string()) {
            encoder.on_depth(b, msgs::cdr::decode(&m.data).unwrap()).unwrap()
        } else if let Some(b) = bubble(|b| topics::bubble_flow(b).name.to_string()) {
            encoder.on_flow(b, msgs::cdr::decode(&m.data).unwrap()).unwrap()
        } else if let Some(b) = bubble(|b| topics::bubble_depth_info(b).name.to_string()) {
            encoder.on_camera_info(b, &msgs::cdr::decode(&m.data).unwrap()).unwrap();
            Vec::new()
        } else if m.topic == topics::TF_STATIC.name.as_ref() {
            encoder.on_tf_static(&msgs::cdr::decode(&m.data).unwrap()).unwrap();
            Vec::new()
        } else if m.topic == topics::CURRENT_POSE.name.as_ref() {
            encoder.on_pose(&msgs::cdr::decode(&m.data).unwrap(), &m.topic).unwrap()
        } else if m.topic == topics::SIM_PARTICLES.name.as_ref() {
            let mut cloud: msgs::sensor_msgs::PointCloud2 = msgs::cdr::decode(&m.data).unwrap();
            cloud.header.stamp = msgs::builtin_interfaces::Time::from_nanos(cloud.header.stamp.as_nanos() + shift_ns);
            out.extend(core.on_particles(&cloud, 0).unwrap());
            continue;
        } else {
            continue;
        };
        for mut f in frames {
            f.stamp = msgs::builtin_interfaces::Time::from_nanos(f.stamp.as_nanos() + shift_ns);
            // Partial frames can come out of stamp order; the core refuses those, as the node would.
            let _ = core.on_tactile(&f.to_cloud().unwrap(), 0);
        }
    }
    out.extend(core.finish());
    out
}

fn tactile_encoder_core(checkpoint: &str) -> EncoderCore<robopack_model::tactile_ae::TactileEncoder> {
    let encoder = robopack_model::tactile_ae::TactileEncoder::load(Path::new(checkpoint), Device::Cpu).unwrap();
    EncoderCore::new(EncoderConfig::from_params(&TactileEncoderConfig::default()), encoder)
}

fn max_difference(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

fn frames_params() -> StateEstimatorConfig {
    StateEstimatorConfig { step_source: StepSource::Frames, vision: Vision::StartOnly, seed: SEED, ..Default::default() }
}

/// Replays `bag` through a core on checkpoint `name` and checks every estimate against the
/// offline loop; returns the core and its estimates.
fn equal_to_offline(name: &str, bag: &str) -> (EstimatorCore, Vec<Estimate>, String) {
    let (_, meta) = common::load(name);
    let bag = common::root().join(bag);
    let source = EpisodeSource { tactile_checkpoint: Path::new(&meta.tactile_checkpoint), particles: ParticleSource::of(true), held: None };
    let episode = load_episode(&bag, &source).unwrap();
    let expected = offline(name, &episode);
    let mut core = common::core(name, frames_params());
    let got = replay(&mut core, &bag, &meta.tactile_checkpoint, 0);
    assert_eq!(got.len(), expected.len(), "one estimate per paired frame ({} steps in the episode); stats {:?}", episode.steps.len(), core.stats);
    assert_eq!(got[0].kind, EstimateKind::Start);
    let mut worst = 0.0f32;
    for (k, (e, (objects, physics))) in got.iter().zip(&expected).enumerate() {
        assert_eq!(e.step, k as u32);
        assert_eq!(e.stamp.as_nanos(), episode.steps[k].stamp_ns, "estimate {k} is at its frame's stamp");
        let d = max_difference(&e.physics, physics).max(max_difference(e.objects.as_flattened(), objects.as_flattened()));
        assert!(d <= 1e-5, "{name}: estimate {k} differs from the offline loop's by {d}");
        worst = worst.max(d);
    }
    let moved = max_difference(&got.last().unwrap().physics, &got[0].physics);
    assert!(moved > 1e-3, "the physics vectors moved along the episode ({moved})");
    println!("{name} over {}: {} estimates, largest difference from the offline loop {worst:e}; {:?}", bag.display(), got.len(), core.stats);
    (core, got, meta.tactile_checkpoint)
}

#[test]
fn dense_packing_estimates_equal_the_offline_loop_of_eval_latents() {
    // The dense-packing checkpoint has no push band: eval-latents runs exactly this loop.
    equal_to_offline("dense_packing", "bags/dense_packing/dense_packing_rows_2x3_seed1");
}

#[test]
fn box_pushing_estimates_equal_the_offline_loop_and_the_memory_is_carried() {
    // eval-latents cuts box-pushing episodes to the push phases (the checkpoint's push band),
    // which needs the whole episode's lowest bubble height; online every paired frame is a step.
    let bag = "bags/box_pushing/box_pushing_box_1_seed0";
    let (mut core, first, tactile_checkpoint) = equal_to_offline("box_pushing", bag);

    // The memory is carried: the estimate after step k, computed instead from a cleared memory
    // (xi_0 and a zero LSTM state) at step k-1's particles and touch, is another one.
    let (model, meta) = common::load("box_pushing");
    let source = EpisodeSource { tactile_checkpoint: Path::new(&meta.tactile_checkpoint), particles: ParticleSource::of(true), held: None };
    let episode = load_episode(&common::root().join(bag), &source).unwrap();
    let physics0 = sample_physics0(1, 1, 16, meta.config.model.physics_init_std, SEED, Device::Cpu);
    let k = episode.steps.len() - 1;
    let prev = &episode.steps[k - 1];
    let mut cleared = EstimatorRun::start(&model.estimator, &first[k - 1].objects, &prev.tools, &prev.codes, &physics0, false);
    cleared.step(&model.estimator, &episode.steps[k].tools, &episode.steps[k].codes);
    let d = max_difference(&cleared.physics(), &first[k].physics);
    assert!(d > 1e-3, "with the memory cleared before step {k} the physics differs by only {d}");

    // `~/reset` and the same messages again (later in time): the first run's estimates.
    core.reset();
    let again = replay(&mut core, &common::root().join(bag), &tactile_checkpoint, 1_000_000_000_000);
    assert_eq!(again.len(), first.len());
    for (k, (a, b)) in again.iter().zip(&first).enumerate() {
        assert_eq!(a.step, b.step);
        assert_eq!(max_difference(&a.physics, &b.physics), 0.0, "estimate {k} after the reset");
        assert_eq!(max_difference(a.objects.as_flattened(), b.objects.as_flattened()), 0.0, "estimate {k} after the reset");
    }
}
