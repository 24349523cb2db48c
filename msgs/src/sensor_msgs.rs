//! sensor_msgs: Image, CameraInfo (with RegionOfInterest), PointCloud2 and PointField.

use crate::std_msgs::Header;

ros_message! {
    /// An uncompressed image. Encodings used here: rgb8, mono8 (label masks), 16UC1 (depth in
    /// millimetres) and 32FC2 (the bubbles' flow field).
    #[derive(Default)]
    pub struct Image in "sensor_msgs"/"msg",
        definition = include_str!("../interfaces/sensor_msgs/msg/Image.msg"), {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub encoding: String,
        pub is_bigendian: u8,
        pub step: u32,
        #[serde(with = "crate::uint8_array")]
        pub data: Vec<u8>,
    }
}

/// Why an image's size fields do not describe its data. Sizes are computed with checked
/// arithmetic, so a hostile `width` or `step` cannot wrap around and pass.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ImageLayoutError {
    #[error("width {width} x {bytes_per_pixel} bytes per pixel overflows a u32 step")]
    RowOverflow { width: u32, bytes_per_pixel: u32 },
    #[error("step {step} < width {width} x {bytes_per_pixel} bytes")]
    ShortStep {
        step: u32,
        width: u32,
        bytes_per_pixel: u32,
    },
    #[error("step {step} x height {height} overflows the address space")]
    SizeOverflow { step: u32, height: u32 },
    #[error("data is {got} bytes, step x height needs {needed}")]
    ShortData { got: usize, needed: usize },
}

impl Image {
    /// Checks that a row of `width` pixels of `bytes_per_pixel` bytes fits in `step` and that
    /// `height` rows of `step` bytes fit in `data`. After this, `row * step + width *
    /// bytes_per_pixel` indexes into `data` for every row, and `width * height` fits a `usize`.
    pub fn check_layout(&self, bytes_per_pixel: u32) -> Result<(), ImageLayoutError> {
        let (width, height, step) = (self.width, self.height, self.step);
        let row = width
            .checked_mul(bytes_per_pixel)
            .ok_or(ImageLayoutError::RowOverflow {
                width,
                bytes_per_pixel,
            })?;
        if step < row {
            return Err(ImageLayoutError::ShortStep {
                step,
                width,
                bytes_per_pixel,
            });
        }
        let needed = (step as usize)
            .checked_mul(height as usize)
            .ok_or(ImageLayoutError::SizeOverflow { step, height })?;
        if self.data.len() < needed {
            return Err(ImageLayoutError::ShortData {
                got: self.data.len(),
                needed,
            });
        }
        Ok(())
    }

    /// `width x height`, or `None` where that overflows a `usize`.
    pub fn pixel_count(&self) -> Option<usize> {
        (self.width as usize).checked_mul(self.height as usize)
    }
}

ros_message! {
    #[derive(Default)]
    pub struct RegionOfInterest in "sensor_msgs"/"msg",
        definition = include_str!("../interfaces/sensor_msgs/msg/RegionOfInterest.msg"), {
        pub x_offset: u32,
        pub y_offset: u32,
        pub height: u32,
        pub width: u32,
        pub do_rectify: bool,
    }
}

ros_message! {
    /// Pinhole calibration; `k = [fx 0 cx; 0 fy cy; 0 0 1]` row-major.
    #[derive(Default)]
    pub struct CameraInfo in "sensor_msgs"/"msg",
        definition = include_str!("../interfaces/sensor_msgs/msg/CameraInfo.msg"), {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub distortion_model: String,
        pub d: Vec<f64>,
        pub k: [f64; 9],
        pub r: [f64; 9],
        pub p: [f64; 12],
        pub binning_x: u32,
        pub binning_y: u32,
        pub roi: RegionOfInterest,
    }
}

ros_message! {
    /// One named column of a PointCloud2.
    #[derive(Default)]
    pub struct PointField in "sensor_msgs"/"msg",
        definition = include_str!("../interfaces/sensor_msgs/msg/PointField.msg"), {
        pub name: String,
        pub offset: u32,
        pub datatype: u8,
        pub count: u32,
    }
    consts {
        pub const INT8: u8 = 1;
        pub const UINT8: u8 = 2;
        pub const INT16: u8 = 3;
        pub const UINT16: u8 = 4;
        pub const INT32: u8 = 5;
        pub const UINT32: u8 = 6;
        pub const FLOAT32: u8 = 7;
        pub const FLOAT64: u8 = 8;
    }
}

ros_message! {
    /// Points as rows of named binary columns; see [`crate::pointcloud`] to build and read them.
    #[derive(Default)]
    pub struct PointCloud2 in "sensor_msgs"/"msg",
        definition = include_str!("../interfaces/sensor_msgs/msg/PointCloud2.msg"), {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub fields: Vec<PointField>,
        pub is_bigendian: bool,
        pub point_step: u32,
        pub row_step: u32,
        #[serde(with = "crate::uint8_array")]
        pub data: Vec<u8>,
        pub is_dense: bool,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(width: u32, height: u32, step: u32, bytes: usize) -> Image {
        Image {
            width,
            height,
            step,
            data: vec![0; bytes],
            ..Default::default()
        }
    }

    #[test]
    fn a_packed_image_fits_and_short_ones_are_named() {
        // 4 x 2 pixels of 2 bytes: step 8, 16 bytes.
        assert_eq!(image(4, 2, 8, 16).check_layout(2), Ok(()));
        assert_eq!(
            image(4, 2, 7, 16).check_layout(2),
            Err(ImageLayoutError::ShortStep {
                step: 7,
                width: 4,
                bytes_per_pixel: 2
            })
        );
        assert_eq!(
            image(4, 2, 8, 15).check_layout(2),
            Err(ImageLayoutError::ShortData {
                got: 15,
                needed: 16
            })
        );
    }

    #[test]
    fn overflowing_sizes_are_errors_not_wrap_arounds() {
        // 2^31 pixels x 2 bytes = 2^32: wraps to a step of 0 in u32, which any step would pass.
        let wide = image(1 << 31, 1, 0, 0);
        assert_eq!(
            wide.check_layout(2),
            Err(ImageLayoutError::RowOverflow {
                width: 1 << 31,
                bytes_per_pixel: 2
            })
        );
        assert_eq!(
            image(u32::MAX, u32::MAX, u32::MAX, 0).pixel_count(),
            (u32::MAX as usize).checked_mul(u32::MAX as usize)
        );
        // On a 64-bit target step x height always fits (< 2^64); where usize is 32 bits it does not.
        let tall = image(1, u32::MAX, u32::MAX, 0).check_layout(1).unwrap_err();
        if usize::BITS < 64 {
            assert_eq!(
                tall,
                ImageLayoutError::SizeOverflow {
                    step: u32::MAX,
                    height: u32::MAX
                }
            );
        } else {
            assert!(
                matches!(tall, ImageLayoutError::ShortData { got: 0, .. }),
                "{tall}"
            );
        }
    }
}
