//! A simulated grayscale camera that sees the tray's AprilTags.
//!
//! A pinhole camera (intrinsics `fx, fy, cx, cy` in pixels, pose `x_w_camera` from
//! [`CameraParams::position_m`] looking at [`CameraParams::look_at_m`]) renders a mono8 image of
//! the scene: a floor, the two supports, the tray (plate top with tag36h11 tags near the rim, a
//! plain rim) at `x_w_tray`, and the EE disk at `x_w_ee` as an occluder. A pixel `(u, v)` (column,
//! row; pixel centres at integer coordinates, so pixel `(u, v)` covers `[u-0.5, u+0.5] x
//! [v-0.5, v+0.5]`) sees the camera-frame ray `d_c = ((u - cx)/fx, (v - cy)/fy, 1)` (camera frame:
//! x right, y down, z forward, as in OpenCV and AprilTag).
//!
//! Rendering is ray casting against the scene's analytic geometry with Lambertian shading
//! `albedo * (ambient + diffuse * max(0, n . l))`. Area anti-aliasing: the image is sampled at
//! every pixel corner; a pixel whose four corners see the same surface (same face and material)
//! is the mean of its corners, any other pixel (an edge) is the box-filtered mean of
//! `aa_samples_per_axis^2` stratified samples inside it (if all four corners see the flat plate
//! top, as at tag-cell edges, a sample's plate point is interpolated from the corners' and only
//! the texture is looked up). Optional Gaussian pixel noise is seeded by `(seed, frame_index)`,
//! so a run is reproducible. Cost (640 x 480, default scene): about 7-9 ms of one core per frame.
//!
//! Not rendered: the arm's links (only the EE disk occludes), shadows, specular light, lens
//! distortion and blur.
//!
//! This module depends on nothing but `nalgebra`, `serde` and `thiserror`, so it compiles alone.
//!
//! ```text
//! let mut camera = Camera::new(CameraParams::default(), SceneParams::default())?;
//! let mut image = camera.new_image();
//! render_scene(&mut camera, &x_w_tray, &x_w_ee, frame_index, &mut image)?;  // no allocation
//! ```

mod clock;
mod geometry;
mod render;
mod rig;
mod scene;
pub mod tag36h11;

pub use clock::{CapturedFrame, FrameClock};
pub use render::{Camera, MonoImage, render_scene};
pub use rig::{CameraRig, Frame};
pub use scene::{BoxParams, CameraParams, SceneParams, TagPlacement, default_tag_layout, rig_z_plate_top};

/// Bad camera or scene parameters, or a wrong output buffer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    /// A parameter is outside its valid range (or NaN).
    #[error("camera parameter `{field}` must be {rule}, found {value}; fix the camera/scene parameters")]
    InvalidParameter {
        /// Parameter name, e.g. `fx_px`.
        field: &'static str,
        /// The rule it breaks, e.g. `finite and > 0`.
        rule: &'static str,
        /// The offending value, formatted.
        value: String,
    },
    /// The output image has the wrong size.
    #[error(
        "output image must be {expected_w} x {expected_h} (the camera's size), found {found_w} x {found_h}; \
         allocate it with Camera::new_image()"
    )]
    ImageSize {
        /// Camera width in pixels.
        expected_w: u32,
        /// Camera height in pixels.
        expected_h: u32,
        /// Given image width.
        found_w: u32,
        /// Given image height.
        found_h: u32,
    },
}
