//! Camera point tracking (paper section 3.B.1 "Visual Perception", appendix F "Tracking Module
//! Details"), pure: no DDS, no clock, no files.
//!
//! From up to four calibrated RGB-D views with instance label masks:
//! - [`fusion`]: back-projects every valid, labelled depth pixel into the base frame
//!   ([`fusion::fuse`]); a missing or blank camera is skipped, a malformed image is an error
//!   naming its topic;
//! - [`sampling`]: 20 surface points per object by farthest point sampling (deterministic, seeded
//!   at the point nearest the object's centroid);
//! - [`tracker`]: per object and frame, optimises rotation R (Euler angles), translation T and,
//!   for deformable objects, per-axis scale S applied to the previous points about their centroid,
//!   `p' = R (S o (p - c)) + c + T`, with the four loss terms of appendix F ([`loss`]) and Adam
//!   with reduce-on-plateau ([`optim`]); the hyperparameters of the appendix table are in
//!   [`config::TrackerConfig`]. Point k of object j only ever moves with its object's transform,
//!   so it stays the same surface point in every frame.
//! - [`camera`]: intrinsics from CameraInfo, extrinsics from `/tf_static`, and
//!   [`camera::project_points`] for overlays.
//!
//! Gradients are analytic (chain rule through the transform and the pinhole projection), checked
//! against finite differences in the tests; 20 points per object make a tensor library overkill.
//!
//! Left out, and said so:
//! - DINOv2 features: the semantic-alignment term takes an optional per-pixel feature image
//!   ([`fusion::FeatureImage`]) and otherwise uses the colour image (rgb scaled to [0, 1]).
//! - The paper's depth term compares interpolated multi-view depth with each point's projected
//!   depth; here "distance to surface" is the distance from each point to the nearest fused
//!   point of its object (a k-d tree per object per frame), which asks the same thing of a point
//!   and also pulls it onto the surface from behind.
//! - No outlier filtering of the fused cloud (the cameras of the simulator have no flying pixels);
//!   no lens distortion (plumb_bob coefficients are ignored, as the aligned RealSense streams are
//!   rectified).
//! - Read with care, the paper's units: its table gives weights and learning rates but not the
//!   units they apply in. Choices here (each argued at its field of [`config::TrackerConfig`]):
//!   learning rates in units of 10 cm / 0.1 rad (SI units diverge), mask distances in
//!   normalised image coordinates, depth distances in millimetres, squared motion regularisers.
//! - The objective is evaluated on 150 farthest-point samples per object, the first 20 of which
//!   are the output points; with 20 alone the mask term prefers spreading the points over
//!   aligning them.
//! - Objects that appear after the first frame are not picked up; an object that vanishes from
//!   every view holds its last points.

pub mod camera;
pub mod config;
pub mod fusion;
pub mod image;
pub mod kdtree;
pub mod loss;
pub mod optim;
pub mod sampling;
pub mod tracker;

pub use camera::{camera_extrinsic, project_points, Intrinsics};
pub use config::TrackerConfig;
pub use fusion::{fuse, CameraInput, FeatureImage, Frame, Topic, View};
pub use tracker::{ObjectUpdate, TrackedObject, Tracker};

/// Why a frame could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackerError {
    #[error("{topic}: encoding '{found}', expected {expected}")]
    Encoding { topic: String, found: String, expected: &'static str },
    #[error("{topic}: {reason}")]
    Layout { topic: String, reason: String },
    #[error("{topic}: image is {found_w}x{found_h}, camera_info says {info_w}x{info_h}")]
    SizeMismatch { topic: String, found_w: u32, found_h: u32, info_w: u32, info_h: u32 },
    #[error("{topic}: camera_info {reason}")]
    CameraInfo { topic: String, reason: String },
    #[error("{topic}: feature image {reason}")]
    Features { topic: String, reason: String },
    #[error("no transform from '{parent}' to '{child}' in the TF message")]
    MissingTransform { parent: String, child: String },
    #[error("transform '{parent}' -> '{child}': {reason}")]
    BadTransform { parent: String, child: String, reason: String },
    #[error("no object is visible in any camera: nothing to track")]
    NoObjects,
}
