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
    if img.step < img.width * bytes_per_pixel {
        return Err(TactileError::Layout { topic: topic.into(), reason: format!("step {} < width {} x {bytes_per_pixel} bytes", img.step, img.width) });
    }
    let needed = img.step as usize * img.height as usize;
    if img.data.len() < needed {
        return Err(TactileError::Layout { topic: topic.into(), reason: format!("data is {} bytes, step x height needs {needed}", img.data.len()) });
    }
    Ok(())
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

    /// Depth at (u, v) in metres, `None` for no return.
    pub fn metres(&self, u: u32, v: u32) -> Option<f32> {
        let i = (v * self.img.step + 2 * u) as usize;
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

    /// `(du, dv)` at (u, v); non-finite values read as zero flow (no measurement).
    pub fn at(&self, u: u32, v: u32) -> [f32; 2] {
        let i = (v * self.img.step + 8 * u) as usize;
        let f = |k: usize| {
            let x = f32::from_le_bytes([self.img.data[k], self.img.data[k + 1], self.img.data[k + 2], self.img.data[k + 3]]);
            if x.is_finite() { x } else { 0.0 }
        };
        [f(i), f(i + 4)]
    }
}
