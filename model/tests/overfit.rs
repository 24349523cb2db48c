//! A tiny overfit run: one short synthetic push, a small network, the paper's training procedure
//! (random history length, estimator then predictor): the loss must fall by 100x.

use robopack_model::data::{EpisodeData, SequenceBatch, StepData, Window};
use robopack_model::config::{DynamicsConfig, SceneLayout};
use robopack_model::estimator::sample_physics0;
use robopack_model::checkpoint::Dynamics;
use robopack_model::rng::Rng;
use robopack_model::training::{optimizer, sequence_loss};
use tch::Device;

/// 12 steps: two bubbles move +4 mm in x per step; the box, 8 mm ahead, is reached at step 2 and
/// then moves with them. Codes are 1 while in contact.
fn push_episode() -> EpisodeData {
    let layout = SceneLayout { objects: 1, tools: 2, points: 20 };
    let grid = |x0: f32, y0: f32, s: f32| -> Vec<[f32; 3]> { (0..20).map(|i| [x0 + s * (i % 5) as f32, y0 + s * (i / 5) as f32, 0.02]).collect() };
    let steps = (0..12)
        .map(|i| {
            let tool_x = 0.30 + 0.004 * i as f32;
            let box_x = 0.33 + 0.004 * (i as f32 - 2.0).max(0.0);
            let contact = if i >= 2 { 1.0 } else { 0.0 };
            StepData {
                stamp_ns: i as i64,
                objects: grid(box_x, -0.03, 0.015),
                tools: [grid(tool_x, 0.01, 0.003), grid(tool_x, -0.02, 0.003)].concat(),
                codes: vec![[contact; 5]; 40],
                held: None,
            }
        })
        .collect();
    EpisodeData { name: "synthetic".into(), scenario: "box_1".into(), layout, steps }
}

#[test]
fn one_sequence_is_learned_down_to_a_hundredth_of_its_loss() {
    tch::manual_seed(0);
    let ep = push_episode();
    ep.validate().unwrap();
    let cfg = DynamicsConfig { hidden_dim: 32, lstm_hidden: 32, ..Default::default() };
    let model = Dynamics::new(&cfg, ep.layout, Device::Cpu).unwrap();
    let eps = [ep];
    let batch = SequenceBatch::new(&eps, &[Window { episode: 0, start: 0 }], 12, Device::Cpu);
    let physics0 = sample_physics0(1, 1, 16, 0.1, 0, Device::Cpu);
    let eval = |k| tch::no_grad(|| sequence_loss(&model, &batch, k, false, &physics0).double_value(&[]));
    let before: f64 = (0..12).map(eval).sum::<f64>() / 12.0;
    let mut opt = optimizer(&model, 5e-4);
    let mut rng = Rng::new(1);
    // Adam at the paper's 5e-4, halved every 100 iterations so the last ones settle.
    for i in 0..500 {
        if i > 0 && i % 100 == 0 {
            opt.set_lr(5e-4 / f64::powi(2.0, i / 100));
        }
        let loss = sequence_loss(&model, &batch, rng.below(12), false, &physics0);
        opt.backward_step(&loss);
    }
    println!("per k: {:?}", (0..12).map(|k| (eval(k) * 1e6 * 100.0).round() / 100.0).collect::<Vec<_>>());
    let after: f64 = (0..12).map(eval).sum::<f64>() / 12.0;
    println!("loss {:.3} mm^2 -> {:.5} mm^2", before * 1e6, after * 1e6);
    assert!(after < before / 100.0, "loss {before:e} -> {after:e}");
}

