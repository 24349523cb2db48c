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
