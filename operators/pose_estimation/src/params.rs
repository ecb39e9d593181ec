//! Estimator parameters (SI units; defaults match the simulator's camera and tray).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::ParamError;
use crate::pnp::Intrinsics;

/// The camera as the estimator knows it: image size, intrinsics and pose in world.
///
/// The field names are those of the simulator's `camera::CameraParams`, and the defaults of
/// both come from `models/camera.yaml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraModel {
    /// Image width, pixels. Default 640.
    pub width_px: u32,
    /// Image height, pixels. Default 480.
    pub height_px: u32,
    /// Focal length x, pixels. Default 600.
    pub fx_px: f64,
    /// Focal length y, pixels. Default 600.
    pub fy_px: f64,
    /// Principal point x, pixels (pixel centres at integers). Default 319.5.
    pub cx_px: f64,
    /// Principal point y, pixels. Default 239.5.
    pub cy_px: f64,
    /// Camera centre in world, m. Default [1.30, 0, 1.20].
    pub position_m: [f64; 3],
    /// World point on the optical axis, m; image x axis horizontal. Default [0.58, 0, 0.50].
    pub look_at_m: [f64; 3],
}

/// `models/camera.yaml`, the one place for the camera and the tags (the simulator renders
/// with the same file).
const RIG_FILE: &str = include_str!("../../../models/camera.yaml");

/// What `models/camera.yaml` holds (its own types: [`CameraModel`]'s serde defaults come from
/// this file, so parsing the file into it would recurse).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    camera: RigCamera,
    tags: Vec<TagOnTray>,
    z_plate_top_m: f64,
}

/// The camera of `models/camera.yaml`, every field required.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RigCamera {
    width_px: u32,
    height_px: u32,
    fx_px: f64,
    fy_px: f64,
    cx_px: f64,
    cy_px: f64,
    position_m: [f64; 3],
    look_at_m: [f64; 3],
}

/// `models/camera.yaml`, parsed once (a malformed file fails every test of this crate).
fn rig() -> &'static RigFile {
    static RIG: std::sync::OnceLock<RigFile> = std::sync::OnceLock::new();
    RIG.get_or_init(|| serde_saphyr::from_str(RIG_FILE).unwrap_or_else(|e| panic!("models/camera.yaml: {e}")))
}

impl Default for CameraModel {
    /// The camera of `models/camera.yaml`.
    fn default() -> Self {
        let c = &rig().camera;
        Self {
            width_px: c.width_px,
            height_px: c.height_px,
            fx_px: c.fx_px,
            fy_px: c.fy_px,
            cx_px: c.cx_px,
            cy_px: c.cy_px,
            position_m: c.position_m,
            look_at_m: c.look_at_m,
        }
    }
}

impl CameraModel {
    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics { fx: self.fx_px, fy: self.fy_px, cx: self.cx_px, cy: self.cy_px }
    }

    /// Pose of the camera frame (x right, y down, z forward) in world, `x_w_camera`: z towards
    /// `look_at_m`, x horizontal (`z x world_z`), y = z x x.
    pub fn x_w_camera(&self) -> Isometry3<f64> {
        let p = Vector3::from(self.position_m);
        let z = (Vector3::from(self.look_at_m) - p).normalize();
        let x = z.cross(&Vector3::z()).normalize();
        let y = z.cross(&x);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Isometry3::from_parts(Translation3::from(p), UnitQuaternion::from_rotation_matrix(&r))
    }
}

/// A tag printed on the tray's plate top (same convention as the simulator's `TagPlacement`):
/// centre `(center_m, z_plate_top)` in the tray frame, printed columns along
/// `e_u = (cos yaw, sin yaw, 0)`, rows along `e_v = (sin yaw, -cos yaw, 0)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagOnTray {
    /// tag36h11 id.
    pub id: u32,
    /// Centre, tray frame x, y, m.
    pub center_m: [f64; 2],
    /// Rotation about tray z, rad.
    pub yaw_rad: f64,
    /// Width of the black border square, m.
    pub size_m: f64,
}

impl TagOnTray {
    /// Tray-frame point of tag coordinates `(a, b)` (`[-1, 1]^2` spans the black border).
    pub fn point(&self, a: f64, b: f64, z_plate_top: f64) -> Point3<f64> {
        let (s, c) = self.yaw_rad.sin_cos();
        let h = 0.5 * self.size_m;
        Point3::new(self.center_m[0] + h * (a * c + b * s), self.center_m[1] + h * (a * s - b * c), z_plate_top)
    }
}

/// The tags of `models/camera.yaml` (ids 0..8, 0.06 m, radius 0.16 m, every 45 degrees).
pub fn default_tags() -> Vec<TagOnTray> {
    rig().tags.clone()
}

/// Everything the estimator needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseEstimatorParams {
    /// The camera. Default: `models/camera.yaml`'s.
    pub camera: CameraModel,
    /// Tags on the tray. Default [`default_tags`].
    pub tags: Vec<TagOnTray>,
    /// Height of the plate top (where the tags are) in the tray frame, m. Default
    /// `models/camera.yaml`'s (-0.007: tray origin at the middle of its 0.022 m height, plate
    /// 0.004 m thick).
    pub z_plate_top_m: f64,
    /// Quad-search decimation of the detector (1 = full resolution). Default 1 (2 misses the
    /// far, foreshortened tags of the default view).
    pub decimation: u32,
    /// A tag whose corners miss the fused pose by more than this RMS is dropped as an
    /// outlier (while at least 2 tags remain), px. Default 3.
    pub outlier_tag_rms_px: f64,
    /// A pose whose reprojection RMS exceeds this is flagged `HighReprojectionError`, px.
    /// Default 2.
    pub max_reprojection_rms_px: f64,
    /// A measurement farther than this from the last accepted pose is flagged `PoseJump`, m.
    /// Default 0.1 (the tray moves well under 1 m/s, so at 10 Hz a real step is < 0.1 m).
    pub max_jump_m: f64,
    /// A measurement turned by more than this from the last accepted pose is flagged
    /// `PoseJump`, rad. Default 0.5.
    pub max_jump_rad: f64,
    /// After this many consecutive flagged jumps that agree with each other (within the jump
    /// limits), the new pose is accepted (the tray really moved, e.g. while unseen). Default 3.
    pub jump_confirm_frames: u32,
    /// Levenberg-Marquardt iteration limit of each pose solve. Default 30.
    pub max_iterations: u32,
}

impl Default for PoseEstimatorParams {
    fn default() -> Self {
        Self {
            camera: CameraModel::default(),
            tags: default_tags(),
            z_plate_top_m: rig().z_plate_top_m,
            decimation: 1,
            outlier_tag_rms_px: 3.0,
            max_reprojection_rms_px: 2.0,
            max_jump_m: 0.1,
            max_jump_rad: 0.5,
            jump_confirm_frames: 3,
            max_iterations: 30,
        }
    }
}

fn check(ok: bool, field: &'static str, rule: &'static str, value: impl std::fmt::Debug) -> Result<(), ParamError> {
    if ok { Ok(()) } else { Err(ParamError { field, rule, value: format!("{value:?}") }) }
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

impl PoseEstimatorParams {
    /// Checks every field; the error names the field, the rule and the value.
    pub fn validate(&self) -> Result<(), ParamError> {
        let c = &self.camera;
        check((1..=8192).contains(&c.width_px), "camera.width_px", "in 1..=8192", c.width_px)?;
        check((1..=8192).contains(&c.height_px), "camera.height_px", "in 1..=8192", c.height_px)?;
        check(positive(c.fx_px), "camera.fx_px", "finite and > 0", c.fx_px)?;
        check(positive(c.fy_px), "camera.fy_px", "finite and > 0", c.fy_px)?;
        check(c.cx_px.is_finite(), "camera.cx_px", "finite", c.cx_px)?;
        check(c.cy_px.is_finite(), "camera.cy_px", "finite", c.cy_px)?;
        let finite3 = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        check(finite3(&c.position_m), "camera.position_m", "finite", c.position_m)?;
        check(finite3(&c.look_at_m), "camera.look_at_m", "finite", c.look_at_m)?;
        let axis = Vector3::from(c.look_at_m) - Vector3::from(c.position_m);
        check(
            axis.xy().norm() > 1e-6 * axis.norm().max(1e-300) && axis.norm() > 1e-6,
            "camera.look_at_m",
            "distinct from position_m and not straight above or below it",
            c.look_at_m,
        )?;
        check(!self.tags.is_empty() && self.tags.len() <= 64, "tags", "1..=64 tags", self.tags.len())?;
        for (i, t) in self.tags.iter().enumerate() {
            check(t.id < 587, "tags.id", "a tag36h11 id (< 587)", t.id)?;
            check(positive(t.size_m), "tags.size_m", "finite and > 0", t.size_m)?;
            check(t.center_m.iter().all(|x| x.is_finite()), "tags.center_m", "finite", t.center_m)?;
            check(t.yaw_rad.is_finite(), "tags.yaw_rad", "finite", t.yaw_rad)?;
            check(!self.tags[..i].iter().any(|o| o.id == t.id), "tags.id", "unique", t.id)?;
        }
        check(self.z_plate_top_m.is_finite(), "z_plate_top_m", "finite", self.z_plate_top_m)?;
        check((1..=8).contains(&self.decimation), "decimation", "in 1..=8", self.decimation)?;
        check(positive(self.outlier_tag_rms_px), "outlier_tag_rms_px", "finite and > 0", self.outlier_tag_rms_px)?;
        check(
            positive(self.max_reprojection_rms_px),
            "max_reprojection_rms_px",
            "finite and > 0",
            self.max_reprojection_rms_px,
        )?;
        check(positive(self.max_jump_m), "max_jump_m", "finite and > 0", self.max_jump_m)?;
        check(positive(self.max_jump_rad), "max_jump_rad", "finite and > 0", self.max_jump_rad)?;
        check(self.jump_confirm_frames >= 1, "jump_confirm_frames", ">= 1", self.jump_confirm_frames)?;
        check((1..=1000).contains(&self.max_iterations), "max_iterations", "in 1..=1000", self.max_iterations)?;
        Ok(())
    }
}
