//! Signed distances, witness points and normals of the contact pairs, from parry3d-f64.
//!
//! This is the only module that touches parry's glam types: inputs and outputs are nalgebra.
//! Every pair is (A, tray); the tray is the contact cylinder of its [`ObjectModel`] (radius
//! `radius`, axis along the tray frame's z, from `z = -bottom_depth` to `height - bottom_depth`;
//! for the paper's tray centred on the frame origin). Parry's cylinders are along local y, hence
//! the fixed rotation below.

use nalgebra::{UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Cylinder, HalfSpace};

use crate::object::ObjectModel;
use crate::scene::{ContactBody, ContactShape, ContactSpec};

/// Distances beyond this are still reported (parry's `prediction`), m.
const PREDICTION: f64 = 1.0e3;

/// Geometry of one contact pair in world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// Signed distance, m (negative = penetration).
    pub phi: f64,
    /// Witness point on geometry A, world, m.
    pub p_w_a: Vector3<f64>,
    /// Witness point on the tray, world, m.
    pub p_w_b: Vector3<f64>,
    /// Unit normal from the tray (B) towards A, world.
    pub n_w_ba: Vector3<f64>,
}

fn v(x: &Vector3<f64>) -> Vector {
    Vector::new(x.x, x.y, x.z)
}
fn nv(x: Vector) -> Vector3<f64> {
    Vector3::new(x.x, x.y, x.z)
}

/// The tray's collision shape and pose adapter; built once.
#[derive(Clone, Debug)]
pub struct TrayGeometry {
    cylinder: Cylinder,
    /// Cylinder centre from the tray frame origin, tray frame, m.
    p_tray_center: Vector3<f64>,
    y_to_z: Rotation,
}

impl Default for TrayGeometry {
    /// The paper's tray ([`ObjectModel::paper_tray`]).
    fn default() -> Self {
        TrayGeometry::new(&ObjectModel::paper_tray())
    }
}

impl TrayGeometry {
    /// The contact cylinder of `object`.
    pub fn new(object: &ObjectModel) -> TrayGeometry {
        TrayGeometry {
            cylinder: Cylinder::new(0.5 * object.height, object.radius),
            p_tray_center: Vector3::new(0.0, 0.0, object.cylinder_center_z()),
            y_to_z: Rotation::from_rotation_x(std::f64::consts::FRAC_PI_2),
        }
    }

    /// Contact geometry of `spec` with the tray at (`q_w_tray` unit quaternion, `p_w_tray`) and the
    /// EE origin at `p_w_ee`. Returns `None` only if parry reports no contact within 1 km.
    pub fn contact(
        &self,
        spec: &ContactSpec,
        p_w_ee: &Vector3<f64>,
        q_w_tray: &UnitQuaternion<f64>,
        p_w_tray: &Vector3<f64>,
    ) -> Option<ContactPoint> {
        let q = q_w_tray.quaternion();
        let rot = Rotation::from_xyzw(q.i, q.j, q.k, q.w) * self.y_to_z;
        let pose_tray = Pose::from_parts(v(&(p_w_tray + q_w_tray * self.p_tray_center)), rot);
        let c = match spec.shape {
            ContactShape::Sphere { center, radius } => {
                let p_w_center = match spec.body {
                    ContactBody::EndEffector => p_w_ee + center,
                    ContactBody::World => center,
                };
                let pose_a = Pose::from_translation(v(&p_w_center));
                query::contact(&pose_a, &Ball::new(radius), &pose_tray, &self.cylinder, PREDICTION).ok()??
            }
            ContactShape::HalfSpace { point, normal } => {
                // parry's half-space is {p : p . n <= 0} in its local frame with outward normal n;
                // with an identity rotation the local normal is the world normal.
                let pose_a = Pose::from_translation(v(&point));
                let hs = HalfSpace::new(v(&normal.normalize()));
                query::contact(&pose_a, &hs, &pose_tray, &self.cylinder, PREDICTION).ok()??
            }
        };
        // query::contact returns world-space points and normal1 = outward normal of A (towards B).
        Some(ContactPoint { phi: c.dist, p_w_a: nv(c.point1), p_w_b: nv(c.point2), n_w_ba: -nv(c.normal1) })
    }
}
