//! Pinhole cameras: intrinsics from CameraInfo, extrinsics from a TF message, projection.

use msgs::sensor_msgs::CameraInfo;
use msgs::tf2_msgs::TFMessage;
use nalgebra::{Isometry3, Point3};

use crate::TrackerError;

/// Pinhole intrinsics. As in ROS and OpenCV, pixel centres sit at integer coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl Intrinsics {
    /// Reads `k`; rejects a zero-sized image or a non-positive / non-finite focal length rather
    /// than dividing by it later.
    pub fn from_camera_info(info: &CameraInfo, topic: &str) -> Result<Self, TrackerError> {
        let bad = |reason: String| TrackerError::CameraInfo { topic: topic.into(), reason };
        if info.width == 0 || info.height == 0 {
            return Err(bad(format!("size {}x{} is empty", info.width, info.height)));
        }
        let (fx, fy, cx, cy) = (info.k[0], info.k[4], info.k[2], info.k[5]);
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(bad(format!("k has focal lengths fx {fx}, fy {fy}")));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(bad(format!("k has principal point ({cx}, {cy})")));
        }
        Ok(Intrinsics { width: info.width, height: info.height, fx: fx as f32, fy: fy as f32, cx: cx as f32, cy: cy as f32 })
    }

    /// Pixel (u, v) of a point in the optical frame; `None` behind (or on) the image plane.
    pub fn project(&self, p: &Point3<f32>) -> Option<[f32; 2]> {
        (p.z > 1e-6).then(|| [self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy])
    }

    /// The optical-frame point at depth `z` (metres along the optical axis) behind pixel (u, v).
    pub fn back_project(&self, u: f32, v: f32, z: f32) -> Point3<f32> {
        Point3::new((u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z)
    }

    /// Whether pixel coordinates fall on the image (pixel centres at 0..width-1, so a pixel
    /// covers +-0.5 around its centre).
    pub fn contains(&self, uv: [f32; 2]) -> bool {
        uv[0] >= -0.5 && uv[1] >= -0.5 && uv[0] < self.width as f32 - 0.5 && uv[1] < self.height as f32 - 0.5
    }
}

/// Projects base-frame points into a camera whose optical frame has pose `extrinsic` in the base
/// frame. `None` for a point behind the camera or outside the image. Kept free of any image
/// library so that an overlay writer elsewhere can draw with it.
pub fn project_points(intrinsics: &Intrinsics, extrinsic: &Isometry3<f32>, points: &[Point3<f32>]) -> Vec<Option<[f32; 2]>> {
    points
        .iter()
        .map(|p| intrinsics.project(&extrinsic.inverse_transform_point(p)).filter(|uv| intrinsics.contains(*uv)))
        .collect()
}

/// The pose of frame `child` in frame `parent` from a TF message (`/tf_static`), as published:
/// one direct parent -> child transform (no chaining). A quaternion that is not unit length
/// (beyond rounding) is rejected rather than normalised, since it means a broken calibration.
pub fn camera_extrinsic(tf: &TFMessage, parent: &str, child: &str) -> Result<Isometry3<f32>, TrackerError> {
    let t = tf
        .transforms
        .iter()
        .find(|t| t.header.frame_id == parent && t.child_frame_id == child)
        .ok_or_else(|| TrackerError::MissingTransform { parent: parent.into(), child: child.into() })?;
    Isometry3::try_from(t.transform).map_err(|e| TrackerError::BadTransform { parent: parent.into(), child: child.into(), reason: e.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion, Vector3};

    fn rig() -> Intrinsics {
        Intrinsics { width: 320, height: 240, fx: 280.0, fy: 280.0, cx: 159.5, cy: 119.5 }
    }

    #[test]
    fn a_point_on_the_optical_axis_lands_on_the_principal_point() {
        // Camera 1 m above the origin looking straight down (optical z = -base z): the origin
        // is on the axis, so it projects to (cx, cy) = (159.5, 119.5).
        let pose = Isometry3::from_parts(Translation3::new(0.0, 0.0, 1.0), UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::PI));
        let uv = project_points(&rig(), &pose, &[Point3::origin(), Point3::new(0.0, 0.0, 2.0)]);
        let c = uv[0].expect("in view");
        assert!((c[0] - 159.5).abs() < 1e-4 && (c[1] - 119.5).abs() < 1e-4);
        // 0.1 m along base x is optical +x at depth 1: u = 280 * 0.1 + 159.5 = 187.5.
        let uv = project_points(&rig(), &pose, &[Point3::new(0.1, 0.0, 0.0)]);
        assert!((uv[0].expect("in view")[0] - 187.5).abs() < 1e-3);
        // The point above the camera is behind it.
        assert_eq!(project_points(&rig(), &pose, &[Point3::new(0.0, 0.0, 2.0)])[0], None);
    }

    #[test]
    fn back_projection_inverts_projection() {
        let k = rig();
        let p = k.back_project(10.0, 200.0, 0.8);
        let uv = k.project(&p).expect("in front");
        assert!((uv[0] - 10.0).abs() < 1e-4 && (uv[1] - 200.0).abs() < 1e-4);
    }

    #[test]
    fn a_transform_with_a_bad_quaternion_is_rejected_naming_the_field() {
        use msgs::geometry_msgs::{Quaternion, TransformStamped};
        let tf = |rotation: Quaternion| {
            let mut t = TransformStamped::default();
            (t.header.frame_id, t.child_frame_id, t.transform.rotation) = ("base".into(), "cam".into(), rotation);
            TFMessage { transforms: vec![t] }
        };
        let e = camera_extrinsic(&tf(Quaternion { w: f64::NAN, ..Default::default() }), "base", "cam").unwrap_err();
        assert_eq!(e.to_string(), "transform 'base' -> 'cam': rotation.w is NaN");
        // (0, 0, 0, 2): norm 2, rejected rather than normalised to the identity.
        let e = camera_extrinsic(&tf(Quaternion { w: 2.0, ..Default::default() }), "base", "cam").unwrap_err();
        assert!(e.to_string().contains("rotation is not a unit quaternion: norm 2"), "{e}");
        assert!(camera_extrinsic(&tf(Quaternion::default()), "base", "cam").is_ok());
    }

    #[test]
    fn camera_info_with_zero_focal_length_is_rejected() {
        let info = CameraInfo { width: 320, height: 240, ..Default::default() };
        let e = Intrinsics::from_camera_info(&info, "/cam_0/color/camera_info").unwrap_err();
        assert!(e.to_string().starts_with("/cam_0/color/camera_info"), "{e}");
    }
}
