//! The manipulated object of the LCS (the tray, with whatever C3 is told rides on it): its mass
//! properties and its contact cylinder, in the tray frame.
//!
//! The tray frame is the frame whose pose the LCS state holds (`q_w_tray`, `p_w_tray`, from pose
//! estimation): origin at the centre of the tray's bounding cylinder, z along the plate normal
//! (`models/README.md`). The COM need not be at that origin ([`ObjectModel::p_tray_com`]); the
//! dynamics ([`crate::dynamics`]) use the exact rigid-body equations for a body whose frame
//! origin is not its COM.
//!
//! Composition ([`ObjectModel::add_payload`]) is the usual one: total mass, mass-weighted COM, and
//! each part's inertia about its own COM moved to the combined COM by the parallel-axis theorem
//! `I = sum_i [I_i + m_i (|d_i|^2 I_3 - d_i d_i^T)]`, `d_i = c_i - c`.
//!
//! This module holds no parser: [`crate::scene_file`] builds an [`ObjectModel`] from a scene file.

use nalgebra::{Matrix3, Vector3};

use crate::error::C3Error;

/// The paper's tray (Table II): 1 kg, radius 0.228 m, total height 0.022 m.
const PAPER_TRAY_MASS: f64 = 1.0;
const PAPER_TRAY_RADIUS: f64 = 0.228;
const PAPER_TRAY_HEIGHT: f64 = 0.022;

/// Mass properties and contact cylinder of the object (tray + modelled payloads), tray frame.
///
/// The contact cylinder's axis is the tray frame's z; it spans
/// `z in [-bottom_depth, height - bottom_depth]` (the bottom face is the face the palm and the
/// supports touch). Copy: the LCS factory and the dynamics hold it by value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectModel {
    /// Total mass, kg (> 0).
    pub mass: f64,
    /// COM from the tray frame origin, tray frame, m.
    pub p_tray_com: Vector3<f64>,
    /// Rotational inertia about the COM, tray axes, kg m^2 (symmetric positive definite).
    pub inertia_com: Matrix3<f64>,
    /// Radius of the contact cylinder, m (> 0).
    pub radius: f64,
    /// Depth of the bottom (contact) face below the tray frame origin, m: the face is the plane
    /// `z = -bottom_depth` of the tray frame (0.011 for the paper's tray).
    pub bottom_depth: f64,
    /// Height of the contact cylinder, m (> 0).
    pub height: f64,
}

impl Default for ObjectModel {
    /// [`ObjectModel::paper_tray`].
    fn default() -> Self {
        ObjectModel::paper_tray()
    }
}

/// A body rigidly attached to the tray (mug 0.319 kg, sugar box 0.515 kg, a second tray 1 kg).
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    /// For messages.
    pub name: String,
    /// Mass, kg (> 0).
    pub mass: f64,
    /// Its COM in the tray frame, m.
    pub p_tray_com: Vector3<f64>,
    /// Its rotational inertia about its COM, tray axes, kg m^2 (symmetric positive
    /// semidefinite; zero for a point mass).
    pub inertia_com: Matrix3<f64>,
}

impl ObjectModel {
    /// A uniform solid cylinder of `mass` (kg), `radius` and `height` (m) whose centre is the tray
    /// frame origin (COM there; `bottom_depth = height / 2`):
    /// `Ixx = Iyy = m (3 r^2 + h^2) / 12`, `Izz = m r^2 / 2`.
    pub fn uniform_cylinder(mass: f64, radius: f64, height: f64) -> ObjectModel {
        let r2 = radius * radius;
        let h2 = height * height;
        let ixx = mass * (3.0 * r2 + h2) / 12.0;
        ObjectModel {
            mass,
            p_tray_com: Vector3::zeros(),
            inertia_com: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, 0.5 * mass * r2)),
            radius,
            bottom_depth: 0.5 * height,
            height,
        }
    }

    /// The tray as the paper's authors model it in C3 (paper VI-A: "We model the tray as a
    /// cylinder with uniform density"), with Table II's numbers: 1 kg, radius 0.228 m, height
    /// 0.022 m, COM at the frame origin. The same as the default scene file's model
    /// (`models/scenes/tray_supports.yaml` with [`crate::scene_file::TrayInertia::UniformCylinder`]).
    pub fn paper_tray() -> ObjectModel {
        ObjectModel::uniform_cylinder(PAPER_TRAY_MASS, PAPER_TRAY_RADIUS, PAPER_TRAY_HEIGHT)
    }

    /// Centre of the contact cylinder from the tray frame origin along the tray z, m.
    pub fn cylinder_center_z(&self) -> f64 {
        0.5 * self.height - self.bottom_depth
    }

    /// Adds a payload (mass, COM and inertia composited as in the module doc; the contact
    /// cylinder is unchanged: payloads ride on top of the tray).
    pub fn add_payload(&mut self, p: &Payload) {
        let m = self.mass + p.mass;
        let c = (self.p_tray_com * self.mass + p.p_tray_com * p.mass) / m;
        let shift = |mass: f64, d: Vector3<f64>| (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass;
        let inertia =
            self.inertia_com + shift(self.mass, self.p_tray_com - c) + p.inertia_com + shift(p.mass, p.p_tray_com - c);
        self.mass = m;
        self.p_tray_com = c;
        // Symmetric in exact arithmetic.
        self.inertia_com = 0.5 * (inertia + inertia.transpose());
    }

    /// Checks every field: finite, mass/radius/height > 0, inertia symmetric positive definite.
    /// `what` names the model in the error (e.g. the scene file's field).
    pub fn validate(&self, what: &str) -> Result<(), C3Error> {
        let bad = |field: &str, rule: &str, value: String| C3Error::Model {
            what: what.into(),
            field: field.into(),
            rule: rule.into(),
            value,
        };
        for (field, v) in [("mass", self.mass), ("radius", self.radius), ("height", self.height)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, "must be a finite number > 0", format!("{v}")));
            }
        }
        if !self.bottom_depth.is_finite() {
            return Err(bad("bottom_depth", "must be finite", format!("{}", self.bottom_depth)));
        }
        if self.p_tray_com.iter().any(|v| !v.is_finite()) {
            return Err(bad("p_tray_com", "must be finite", format!("{:?}", self.p_tray_com.as_slice())));
        }
        let i = &self.inertia_com;
        let asym = (i - i.transpose()).amax();
        if i.iter().any(|v| !v.is_finite()) || asym > 1e-12 * i.amax().max(1.0) {
            return Err(bad("inertia_com", "must be finite and symmetric", format!("{:?}", i.as_slice())));
        }
        let min_eig = i.symmetric_eigenvalues().min();
        if min_eig <= 0.0 {
            return Err(bad(
                "inertia_com",
                "must be positive definite (a rigid body with volume)",
                format!("{:?} (smallest eigenvalue {min_eig})", i.as_slice()),
            ));
        }
        Ok(())
    }
}

impl Payload {
    /// A payload from the scene file's numbers: inertia `[ixx, iyy, izz, ixy, ixz, iyz]` about
    /// its COM (kg m^2).
    pub fn new(name: impl Into<String>, mass: f64, p_tray_com: [f64; 3], inertia: [f64; 6]) -> Payload {
        let [ixx, iyy, izz, ixy, ixz, iyz] = inertia;
        Payload {
            name: name.into(),
            mass,
            p_tray_com: Vector3::from(p_tray_com),
            inertia_com: Matrix3::new(ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz),
        }
    }
}
