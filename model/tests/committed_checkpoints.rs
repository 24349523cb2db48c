//! The committed tactile checkpoints load with their config, and encode a signal to 5 numbers.

use std::path::Path;

use robopack_model::tactile_ae::{load, to_tensor};
use tch::Device;

#[test]
fn committed_tactile_checkpoints_load_and_encode() {
    for task in ["box_pushing", "dense_packing", "box_pushing_fixed"] {
        let stem = Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints/tactile").join(task);
        let (_vs, model, meta) = load(&stem, Device::Cpu).unwrap_or_else(|e| panic!("{task}: {e}"));
        assert_eq!((meta.config.hidden_dim, meta.config.latent_dim), (32, 5));
        assert!(meta.validation_mse.is_some_and(|m| m < 0.01), "{task}: held-out MSE {:?}", meta.validation_mse);
        let z = tch::no_grad(|| model.encode(&to_tensor(&[[0.0; 5]], Device::Cpu)));
        assert_eq!(z.size(), [1, 5]);
        // The most common signal, no contact (all zeros raw), normalised as stored, reconstructs
        // closely: the decoder undoes the encoder where the training data was.
        let rest: [f32; 5] = std::array::from_fn(|k| ((0.0 - meta.norm_mean[k]) / meta.norm_scale[k]).clamp(-2.0, 2.0) / 2.0);
        let x = to_tensor(&[rest], Device::Cpu);
        let err = tch::no_grad(|| model.reconstruct(&x).mse_loss(&x, tch::Reduction::Mean).double_value(&[]));
        assert!(err < 0.01, "{task}: reconstruction error {err}");
    }
}

#[test]
fn the_inference_wrapper_normalises_like_training_and_batches() {
    use robopack_model::tactile_ae::TactileEncoder;
    let stem = Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints/tactile/box_pushing");
    let enc = TactileEncoder::load(&stem, Device::Cpu).unwrap();
    let (_vs, model, meta) = load(&stem, Device::Cpu).unwrap();
    let raw = [[0.0f32; 5], [1.5, -0.5, 0.2, -0.1, 2.0], [-30.0, 30.0, 5.0, -5.0, 40.0]];
    let codes = enc.encode(&raw);
    assert_eq!(codes.len(), 3);
    for (x, z) in raw.iter().zip(&codes) {
        // By hand: standardise, clip to +-2, halve; then the encoder alone.
        let n: [f32; 5] = std::array::from_fn(|k| ((x[k] - meta.norm_mean[k]) / meta.norm_scale[k]).clamp(-2.0, 2.0) / 2.0);
        let want = Vec::<f32>::try_from(tch::no_grad(|| model.encode(&to_tensor(&[n], Device::Cpu))).view([-1])).unwrap();
        // A batch of 3 and a batch of 1 may round differently in the matrix product.
        assert!(z.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6), "{z:?} vs {want:?}");
    }
    let alone = &enc.encode(&raw[1..2])[0];
    assert!(alone.iter().zip(&codes[1]).all(|(a, b)| (a - b).abs() < 1e-6));
    assert!(enc.encode(&[]).is_empty());
}

#[test]
fn committed_dynamics_checkpoints_load_and_predict() {
    use robopack_model::estimator::{sample_physics0, TouchStep};
    use robopack_model::checkpoint;
    use robopack_model::task::Task;
    use tch::{Kind, Tensor};
    // box_pushing_rod has the rod as a third tool (`held_object_particles`).
    for (stem, task, objects_in_scene, tool_count, no_tactile) in [
        ("box_pushing", Task::BoxPushing, 1, 2, false),
        ("box_pushing_no_tactile", Task::BoxPushing, 1, 2, true),
        ("dense_packing", Task::DensePacking, 6, 2, false),
        ("dense_packing_no_tactile", Task::DensePacking, 6, 2, true),
        ("box_pushing_rod", Task::BoxPushing, 1, 3, false),
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("checkpoints/dynamics").join(stem);
        let (model, meta) = checkpoint::load(&path, Device::Cpu).unwrap_or_else(|e| panic!("{stem}: {e}"));
        assert_eq!((meta.config.task, meta.config.no_tactile), (task, no_tactile));
        // The record says what it was trained on: the simulator's particles, and the rod as a
        // graph object exactly where the scene has a third tool.
        assert_eq!(meta.schema_version, checkpoint::SCHEMA_VERSION, "{stem}");
        assert!(meta.config.ground_truth, "{stem}");
        assert_eq!(meta.config.held_object_particles, tool_count == 3, "{stem}");
        // The latest epoch of the run reads as well.
        let last = checkpoint::load_meta(&checkpoint::last_stem(&path)).unwrap_or_else(|e| panic!("{stem}.last: {e}"));
        assert_eq!(last.config.model, meta.config.model, "{stem}");
        assert_eq!((meta.layout.objects, meta.layout.tools, meta.layout.points), (objects_in_scene, tool_count, 20));
        assert!(meta.best_validation.is_finite() && meta.epochs > 0, "{stem}: {meta:?}");
        // Objects 10 cm apart in a row (a box, or the tray's objects), each a 5 x 4 grid of
        // particles 2 cm apart, and the tools (two bubbles, and the rod where the model has it) in
        // a line 5 cm behind the first, pushing 5 mm: every output finite and moved by less than
        // the bounds allow (5 cm per step).
        let n = 20 * objects_in_scene;
        let objects = Tensor::from_slice(&(0..n).flat_map(|i| [0.45 + 0.02 * (i % 5) as f32, 0.10 * (i / 20) as f32 + 0.02 * (i % 20 / 5) as f32, 0.03]).collect::<Vec<f32>>()).view([1, n, 3]);
        let t = 20 * tool_count;
        let tools = Tensor::from_slice(&(0..t).flat_map(|i| [0.40, -0.03 + 0.0015 * i as f32, 0.03]).collect::<Vec<f32>>()).view([1, t, 3]);
        let tools_now = &tools + Tensor::from_slice(&[0.005f32, 0.0, 0.0]).view([1, 1, 3]);
        let codes = Tensor::zeros([1, t, 5], (Kind::Float, Device::Cpu));
        let physics0 = sample_physics0(1, objects_in_scene, meta.config.model.physics_dim, 0.1, 0, Device::Cpu);
        let state = tch::no_grad(|| model.estimator.step(&model.estimator.initial_state(&objects, &physics0), &TouchStep { tools_prev: &tools, tools_now: &tools_now, codes_prev: &codes, codes_now: &codes }));
        let moved = (&state.objects - &objects).abs().max().double_value(&[]);
        assert!(moved.is_finite() && moved < 0.05 + 0.03, "{stem}: moved {moved}");
        let paths = Tensor::stack(&[tools.shallow_clone(), tools_now.shallow_clone(), &tools_now + 0.005], 1).repeat([2, 1, 1, 1]);
        let out = tch::no_grad(|| model.predictor.rollout(&state.objects, &state.physics, &paths));
        assert_eq!(out.size(), [2, 2, n, 3]);
        assert!(out.isfinite().all().int64_value(&[]) == 1);
    }
}
