//! Multi-view fusion: the checked, decoded views of one frame and each object's back-projected
//! points in the base frame.

use std::collections::BTreeMap;

use msgs::sensor_msgs::{CameraInfo, Image};
use nalgebra::{Isometry3, Point3};

use crate::camera::Intrinsics;
use crate::image::{depth_metres, labels, rgb_unit};
use crate::TrackerError;

/// A message and the topic it came on, so that an error can say which stream was bad.
#[derive(Debug)]
pub struct Topic<'a, T> {
    pub topic: &'a str,
    pub msg: &'a T,
}

// Manual impls: the derive would require `T: Copy`, but only references are copied.
impl<T> Clone for Topic<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<'_, T> {}

/// A dense per-pixel feature map (e.g. DINOv2 features upsampled to the image), row-major with
/// `channels` values per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureImage {
    pub width: u32,
    pub height: u32,
    pub channels: usize,
    pub data: Vec<f32>,
}

/// One camera's messages of a frame and its calibration.
#[derive(Debug, Clone, Copy)]
pub struct CameraInput<'a> {
    pub depth: Topic<'a, Image>,
    pub info: Topic<'a, CameraInfo>,
    pub mask: Topic<'a, Image>,
    /// Used as the appearance feature when `features` is `None`.
    pub color: Option<Topic<'a, Image>>,
    pub features: Option<Topic<'a, FeatureImage>>,
    /// The optical frame's pose in the base frame.
    pub extrinsic: Isometry3<f32>,
}

/// One decoded camera view.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// Position of this camera in the slice given to [`fuse`].
    pub camera: usize,
    pub intrinsics: Intrinsics,
    /// Optical frame in the base frame.
    pub extrinsic: Isometry3<f32>,
    /// Metres, 0 = no return.
    pub depth_m: Vec<f32>,
    pub labels: Vec<u8>,
    /// Appearance features per pixel (`feature_channels` each); empty when the camera gave none.
    pub features: Vec<f32>,
    pub feature_channels: usize,
}

/// A fused frame: the usable views and, per object label, its points in the base frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub views: Vec<View>,
    pub objects: BTreeMap<u8, Vec<Point3<f32>>>,
}

impl View {
    fn index(&self, u: u32, v: u32) -> usize {
        v as usize * self.intrinsics.width as usize + u as usize
    }

    /// Label and depth of the pixel containing (u, v); `None` off the image.
    pub fn pixel(&self, uv: [f32; 2]) -> Option<(u8, f32)> {
        if !self.intrinsics.contains(uv) {
            return None;
        }
        let (u, v) = ((uv[0] + 0.5) as u32, (uv[1] + 0.5) as u32);
        let i = self.index(u.min(self.intrinsics.width - 1), v.min(self.intrinsics.height - 1));
        Some((self.labels[i], self.depth_m[i]))
    }

    /// Bilinear feature at (u, v) into `out`, and its derivatives along u and v into `du`, `dv`
    /// (needed by the appearance gradient). False when the view has no features or (u, v) is off
    /// the image.
    pub fn sample_features(&self, uv: [f64; 2], out: &mut [f64], du: &mut [f64], dv: &mut [f64]) -> bool {
        let c = self.feature_channels;
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        if c == 0 || w < 2 || h < 2 || !self.intrinsics.contains([uv[0] as f32, uv[1] as f32]) {
            return false;
        }
        // Clamp so that the 2x2 neighbourhood stays on the image; at the border the sample is
        // extrapolated linearly from the last two pixels, which keeps the gradient defined.
        let u0 = (uv[0].floor() as i64).clamp(0, w as i64 - 2) as u32;
        let v0 = (uv[1].floor() as i64).clamp(0, h as i64 - 2) as u32;
        let (a, b) = (uv[0] - u0 as f64, uv[1] - v0 as f64);
        let at = |u: u32, v: u32, k: usize| self.features[self.index(u, v) * c + k] as f64;
        for k in 0..c {
            let (f00, f10, f01, f11) = (at(u0, v0, k), at(u0 + 1, v0, k), at(u0, v0 + 1, k), at(u0 + 1, v0 + 1, k));
            out[k] = f00 * (1.0 - a) * (1.0 - b) + f10 * a * (1.0 - b) + f01 * (1.0 - a) * b + f11 * a * b;
            du[k] = (f10 - f00) * (1.0 - b) + (f11 - f01) * b;
            dv[k] = (f01 - f00) * (1.0 - a) + (f11 - f10) * a;
        }
        true
    }
}

/// Decodes every present camera and back-projects its valid depth pixels that carry an object
/// label. A `None` camera, or one whose depth has no valid pixel at all (a dead stream), is left
/// out of the frame rather than failing it: tracking goes on with the other views. A malformed
/// image is an error naming its topic.
pub fn fuse(cameras: &[Option<CameraInput>]) -> Result<Frame, TrackerError> {
    let mut frame = Frame { views: Vec::new(), objects: BTreeMap::new() };
    for (camera, input) in cameras.iter().enumerate() {
        let Some(cam) = input else { continue };
        let view = decode(camera, cam)?;
        if view.depth_m.iter().all(|&d| d <= 0.0) {
            continue;
        }
        let k = &view.intrinsics;
        for v in 0..k.height {
            for u in 0..k.width {
                let i = view.index(u, v);
                let (label, z) = (view.labels[i], view.depth_m[i]);
                if label == 0 || z <= 0.0 {
                    continue;
                }
                let p = view.extrinsic * k.back_project(u as f32, v as f32, z);
                frame.objects.entry(label).or_default().push(p);
            }
        }
        frame.views.push(view);
    }
    Ok(frame)
}

fn decode(camera: usize, cam: &CameraInput) -> Result<View, TrackerError> {
    let intrinsics = Intrinsics::from_camera_info(cam.info.msg, cam.info.topic)?;
    let depth_m = depth_metres(cam.depth.msg, cam.depth.topic, &intrinsics)?;
    let labels = labels(cam.mask.msg, cam.mask.topic, &intrinsics)?;
    let (features, feature_channels) = match (&cam.features, &cam.color) {
        (Some(f), _) => {
            let bad = |reason: String| TrackerError::Features { topic: f.topic.into(), reason };
            let m = f.msg;
            if (m.width, m.height) != (intrinsics.width, intrinsics.height) {
                return Err(bad(format!("is {}x{}, camera_info says {}x{}", m.width, m.height, intrinsics.width, intrinsics.height)));
            }
            // depth_m has one value per pixel of this size.
            let needed = m.channels.checked_mul(depth_m.len());
            if m.channels == 0 || Some(m.data.len()) != needed {
                let needed = needed.map_or("more than a usize".to_string(), |n| n.to_string());
                return Err(bad(format!("has {} values, {} channels x {}x{} needs {needed}", m.data.len(), m.channels, m.width, m.height)));
            }
            if m.data.iter().any(|x| !x.is_finite()) {
                return Err(bad("has non-finite values".into()));
            }
            (m.data.clone(), m.channels)
        }
        (None, Some(c)) => (rgb_unit(c.msg, c.topic, &intrinsics)?, 3),
        (None, None) => (Vec::new(), 0),
    };
    Ok(View { camera, intrinsics, extrinsic: cam.extrinsic, depth_m, labels, features, feature_channels })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn info() -> CameraInfo {
        CameraInfo { width: 32, height: 24, k: [28.0, 0.0, 15.5, 0.0, 28.0, 11.5, 0.0, 0.0, 1.0], ..Default::default() }
    }

    /// A camera 1 m above the table looking straight down sees the plane z = 0 at 1000 mm; the
    /// left half of the image is labelled object 1, the right half object 2.
    fn plane_images() -> (Image, Image) {
        let depth: Vec<u8> = (0..32 * 24).flat_map(|_| 1000u16.to_le_bytes()).collect();
        let mask: Vec<u8> = (0..32 * 24).map(|i| if i % 32 < 16 { 1 } else { 2 }).collect();
        (
            Image { width: 32, height: 24, encoding: "16UC1".into(), step: 64, data: depth, ..Default::default() },
            Image { width: 32, height: 24, encoding: "mono8".into(), step: 32, data: mask, ..Default::default() },
        )
    }

    fn down() -> Isometry3<f32> {
        Isometry3::from_parts(Translation3::new(0.5, 0.0, 1.0), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::PI))
    }

    #[test]
    fn a_plane_seen_from_above_fuses_onto_the_plane() {
        let (depth, mask) = plane_images();
        let info = info();
        let cam = CameraInput {
            depth: Topic { topic: "/d", msg: &depth },
            info: Topic { topic: "/i", msg: &info },
            mask: Topic { topic: "/m", msg: &mask },
            color: None,
            features: None,
            extrinsic: down(),
        };
        let f = fuse(&[Some(cam)]).expect("valid");
        // 32 x 24 pixels, half per label: 384 points each, all at z = 1 - 1 = 0.
        assert_eq!((f.objects[&1].len(), f.objects[&2].len()), (384, 384));
        assert!(f.objects.values().flatten().all(|p| p.z.abs() < 1e-5));
        // Pixel u of a camera at x = 0.5 looking down with optical x = base x lands at
        // x = 0.5 + (u - 15.5) / 28 * 1 m: object 1 (u < 16) at x < 0.5 + 0.5/28, object 2 beyond.
        assert!(f.objects[&1].iter().all(|p| p.x < 0.5 + 0.5 / 28.0 + 1e-5));
        assert!(f.objects[&2].iter().all(|p| p.x > 0.5));
        // The corner pixel (0, 0): x = 0.5 - 15.5/28 = -0.05357, y: optical y = -base y, so
        // y = +11.5/28 = 0.41071.
        let p = f.objects[&1][0];
        assert!((p.x - (0.5 - 15.5 / 28.0)).abs() < 1e-5 && (p.y - 11.5 / 28.0).abs() < 1e-5, "{p}");
    }

    #[test]
    fn a_missing_or_blank_camera_is_skipped() {
        let (depth, mask) = plane_images();
        let blank = Image { data: vec![0; depth.data.len()], ..depth.clone() };
        let info = info();
        let cam = |d| CameraInput {
            depth: Topic { topic: "/d", msg: d },
            info: Topic { topic: "/i", msg: &info },
            mask: Topic { topic: "/m", msg: &mask },
            color: None,
            features: None,
            extrinsic: down(),
        };
        let f = fuse(&[None, Some(cam(&blank)), Some(cam(&depth))]).expect("valid");
        assert_eq!(f.views.len(), 1);
        assert_eq!(f.views[0].camera, 2);
        assert_eq!(f.objects[&1].len(), 384);
    }

    #[test]
    fn a_bad_mask_names_its_topic() {
        let (depth, mut mask) = plane_images();
        mask.encoding = "rgb8".into();
        let info = info();
        let cam = CameraInput {
            depth: Topic { topic: "/d", msg: &depth },
            info: Topic { topic: "/i", msg: &info },
            mask: Topic { topic: "/cam_1/masks", msg: &mask },
            color: None,
            features: None,
            extrinsic: down(),
        };
        let e = fuse(&[Some(cam)]).unwrap_err();
        assert!(e.to_string().starts_with("/cam_1/masks: encoding 'rgb8'"), "{e}");
    }

    #[test]
    fn bilinear_features_interpolate_and_differentiate() {
        // One channel f(u, v) = 2u + 3v is reproduced exactly by bilinear interpolation, with
        // derivatives 2 and 3 everywhere.
        let k = Intrinsics { width: 4, height: 3, fx: 1.0, fy: 1.0, cx: 1.5, cy: 1.0 };
        let features = (0..12).map(|i| (2 * (i % 4) + 3 * (i / 4)) as f32).collect();
        let view = View { camera: 0, intrinsics: k, extrinsic: Isometry3::identity(), depth_m: vec![1.0; 12], labels: vec![0; 12], features, feature_channels: 1 };
        let (mut f, mut du, mut dv) = ([0.0], [0.0], [0.0]);
        assert!(view.sample_features([1.25, 0.5], &mut f, &mut du, &mut dv));
        assert!((f[0] - 4.0).abs() < 1e-9 && (du[0] - 2.0).abs() < 1e-9 && (dv[0] - 3.0).abs() < 1e-9);
    }
}
