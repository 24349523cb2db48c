//! Soft-Bubble tactile signals (paper section 3.B.2-3, appendix A.1; DESIGN.md section 3), pure:
//! no DDS, no clock, no files.
//!
//! From one bubble's depth image + camera_info, flow field and force message:
//! - [`image`]: checked views of the 16UC1 depth and 32FC2 flow images (a wrong encoding, size or
//!   a short buffer is an error naming the field);
//! - [`membrane`]: the depth image projected to 3-D in the bubble camera frame, and a fixed set of
//!   20 membrane pixels chosen once by farthest point sampling, so point k stays at the same place
//!   on the membrane in every frame;
//! - [`signal`]: the point-wise signal `<q_x, q_y, Q_x, Q_y, |Q|>` (paper eq. 4) and its
//!   normalisation statistics.
//!
//! The autoencoder lives in the model crate (`robopack_model::tactile_ae`), the ROS node in
//! `nodes/tactile_encoder`.

pub mod image;
pub mod membrane;
pub mod signal;

/// Why a bubble frame could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TactileError {
    #[error("{topic}: encoding '{found}', expected {expected}")]
    Encoding { topic: String, found: String, expected: &'static str },
    #[error("{topic}: {reason}")]
    Layout { topic: String, reason: String },
    #[error("camera_info: {0}")]
    CameraInfo(String),
    #[error("{0} and {1} disagree on the image size")]
    SizeMismatch(String, String),
    #[error("no valid depth pixel on the membrane")]
    NoMembrane,
}
