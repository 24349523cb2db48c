//! Conversions between the geometry_msgs wire types and nalgebra, in one place.
//!
//! Wire -> domain is `TryFrom` and rejects bad data instead of fixing it: a non-finite component
//! (the error names the field: `orientation.w is NaN`) or a quaternion whose norm is not 1 within
//! [`UNIT_NORM_TOLERANCE`] (the error gives the norm). A quaternion inside the tolerance is
//! renormalised, which only removes rounding: a unit quaternion that went through f32 (a
//! calibration file, a `float32` array) comes back with a norm off by about 1e-7, and nalgebra's
//! rotations assume an exact unit norm. Anything further from 1 is a broken message or
//! calibration and is never normalised silently.
//!
//! Domain -> wire is `From` (it cannot fail). Both directions exist for `f64` and `f32`.
//!
//! Also here: the calibration-parameter form `[x, y, z, qx, qy, qz, qw]` of node configs
//! ([`isometry_from_xyz_qxyzw`]), with the same checks.

use nalgebra::{Isometry3, RealField, Translation3, UnitQuaternion};

use crate::geometry_msgs::{Point, Pose, Quaternion, Transform, Vector3};

/// How far from 1 a quaternion's norm may be and still count as a unit quaternion: loose enough
/// for f32 round trips and printed calibrations (six decimals give about 1e-6), tight enough to
/// reject anything that is not a rotation (a doubled component is off by at least 0.3 or so).
pub const UNIT_NORM_TOLERANCE: f64 = 1e-3;

/// A wire value that is not a pose or rotation. `field` is the path inside the converted value
/// (`orientation.w`); [`GeometryError::within`] prefixes the path of the value in its message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeometryError {
    #[error("{field} is {value}")]
    NotFinite { field: String, value: f64 },
    /// `field` is empty when the quaternion is the converted value itself.
    #[error(
        "{}not a unit quaternion: norm {norm} (|norm - 1| must be at most {UNIT_NORM_TOLERANCE})",
        is_prefix(field)
    )]
    NotUnit { field: String, norm: f64 },
    #[error(
        "{}7 numbers [x, y, z, qx, qy, qz, qw] expected, got {len}",
        colon_prefix(field)
    )]
    WrongLength { field: String, len: usize },
}

fn is_prefix(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("{field} is ")
    }
}

fn colon_prefix(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("{field}: ")
    }
}

impl GeometryError {
    /// The path of the bad field (empty: the converted value itself).
    pub fn field(&self) -> &str {
        match self {
            GeometryError::NotFinite { field, .. }
            | GeometryError::NotUnit { field, .. }
            | GeometryError::WrongLength { field, .. } => field,
        }
    }

    /// The same error with `parent` in front of its field path: `within("pose")` turns
    /// `orientation.w is NaN` into `pose.orientation.w is NaN`.
    pub fn within(mut self, parent: &str) -> GeometryError {
        let (GeometryError::NotFinite { field, .. }
        | GeometryError::NotUnit { field, .. }
        | GeometryError::WrongLength { field, .. }) = &mut self;
        *field = if field.is_empty() {
            parent.to_string()
        } else {
            format!("{parent}.{field}")
        };
        self
    }
}

fn finite(field: &str, value: f64) -> Result<f64, GeometryError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(GeometryError::NotFinite {
            field: field.to_string(),
            value,
        })
    }
}

/// Checks `(x, y, z, w)` named `names` (the quaternion itself named `field`) and converts it.
fn unit_quaternion<T: RealField + Copy>(
    field: &str,
    names: [&str; 4],
    xyzw: [f64; 4],
) -> Result<UnitQuaternion<T>, GeometryError> {
    for (name, v) in names.iter().zip(xyzw) {
        finite(name, v)?;
    }
    let [x, y, z, w] = xyzw;
    let norm = (x * x + y * y + z * z + w * w).sqrt();
    if (norm - 1.0).abs() > UNIT_NORM_TOLERANCE {
        return Err(GeometryError::NotUnit {
            field: field.to_string(),
            norm,
        });
    }
    let c = nalgebra::convert::<f64, T>;
    // Inside the tolerance: removes rounding only (see the module documentation).
    Ok(UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
        c(w),
        c(x),
        c(y),
        c(z),
    )))
}

fn translation<T: RealField + Copy>(
    names: [&str; 3],
    xyz: [f64; 3],
) -> Result<Translation3<T>, GeometryError> {
    for (name, v) in names.iter().zip(xyz) {
        finite(name, v)?;
    }
    let c = nalgebra::convert::<f64, T>;
    Ok(Translation3::new(c(xyz[0]), c(xyz[1]), c(xyz[2])))
}

/// `field` names: `x`, `y`, `z`, `w`; a non-unit norm has an empty field (the value itself).
impl<T: RealField + Copy> TryFrom<Quaternion> for UnitQuaternion<T> {
    type Error = GeometryError;
    fn try_from(q: Quaternion) -> Result<Self, GeometryError> {
        unit_quaternion("", ["x", "y", "z", "w"], [q.x, q.y, q.z, q.w])
    }
}

/// `field` names: `position.x` ... `orientation.w`, and `orientation` for a non-unit norm.
impl<T: RealField + Copy> TryFrom<Pose> for Isometry3<T> {
    type Error = GeometryError;
    fn try_from(p: Pose) -> Result<Self, GeometryError> {
        let (t, q) = (p.position, p.orientation);
        let translation = translation(["position.x", "position.y", "position.z"], [t.x, t.y, t.z])?;
        let rotation = unit_quaternion(
            "orientation",
            [
                "orientation.x",
                "orientation.y",
                "orientation.z",
                "orientation.w",
            ],
            [q.x, q.y, q.z, q.w],
        )?;
        Ok(Isometry3::from_parts(translation, rotation))
    }
}

/// `field` names: `translation.x` ... `rotation.w`, and `rotation` for a non-unit norm.
impl<T: RealField + Copy> TryFrom<Transform> for Isometry3<T> {
    type Error = GeometryError;
    fn try_from(tf: Transform) -> Result<Self, GeometryError> {
        let (t, q) = (tf.translation, tf.rotation);
        let translation = translation(
            ["translation.x", "translation.y", "translation.z"],
            [t.x, t.y, t.z],
        )?;
        let rotation = unit_quaternion(
            "rotation",
            ["rotation.x", "rotation.y", "rotation.z", "rotation.w"],
            [q.x, q.y, q.z, q.w],
        )?;
        Ok(Isometry3::from_parts(translation, rotation))
    }
}

/// A pose from the calibration-parameter form `[x, y, z, qx, qy, qz, qw]` (metres, then the
/// quaternion in ROS order), as node configs give extrinsics. `field` names: `x` ... `qw`; an
/// empty field for a wrong length or a non-unit quaternion. Callers add the parameter's name
/// with [`GeometryError::within`] (`extrinsics.cam_0_color_optical_frame.qw is NaN`).
pub fn isometry_from_xyz_qxyzw<T: RealField + Copy>(
    v: &[f64],
) -> Result<Isometry3<T>, GeometryError> {
    let &[x, y, z, qx, qy, qz, qw] = v else {
        return Err(GeometryError::WrongLength {
            field: String::new(),
            len: v.len(),
        });
    };
    let translation = translation(["x", "y", "z"], [x, y, z])?;
    let rotation = unit_quaternion("", ["qx", "qy", "qz", "qw"], [qx, qy, qz, qw])?;
    Ok(Isometry3::from_parts(translation, rotation))
}

/// The calibration-parameter form `[x, y, z, qx, qy, qz, qw]` of a pose.
pub fn xyz_qxyzw<T: RealField + Copy + Into<f64>>(pose: &Isometry3<T>) -> [f64; 7] {
    let (t, q) = (pose.translation.vector, pose.rotation.quaternion().coords);
    // nalgebra stores a quaternion's coordinates as [i, j, k, w], the ROS order.
    [
        t.x.into(),
        t.y.into(),
        t.z.into(),
        q.x.into(),
        q.y.into(),
        q.z.into(),
        q.w.into(),
    ]
}

impl<T: RealField + Copy + Into<f64>> From<UnitQuaternion<T>> for Quaternion {
    fn from(q: UnitQuaternion<T>) -> Quaternion {
        Quaternion {
            x: q.i.into(),
            y: q.j.into(),
            z: q.k.into(),
            w: q.w.into(),
        }
    }
}

impl<T: RealField + Copy + Into<f64>> From<Isometry3<T>> for Pose {
    fn from(p: Isometry3<T>) -> Pose {
        let t = p.translation.vector;
        Pose {
            position: Point {
                x: t.x.into(),
                y: t.y.into(),
                z: t.z.into(),
            },
            orientation: p.rotation.into(),
        }
    }
}

impl<T: RealField + Copy + Into<f64>> From<Isometry3<T>> for Transform {
    fn from(p: Isometry3<T>) -> Transform {
        let t = p.translation.vector;
        Transform {
            translation: Vector3 {
                x: t.x.into(),
                y: t.y.into(),
                z: t.z.into(),
            },
            rotation: p.rotation.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn q(x: f64, y: f64, z: f64, w: f64) -> Quaternion {
        Quaternion { x, y, z, w }
    }

    #[test]
    fn identity_converts_both_ways() {
        let r: UnitQuaternion<f64> = Quaternion::default().try_into().unwrap();
        assert_eq!(r, UnitQuaternion::identity());
        assert_eq!(Quaternion::from(r), Quaternion::default());
    }

    #[test]
    fn a_quarter_turn_about_z_rotates_x_onto_y() {
        // (x, y, z, w) = (0, 0, sin 45°, cos 45°) is +90° about z: x -> y.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let pose = Pose {
            position: Point {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
            orientation: q(0.0, 0.0, h, h),
        };
        let iso: Isometry3<f32> = pose.try_into().unwrap();
        // x axis rotated onto y, then moved by (1, 2, 3): (1, 3, 3).
        let p = iso * nalgebra::Point3::new(1.0f32, 0.0, 0.0);
        assert!(
            (p - nalgebra::Point3::new(1.0, 3.0, 3.0)).norm() < 1e-6,
            "{p}"
        );
    }

    #[test]
    fn non_finite_components_are_named() {
        let e = UnitQuaternion::<f64>::try_from(q(0.0, 0.0, 0.0, f64::NAN)).unwrap_err();
        assert_eq!(e.to_string(), "w is NaN");
        let pose = Pose {
            orientation: q(0.0, 0.0, 0.0, f64::NAN),
            ..Default::default()
        };
        assert_eq!(
            Isometry3::<f32>::try_from(pose).unwrap_err().to_string(),
            "orientation.w is NaN"
        );
        let pose = Pose {
            position: Point {
                x: 0.0,
                y: f64::INFINITY,
                z: 0.0,
            },
            ..Default::default()
        };
        assert_eq!(
            Isometry3::<f64>::try_from(pose).unwrap_err().to_string(),
            "position.y is inf"
        );
        let tf = Transform {
            translation: Vector3 {
                x: f64::NEG_INFINITY,
                y: 0.0,
                z: 0.0,
            },
            ..Default::default()
        };
        assert_eq!(
            Isometry3::<f64>::try_from(tf).unwrap_err().to_string(),
            "translation.x is -inf"
        );
    }

    #[test]
    fn a_non_unit_quaternion_is_rejected_with_its_norm() {
        // (0, 0, 0, 2) has norm 2: a scaled identity, not a rotation.
        let e = UnitQuaternion::<f64>::try_from(q(0.0, 0.0, 0.0, 2.0)).unwrap_err();
        assert_eq!(
            e,
            GeometryError::NotUnit {
                field: String::new(),
                norm: 2.0
            }
        );
        assert!(
            e.to_string().starts_with("not a unit quaternion: norm 2 "),
            "{e}"
        );
        let tf = Transform {
            rotation: q(0.0, 0.0, 0.0, 0.0),
            ..Default::default()
        };
        let e = Isometry3::<f32>::try_from(tf).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("rotation is not a unit quaternion: norm 0 "),
            "{e}"
        );
        // Just outside the tolerance: norm 1.0011 > 1 + 1e-3.
        assert!(UnitQuaternion::<f64>::try_from(q(0.0, 0.0, 0.0, 1.0011)).is_err());
    }

    #[test]
    fn rounding_inside_the_tolerance_is_accepted_and_removed() {
        // Norm 1.0005 is within 1e-3: accepted, and the result is exactly unit (to f64 rounding).
        let r = UnitQuaternion::<f64>::try_from(q(0.0, 0.0, 0.0, 1.0005)).unwrap();
        assert!((r.quaternion().norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn within_prefixes_the_message_path() {
        let e = UnitQuaternion::<f64>::try_from(q(0.0, 0.0, 0.0, 2.0))
            .unwrap_err()
            .within("pose.orientation");
        assert!(
            e.to_string()
                .starts_with("pose.orientation is not a unit quaternion"),
            "{e}"
        );
        let pose = Pose {
            orientation: q(f64::NAN, 0.0, 0.0, 1.0),
            ..Default::default()
        };
        let e = Isometry3::<f64>::try_from(pose).unwrap_err().within("pose");
        assert_eq!(
            (e.field(), e.to_string().as_str()),
            ("pose.orientation.x", "pose.orientation.x is NaN")
        );
    }

    #[test]
    fn calibration_parameters_are_checked_like_messages() {
        let iso = isometry_from_xyz_qxyzw::<f32>(&[0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0]).unwrap();
        assert_eq!(
            iso.translation.vector,
            nalgebra::Vector3::new(0.1, 0.2, 0.3)
        );
        assert_eq!(
            xyz_qxyzw(
                &isometry_from_xyz_qxyzw::<f64>(&[0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0]).unwrap()
            ),
            [0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0]
        );
        let e = isometry_from_xyz_qxyzw::<f64>(&[0.0; 6])
            .unwrap_err()
            .within("extrinsics.cam_0");
        assert_eq!(
            e.to_string(),
            "extrinsics.cam_0: 7 numbers [x, y, z, qx, qy, qz, qw] expected, got 6"
        );
        let e = isometry_from_xyz_qxyzw::<f64>(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, f64::NAN])
            .unwrap_err()
            .within("extrinsics.cam_0");
        assert_eq!(e.to_string(), "extrinsics.cam_0.qw is NaN");
        let e = isometry_from_xyz_qxyzw::<f64>(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
            .unwrap_err()
            .within("extrinsics.cam_0");
        assert!(
            e.to_string()
                .starts_with("extrinsics.cam_0 is not a unit quaternion: norm 2 "),
            "{e}"
        );
    }

    fn unit_quaternion_strategy() -> impl Strategy<Value = UnitQuaternion<f64>> {
        // Uniform enough for a round trip: a random axis-angle.
        (
            -1.0f64..1.0,
            -1.0f64..1.0,
            -1.0f64..1.0,
            -std::f64::consts::PI..std::f64::consts::PI,
        )
            .prop_filter_map("axis", |(x, y, z, a)| {
                nalgebra::Unit::try_new(nalgebra::Vector3::new(x, y, z), 1e-3)
                    .map(|axis| UnitQuaternion::from_axis_angle(&axis, a))
            })
    }

    proptest! {
        #[test]
        fn unit_quaternions_round_trip(r in unit_quaternion_strategy(), t in proptest::array::uniform3(-10.0f64..10.0)) {
            let back: UnitQuaternion<f64> = Quaternion::from(r).try_into().unwrap();
            prop_assert!(back.angle_to(&r) < 1e-12);
            let iso = Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), r);
            let back: Isometry3<f64> = Pose::from(iso).try_into().unwrap();
            prop_assert!((back.translation.vector - iso.translation.vector).norm() < 1e-12 && back.rotation.angle_to(&r) < 1e-12);
            let back: Isometry3<f64> = Transform::from(iso).try_into().unwrap();
            prop_assert!((back.translation.vector - iso.translation.vector).norm() < 1e-12 && back.rotation.angle_to(&r) < 1e-12);
            // Through f32 and back: the norm drifts by ~1e-7, well inside the tolerance.
            let r32: UnitQuaternion<f32> = r.cast::<f32>();
            let back: UnitQuaternion<f32> = Quaternion::from(r32).try_into().unwrap();
            prop_assert!(back.angle_to(&r32) < 1e-5);
        }

        #[test]
        fn scaled_quaternions_are_rejected(r in unit_quaternion_strategy(), s in prop_oneof![0.0f64..0.99, 1.01f64..100.0]) {
            let w = Quaternion::from(r);
            let scaled = Quaternion { x: w.x * s, y: w.y * s, z: w.z * s, w: w.w * s };
            let e = UnitQuaternion::<f32>::try_from(scaled).unwrap_err();
            prop_assert!(matches!(e, GeometryError::NotUnit { norm, .. } if (norm - s).abs() < 1e-9), "{}", e);
        }

        #[test]
        fn nan_is_rejected_in_any_component(r in unit_quaternion_strategy(), k in 0usize..4) {
            let w = Quaternion::from(r);
            let mut c = [w.x, w.y, w.z, w.w];
            c[k] = f64::NAN;
            let e = UnitQuaternion::<f64>::try_from(Quaternion { x: c[0], y: c[1], z: c[2], w: c[3] }).unwrap_err();
            prop_assert_eq!(e.to_string(), format!("{} is NaN", ["x", "y", "z", "w"][k]));
        }
    }
}
