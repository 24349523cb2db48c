//! The membrane as points: the depth image back-projected with the camera intrinsics, and 20
//! membrane pixels fixed at the first frame by farthest point sampling.

use msgs::sensor_msgs::CameraInfo;
use nalgebra::{Isometry3, Point3};

use crate::image::DepthView;
use crate::TactileError;

/// Pinhole intrinsics from a CameraInfo (K), checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl Intrinsics {
    pub fn from_camera_info(info: &CameraInfo) -> Result<Intrinsics, TactileError> {
        let k = &info.k;
        let (fx, fy, cx, cy) = (k[0] as f32, k[4] as f32, k[2] as f32, k[5] as f32);
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0 && cx.is_finite() && cy.is_finite()) {
            return Err(TactileError::CameraInfo(format!("k has no usable focal lengths (fx {fx}, fy {fy}, cx {cx}, cy {cy})")));
        }
        Ok(Intrinsics { fx, fy, cx, cy })
    }

    /// The 3-D point at pixel (u, v) with depth `z` (pixel centres at integer coordinates).
    pub fn back_project(&self, u: u32, v: u32, z: f32) -> Point3<f32> {
        Point3::new((u as f32 - self.cx) / self.fx * z, (v as f32 - self.cy) / self.fy * z, z)
    }
}

/// Every valid depth pixel as (u, v, point in the camera frame).
pub fn membrane_points(depth: &DepthView, k: &Intrinsics) -> Vec<(u32, u32, Point3<f32>)> {
    let mut out = Vec::new();
    for v in 0..depth.height() {
        for u in 0..depth.width() {
            if let Some(z) = depth.metres(u, v) {
                out.push((u, v, k.back_project(u, v, z)));
            }
        }
    }
    out
}

/// The membrane pixels the bubble's particles sit at, chosen once.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticlePixels {
    pub pixels: Vec<(u32, u32)>,
}

impl ParticlePixels {
    /// Farthest point sampling of `k` membrane points of a reference frame (the first, or one
    /// without contact), starting from the point nearest the image centre; deterministic.
    pub fn choose(points: &[(u32, u32, Point3<f32>)], k: usize, width: u32, height: u32) -> Result<ParticlePixels, TactileError> {
        if points.is_empty() {
            return Err(TactileError::NoMembrane);
        }
        let (cu, cv) = ((width as f32 - 1.0) / 2.0, (height as f32 - 1.0) / 2.0);
        let centre_dist = |p: &(u32, u32, Point3<f32>)| (p.0 as f32 - cu).powi(2) + (p.1 as f32 - cv).powi(2);
        let first = (0..points.len()).min_by(|&a, &b| centre_dist(&points[a]).total_cmp(&centre_dist(&points[b])).then(a.cmp(&b))).unwrap_or(0);
        let mut chosen = vec![first];
        let mut dist: Vec<f32> = points.iter().map(|p| (p.2 - points[first].2).norm()).collect();
        while chosen.len() < k.min(points.len()) {
            let next = (0..points.len()).max_by(|&a, &b| dist[a].total_cmp(&dist[b]).then(b.cmp(&a))).unwrap_or(0);
            chosen.push(next);
            for (i, p) in points.iter().enumerate() {
                dist[i] = dist[i].min((p.2 - points[next].2).norm());
            }
        }
        Ok(ParticlePixels { pixels: chosen.into_iter().map(|i| (points[i].0, points[i].1)).collect() })
    }

    /// The particles in `frame` (camera to the frame wanted, e.g. the base): the membrane point
    /// at each fixed pixel. A pixel without depth this frame takes the nearest valid depth in its
    /// 5x5 neighbourhood, or `fallback_depth_m`.
    pub fn particles(&self, depth: &DepthView, k: &Intrinsics, camera_to_frame: &Isometry3<f32>, fallback_depth_m: f32) -> Vec<Point3<f32>> {
        self.pixels
            .iter()
            .map(|&(u, v)| {
                let z = depth.metres(u, v).or_else(|| {
                    let mut best: Option<(i64, f32)> = None;
                    for dv in -2i64..=2 {
                        for du in -2i64..=2 {
                            let (x, y) = (u as i64 + du, v as i64 + dv);
                            if x < 0 || y < 0 || x >= depth.width() as i64 || y >= depth.height() as i64 {
                                continue;
                            }
                            if let Some(z) = depth.metres(x as u32, y as u32) {
                                let d = du * du + dv * dv;
                                if best.is_none_or(|b| d < b.0) {
                                    best = Some((d, z));
                                }
                            }
                        }
                    }
                    best.map(|b| b.1)
                });
                camera_to_frame * k.back_project(u, v, z.unwrap_or(fallback_depth_m))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::sensor_msgs::Image;

    fn depth_image(w: u32, h: u32, mm: impl Fn(u32, u32) -> u16) -> Image {
        let mut data = Vec::new();
        for v in 0..h {
            for u in 0..w {
                data.extend_from_slice(&mm(u, v).to_le_bytes());
            }
        }
        Image { height: h, width: w, encoding: "16UC1".into(), step: 2 * w, data, ..Default::default() }
    }

    fn info(fx: f64, cx: f64, cy: f64) -> CameraInfo {
        CameraInfo { k: [fx, 0.0, cx, 0.0, fx, cy, 0.0, 0.0, 1.0], ..Default::default() }
    }

    #[test]
    fn a_fronto_parallel_plane_projects_to_its_depth_and_lateral_offsets() {
        // Plane at 45 mm; fx = 50, cx = 9.5: pixel u = 19 sits (19 - 9.5) / 50 * 0.045 = 8.55 mm right.
        let img = depth_image(20, 10, |_, _| 45);
        let d = DepthView::new(&img, "/bubble_1/depth/image_rect_raw").unwrap();
        let k = Intrinsics::from_camera_info(&info(50.0, 9.5, 4.5)).unwrap();
        let pts = membrane_points(&d, &k);
        assert_eq!(pts.len(), 200);
        assert!(pts.iter().all(|p| (p.2.z - 0.045).abs() < 1e-6));
        let p = pts.iter().find(|p| p.0 == 19 && p.1 == 4).unwrap().2;
        assert!((p.x - 0.00855).abs() < 1e-6 && (p.y - (-0.5 / 50.0 * 0.045)).abs() < 1e-6, "{p}");
        // Into another frame: a camera 5 cm above a base frame's origin.
        let parts = ParticlePixels { pixels: vec![(19, 4)] }.particles(&d, &k, &Isometry3::translation(0.0, 0.0, 0.05), 0.045);
        assert!((parts[0].z - 0.095).abs() < 1e-6);
    }

    #[test]
    fn sampling_is_stable_when_the_membrane_does_not_move() {
        let dome = |u: u32, v: u32| 45 - (((u as i32 - 40).pow(2) + (v as i32 - 30).pow(2)) / 200) as u16;
        let img = depth_image(80, 60, dome);
        let d = DepthView::new(&img, "depth").unwrap();
        let k = Intrinsics::from_camera_info(&info(55.0, 39.5, 29.5)).unwrap();
        let chosen = ParticlePixels::choose(&membrane_points(&d, &k), 20, 80, 60).unwrap();
        assert_eq!(chosen.pixels.len(), 20);
        // Same membrane, same pixels, same particles, every time.
        let again = ParticlePixels::choose(&membrane_points(&d, &k), 20, 80, 60).unwrap();
        assert_eq!(chosen, again);
        let a = chosen.particles(&d, &k, &Isometry3::identity(), 0.045);
        let b = chosen.particles(&d, &k, &Isometry3::identity(), 0.045);
        assert_eq!(a, b);
        // The first particle is the pixel nearest the image centre (39.5, 29.5).
        assert!([(39, 29), (40, 29), (39, 30), (40, 30)].contains(&chosen.pixels[0]));
    }

    #[test]
    fn holes_in_the_depth_take_a_neighbour_and_bad_inputs_are_named() {
        let img = depth_image(10, 10, |u, v| if (u, v) == (5, 5) { 0 } else { 40 });
        let d = DepthView::new(&img, "depth").unwrap();
        let k = Intrinsics::from_camera_info(&info(50.0, 4.5, 4.5)).unwrap();
        let p = ParticlePixels { pixels: vec![(5, 5)] }.particles(&d, &k, &Isometry3::identity(), 0.045);
        assert!((p[0].z - 0.040).abs() < 1e-6, "the hole took its neighbour's 40 mm");
        let mut bad = img.clone();
        bad.encoding = "32FC1".into();
        assert!(DepthView::new(&bad, "/bubble_2/depth/image_rect_raw").err().unwrap().to_string().contains("/bubble_2/depth/image_rect_raw"));
        bad = img.clone();
        bad.data.truncate(10);
        assert!(matches!(DepthView::new(&bad, "d"), Err(TactileError::Layout { .. })));
        assert!(Intrinsics::from_camera_info(&CameraInfo::default()).is_err());
        assert_eq!(ParticlePixels::choose(&[], 20, 10, 10), Err(TactileError::NoMembrane));
    }
}
