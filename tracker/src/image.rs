//! Checked decoding of the camera images into row-major buffers of the camera_info's size.

use msgs::sensor_msgs::Image;

use crate::camera::Intrinsics;
use crate::TrackerError;

fn check(img: &Image, topic: &str, k: &Intrinsics, encoding: &'static str, bytes_per_pixel: u32) -> Result<(), TrackerError> {
    if img.encoding != encoding {
        return Err(TrackerError::Encoding { topic: topic.into(), found: img.encoding.clone(), expected: encoding });
    }
    if (img.width, img.height) != (k.width, k.height) {
        return Err(TrackerError::SizeMismatch { topic: topic.into(), found_w: img.width, found_h: img.height, info_w: k.width, info_h: k.height });
    }
    // Byte order only matters for multi-byte values.
    if bytes_per_pixel > 1 && encoding == "16UC1" && img.is_bigendian != 0 {
        return Err(TrackerError::Layout { topic: topic.into(), reason: "big-endian data".into() });
    }
    img.check_layout(bytes_per_pixel).map_err(|e| TrackerError::Layout { topic: topic.into(), reason: e.to_string() })
}

/// `width x height` of a checked image (its data holds at least that many bytes, so it fits).
fn pixels(img: &Image) -> usize {
    img.width as usize * img.height as usize
}

/// A 16UC1 depth image in millimetres as metres; 0 (no return) stays 0.
pub fn depth_metres(img: &Image, topic: &str, k: &Intrinsics) -> Result<Vec<f32>, TrackerError> {
    check(img, topic, k, "16UC1", 2)?;
    let mut out = Vec::with_capacity(pixels(img));
    for v in 0..img.height as usize {
        let row = &img.data[v * img.step as usize..];
        for u in 0..img.width as usize {
            out.push(u16::from_le_bytes([row[2 * u], row[2 * u + 1]]) as f32 / 1000.0);
        }
    }
    Ok(out)
}

/// A mono8 label mask (0 background, k object k).
pub fn labels(img: &Image, topic: &str, k: &Intrinsics) -> Result<Vec<u8>, TrackerError> {
    check(img, topic, k, "mono8", 1)?;
    let mut out = Vec::with_capacity(pixels(img));
    for v in 0..img.height as usize {
        let start = v * img.step as usize;
        out.extend_from_slice(&img.data[start..start + img.width as usize]);
    }
    Ok(out)
}

/// An rgb8 image as three channels in [0, 1], the fallback appearance feature.
pub fn rgb_unit(img: &Image, topic: &str, k: &Intrinsics) -> Result<Vec<f32>, TrackerError> {
    check(img, topic, k, "rgb8", 3)?;
    let mut out = Vec::with_capacity(3 * pixels(img));
    for v in 0..img.height as usize {
        let start = v * img.step as usize;
        out.extend(img.data[start..start + 3 * img.width as usize].iter().map(|&b| b as f32 / 255.0));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k() -> Intrinsics {
        Intrinsics { width: 4, height: 2, fx: 1.0, fy: 1.0, cx: 1.5, cy: 0.5 }
    }

    fn depth(data: Vec<u8>) -> Image {
        Image { width: 4, height: 2, encoding: "16UC1".into(), step: 8, data, ..Default::default() }
    }

    #[test]
    fn depth_reads_little_endian_millimetres() {
        // 1234 mm = 0x04D2, little-endian [0xD2, 0x04], at pixel 0; the rest 0.
        let mut data = vec![0u8; 16];
        data[0] = 0xD2;
        data[1] = 0x04;
        let d = depth_metres(&depth(data), "/d", &k()).expect("valid");
        assert!((d[0] - 1.234).abs() < 1e-6 && d[1..].iter().all(|&x| x == 0.0));
    }

    #[test]
    fn a_short_buffer_names_the_topic() {
        let e = depth_metres(&depth(vec![0; 15]), "/cam_2/aligned_depth_to_color/image_raw", &k()).unwrap_err();
        assert!(matches!(e, TrackerError::Layout { ref topic, .. } if topic == "/cam_2/aligned_depth_to_color/image_raw"), "{e}");
    }

    #[test]
    fn wrong_encoding_and_wrong_size_are_errors() {
        let mut img = depth(vec![0; 16]);
        img.encoding = "32FC1".into();
        assert!(matches!(depth_metres(&img, "/d", &k()), Err(TrackerError::Encoding { .. })));
        let img = Image { width: 2, height: 2, encoding: "mono8".into(), step: 2, data: vec![0; 4], ..Default::default() };
        assert!(matches!(labels(&img, "/m", &k()), Err(TrackerError::SizeMismatch { .. })));
    }
}
