//! The committed tactile checkpoints load with their config, and encode a signal to 5 numbers.

use std::path::Path;

use robopack_model::tactile_ae::{load, to_tensor};
use tch::Device;

#[test]
fn committed_tactile_checkpoints_load_and_encode() {
    for task in ["box_pushing", "dense_packing"] {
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
