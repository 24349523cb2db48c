//! Ray intersections with the few primitive shapes the renderers need. Rays are `o + t d`;
//! every function returns the smallest `t > 0` of a hit and the outward unit normal there.

use nalgebra::{Isometry3, Point3, Vector3};

pub type Hit = (f32, Vector3<f32>);

/// The plane `z = 0` (normal +z), hit from above only, within `|x - cx| < hx`, `|y - cy| < hy`.
pub fn ray_table(o: &Point3<f32>, d: &Vector3<f32>, centre: [f32; 2], half: [f32; 2]) -> Option<Hit> {
    if d.z >= 0.0 || o.z <= 0.0 {
        return None;
    }
    let t = -o.z / d.z;
    let p = o + d * t;
    if (p.x - centre[0]).abs() < half[0] && (p.y - centre[1]).abs() < half[1] {
        Some((t, Vector3::z()))
    } else {
        None
    }
}

/// An oriented box with half extents `h` at `pose` (slab method in the box frame).
pub fn ray_obb(o: &Point3<f32>, d: &Vector3<f32>, pose: &Isometry3<f32>, h: &Vector3<f32>) -> Option<Hit> {
    let lo = pose.inverse_transform_point(o);
    let ld = pose.inverse_transform_vector(d);
    let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
    let mut axis = 0usize;
    let mut sign = -1.0f32;
    for i in 0..3 {
        if ld[i].abs() < 1e-12 {
            if lo[i].abs() > h[i] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / ld[i];
        let (mut a, mut b) = ((-h[i] - lo[i]) * inv, (h[i] - lo[i]) * inv);
        let mut s = -1.0;
        if a > b {
            std::mem::swap(&mut a, &mut b);
            s = 1.0;
        }
        if a > t0 {
            t0 = a;
            axis = i;
            sign = s;
        }
        t1 = t1.min(b);
        if t0 > t1 {
            return None;
        }
    }
    if t0 <= 0.0 {
        return None;
    }
    let mut n = Vector3::zeros();
    n[axis] = sign;
    Some((t0, pose.rotation * n))
}

/// A sphere of radius `r` at `c`.
pub fn ray_sphere(o: &Point3<f32>, d: &Vector3<f32>, c: &Point3<f32>, r: f32) -> Option<Hit> {
    let oc = o - c;
    let a = d.dot(d);
    let b = oc.dot(d);
    let cc = oc.dot(&oc) - r * r;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= 0.0 {
        return None;
    }
    let p = o + d * t;
    Some((t, (p - c) / r))
}

/// A capsule: the segment `a`-`b` swept by radius `r`.
pub fn ray_capsule(o: &Point3<f32>, d: &Vector3<f32>, a: &Point3<f32>, b: &Point3<f32>, r: f32) -> Option<Hit> {
    let ba = b - a;
    let oa = o - a;
    let baba = ba.dot(&ba);
    let bard = ba.dot(d);
    let baoa = ba.dot(&oa);
    let rdoa = d.dot(&oa);
    let rdrd = d.dot(d);
    let oaoa = oa.dot(&oa);
    let qa = baba * rdrd - bard * bard;
    let qb = baba * rdoa - baoa * bard;
    let qc = baba * oaoa - baoa * baoa - r * r * baba;
    let mut best: Option<f32> = None;
    if qa.abs() > 1e-12 {
        let h = qb * qb - qa * qc;
        if h >= 0.0 {
            let t = (-qb - h.sqrt()) / qa;
            let y = baoa + t * bard;
            if t > 0.0 && y > 0.0 && y < baba {
                best = Some(t);
            }
        }
    }
    if best.is_none() {
        // The end caps.
        let caps = [ray_sphere(o, d, a, r), ray_sphere(o, d, b, r)];
        best = caps.iter().flatten().map(|h| h.0).fold(None, |m: Option<f32>, t| Some(m.map_or(t, |m| m.min(t))));
    }
    let t = best?;
    let p = o + d * t;
    let s = ((p - a).dot(&ba) / baba).clamp(0.0, 1.0);
    let axis_point = a + ba * s;
    Some((t, (p - axis_point) / r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_at_the_expected_distances() {
        let o = Point3::new(0.0, 0.0, 1.0);
        let down = Vector3::new(0.0, 0.0, -1.0);
        // Table 1 m below.
        assert_eq!(ray_table(&o, &down, [0.0, 0.0], [1.0, 1.0]).unwrap().0, 1.0);
        // A unit cube's top face at z = 0.5: t = 0.5, normal +z.
        let (t, n) = ray_obb(&o, &down, &Isometry3::identity(), &Vector3::new(0.5, 0.5, 0.5)).unwrap();
        assert!((t - 0.5).abs() < 1e-6 && (n - Vector3::z()).norm() < 1e-6);
        // A capsule lying along x at z = 0 with radius 0.1: top at z = 0.1, t = 0.9.
        let (t, n) = ray_capsule(&o, &down, &Point3::new(-1.0, 0.0, 0.0), &Point3::new(1.0, 0.0, 0.0), 0.1).unwrap();
        assert!((t - 0.9).abs() < 1e-5 && (n - Vector3::z()).norm() < 1e-5, "{t} {n}");
        // Its end cap from the side: sphere at x = 1 hit at x = 1.1 from +x.
        let (t, _) = ray_capsule(&Point3::new(3.0, 0.0, 0.0), &Vector3::new(-1.0, 0.0, 0.0), &Point3::new(-1.0, 0.0, 0.0), &Point3::new(1.0, 0.0, 0.0), 0.1).unwrap();
        assert!((t - 1.9).abs() < 1e-5);
        assert!(ray_sphere(&o, &Vector3::new(1.0, 0.0, 0.0), &Point3::origin(), 0.5).is_none());
    }
}
