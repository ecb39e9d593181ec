//! Camera and scene parameters (SI units, defaults in `Default` impls).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::CameraError;
use super::tag36h11;

/// The camera: image size, pinhole intrinsics, placement, timing and image quality.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Image width, pixels. Default (as every field through `look_at_m`): `models/camera.yaml`'s,
    /// 640.
    pub width_px: u32,
    /// Image height, pixels. Default 480.
    pub height_px: u32,
    /// Focal length along x, pixels. Default 600 (a 56 degree horizontal field of view).
    pub fx_px: f64,
    /// Focal length along y, pixels. Default 600.
    pub fy_px: f64,
    /// Principal point x (column), pixels, pixel centres at integers. Default 319.5.
    pub cx_px: f64,
    /// Principal point y (row), pixels. Default 239.5.
    pub cy_px: f64,
    /// Camera centre in world, m. Default [1.30, 0, 1.20]: above and in front of the supports
    /// (on the far side from the robot base).
    pub position_m: [f64; 3],
    /// World point on the optical axis, m. Default [0.58, 0, 0.50] (the middle of the tray's
    /// working area of Table I). The image's x axis is horizontal (perpendicular to world z).
    pub look_at_m: [f64; 3],
    /// Frame rate, Hz. Default 10 (the paper's motion capture rate).
    pub rate_hz: f64,
    /// Delay from capture to delivery of a frame (exposure, readout, transfer), s, in either
    /// clock; frames keep coming at the frame rate meanwhile. Default 0.03 (a machine-vision
    /// camera at 30 Hz delivers about a frame period after the exposure starts).
    pub latency_s: f64,
    /// Standard deviation of additive Gaussian pixel noise, gray levels (0-255). Default 2.
    pub noise_std: f64,
    /// Seed of the pixel noise. Default 7.
    pub seed: u64,
    /// Samples per axis inside an edge pixel (area anti-aliasing), 1..=8. Default 3.
    pub aa_samples_per_axis: u32,
}

/// `models/camera.yaml`, the one place for the camera and the tags (the pose estimator inverts
/// the same file).
const RIG_FILE: &str = include_str!("../../../models/camera.yaml");

/// The pinhole camera of `models/camera.yaml`.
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

/// What `models/camera.yaml` holds.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    camera: RigCamera,
    tags: Vec<TagPlacement>,
    /// Checked against the rendered tray's plate top by the tests.
    #[allow(dead_code)]
    z_plate_top_m: f64,
}

/// `models/camera.yaml`, parsed once (a malformed file fails every camera test).
fn rig() -> &'static RigFile {
    static RIG: std::sync::OnceLock<RigFile> = std::sync::OnceLock::new();
    RIG.get_or_init(|| serde_saphyr::from_str(RIG_FILE).unwrap_or_else(|e| panic!("models/camera.yaml: {e}")))
}

/// The plate top height of `models/camera.yaml` (what the estimator assumes), tray frame, m.
pub fn rig_z_plate_top() -> f64 {
    rig().z_plate_top_m
}

impl Default for CameraParams {
    /// The camera of `models/camera.yaml`; 10 Hz, 30 ms latency, noise 2 gray levels.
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
            rate_hz: 10.0,
            latency_s: 0.03,
            noise_std: 2.0,
            seed: 7,
            aa_samples_per_axis: 3,
        }
    }
}

fn check(ok: bool, field: &'static str, rule: &'static str, value: impl std::fmt::Debug) -> Result<(), CameraError> {
    if ok { Ok(()) } else { Err(CameraError::InvalidParameter { field, rule, value: format!("{value:?}") }) }
}

fn positive(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl CameraParams {
    /// Checks every field; the error names the field, the rule and the value.
    pub fn validate(&self) -> Result<(), CameraError> {
        check((1..=8192).contains(&self.width_px), "width_px", "in 1..=8192", self.width_px)?;
        check((1..=8192).contains(&self.height_px), "height_px", "in 1..=8192", self.height_px)?;
        check(positive(self.fx_px), "fx_px", "finite and > 0", self.fx_px)?;
        check(positive(self.fy_px), "fy_px", "finite and > 0", self.fy_px)?;
        check(self.cx_px.is_finite(), "cx_px", "finite", self.cx_px)?;
        check(self.cy_px.is_finite(), "cy_px", "finite", self.cy_px)?;
        check(finite3(&self.position_m), "position_m", "finite", self.position_m)?;
        check(finite3(&self.look_at_m), "look_at_m", "finite", self.look_at_m)?;
        let axis = Vector3::from(self.look_at_m) - Vector3::from(self.position_m);
        check(axis.norm() > 1e-6, "look_at_m", "distinct from position_m", self.look_at_m)?;
        check(
            axis.xy().norm() > 1e-6 * axis.norm(),
            "look_at_m",
            "not straight above or below position_m (the image x axis is horizontal)",
            self.look_at_m,
        )?;
        check(positive(self.rate_hz), "rate_hz", "finite and > 0", self.rate_hz)?;
        check(self.latency_s.is_finite() && self.latency_s >= 0.0, "latency_s", "finite and >= 0", self.latency_s)?;
        check(self.noise_std.is_finite() && self.noise_std >= 0.0, "noise_std", "finite and >= 0", self.noise_std)?;
        check(
            (1..=8).contains(&self.aa_samples_per_axis),
            "aa_samples_per_axis",
            "in 1..=8",
            self.aa_samples_per_axis,
        )?;
        Ok(())
    }

    /// Pose of the camera frame (x right, y down, z forward) in world: `x_w_camera`.
    pub fn x_w_camera(&self) -> Isometry3<f64> {
        look_at(&self.position_m, &self.look_at_m)
    }

    /// Intrinsic matrix `K = [fx 0 cx; 0 fy cy; 0 0 1]`.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx_px, 0.0, self.cx_px, 0.0, self.fy_px, self.cy_px, 0.0, 0.0, 1.0)
    }
}

/// Camera pose looking from `position` at `target`, image x axis horizontal, y axis pointing
/// down (towards world -z) in the image. Caller guarantees the axis is not vertical.
pub(super) fn look_at(position: &[f64; 3], target: &[f64; 3]) -> Isometry3<f64> {
    let p = Vector3::from(*position);
    let z = (Vector3::from(*target) - p).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(Translation3::from(p), UnitQuaternion::from_rotation_matrix(&r))
}

/// One tag printed on the tray's plate top.
///
/// In the tray frame the tag's centre is `(center_m[0], center_m[1], z_plate_top)`; the printed
/// image's x axis (columns) points along `e_u = (cos yaw, sin yaw, 0)` and its y axis (rows) along
/// `e_v = (sin yaw, -cos yaw, 0)`, so that the tag reads correctly seen from above (+z).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagPlacement {
    /// tag36h11 id (`< tag36h11::N_CODES`).
    pub id: u32,
    /// Centre on the plate top, tray frame x, y, m.
    pub center_m: [f64; 2],
    /// Rotation of the tag about tray z, rad.
    pub yaw_rad: f64,
    /// Tag size: width of the black border square, m (the white quiet ring adds 1/8 on each side).
    pub size_m: f64,
}

impl TagPlacement {
    /// In-plane axes `(e_u, e_v)` of the printed image's columns and rows, tray frame.
    pub fn axes(&self) -> ([f64; 2], [f64; 2]) {
        let (s, c) = self.yaw_rad.sin_cos();
        ([c, s], [s, -c])
    }

    /// Tray-frame point of tag coordinates `(a, b)` in `[-1, 1]^2` (the black border square;
    /// `a` along columns, `b` along rows) on the plane `z = z_plate_top`.
    pub fn point(&self, a: f64, b: f64, z_plate_top: f64) -> Point3<f64> {
        let (eu, ev) = self.axes();
        let h = 0.5 * self.size_m;
        Point3::new(
            self.center_m[0] + h * (a * eu[0] + b * ev[0]),
            self.center_m[1] + h * (a * eu[1] + b * ev[1]),
            z_plate_top,
        )
    }
}

/// The tags of `models/camera.yaml`: ids 0..8 of size 0.06 m at radius 0.16 m, every 45
/// degrees, each turned to face outwards.
pub fn default_tag_layout() -> Vec<TagPlacement> {
    rig().tags.clone()
}

/// An axis-aligned static box in world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxParams {
    /// Centre, world, m.
    pub center_m: [f64; 3],
    /// Half extents along world x, y, z, m.
    pub half_extents_m: [f64; 3],
}

/// Geometry and appearance of everything the camera sees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SceneParams {
    /// Tray radius, m. Default 0.228.
    pub tray_radius_m: f64,
    /// Tray total height incl. rim, m; the tray origin is at half of it. Default 0.022.
    pub tray_height_m: f64,
    /// Plate thickness, m. Default 0.004.
    pub tray_plate_thickness_m: f64,
    /// Rim wall thickness, m. Default 0.004.
    pub tray_rim_thickness_m: f64,
    /// Tags on the plate top. Default [`default_tag_layout`].
    pub tags: Vec<TagPlacement>,
    /// EE disk radius, m; disk frame origin at its centre, axis z. Default 0.0725.
    pub ee_radius_m: f64,
    /// EE disk thickness, m. Default 0.01.
    pub ee_thickness_m: f64,
    /// Static boxes (the supports). Default: the two supports of `supports.urdf`.
    pub supports: Vec<BoxParams>,
    /// Floor height, world z, m. Default 0.
    pub floor_z_m: f64,
    /// Direction towards the (directional) light, world; normalised on use. Default [0.3, 0.2, 1].
    pub light_dir: [f64; 3],
    /// Ambient light fraction. Default 0.35.
    pub ambient: f64,
    /// Diffuse light fraction. Default 0.65.
    pub diffuse: f64,
    /// Albedo of the floor, 0..1. Default 0.3.
    pub albedo_floor: f64,
    /// Albedo of the supports. Default 0.45.
    pub albedo_support: f64,
    /// Albedo of the tray's plate top and rim. Default 0.55.
    pub albedo_tray: f64,
    /// Albedo of black tag cells. Default 0.05.
    pub albedo_tag_black: f64,
    /// Albedo of white tag cells. Default 0.95.
    pub albedo_tag_white: f64,
    /// Albedo of the EE disk. Default 0.7.
    pub albedo_ee: f64,
    /// Gray level (0..1) of rays that hit nothing. Default 0.2.
    pub background: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        let support = |y: f64| BoxParams { center_m: [0.8, y, 0.45], half_extents_m: [0.2, 0.01, 0.024] };
        Self {
            tray_radius_m: 0.228,
            tray_height_m: 0.022,
            tray_plate_thickness_m: 0.004,
            tray_rim_thickness_m: 0.004,
            tags: default_tag_layout(),
            ee_radius_m: 0.0725,
            ee_thickness_m: 0.01,
            supports: vec![support(0.15), support(-0.15)],
            floor_z_m: 0.0,
            light_dir: [0.3, 0.2, 1.0],
            ambient: 0.35,
            diffuse: 0.65,
            albedo_floor: 0.3,
            albedo_support: 0.45,
            albedo_tray: 0.55,
            albedo_tag_black: 0.05,
            albedo_tag_white: 0.95,
            albedo_ee: 0.7,
            background: 0.2,
        }
    }
}

fn unit(x: f64) -> bool {
    (0.0..=1.0).contains(&x)
}

impl SceneParams {
    /// Plate top in the tray frame: `z = -height/2 + plate thickness`.
    pub fn z_plate_top(&self) -> f64 {
        -0.5 * self.tray_height_m + self.tray_plate_thickness_m
    }

    /// Checks every field; the error names the field, the rule and the value.
    pub fn validate(&self) -> Result<(), CameraError> {
        check(positive(self.tray_radius_m), "tray_radius_m", "finite and > 0", self.tray_radius_m)?;
        check(positive(self.tray_height_m), "tray_height_m", "finite and > 0", self.tray_height_m)?;
        check(
            positive(self.tray_plate_thickness_m) && self.tray_plate_thickness_m < self.tray_height_m,
            "tray_plate_thickness_m",
            "in (0, tray_height_m)",
            self.tray_plate_thickness_m,
        )?;
        check(
            positive(self.tray_rim_thickness_m) && self.tray_rim_thickness_m < self.tray_radius_m,
            "tray_rim_thickness_m",
            "in (0, tray_radius_m)",
            self.tray_rim_thickness_m,
        )?;
        check(self.tags.len() <= 64, "tags", "at most 64 tags", self.tags.len())?;
        for t in &self.tags {
            check((t.id as usize) < tag36h11::N_CODES, "tags.id", "< tag36h11::N_CODES (32)", t.id)?;
            check(positive(t.size_m), "tags.size_m", "finite and > 0", t.size_m)?;
            check(t.yaw_rad.is_finite(), "tags.yaw_rad", "finite", t.yaw_rad)?;
            let reach = t.center_m[0].hypot(t.center_m[1]) + t.size_m * 1.25 * std::f64::consts::FRAC_1_SQRT_2;
            check(
                reach.is_finite() && reach <= self.tray_radius_m - self.tray_rim_thickness_m,
                "tags.center_m",
                "such that the whole tag (with its quiet ring) lies inside the rim",
                t.center_m,
            )?;
        }
        check(positive(self.ee_radius_m), "ee_radius_m", "finite and > 0", self.ee_radius_m)?;
        check(positive(self.ee_thickness_m), "ee_thickness_m", "finite and > 0", self.ee_thickness_m)?;
        for b in &self.supports {
            check(finite3(&b.center_m), "supports.center_m", "finite", b.center_m)?;
            check(
                b.half_extents_m.iter().all(|&h| positive(h)),
                "supports.half_extents_m",
                "finite and > 0",
                b.half_extents_m,
            )?;
        }
        check(self.floor_z_m.is_finite(), "floor_z_m", "finite", self.floor_z_m)?;
        check(
            finite3(&self.light_dir) && Vector3::from(self.light_dir).norm() > 1e-9,
            "light_dir",
            "finite and non-zero",
            self.light_dir,
        )?;
        for (field, v) in [
            ("ambient", self.ambient),
            ("diffuse", self.diffuse),
            ("albedo_floor", self.albedo_floor),
            ("albedo_support", self.albedo_support),
            ("albedo_tray", self.albedo_tray),
            ("albedo_tag_black", self.albedo_tag_black),
            ("albedo_tag_white", self.albedo_tag_white),
            ("albedo_ee", self.albedo_ee),
            ("background", self.background),
        ] {
            check(unit(v), field, "in [0, 1]", v)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(r: Result<(), CameraError>) -> &'static str {
        match r {
            Err(CameraError::InvalidParameter { field, .. }) => field,
            other => panic!("expected a parameter error, got {other:?}"),
        }
    }

    #[test]
    fn invalid_parameters_name_their_field() {
        let c = CameraParams::default;
        assert!(c().validate().is_ok() && SceneParams::default().validate().is_ok());
        assert_eq!(field_of(CameraParams { fy_px: f64::NAN, ..c() }.validate()), "fy_px");
        assert_eq!(field_of(CameraParams { width_px: 0, ..c() }.validate()), "width_px");
        assert_eq!(field_of(CameraParams { look_at_m: [1.3, 0.0, 0.0], ..c() }.validate()), "look_at_m");
        assert_eq!(field_of(CameraParams { aa_samples_per_axis: 0, ..c() }.validate()), "aa_samples_per_axis");
        assert_eq!(field_of(CameraParams { rate_hz: 0.0, ..c() }.validate()), "rate_hz");
        let s = SceneParams::default;
        assert_eq!(field_of(SceneParams { albedo_tray: 1.5, ..s() }.validate()), "albedo_tray");
        let mut bad = s();
        bad.tags[0].id = 99;
        assert_eq!(field_of(bad.validate()), "tags.id");
        let mut bad = s();
        bad.tags[0].center_m = [0.2, 0.0];
        assert_eq!(field_of(bad.validate()), "tags.center_m");
    }

    /// The camera frame looks at the target with a horizontal x axis and y pointing down.
    #[test]
    fn look_at_frame() {
        let c = CameraParams::default();
        let x = c.x_w_camera();
        let r = x.rotation;
        let z = r * Vector3::z();
        let to_target = (Vector3::from(c.look_at_m) - Vector3::from(c.position_m)).normalize();
        assert!((z - to_target).norm() < 1e-12);
        assert!((r * Vector3::x()).z.abs() < 1e-12);
        assert!((r * Vector3::y()).z < 0.0);
        assert!((x.translation.vector - Vector3::from(c.position_m)).norm() < 1e-15);
    }

    /// The tag's printed axes: `a` along e_u, `b` along e_v = e_u turned by -90 degrees about z,
    /// so the print reads correctly from above.
    #[test]
    fn tag_points() {
        let t = TagPlacement { id: 0, center_m: [0.1, 0.05], yaw_rad: 0.3, size_m: 0.06 };
        let (eu, ev) = t.axes();
        assert!((eu[0] * ev[0] + eu[1] * ev[1]).abs() < 1e-15);
        // e_u x e_v = -z (rows go "down" when the tag is seen from above with columns to the right).
        assert!((eu[0] * ev[1] - eu[1] * ev[0] + 1.0).abs() < 1e-15);
        let p = t.point(1.0, -1.0, -0.007);
        let expect = [0.1 + 0.03 * (eu[0] - ev[0]), 0.05 + 0.03 * (eu[1] - ev[1])];
        assert!((p.x - expect[0]).abs() < 1e-15 && (p.y - expect[1]).abs() < 1e-15 && p.z == -0.007);
    }
}
