//! Checked access to the bubble images.

use msgs::sensor_msgs::Image;

use crate::TactileError;

fn check(img: &Image, topic: &str, encoding: &'static str, bytes_per_pixel: u32) -> Result<(), TactileError> {
    if img.encoding != encoding {
        return Err(TactileError::Encoding { topic: topic.into(), found: img.encoding.clone(), expected: encoding });
    }
    if img.is_bigendian != 0 {
        return Err(TactileError::Layout { topic: topic.into(), reason: "big-endian data".into() });
    }
    // An empty image has no membrane; 0 x 4e9 would still cost 4e9 row visits (found by fuzzing).
    if img.width == 0 || img.height == 0 {
        return Err(TactileError::Layout { topic: topic.into(), reason: format!("empty image ({} x {})", img.width, img.height) });
    }
    // Checked arithmetic: a hostile width must not wrap around and pass (found by fuzzing).
    img.check_layout(bytes_per_pixel).map_err(|e| TactileError::Layout { topic: topic.into(), reason: e.to_string() })
}

/// The byte offset of pixel (u, v), in `usize` so that it cannot wrap; inside the data for
/// u < width and v < height once `check` passed.
fn offset(img: &Image, u: u32, v: u32, bytes_per_pixel: usize) -> usize {
    v as usize * img.step as usize + bytes_per_pixel * u as usize
}

/// A 16UC1 depth image in millimetres (0 = no return).
pub struct DepthView<'a> {
    img: &'a Image,
}

impl<'a> DepthView<'a> {
    pub fn new(img: &'a Image, topic: &str) -> Result<Self, TactileError> {
        check(img, topic, "16UC1", 2)?;
        Ok(DepthView { img })
    }

    pub fn width(&self) -> u32 {
        self.img.width
    }

    pub fn height(&self) -> u32 {
        self.img.height
    }

    /// Depth at (u, v) in metres, `None` for no return; u < width, v < height.
    pub fn metres(&self, u: u32, v: u32) -> Option<f32> {
        let i = offset(self.img, u, v, 2);
        let mm = u16::from_le_bytes([self.img.data[i], self.img.data[i + 1]]);
        (mm > 0).then(|| mm as f32 / 1000.0)
    }
}

/// A 32FC2 flow image: the membrane's in-plane displacement in pixels per pixel.
pub struct FlowView<'a> {
    img: &'a Image,
}

impl<'a> FlowView<'a> {
    pub fn new(img: &'a Image, topic: &str) -> Result<Self, TactileError> {
        check(img, topic, "32FC2", 8)?;
        Ok(FlowView { img })
    }

    pub fn width(&self) -> u32 {
        self.img.width
    }

    pub fn height(&self) -> u32 {
        self.img.height
    }

    /// `(du, dv)` at (u, v), u < width, v < height; non-finite values read as zero flow (no
    /// measurement).
    pub fn at(&self, u: u32, v: u32) -> [f32; 2] {
        let i = offset(self.img, u, v, 8);
        let f = |k: usize| {
            let x = f32::from_le_bytes([self.img.data[k], self.img.data[k + 1], self.img.data[k + 2], self.img.data[k + 3]]);
            if x.is_finite() { x } else { 0.0 }
        };
        [f(i), f(i + 4)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn depth(width: u32, height: u32, step: u32, data: Vec<u8>) -> Image {
        Image { width, height, step, encoding: "16UC1".into(), data, ..Default::default() }
    }

    #[test]
    fn a_width_whose_row_size_wraps_around_is_a_layout_error() {
        // 2 x 0x8000_0004 = 2^32 + 8 wraps to 8 in u32: the old check let step 8 pass and the
        // reads went past the 24 bytes (found by fuzzing; tests/src/fuzz.rs).
        let img = depth(0x8000_0004, 3, 8, vec![0; 24]);
        let e = DepthView::new(&img, "/bubble_1/depth").err().expect("rejected");
        assert!(e.to_string().contains("overflows"), "{e}");
    }

    #[test]
    fn an_empty_image_is_a_layout_error() {
        // 0 x 4e9 with step 0 fits in no data, but no membrane either.
        let e = DepthView::new(&depth(0, 4_000_000_000, 0, vec![]), "/bubble_1/depth").err().expect("rejected");
        assert!(e.to_string().contains("empty image"), "{e}");
    }

    #[test]
    fn pixels_are_read_at_row_times_step_plus_column() {
        // 2 x 2 depth image with 2 padding bytes per row (step 6): pixel (1, 1) starts at byte
        // 1 * 6 + 2 * 1 = 8; 1500 mm = 0x05DC -> [0xDC, 0x05].
        let mut data = vec![0u8; 12];
        data[8] = 0xDC;
        data[9] = 0x05;
        let img = depth(2, 2, 6, data);
        let d = DepthView::new(&img, "/bubble_1/depth").unwrap();
        assert_eq!(d.metres(1, 1), Some(1.5));
        assert_eq!(d.metres(0, 1), None);
    }
}
