//! C3's [`PlantModel`] from a simulator scene file (`models/scenes/*.yaml`), so that C3 and the
//! simulator can read their masses and geometry from the same URDFs.
//!
//! Only two sections are read, leniently (every other key belongs to the simulator and is
//! ignored; the simulator checks the whole file):
//!
//! ```yaml
//! robot:
//!   urdf: ../panda_with_disk.urdf   # the EE disk: link `ee_frame`'s <inertial> mass and
//!   ee_frame: ee_disk               #   <collision> cylinder (radius, palm = top face); default ee_disk
//! tray:
//!   urdf: ../tray.urdf              # the root link's <inertial> and <collision> cylinder
//!   payloads:                       # optional; composited into the object (crate::object)
//!     - { name: tray2, mass: 1.0, position: [0.0, 0.0, 0.022], inertia: [ixx, iyy, izz, ixy, ixz, iyz] }
//! ```
//! Paths are relative to the scene file's folder. `position` is the payload's COM in the tray
//! frame (m); `inertia` is about that COM, tray axes (kg m^2, default 0: a point mass).
//!
//! The tray's own body is, by default, modelled as the paper's authors model it
//! ([`TrayInertia::UniformCylinder`]: the URDF's mass spread uniformly over its collision
//! cylinder, paper VI-A), not with the URDF's `<inertial>` (which the simulator uses: the real
//! tray's plate makes its COM 7.5 mm below the frame origin). [`TrayInertia::Urdf`] takes the
//! `<inertial>` as it is. Payloads are composited either way.
//!
//! Errors name the scene file and the field (and the URDF, for URDF problems).

use std::path::{Path, PathBuf};

use palmflow_model::{Model, Shape};
use serde::{Deserialize, Serialize};

use crate::error::C3Error;
use crate::object::{ObjectModel, Payload};
use crate::plant::{EeModel, PlantModel};

/// How the tray's own body (before payloads) gets its mass distribution.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrayInertia {
    /// The URDF `<inertial>`'s mass as a uniform solid cylinder filling the `<collision>`
    /// cylinder (COM at its centre): the paper's model (VI-A) and the authors' `tray_lcs.sdf`.
    /// Default.
    #[default]
    UniformCylinder,
    /// The URDF `<inertial>` as written (mass, COM, inertia about it).
    Urdf,
}

// The part of a scene file C3 reads; unknown keys are ignored on purpose (see the module doc).
#[derive(Deserialize)]
struct SceneFileC3 {
    robot: Option<RobotPart>,
    tray: Option<TrayPart>,
}

#[derive(Deserialize)]
struct RobotPart {
    urdf: Option<PathBuf>,
    ee_frame: Option<String>,
}

#[derive(Deserialize)]
struct TrayPart {
    urdf: Option<PathBuf>,
    #[serde(default)]
    payloads: Vec<PayloadPart>,
}

// Every key of a payload is C3's, so typos are errors here.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PayloadPart {
    name: Option<String>,
    mass: Option<f64>,
    position: Option<[f64; 3]>,
    #[serde(default)]
    inertia: [f64; 6],
}

fn scene_err(file: &str, field: &str, message: impl Into<String>) -> C3Error {
    C3Error::SceneFile { file: file.into(), field: field.into(), message: message.into() }
}

/// A scene file's text, parsed: its folder resolves the URDF paths; `file` names it in errors.
struct Source<'a> {
    file: &'a str,
    base: &'a Path,
    scene: SceneFileC3,
}

impl<'a> Source<'a> {
    fn parse(yaml: &str, base: &'a Path, file: &'a str) -> Result<Source<'a>, C3Error> {
        let scene: SceneFileC3 = serde_saphyr::from_str(yaml).map_err(|e| {
            scene_err(file, "robot / tray", format!("not a scene file C3 can read: {e}; see palmflow_c3::scene_file"))
        })?;
        Ok(Source { file, base, scene })
    }

    fn urdf(&self, field: &str, p: &Path) -> Result<(Model, PathBuf), C3Error> {
        let full = self.base.join(p);
        if !full.is_file() {
            return Err(scene_err(
                self.file,
                field,
                format!(
                    "URDF `{}` not found; paths are relative to the scene file's folder (e.g. ../tray.urdf)",
                    full.display()
                ),
            ));
        }
        let model = Model::from_urdf_file(&full)
            .map_err(|e| scene_err(self.file, field, format!("URDF `{}`: {e}", full.display())))?;
        Ok((model, full))
    }

    fn object(&self, tray_inertia: TrayInertia) -> Result<ObjectModel, C3Error> {
        let file = self.file;
        let tray = self.scene.tray.as_ref().ok_or_else(|| {
            scene_err(file, "tray", "missing; C3's object model is the scene's `tray` section (urdf, payloads)")
        })?;
        let urdf = tray.urdf.as_ref().ok_or_else(|| {
            scene_err(file, "tray.urdf", "missing; expected the tray's URDF path, e.g. `urdf: ../tray.urdf`")
        })?;
        let (model, full) = self.urdf("tray.urdf", urdf)?;
        let link = model.root_link().to_string();
        let in_urdf = |message: String| scene_err(file, "tray.urdf", format!("URDF `{}`: {message}", full.display()));
        let inertial = model
            .link_inertial(&link)
            .map_err(|e| in_urdf(e.to_string()))?
            .ok_or_else(|| in_urdf(format!("link `{link}` has no <inertial>; C3 takes the tray's mass from it")))?;
        if !(inertial.mass.is_finite() && inertial.mass > 0.0) {
            return Err(in_urdf(format!("link `{link}` <inertial> mass must be > 0 kg, found {}", inertial.mass)));
        }
        let (radius, z_lo, z_hi) = link_cylinder(&model, &link).map_err(in_urdf)?;
        let mut object = match tray_inertia {
            TrayInertia::UniformCylinder => {
                let mut o = ObjectModel::uniform_cylinder(inertial.mass, radius, z_hi - z_lo);
                o.p_tray_com.z = 0.5 * (z_hi + z_lo);
                o
            }
            TrayInertia::Urdf => ObjectModel {
                mass: inertial.mass,
                p_tray_com: inertial.com,
                inertia_com: inertial.inertia_com,
                radius,
                bottom_depth: 0.0,
                height: z_hi - z_lo,
            },
        };
        object.bottom_depth = -z_lo;
        object.validate(&format!("scene file `{file}`, field `tray.urdf` (URDF `{}`)", full.display()))?;
        for (i, p) in tray.payloads.iter().enumerate() {
            let name = p.name.as_deref().unwrap_or("?");
            let field = |f: &str| format!("tray.payloads[{i}] ({name}).{f}");
            let Some(pname) = &p.name else {
                return Err(scene_err(file, &format!("tray.payloads[{i}].name"), "missing; give each payload a name"));
            };
            let mass = p.mass.ok_or_else(|| scene_err(file, &field("mass"), "missing; expected kg > 0"))?;
            if !(mass.is_finite() && mass > 0.0) {
                return Err(scene_err(
                    file,
                    &field("mass"),
                    format!("must be > 0 kg (mug 0.319, sugar box 0.515), found {mass}"),
                ));
            }
            let position = p.position.ok_or_else(|| {
                scene_err(file, &field("position"), "missing; expected its COM in the tray frame, [x, y, z] m")
            })?;
            if position.iter().any(|v| !v.is_finite()) {
                return Err(scene_err(file, &field("position"), format!("must be finite, found {position:?}")));
            }
            let payload = Payload::new(pname.clone(), mass, position, p.inertia);
            let eig = payload.inertia_com.symmetric_eigenvalues().min();
            if p.inertia.iter().any(|v| !v.is_finite()) || eig < -1e-12 {
                return Err(scene_err(
                    file,
                    &field("inertia"),
                    format!(
                        "must be a finite positive semidefinite [ixx, iyy, izz, ixy, ixz, iyz] about the payload's COM \
                         (kg m^2), found {:?}",
                        p.inertia
                    ),
                ));
            }
            object.add_payload(&payload);
        }
        Ok(object)
    }

    fn ee(&self) -> Result<EeModel, C3Error> {
        let file = self.file;
        let robot = self.scene.robot.as_ref().ok_or_else(|| {
            scene_err(file, "robot", "missing; C3 reads the EE disk (mass, radius, palm) from `robot.urdf`")
        })?;
        let urdf = robot.urdf.as_ref().ok_or_else(|| {
            scene_err(file, "robot.urdf", "missing; expected the robot's URDF, e.g. `urdf: ../panda_with_disk.urdf`")
        })?;
        let frame = robot.ee_frame.as_deref().unwrap_or("ee_disk");
        let (model, full) = self.urdf("robot.urdf", urdf)?;
        let in_urdf = |message: String| scene_err(file, "robot.urdf", format!("URDF `{}`: {message}", full.display()));
        let inertial = model
            .link_inertial(frame)
            .map_err(|e| in_urdf(format!("{e} (`robot.ee_frame` names the EE disk link)")))?
            .ok_or_else(|| in_urdf(format!("link `{frame}` has no <inertial>; C3 takes the EE mass from it")))?;
        let (radius, _, z_hi) = link_cylinder(&model, frame).map_err(in_urdf)?;
        let ee = EeModel { mass: inertial.mass, radius, palm_offset: z_hi };
        ee.validate(&format!("scene file `{file}`, field `robot.urdf` (URDF `{}`, link `{frame}`)", full.display()))?;
        Ok(ee)
    }
}

/// The bounding cylinder (axis = link z) of a link's cylinder collision elements:
/// `(radius, z_lo, z_hi)` in the link frame, m. The same rule as the simulator's.
fn link_cylinder(model: &Model, link: &str) -> Result<(f64, f64, f64), String> {
    let (mut r, mut z_lo, mut z_hi) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for c in model.collisions().iter().filter(|c| c.link == link) {
        match &c.shape {
            Shape::Cylinder { radius, length } => {
                let o = c.origin.to_isometry();
                if (o.rotation * nalgebra::Vector3::z()).z < 1.0 - 1e-9 {
                    return Err(format!("link `{link}`: its <collision> cylinder must be along the link z axis"));
                }
                r = r.max(radius + o.translation.vector.xy().norm());
                z_lo = z_lo.min(o.translation.z - 0.5 * length);
                z_hi = z_hi.max(o.translation.z + 0.5 * length);
            }
            other => {
                return Err(format!("link `{link}`: expected <collision> cylinder geometry, found {other:?}"));
            }
        }
    }
    if r <= 0.0 || z_hi <= z_lo {
        return Err(format!(
            "link `{link}` has no <collision><geometry><cylinder>; add one (it is the contact surface)"
        ));
    }
    Ok((r, z_lo, z_hi))
}

fn read(path: &Path) -> Result<String, C3Error> {
    std::fs::read_to_string(path).map_err(|e| {
        scene_err(&path.display().to_string(), "(file)", format!("cannot read the scene file: {e}; check the path"))
    })
}

fn parent(path: &Path) -> &Path {
    path.parent().unwrap_or(Path::new("."))
}

impl ObjectModel {
    /// The object model of a scene file's `tray` section (see the module doc).
    pub fn from_scene_file(path: &Path, tray_inertia: TrayInertia) -> Result<ObjectModel, C3Error> {
        let file = path.display().to_string();
        Source::parse(&read(path)?, parent(path), &file)?.object(tray_inertia)
    }

    /// As [`ObjectModel::from_scene_file`] from text; `base_dir` resolves the URDF paths, `file`
    /// names the scene in errors.
    pub fn from_scene_str(
        yaml: &str,
        base_dir: &Path,
        file: &str,
        tray_inertia: TrayInertia,
    ) -> Result<ObjectModel, C3Error> {
        Source::parse(yaml, base_dir, file)?.object(tray_inertia)
    }
}

impl PlantModel {
    /// EE (`robot` section) and object (`tray` section) of a scene file (see the module doc).
    pub fn from_scene_file(path: &Path, tray_inertia: TrayInertia) -> Result<PlantModel, C3Error> {
        let file = path.display().to_string();
        Self::from_scene_str(&read(path)?, parent(path), &file, tray_inertia)
    }

    /// As [`PlantModel::from_scene_file`] from text; `base_dir` resolves the URDF paths, `file`
    /// names the scene in errors.
    pub fn from_scene_str(
        yaml: &str,
        base_dir: &Path,
        file: &str,
        tray_inertia: TrayInertia,
    ) -> Result<PlantModel, C3Error> {
        let src = Source::parse(yaml, base_dir, file)?;
        Ok(PlantModel { ee: src.ee()?, object: src.object(tray_inertia)? })
    }
}
