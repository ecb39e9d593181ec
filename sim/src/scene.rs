//! Scene files (YAML): what is simulated, where it starts, which friction acts between what.
//!
//! Masses and geometry come from the URDFs the scene names (resolved relative to the scene
//! file's directory): the robot with its EE disk, the tray, the static supports / wall. The scene
//! adds the initial state, payloads on the tray, friction per pair and scheduled perturbations.
//! Every key is checked (`deny_unknown_fields`) and every value validated before a run; errors
//! name the file, the field, the rule and the value.
//!
//! Payloads are rigidly attached to the tray (their mass and inertia join the tray's; no geometry
//! of their own): a simplification, in the paper the objects rest freely on it. The paper's mug
//! and sugar box are in `models/payloads.yaml` ([`load_payloads`]); `scenes/tray_stacked.yaml`
//! carries a second tray. [`TrayEdit`] changes a scene's tray before validation (the sim
//! operator's experiment parameters).
//!
//! ```yaml
//! robot:
//!   urdf: ../panda_with_disk.urdf
//!   ee_frame: ee_disk                      # default
//!   initial:
//!     ee_position: [0.55, 0.0, 0.45]       # solved by IK with the disk flat (or `q: [...]`)
//!     q_guess: [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81]
//! tray:
//!   urdf: ../tray.urdf
//!   position: [0.7, 0.0, 0.485]            # tray frame origin [m]
//!   orientation_wxyz: [1.0, 0.0, 0.0, 0.0] # default
//!   payloads:                              # COM [m, tray frame], inertia about it [kg m^2]
//!     - { name: mug, mass: 0.319, position: [0.1, 0.0, 0.0311153],
//!         inertia: [4.884193e-4, 4.884193e-4, 3.955306e-4, 0.0, 0.0, 0.0] }
//! supports: { urdf: ../supports.urdf }
//! friction: { tray_ee: 0.5, tray_supports: 0.18 }
//! perturbations: [{ t_start_s: 2.0, duration_s: 0.1, force: [0.0, 3.0, 0.0] }]
//! ```

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use palmflow_model::{FrameId, JointLimits, Model, Shape as UrdfShape};
use serde::{Deserialize, Serialize};

use crate::arm::solve_ik;
use crate::body::MassProperties;
use crate::error::{FieldIssue, SimError};
use crate::geometry::Shape;
use crate::solver::{ArmVec, NV, SolverParams};
use crate::world::{ArmConfig, BodyConfig, ContactPair, Geom, GeomKind, Owner, ScheduledWrench, Sim, SimConfig};

/// Top level of a scene file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Control period [s]. Default 0.001.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Substeps per period. Default 1.
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    pub robot: Option<RobotSection>,
    pub tray: TraySection,
    pub supports: Option<StaticSection>,
    pub wall: Option<StaticSection>,
    /// A floor (z = height) under everything, for the tray only. Default: none.
    pub floor: Option<FloorSection>,
    pub friction: FrictionSection,
    #[serde(default)]
    pub perturbations: Vec<Perturbation>,
    #[serde(default)]
    pub solver: SolverSection,
}

fn default_dt() -> f64 {
    0.001
}
fn default_substeps() -> usize {
    1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    pub urdf: PathBuf,
    /// EE frame (the disk). Default `ee_disk`.
    #[serde(default = "default_ee")]
    pub ee_frame: String,
    pub initial: InitialArm,
    /// Reflected rotor inertia per joint [kg m^2]. Default none.
    pub armature: Option<[f64; NV]>,
    /// Coarse link capsules collide with supports and wall. Default true.
    #[serde(default = "default_true")]
    pub link_collisions: bool,
}

fn default_ee() -> String {
    "ee_disk".into()
}
fn default_true() -> bool {
    true
}

/// Initial arm configuration: joint positions, or an EE position reached by IK with the disk flat.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialArm {
    pub q: Option<[f64; NV]>,
    pub ee_position: Option<[f64; 3]>,
    /// IK start and null-space target. Default: the paper authors' q_init.
    pub q_guess: Option<[f64; NV]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TraySection {
    pub urdf: PathBuf,
    /// Tray frame origin [m, world].
    pub position: [f64; 3],
    /// Orientation quaternion (w, x, y, z). Default identity.
    #[serde(default = "identity_wxyz")]
    pub orientation_wxyz: [f64; 4],
    /// Initial velocity of the tray origin [m/s]. Default 0.
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Initial angular velocity [rad/s, world]. Default 0.
    #[serde(default)]
    pub angular_velocity: [f64; 3],
    #[serde(default)]
    pub payloads: Vec<Payload>,
}

fn identity_wxyz() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// A mass rigidly attached to the tray (mug 0.319 kg, sugar box 0.515 kg, a second tray 1 kg).
///
/// Rigidly attached: its mass and inertia are added to the tray's (one rigid body, see
/// [`MassProperties::combine`]); it has no collision geometry and can neither slide nor tip. A
/// simplification of the paper's experiments (section VII-C), where the objects rest freely on
/// the tray. The measured objects are in `models/payloads.yaml` ([`load_payloads`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    pub name: String,
    /// [kg], > 0.
    pub mass: f64,
    /// Centre of mass in the tray frame [m] (the tray's plate top, where objects stand, is at
    /// z = -0.007).
    pub position: [f64; 3],
    /// Inertia about its COM, tray axes, as [ixx, iyy, izz, ixy, ixz, iyz] [kg m^2]. Default 0
    /// (point mass).
    #[serde(default)]
    pub inertia: [f64; 6],
}

impl Payload {
    /// Checks the values (mass finite and > 0, finite position, finite positive semidefinite
    /// inertia) and returns the payload's mass properties in the tray frame.
    pub fn mass_properties(&self) -> Result<MassProperties, FieldIssue> {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(FieldIssue::new(
                "mass",
                "a finite number > 0 [kg]",
                self.mass,
                "payload masses are > 0 kg (mug 0.319, sugar box 0.515)",
            ));
        }
        if !self.position.iter().all(|x| x.is_finite()) {
            return Err(FieldIssue::new(
                "position",
                "finite numbers",
                format!("{:?}", self.position),
                "replace NaN/inf",
            ));
        }
        if !self.inertia.iter().all(|x| x.is_finite()) {
            return Err(FieldIssue::new("inertia", "finite numbers", format!("{:?}", self.inertia), "replace NaN/inf"));
        }
        let [ixx, iyy, izz, ixy, ixz, iyz] = self.inertia;
        let inertia = Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz);
        if inertia.symmetric_eigenvalues().min() < -1e-12 {
            return Err(FieldIssue::new(
                "inertia",
                "a positive semidefinite inertia [ixx, iyy, izz, ixy, ixz, iyz]",
                format!("{:?}", self.inertia),
                "check the signs",
            ));
        }
        Ok(MassProperties { mass: self.mass, p_b_com: v3(&self.position), inertia_com_b: inertia })
    }

    /// The same payload moved by `d_m` [m, tray frame] (e.g. placed at `(x, y)` on the tray: the
    /// positions in `models/payloads.yaml` are at the tray's centre).
    pub fn translated(&self, d_m: [f64; 3]) -> Payload {
        let mut p = self.clone();
        p.position.iter_mut().zip(d_m).for_each(|(x, d)| *x += d);
        p
    }
}

/// A payload file: `payloads: [<Payload>, ...]` (see `models/payloads.yaml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PayloadFile {
    payloads: Vec<Payload>,
}

/// Loads a payload file (`models/payloads.yaml`: the mug and the sugar box of the paper's
/// section VII-C, placed at the tray's centre), checks every payload and that names are unique.
pub fn load_payloads(path: impl AsRef<Path>) -> Result<Vec<Payload>, SimError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.to_path_buf(), source })?;
    let parsed: PayloadFile = serde_saphyr::from_str(&text).map_err(|e| SimError::Parse {
        path: path.to_path_buf(),
        message: format!("{e}; expected `payloads: [{{ name, mass, position, inertia }}, ...]`"),
    })?;
    for (i, p) in parsed.payloads.iter().enumerate() {
        p.mass_properties().map_err(|e| e.into_error(&file, &format!("payloads[{i}] ({})", p.name)))?;
        if parsed.payloads[..i].iter().any(|q| q.name == p.name) {
            return Err(SimError::invalid(&file, format!("payloads[{i}].name"), "a unique name", &p.name, "rename it"));
        }
    }
    Ok(parsed.payloads)
}

/// Edits of a scene's tray made before it is validated (the sim operator's experiment parameters;
/// the default changes nothing).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrayEdit {
    /// Added to `tray.position` [m, world].
    pub offset_m: [f64; 3],
    /// Replaces `tray.orientation_wxyz` (w, x, y, z) if given.
    pub orientation_wxyz: Option<[f64; 4]>,
    /// Then turns the orientation about the world z axis through the tray frame origin [deg]:
    /// `q = Rz(yaw) * q_scene` (the position is kept).
    pub yaw_deg: f64,
    /// Appended to `tray.payloads`.
    pub payloads: Vec<Payload>,
}

impl TrayEdit {
    /// Applies the edit to `scene`.
    pub fn apply(&self, scene: &mut SceneFile) {
        let t = &mut scene.tray;
        t.position.iter_mut().zip(self.offset_m).for_each(|(x, o)| *x += o);
        let [w, x, y, z] = self.orientation_wxyz.unwrap_or(t.orientation_wxyz);
        let half = 0.5 * self.yaw_deg.to_radians();
        let q = Quaternion::new(half.cos(), 0.0, 0.0, half.sin()) * Quaternion::new(w, x, y, z);
        t.orientation_wxyz = [q.w, q.i, q.j, q.k];
        t.payloads.extend(self.payloads.iter().cloned());
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticSection {
    /// URDF whose box collision elements are the static geometry (world coordinates).
    pub urdf: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorSection {
    /// Floor height [m].
    pub height: f64,
}

/// Coulomb coefficients per pair (static = dynamic, as the paper measures them).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrictionSection {
    /// Tray / EE disk (paper Table II: 0.5).
    pub tray_ee: f64,
    /// Tray / supports (Table II: 0.18); required with `supports`.
    pub tray_supports: Option<f64>,
    /// Tray / wall (the rotation task's taped rim); required with `wall`.
    pub tray_wall: Option<f64>,
    /// Tray / floor. Default 0.5.
    #[serde(default = "default_floor_mu")]
    pub tray_floor: f64,
    /// Disk and link capsules / supports and wall. Default 0.3.
    #[serde(default = "default_robot_mu")]
    pub robot_statics: f64,
}

fn default_floor_mu() -> f64 {
    0.5
}
fn default_robot_mu() -> f64 {
    0.3
}

/// An external wrench on the tray during `[t_start_s, t_start_s + duration_s)`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Perturbation {
    pub t_start_s: f64,
    pub duration_s: f64,
    /// [N, world]. Default 0.
    #[serde(default)]
    pub force: [f64; 3],
    /// [N m, world]. Default 0.
    #[serde(default)]
    pub torque: [f64; 3],
    /// Point of application in the tray frame [m]. Default the origin.
    #[serde(default)]
    pub point: [f64; 3],
}

/// Solver overrides (defaults: [`SolverParams::default`]).
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSection {
    pub max_iterations: Option<usize>,
    pub tolerance: Option<f64>,
    pub erp: Option<f64>,
    pub margin: Option<f64>,
}

/// The paper authors' initial joint configuration.
pub const Q_INIT_PAPER: [f64; NV] = [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81];

/// Coarse link capsules (link frame, from the URDF joint origins): (link, a, b, radius).
const LINK_CAPSULES: [(&str, [f64; 3], [f64; 3], f64); 6] = [
    ("panda_link3", [0.0, 0.0, -0.1], [0.0825, 0.0, 0.0], 0.06),
    ("panda_link4", [0.0, 0.0, 0.0], [-0.0825, 0.384, 0.0], 0.06),
    ("panda_link5", [0.0, 0.0, -0.22], [0.0, 0.0, 0.0], 0.06),
    ("panda_link6", [0.0, 0.0, 0.0], [0.088, 0.0, 0.0], 0.05),
    ("panda_link7", [0.0, 0.0, -0.03], [0.0, 0.0, 0.05], 0.05),
    ("panda_link5", [0.0, 0.08, -0.1], [0.0, 0.2, -0.1], 0.05),
];

impl Sim {
    /// Loads, validates and builds a scene.
    pub fn from_scene_file(path: impl AsRef<Path>) -> Result<Sim, SimError> {
        Self::from_scene_file_edited(path, |_| {})
    }

    /// Loads a scene, lets `edit` change it (e.g. move the tray's initial pose), validates and builds it.
    pub fn from_scene_file_edited(path: impl AsRef<Path>, edit: impl FnOnce(&mut SceneFile)) -> Result<Sim, SimError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.to_path_buf(), source })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::from_scene_str_edited(&text, base, &path.display().to_string(), edit)
    }

    /// Builds a scene from YAML text; relative URDF paths are resolved against `base_dir`, `file`
    /// names the source in errors.
    pub fn from_scene_str(text: &str, base_dir: &Path, file: &str) -> Result<Sim, SimError> {
        Self::from_scene_str_edited(text, base_dir, file, |_| {})
    }

    fn from_scene_str_edited(
        text: &str,
        base_dir: &Path,
        file: &str,
        edit: impl FnOnce(&mut SceneFile),
    ) -> Result<Sim, SimError> {
        let mut scene: SceneFile = serde_saphyr::from_str(text).map_err(|e| SimError::Parse {
            path: PathBuf::from(file),
            message: format!("{e}; see the documented keys in palmflow_sim::scene"),
        })?;
        edit(&mut scene);
        let cfg = resolve(&scene, base_dir, file)?;
        Sim::new_named(cfg, file)
    }
}

fn finite(file: &str, field: &str, xs: &[f64]) -> Result<(), SimError> {
    if xs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SimError::invalid(file, field, "finite numbers", format!("{xs:?}"), "replace NaN/inf"))
    }
}

fn load_urdf(file: &str, field: &str, base: &Path, p: &Path) -> Result<(Model, PathBuf), SimError> {
    let full = base.join(p);
    if !full.is_file() {
        return Err(SimError::Urdf {
            file: file.into(),
            field: field.into(),
            urdf: full,
            message: "no such file; paths are relative to the scene file's directory (e.g. ../tray.urdf)".into(),
        });
    }
    let model = Model::from_urdf_file(&full).map_err(|e| SimError::Urdf {
        file: file.into(),
        field: field.into(),
        urdf: full.clone(),
        message: e.to_string(),
    })?;
    Ok((model, full))
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Static boxes of a URDF (world coordinates, all links welded to the root).
fn static_boxes(
    file: &str,
    field: &str,
    base: &Path,
    p: &Path,
) -> Result<Vec<(String, Shape, Isometry3<f64>)>, SimError> {
    let (model, full) = load_urdf(file, field, base, p)?;
    if model.nv() != 0 {
        return Err(SimError::Urdf {
            file: file.into(),
            field: field.into(),
            urdf: full,
            message: format!("expected a static URDF (fixed joints only), found {} moving joints", model.nv()),
        });
    }
    let mut data = palmflow_model::Data::new(&model);
    let kin = palmflow_model::forward_kinematics(&model, &mut data, &[], &[]).map_err(|e| SimError::Urdf {
        file: file.into(),
        field: field.into(),
        urdf: full.clone(),
        message: e.to_string(),
    })?;
    let mut out = Vec::new();
    for c in model.collisions() {
        let x = kin.frame_pose(c.frame) * c.origin.to_isometry();
        match &c.shape {
            UrdfShape::Box { size } => out.push((c.link.clone(), Shape::Cuboid { half_extents: size * 0.5 }, x)),
            other => {
                return Err(SimError::Urdf {
                    file: file.into(),
                    field: field.into(),
                    urdf: full,
                    message: format!("link {}: expected box collision geometry, found {other:?}", c.link),
                });
            }
        }
    }
    if out.is_empty() {
        return Err(SimError::Urdf {
            file: file.into(),
            field: field.into(),
            urdf: full,
            message: "no <collision><geometry><box> element; add one per static box".into(),
        });
    }
    Ok(out)
}

/// Bounding cylinder (axis z of the link frame) of a link's cylinder collision elements.
fn link_cylinder(
    file: &str,
    field: &str,
    model: &Model,
    urdf: &Path,
    link: &str,
) -> Result<(Shape, Isometry3<f64>), SimError> {
    let mut r = 0.0f64;
    let (mut zlo, mut zhi) = (f64::INFINITY, f64::NEG_INFINITY);
    for c in model.collisions().iter().filter(|c| c.link == link) {
        match &c.shape {
            UrdfShape::Cylinder { radius, length } => {
                let o = c.origin.to_isometry();
                if (o.rotation * Vector3::z()).z < 1.0 - 1e-9 {
                    return Err(SimError::Urdf {
                        file: file.into(),
                        field: field.into(),
                        urdf: urdf.into(),
                        message: format!("link {link}: cylinder collision must be along the link z axis"),
                    });
                }
                let xy = o.translation.vector.xy().norm();
                r = r.max(radius + xy);
                zlo = zlo.min(o.translation.z - 0.5 * length);
                zhi = zhi.max(o.translation.z + 0.5 * length);
            }
            other => {
                return Err(SimError::Urdf {
                    file: file.into(),
                    field: field.into(),
                    urdf: urdf.into(),
                    message: format!("link {link}: expected cylinder collision geometry, found {other:?}"),
                });
            }
        }
    }
    if r <= 0.0 {
        return Err(SimError::Urdf {
            file: file.into(),
            field: field.into(),
            urdf: urdf.into(),
            message: format!("link {link} has no <collision><geometry><cylinder>; add one (it is the contact surface)"),
        });
    }
    Ok((
        Shape::Cylinder { radius: r, half_height: 0.5 * (zhi - zlo) },
        Isometry3::translation(0.0, 0.0, 0.5 * (zhi + zlo)),
    ))
}

fn positive(file: &str, field: &str, x: f64, fix: &str) -> Result<(), SimError> {
    if x.is_finite() && x > 0.0 { Ok(()) } else { Err(SimError::invalid(file, field, "a finite number > 0", x, fix)) }
}

fn friction(file: &str, field: &str, x: Option<f64>, needed_by: &str) -> Result<f64, SimError> {
    match x {
        Some(mu) if mu.is_finite() && mu >= 0.0 => Ok(mu),
        Some(mu) => Err(SimError::invalid(file, field, "a friction coefficient >= 0", mu, "e.g. 0.18")),
        None => Err(SimError::invalid(
            file,
            field,
            format!("a friction coefficient (required by `{needed_by}`)"),
            "nothing",
            format!("add `{field}: <mu>` under `friction`"),
        )),
    }
}

/// Turns a parsed scene into a [`SimConfig`] (loads the URDFs, solves the initial IK).
pub fn resolve(s: &SceneFile, base: &Path, file: &str) -> Result<SimConfig, SimError> {
    positive(file, "dt_s", s.dt_s, "use 0.001")?;
    if s.substeps == 0 {
        return Err(SimError::invalid(file, "substeps", "an integer >= 1", 0, "use 1"));
    }
    let solver = solver_params(s, file)?;
    let mu_ee = friction(file, "friction.tray_ee", Some(s.friction.tray_ee), "tray")?;
    let mu_robot = friction(file, "friction.robot_statics", Some(s.friction.robot_statics), "robot")?;
    let mut geoms = Vec::new();
    let mut pairs = Vec::new();

    let (tray, tray_shape, x_tray_geom) = tray_body(&s.tray, base, file)?;
    let bodies = vec![tray];
    let tray_geom = geoms.len();
    geoms.push(Geom::new("tray", tray_shape, Owner::Body(0), x_tray_geom).with_kind(GeomKind::Tray));

    // Statics.
    let mut statics = Vec::new(); // (geom index, mu with tray)
    if let Some(sup) = &s.supports {
        let mu = friction(file, "friction.tray_supports", s.friction.tray_supports, "supports")?;
        for (name, shape, x) in static_boxes(file, "supports.urdf", base, &sup.urdf)? {
            statics.push((geoms.len(), mu));
            geoms.push(Geom::new(&name, shape, Owner::Static, x).with_kind(GeomKind::Support));
        }
    }
    if let Some(w) = &s.wall {
        let mu = friction(file, "friction.tray_wall", s.friction.tray_wall, "wall")?;
        for (name, shape, x) in static_boxes(file, "wall.urdf", base, &w.urdf)? {
            statics.push((geoms.len(), mu));
            geoms.push(Geom::new(&name, shape, Owner::Static, x).with_kind(GeomKind::Wall));
        }
    }
    let robot_statics: Vec<usize> = statics.iter().map(|s| s.0).collect();
    if let Some(fl) = &s.floor {
        finite(file, "floor.height", &[fl.height])?;
        let mu = friction(file, "friction.tray_floor", Some(s.friction.tray_floor), "floor")?;
        statics.push((geoms.len(), mu));
        geoms.push(
            Geom::new(
                "floor",
                Shape::Cuboid { half_extents: Vector3::new(3.0, 3.0, 0.05) },
                Owner::Static,
                Isometry3::translation(0.0, 0.0, fl.height - 0.05),
            )
            .with_kind(GeomKind::Floor),
        );
    }
    for &(g, mu) in &statics {
        pairs.push(ContactPair { name: format!("tray/{}", geoms[g].name), a: tray_geom, b: g, mu });
    }

    // Robot.
    let mut arm = None;
    if let Some(r) = &s.robot {
        let (mut model, urdf) = load_urdf(file, "robot.urdf", base, &r.urdf)?;
        if model.nv() != NV {
            return Err(SimError::Urdf {
                file: file.into(),
                field: "robot.urdf".into(),
                urdf,
                message: format!("expected a 7-joint arm, found {} joints", model.nv()),
            });
        }
        if let Some(a) = &r.armature {
            finite(file, "robot.armature", a)?;
            model = model.with_armature(a).map_err(|e| {
                SimError::invalid(file, "robot.armature", "7 values >= 0 [kg m^2]", format!("{a:?}"), e.to_string())
            })?;
        }
        let g_model = model.gravity();
        let ee = model.frame(&r.ee_frame).map_err(|e| {
            SimError::invalid(file, "robot.ee_frame", "a link of the robot URDF", &r.ee_frame, e.to_string())
        })?;
        let lim = model.limits().clone();
        let q0 = initial_q(r, &model, ee, &lim, file)?;
        let (disk_shape, x_disk) = link_cylinder(file, "robot.urdf", &model, &urdf, &r.ee_frame)?;
        let mut frames = vec![r.ee_frame.clone()];
        let disk_geom = geoms.len();
        geoms.push(Geom::new("ee_disk", disk_shape, Owner::Link(0), x_disk).with_kind(GeomKind::EeDisk));
        pairs.push(ContactPair { name: "tray/ee_disk".into(), a: tray_geom, b: disk_geom, mu: mu_ee });
        for &g in &robot_statics {
            pairs.push(ContactPair { name: format!("ee_disk/{}", geoms[g].name), a: disk_geom, b: g, mu: mu_robot });
        }
        if r.link_collisions {
            for (li, (link, a, b, rad)) in LINK_CAPSULES.iter().enumerate() {
                let fi = match frames.iter().position(|f| f == link) {
                    Some(i) => i,
                    None => {
                        frames.push(link.to_string());
                        frames.len() - 1
                    }
                };
                let gi = geoms.len();
                geoms.push(
                    Geom::new(
                        &format!("{link}#{li}"),
                        Shape::Capsule { a: v3(a), b: v3(b), radius: *rad },
                        Owner::Link(fi),
                        Isometry3::identity(),
                    )
                    .with_kind(GeomKind::ArmLink),
                );
                for &g in &robot_statics {
                    pairs.push(ContactPair {
                        name: format!("{link}#{li}/{}", geoms[g].name),
                        a: gi,
                        b: g,
                        mu: mu_robot,
                    });
                }
            }
        }
        if (g_model - Vector3::new(0.0, 0.0, -9.81)).norm() > 1e-12 {
            return Err(SimError::invalid(
                file,
                "robot.urdf",
                "gravity [0, 0, -9.81]",
                format!("{g_model:?}"),
                "the model and the tray must share gravity",
            ));
        }
        arm = Some(ArmConfig { model, q0, geom_frames: frames, ee_frame: r.ee_frame.clone() });
    }

    let wrenches = perturbations(s, file)?;
    Ok(SimConfig {
        dt_s: s.dt_s,
        substeps: s.substeps,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        arm,
        bodies,
        geoms,
        pairs,
        wrenches,
        solver,
    })
}

/// The contact solver's settings: the defaults, with what the file sets.
fn solver_params(s: &SceneFile, file: &str) -> Result<SolverParams, SimError> {
    let mut solver = SolverParams::default();
    if let Some(n) = s.solver.max_iterations {
        solver.max_iterations = n.max(1);
    }
    if let Some(t) = s.solver.tolerance {
        positive(file, "solver.tolerance", t, "use 1e-7")?;
        solver.tolerance = t;
    }
    if let Some(e) = s.solver.erp {
        if !(e > 0.0 && e <= 1.0) {
            return Err(SimError::invalid(file, "solver.erp", "a number in (0, 1]", e, "use 0.2"));
        }
        solver.erp = e;
    }
    if let Some(m) = s.solver.margin {
        positive(file, "solver.margin", m, "use 0.005")?;
        solver.margin = m;
    }
    Ok(solver)
}

/// The tray: its pose and velocity, its mass from its URDF's `<inertial>` with the payloads
/// added, and its collision cylinder (shape, pose in the tray frame).
fn tray_body(t: &TraySection, base: &Path, file: &str) -> Result<(BodyConfig, Shape, Isometry3<f64>), SimError> {
    finite(file, "tray.position", &t.position)?;
    finite(file, "tray.orientation_wxyz", &t.orientation_wxyz)?;
    finite(file, "tray.velocity", &t.velocity)?;
    finite(file, "tray.angular_velocity", &t.angular_velocity)?;
    let qn =
        Quaternion::new(t.orientation_wxyz[0], t.orientation_wxyz[1], t.orientation_wxyz[2], t.orientation_wxyz[3]);
    if (qn.norm() - 1.0).abs() > 1e-3 {
        return Err(SimError::invalid(
            file,
            "tray.orientation_wxyz",
            "a unit quaternion [w, x, y, z] (norm 1 within 1e-3)",
            format!("{:?} (norm {:.6})", t.orientation_wxyz, qn.norm()),
            "normalise it",
        ));
    }
    let (tray_model, tray_urdf) = load_urdf(file, "tray.urdf", base, &t.urdf)?;
    let tray_link = tray_model.root_link().to_string();
    let inertial = tray_model
        .link_inertial(&tray_link)
        .map_err(|e| SimError::Urdf {
            file: file.into(),
            field: "tray.urdf".into(),
            urdf: tray_urdf.clone(),
            message: e.to_string(),
        })?
        .ok_or_else(|| SimError::Urdf {
            file: file.into(),
            field: "tray.urdf".into(),
            urdf: tray_urdf.clone(),
            message: format!("link {tray_link} has no <inertial>; the tray's mass comes from it"),
        })?;
    positive(file, "tray.urdf <inertial> mass", inertial.mass, "fix the tray URDF")?;
    let mut mass = MassProperties { mass: inertial.mass, p_b_com: inertial.com, inertia_com_b: inertial.inertia_com };
    for (i, p) in t.payloads.iter().enumerate() {
        let m = p.mass_properties().map_err(|e| e.into_error(file, &format!("tray.payloads[{i}] ({})", p.name)))?;
        mass = mass.combine(&m);
    }
    if mass.inertia_com_b.symmetric_eigenvalues().min() <= 0.0 {
        return Err(SimError::invalid(
            file,
            "tray.urdf <inertial>",
            "a positive definite inertia",
            format!("{:?}", mass.inertia_com_b),
            "fix the tray URDF",
        ));
    }
    let (tray_shape, x_tray_geom) = link_cylinder(file, "tray.urdf", &tray_model, &tray_urdf, &tray_link)?;
    let x_w_tray = Isometry3::from_parts(Translation3::from(v3(&t.position)), UnitQuaternion::from_quaternion(qn));
    let body =
        BodyConfig { name: "tray".into(), mass, x_w_b: x_w_tray, v_w: v3(&t.velocity), w_w: v3(&t.angular_velocity) };
    Ok((body, tray_shape, x_tray_geom))
}

/// The arm's initial joint positions: given (within the joint limits), or by IK from an EE
/// position (flat disk) and a guess.
fn initial_q(
    r: &RobotSection,
    model: &Model,
    ee: FrameId,
    lim: &JointLimits,
    file: &str,
) -> Result<[f64; NV], SimError> {
    match (&r.initial.q, &r.initial.ee_position) {
        (Some(q), None) => {
            finite(file, "robot.initial.q", q)?;
            for (i, qi) in q.iter().enumerate() {
                if *qi < lim.lower[i] || *qi > lim.upper[i] {
                    return Err(SimError::invalid(
                        file,
                        format!("robot.initial.q[{i}]"),
                        format!("a joint position within [{}, {}] rad", lim.lower[i], lim.upper[i]),
                        qi,
                        "move it inside the joint limits",
                    ));
                }
            }
            Ok(*q)
        }
        (None, Some(p)) => {
            finite(file, "robot.initial.ee_position", p)?;
            let guess = r.initial.q_guess.unwrap_or(Q_INIT_PAPER);
            finite(file, "robot.initial.q_guess", &guess)?;
            let target = Isometry3::from_parts(Translation3::from(v3(p)), UnitQuaternion::identity());
            let ik = solve_ik(model, ee, &target, &ArmVec::from_column_slice(&guess));
            if ik.residual > 1e-9 {
                return Err(SimError::Ik {
                    file: file.into(),
                    field: "robot.initial.ee_position".into(),
                    residual: ik.residual,
                    iterations: ik.iterations,
                    fix: "choose a reachable EE position or a better q_guess".into(),
                });
            }
            Ok(ik.q.into())
        }
        _ => Err(SimError::invalid(
            file,
            "robot.initial",
            "exactly one of `q` or `ee_position`",
            "both or neither",
            "give joint positions or an EE position for IK",
        )),
    }
}

/// The scheduled pushes on the tray.
fn perturbations(s: &SceneFile, file: &str) -> Result<Vec<ScheduledWrench>, SimError> {
    let mut wrenches = Vec::new();
    for (i, p) in s.perturbations.iter().enumerate() {
        let f = format!("perturbations[{i}]");
        finite(file, &format!("{f}.t_start_s"), &[p.t_start_s, p.duration_s])?;
        if p.t_start_s < 0.0 || p.duration_s < 0.0 {
            return Err(SimError::invalid(
                file,
                &f,
                "t_start_s >= 0 and duration_s >= 0",
                format!("{} / {}", p.t_start_s, p.duration_s),
                "use non-negative times",
            ));
        }
        finite(file, &format!("{f}.force"), &p.force)?;
        finite(file, &format!("{f}.torque"), &p.torque)?;
        finite(file, &format!("{f}.point"), &p.point)?;
        wrenches.push(ScheduledWrench {
            body: 0,
            t_start_s: p.t_start_s,
            duration_s: p.duration_s,
            force_w: v3(&p.force),
            torque_w: v3(&p.torque),
            p_b_point: v3(&p.point),
        });
    }
    Ok(wrenches)
}
