//! The tracking objective of appendix F for one object and its analytic gradient.
//!
//! Parameters `x = [rx, ry, rz, tx, ty, tz, sx, sy, sz]`: Euler angles (R = Rz Ry Rx), translation,
//! and scale offsets (scale = 1 + s, so that "no deformation" is zero and is what the motion
//! regulariser pulls towards). A point p of the previous frame moves to
//! `p' = R (S o (p - c)) + c + T` with c the previous points' centroid: rotation, scaling and
//! translation about the object, so that R and S do not also translate it.
//!
//! Every term is differentiated by hand: d loss / d p' per point (through the pinhole projection
//! for the pixel terms), then through the transform to the 9 parameters.

use nalgebra::{Matrix3, Point3, Rotation3, Vector3};

use crate::config::TrackerConfig;
use crate::fusion::View;
use crate::kdtree::KdTree;

pub const N_PARAMS: usize = 9;

/// The loss and its terms, weighted as they enter the total.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LossTerms {
    pub depth: f64,
    pub align: f64,
    pub reg: f64,
    pub mask: f64,
    pub total: f64,
}

/// Correspondences of one optimisation, re-found every few steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Correspondences {
    /// Per point: its nearest fused point of the object.
    pub surface: Vec<Option<Point3<f64>>>,
    /// Per view, per mask pixel: the point whose projection is nearest.
    pub mask: Vec<Vec<Option<usize>>>,
}

/// One camera as the objective sees it.
pub struct ProblemView<'a> {
    pub view: &'a View,
    /// Base frame to optical frame.
    rot: Matrix3<f64>,
    trans: Vector3<f64>,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    /// This object's subsampled mask pixels (u, v).
    pub mask_pixels: Vec<[f64; 2]>,
    /// Pixels to normalised image coordinates: 2 / (largest side - 1), so that the image spans
    /// [-1, 1] along its longer side (the grid_sample convention of the PyTorch trackers).
    px_scale: f64,
}

impl<'a> ProblemView<'a> {
    pub fn new(view: &'a View, label: u8, stride: u32) -> Self {
        let inv = view.extrinsic.inverse().cast::<f64>();
        let k = &view.intrinsics;
        let stride = stride.max(1);
        let mut mask_pixels = Vec::new();
        for v in (0..k.height).step_by(stride as usize) {
            for u in (0..k.width).step_by(stride as usize) {
                if view.labels[v as usize * k.width as usize + u as usize] == label {
                    mask_pixels.push([u as f64, v as f64]);
                }
            }
        }
        ProblemView {
            view,
            rot: *inv.rotation.to_rotation_matrix().matrix(),
            trans: inv.translation.vector,
            fx: k.fx as f64,
            fy: k.fy as f64,
            cx: k.cx as f64,
            cy: k.cy as f64,
            mask_pixels,
            px_scale: 2.0 / (k.width.max(k.height).max(2) - 1) as f64,
        }
    }

    /// Pixel of a base-frame point and d(u, v)/d p (2x3, base frame); `None` behind the camera.
    fn project(&self, p: &Point3<f64>) -> Option<([f64; 2], [[f64; 3]; 2])> {
        let c = self.rot * p.coords + self.trans;
        if c.z <= 1e-6 {
            return None;
        }
        let iz = 1.0 / c.z;
        let uv = [self.fx * c.x * iz + self.cx, self.fy * c.y * iz + self.cy];
        // d(u, v)/d(camera point), then through the rotation: J = J_cam * rot.
        let ju = Vector3::new(self.fx * iz, 0.0, -self.fx * c.x * iz * iz);
        let jv = Vector3::new(0.0, self.fy * iz, -self.fy * c.y * iz * iz);
        let (ju, jv) = (self.rot.transpose() * ju, self.rot.transpose() * jv);
        Some((uv, [[ju.x, ju.y, ju.z], [jv.x, jv.y, jv.z]]))
    }
}

/// One object's objective for one frame.
pub struct ObjectProblem<'a> {
    pub config: &'a TrackerConfig,
    /// The previous frame's points and their centroid.
    pub base: Vec<Point3<f64>>,
    pub centroid: Point3<f64>,
    /// This object's fused points in the current frame; `None` when no view saw it.
    pub surface: Option<&'a KdTree>,
    pub views: Vec<ProblemView<'a>>,
    /// Per point: its feature recorded at initialisation (`None` if it had none).
    pub init_features: &'a [Option<Vec<f64>>],
    /// Per point: the views (indices into `views`) where it is visible, fixed for the frame so
    /// that the objective stays smooth during the optimisation.
    pub visible_in: Vec<Vec<usize>>,
}

fn smooth_norm(x: f64, y: f64, z: f64, eps: f64) -> f64 {
    (x * x + y * y + z * z + eps * eps).sqrt()
}

/// Rotation Rz(z) Ry(y) Rx(x) and its three partial derivatives.
fn euler(r: &[f64]) -> (Matrix3<f64>, [Matrix3<f64>; 3]) {
    let rx = *Rotation3::from_axis_angle(&Vector3::x_axis(), r[0]).matrix();
    let ry = *Rotation3::from_axis_angle(&Vector3::y_axis(), r[1]).matrix();
    let rz = *Rotation3::from_axis_angle(&Vector3::z_axis(), r[2]).matrix();
    // d/dθ of a rotation about axis a is [a]x R_a(θ).
    let hat = |a: Vector3<f64>| a.cross_matrix();
    let dx = hat(Vector3::x()) * rx;
    let dy = hat(Vector3::y()) * ry;
    let dz = hat(Vector3::z()) * rz;
    (rz * ry * rx, [rz * ry * dx, rz * dy * rx, dz * ry * rx])
}

/// Depth-term smoothing (m) and mask-term smoothing (px): the norms are made differentiable at 0.
const EPS_M: f64 = 1e-5;
const EPS_PX: f64 = 0.1;

impl ObjectProblem<'_> {
    /// The points moved by parameters `x`.
    pub fn transform(&self, x: &[f64; N_PARAMS]) -> Vec<Point3<f64>> {
        let (r, _) = euler(&x[0..3]);
        let t = Vector3::new(x[3], x[4], x[5]);
        let s = self.scale(x);
        self.base.iter().map(|p| self.centroid + r * (p - self.centroid).component_mul(&s) + t).collect()
    }

    fn scale(&self, x: &[f64; N_PARAMS]) -> Vector3<f64> {
        if self.config.use_scale {
            Vector3::new(1.0 + x[6], 1.0 + x[7], 1.0 + x[8])
        } else {
            Vector3::new(1.0, 1.0, 1.0)
        }
    }

    /// The correspondences at the moved points `points`: each point's nearest observed surface
    /// point (depth term) and each mask pixel's nearest projected point (mask term). They are
    /// held fixed between re-searches, which makes the objective smooth in between.
    pub fn correspondences(&self, points: &[Point3<f64>]) -> Correspondences {
        let surface = points.iter().map(|p| self.surface.and_then(|t| t.nearest(p))).collect();
        let mut uv = Vec::with_capacity(points.len());
        let mask = self
            .views
            .iter()
            .map(|pv| {
                uv.clear();
                uv.extend(points.iter().map(|p| pv.project(p).map(|(x, _)| x)));
                pv.mask_pixels
                    .iter()
                    .map(|pix| {
                        let mut best = (f64::INFINITY, None);
                        for (k, x) in uv.iter().enumerate() {
                            if let Some(x) = x {
                                let d2 = (x[0] - pix[0]).powi(2) + (x[1] - pix[1]).powi(2);
                                if d2 < best.0 {
                                    best = (d2, Some(k));
                                }
                            }
                        }
                        best.1
                    })
                    .collect()
            })
            .collect();
        Correspondences { surface, mask }
    }

    /// Loss at `x` with fixed correspondences; adds d loss / d x into `grad` if given.
    pub fn loss(&self, x: &[f64; N_PARAMS], corr: &Correspondences, grad: Option<&mut [f64; N_PARAMS]>) -> LossTerms {
        let cfg = self.config;
        let n = self.base.len().max(1) as f64;
        let pts = self.transform(x);
        // d loss / d p' per point, accumulated by the terms below.
        let mut gp = vec![Vector3::<f64>::zeros(); pts.len()];
        let mut terms = LossTerms::default();

        // (a) Distance to surface: mean distance to the nearest fused point, in units of
        // `depth_unit_m`.
        if cfg.w_depth != 0.0 {
            let w = cfg.w_depth / cfg.depth_unit_m;
            for (k, (p, t)) in pts.iter().zip(&corr.surface).enumerate() {
                if let Some(t) = t {
                    let d = p - t;
                    let norm = smooth_norm(d.x, d.y, d.z, EPS_M);
                    terms.depth += w * norm / n;
                    gp[k] += d * (w / (n * norm));
                }
            }
        }

        // (b) Appearance alignment with the first frame: min(|f(p') - f_init|, clip) averaged
        // over points, f(p') the mean of the bilinear features of the views that see the point.
        if cfg.w_align != 0.0 {
            for (k, p) in pts.iter().enumerate() {
                let Some(f0) = self.init_features.get(k).and_then(|f| f.as_ref()) else { continue };
                let c = f0.len();
                let (mut f, mut jf) = (vec![0.0; c], vec![Vector3::<f64>::zeros(); c]);
                let (mut s, mut du, mut dv) = (vec![0.0; c], vec![0.0; c], vec![0.0; c]);
                let mut count = 0.0;
                for &vi in &self.visible_in[k] {
                    let pv = &self.views[vi];
                    if pv.view.feature_channels != c {
                        continue;
                    }
                    let Some((uv, j)) = pv.project(p) else { continue };
                    if !pv.view.sample_features(uv, &mut s, &mut du, &mut dv) {
                        continue;
                    }
                    count += 1.0;
                    let (ju, jv) = (Vector3::from(j[0]), Vector3::from(j[1]));
                    for ch in 0..c {
                        f[ch] += s[ch];
                        jf[ch] += ju * du[ch] + jv * dv[ch];
                    }
                }
                if count == 0.0 {
                    continue;
                }
                let e: Vec<f64> = f.iter().zip(f0).map(|(a, b)| a / count - b).collect();
                let dist = e.iter().map(|x| x * x).sum::<f64>().sqrt();
                if dist >= cfg.align_clip {
                    terms.align += cfg.w_align * cfg.align_clip / n;
                    continue;
                }
                let norm = (dist * dist + 1e-12).sqrt();
                terms.align += cfg.w_align * norm / n;
                for ch in 0..c {
                    gp[k] += jf[ch] * (cfg.w_align * e[ch] / (norm * n * count));
                }
            }
        }

        // (d) Mask consistency: every (subsampled) mask pixel to its nearest projected point,
        // in normalised image coordinates, averaged over all mask pixels of the object in all
        // views. Normalised rather than raw pixels: in pixels, x 100, this term's noise (its
        // value changes by ~2 between the true pose and no motion on the synthetic box, in
        // either direction) swamps the depth term's clear signal, and the tracker stops
        // following the object.
        if cfg.w_mask != 0.0 {
            let total: usize = self.views.iter().map(|v| v.mask_pixels.len()).sum();
            if total > 0 {
                let scale = cfg.w_mask / total as f64;
                for (pv, assigned) in self.views.iter().zip(&corr.mask) {
                    for (pix, k) in pv.mask_pixels.iter().zip(assigned) {
                        let Some(k) = *k else { continue };
                        let Some((uv, j)) = pv.project(&pts[k]) else { continue };
                        let sc = pv.px_scale;
                        let (du, dv) = (sc * (uv[0] - pix[0]), sc * (uv[1] - pix[1]));
                        let norm = smooth_norm(du, dv, 0.0, EPS_PX * sc);
                        terms.mask += scale * norm;
                        let (gu, gv) = (scale * sc * du / norm, scale * sc * dv / norm);
                        gp[k] += Vector3::from(j[0]) * gu + Vector3::from(j[1]) * gv;
                    }
                }
            }
        }

        // (c) Motion regularisation on the parameters themselves.
        let mut g = [0.0; N_PARAMS];
        let groups = [(0, cfg.w_reg_rotation), (3, cfg.w_reg_translation), (6, if cfg.use_scale { cfg.w_reg_scale } else { 0.0 })];
        for (start, w) in groups {
            if w == 0.0 {
                continue;
            }
            let v = &x[start..start + 3];
            if cfg.squared_motion_reg {
                terms.reg += w * v.iter().map(|a| a * a).sum::<f64>();
                for i in 0..3 {
                    g[start + i] += 2.0 * w * v[i];
                }
            } else {
                let norm = smooth_norm(v[0], v[1], v[2], 1e-9);
                terms.reg += w * norm;
                for i in 0..3 {
                    g[start + i] += w * v[i] / norm;
                }
            }
        }
        terms.total = terms.depth + terms.align + terms.reg + terms.mask;

        if let Some(grad) = grad {
            // Chain d loss / d p' through p' = R (S o d) + c + T, d = p - c.
            let (r, dr) = euler(&x[0..3]);
            let s = self.scale(x);
            for (p, gk) in self.base.iter().zip(&gp) {
                let d = p - self.centroid;
                let q = d.component_mul(&s);
                for a in 0..3 {
                    g[a] += gk.dot(&(dr[a] * q));
                    g[3 + a] += gk[a];
                    if cfg.use_scale {
                        g[6 + a] += gk.dot(&(r.column(a) * d[a]));
                    }
                }
            }
            for i in 0..N_PARAMS {
                grad[i] += g[i];
            }
        }
        terms
    }
}
