//! palmflow-pose-estimation: the tray's pose in world from AprilTags on camera images.
//!
//! # The problem
//!
//! A calibrated pinhole camera (intrinsics `K = [fx 0 cx; 0 fy cy; 0 0 1]`, pose `x_w_camera`,
//! [`CameraModel`]) images the tray, whose plate top carries tag36h11 tags at known places
//! ([`TagOnTray`]: tray-frame corners `X_ik`, tag i, corner k). Given the detected corner pixels
//! `u_ik` of the visible tags ([`TagDetector`], the pure-Rust `kornia-apriltag` detector), find
//!
//! ```text
//! x_c_tray = argmin  sum_{i visible, k} | pi(K x_c_tray X_ik) - u_ik |^2,   pi(p) = p.xy / p.z
//! x_w_tray = x_w_camera x_c_tray
//! ```
//!
//! — one least-squares fit over every visible corner ([`TrayPoseSolver`]): initialised from the
//! plane homography of all corners ([`homography`]), refined by Levenberg-Marquardt on SE(3)
//! ([`pnp`]), with outlier tags dropped. [`PoseEstimator::estimate`] returns a
//! [`TrayPoseEstimate`] `{ stamp_ns, p, q_wxyz, n_tags, reprojection_rms_px, status }` stamped
//! with the image's capture time; a frame with no tags, a missing frame, a high reprojection
//! error or a jump farther than `max_jump_m` is a [`PoseStatus`], never a panic or a NaN.
//! Motion-capture poses ([`MocapPose`]) take the same gates and output type
//! ([`PoseEstimator::accept_mocap`]).
//!
//! Units: m, rad, px, ns. Pixel centres are at integer coordinates. Camera frame: x right,
//! y down, z forward. Quaternions are `[w, x, y, z]`.
//!
//! Pure library: no runtime, no I/O; the operator adapter feeds images and publishes estimates.

pub mod detect;
mod estimator;
pub mod fusion;
pub mod homography;
#[cfg(feature = "operator")]
pub mod operator;
mod params;
pub mod pnp;

pub use detect::{MonoImageView, TAG_CORNERS, TagDetector, TagObservation};
pub use estimator::{MocapPose, PoseEstimator, PoseSource, PoseStatus, TrayPoseEstimate};
pub use fusion::{FusedPose, SolveFailure, TrayPoseSolver};
pub use params::{CameraModel, PoseEstimatorParams, TagOnTray, default_tags};
pub use pnp::{Intrinsics, RefineStatus, Refined, refine_pose};

/// A parameter outside its valid range (or NaN).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("pose_estimation parameter `{field}` must be {rule}, found {value}; fix the pose_estimation parameters")]
pub struct ParamError {
    /// Field path, e.g. `camera.fx_px`.
    pub field: &'static str,
    /// The rule it breaks.
    pub rule: &'static str,
    /// The offending value, formatted.
    pub value: String,
}

/// Bad input to the pose estimator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// Invalid parameters.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The image does not have the size the estimator was configured for.
    #[error(
        "camera image must be {expected_w} x {expected_h} mono8 ({expected_w}*{expected_h} bytes), found {found_w} x {found_h} \
         with {found_len} bytes; configure the estimator with the camera's width_px/height_px"
    )]
    ImageSize {
        /// Configured width.
        expected_w: u32,
        /// Configured height.
        expected_h: u32,
        /// Image width.
        found_w: u32,
        /// Image height.
        found_h: u32,
        /// Image data length.
        found_len: usize,
    },
    /// The detector library rejected its configuration or the image.
    #[error("AprilTag detector error: {0}; check the image size and decimation parameters")]
    Detector(String),
    /// A motion-capture pose that is not finite or whose quaternion is not unit.
    #[error(
        "mocap pose must be finite with a unit quaternion [w, x, y, z], found p = {p:?}, q = {q_wxyz:?}; check the mocap source"
    )]
    Mocap {
        /// Given position.
        p: [f64; 3],
        /// Given quaternion.
        q_wxyz: [f64; 4],
    },
}
