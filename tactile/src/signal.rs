//! The point-wise tactile signal of paper eq. 4: for each particle, `<q_x, q_y, Q_x, Q_y, |Q|>`,
//! where `q` is the local shear vector (the flow at the particle's pixel), `Q_x, Q_y` the mean of
//! the local vectors over the membrane, and `|Q| = sqrt(max|q_x|^2 + max|q_y|^2)` over it.

use serde::{Deserialize, Serialize};

use crate::image::FlowView;
use crate::membrane::ParticlePixels;

/// The membrane-wide part of the signal: `(Q_x, Q_y, |Q|)`.
pub fn global_shear(flow: &FlowView) -> [f32; 3] {
    let (mut sx, mut sy, mut mx, mut my) = (0.0f64, 0.0f64, 0.0f32, 0.0f32);
    let n = (flow.width() * flow.height()).max(1) as f64;
    for v in 0..flow.height() {
        for u in 0..flow.width() {
            let [x, y] = flow.at(u, v);
            sx += x as f64;
            sy += y as f64;
            mx = mx.max(x.abs());
            my = my.max(y.abs());
        }
    }
    [(sx / n) as f32, (sy / n) as f32, (mx * mx + my * my).sqrt()]
}

/// One signal per particle pixel, in pixel order.
pub fn point_signals(flow: &FlowView, pixels: &ParticlePixels) -> Vec<[f32; 5]> {
    let [qx, qy, q] = global_shear(flow);
    pixels
        .pixels
        .iter()
        .map(|&(u, v)| {
            let [x, y] = if u < flow.width() && v < flow.height() { flow.at(u, v) } else { [0.0, 0.0] };
            [x, y, qx, qy, q]
        })
        .collect()
}

/// Normalisation statistics of the signal, computed on a training set and stored with the model.
/// Applied as the authors' code does: standardise, clip to +-2, divide by 2 (so values lie in
/// [-1, 1]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    pub mean: [f32; 5],
    pub scale: [f32; 5],
}

impl Normalizer {
    /// Mean and standard deviation per component (a constant component gets scale 1).
    pub fn fit(samples: &[[f32; 5]]) -> Normalizer {
        let n = samples.len().max(1) as f64;
        let mut mean = [0.0f64; 5];
        for s in samples {
            for k in 0..5 {
                mean[k] += s[k] as f64 / n;
            }
        }
        let mut var = [0.0f64; 5];
        for s in samples {
            for k in 0..5 {
                var[k] += (s[k] as f64 - mean[k]).powi(2) / n;
            }
        }
        let scale = var.map(|v| if v.sqrt() > 1e-9 { v.sqrt() as f32 } else { 1.0 });
        Normalizer { mean: mean.map(|m| m as f32), scale }
    }

    pub fn apply(&self, x: &[f32; 5]) -> [f32; 5] {
        std::array::from_fn(|k| ((x[k] - self.mean[k]) / self.scale[k]).clamp(-2.0, 2.0) / 2.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::sensor_msgs::Image;

    fn flow_image(w: u32, h: u32, f: impl Fn(u32, u32) -> [f32; 2]) -> Image {
        let mut data = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let [x, y] = f(u, v);
                data.extend_from_slice(&x.to_le_bytes());
                data.extend_from_slice(&y.to_le_bytes());
            }
        }
        Image { height: h, width: w, encoding: "32FC2".into(), step: 8 * w, data, ..Default::default() }
    }

    #[test]
    fn uniform_shear() {
        // (1, -2) everywhere: q = Q = (1, -2), |Q| = sqrt(1 + 4) = 2.2360680.
        let img = flow_image(4, 3, |_, _| [1.0, -2.0]);
        let f = FlowView::new(&img, "/bubble_1/flow").unwrap();
        let s = point_signals(&f, &ParticlePixels { pixels: vec![(0, 0), (3, 2)] });
        for p in s {
            assert_eq!(p[..4], [1.0, -2.0, 1.0, -2.0]);
            assert!((p[4] - 5f32.sqrt()).abs() < 1e-6);
        }
    }

    #[test]
    fn one_sheared_pixel() {
        // A 2x2 field with (3, 0) at (1, 0), zero elsewhere, and (0, -1) at (0, 1):
        // Q = ((3 + 0) / 4, (0 - 1) / 4) = (0.75, -0.25); |Q| = sqrt(3^2 + 1^2) = sqrt(10).
        let img = flow_image(2, 2, |u, v| match (u, v) {
            (1, 0) => [3.0, 0.0],
            (0, 1) => [0.0, -1.0],
            _ => [0.0, 0.0],
        });
        let f = FlowView::new(&img, "flow").unwrap();
        let s = point_signals(&f, &ParticlePixels { pixels: vec![(1, 0), (0, 0)] });
        assert_eq!(s[0][..4], [3.0, 0.0, 0.75, -0.25]);
        assert_eq!(s[1][..2], [0.0, 0.0]);
        assert!((s[0][4] - 10f32.sqrt()).abs() < 1e-6);
    }

    #[test]
    fn nan_flow_counts_as_no_measurement_and_wrong_encoding_is_named() {
        let img = flow_image(2, 1, |u, _| if u == 0 { [f32::NAN, 1.0] } else { [2.0, 1.0] });
        let f = FlowView::new(&img, "flow").unwrap();
        // NaN read as 0: Q_x = (0 + 2) / 2 = 1.
        assert_eq!(global_shear(&f)[0], 1.0);
        let mut bad = img.clone();
        bad.encoding = "16UC1".into();
        assert!(FlowView::new(&bad, "/bubble_1/flow").err().unwrap().to_string().contains("32FC2"));
    }

    #[test]
    fn normaliser_standardises_clips_and_halves() {
        // Component 0 takes 0 and 2: mean 1, std 1; a value of 10 standardises to 9, clips to 2,
        // halves to 1. Component 1 is constant: scale 1.
        let n = Normalizer::fit(&[[0.0, 5.0, 0.0, 0.0, 0.0], [2.0, 5.0, 0.0, 0.0, 0.0]]);
        assert_eq!(n.mean[..2], [1.0, 5.0]);
        assert_eq!(n.scale[..2], [1.0, 1.0]);
        let y = n.apply(&[10.0, 5.0, 0.0, 0.0, 0.0]);
        assert_eq!(y[..2], [1.0, 0.0]);
        assert_eq!(n.apply(&[1.5, 4.0, 0.0, 0.0, 0.0])[..2], [0.25, -0.5]);
    }
}
