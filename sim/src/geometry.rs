//! Collision shapes and the one boundary to parry3d-f64 (glam types).
//!
//! Everything in the simulator is nalgebra; parry 0.31 speaks glam (`DVec3`, `DQuat`, `Pose3`).
//! The conversion happens here and nowhere else. Parry answers one question for the simulator:
//! the closest features and normal of two convex shapes (GJK, EPA when they overlap), from which
//! [`crate::manifold`] builds the surface contact patch in closed form.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rotation as PRotation, Vector as PVector};
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Capsule, Cuboid, Cylinder, SupportMap};

/// A convex collision shape in its own local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Box centred on the origin with half extents along local x, y, z [m].
    Cuboid { half_extents: Vector3<f64> },
    /// Solid cylinder centred on the origin, axis = local z [m].
    Cylinder { radius: f64, half_height: f64 },
    /// Capsule: all points within `radius` of the segment `a`-`b` (local coordinates) [m].
    Capsule { a: Vector3<f64>, b: Vector3<f64>, radius: f64 },
}

impl Shape {
    /// Radius of a sphere around [`Shape::bounding_center`] that contains the shape.
    pub fn bounding_radius(&self) -> f64 {
        match *self {
            Shape::Cuboid { half_extents } => half_extents.norm(),
            Shape::Cylinder { radius, half_height } => (radius * radius + half_height * half_height).sqrt(),
            Shape::Capsule { a, b, radius } => 0.5 * (b - a).norm() + radius,
        }
    }

    /// Centre of the bounding sphere in the local frame.
    pub fn bounding_center(&self) -> Vector3<f64> {
        match *self {
            Shape::Capsule { a, b, .. } => 0.5 * (a + b),
            _ => Vector3::zeros(),
        }
    }
}

/// Parry's version of a [`Shape`]: parry cylinders have their axis along y, so a cylinder carries
/// a fixed rotation taking parry's y to our z.
#[derive(Clone, Debug)]
pub(crate) struct ParryShape {
    kind: ParryKind,
    /// The shape shrunk by `skin` on every side (for GJK without EPA in shallow contact).
    core: ParryKind,
    skin: f64,
    /// Pose of the parry shape in the local frame of our shape.
    x_local_parry: Isometry3<f64>,
}

#[derive(Clone, Debug)]
enum ParryKind {
    Cuboid(Cuboid),
    Cylinder(Cylinder),
    Capsule(Capsule),
}

impl ParryShape {
    pub(crate) fn new(shape: &Shape) -> ParryShape {
        let full = Self::kind_of(shape, 0.0);
        let skin = match *shape {
            Shape::Cuboid { half_extents } => (0.25 * half_extents.min()).min(SKIN),
            Shape::Cylinder { radius, half_height } => (0.25 * radius.min(half_height)).min(SKIN),
            Shape::Capsule { radius, .. } => (0.25 * radius).min(SKIN),
        };
        let core = Self::kind_of(shape, skin);
        ParryShape { kind: full.kind, core: core.kind, skin, x_local_parry: full.x_local_parry }
    }

    fn kind_of(shape: &Shape, s: f64) -> ParryShape {
        let dummy = ParryKind::Cuboid(Cuboid::new(PVector::ZERO));
        match *shape {
            Shape::Cuboid { half_extents } => ParryShape {
                kind: ParryKind::Cuboid(Cuboid::new(to_pvec(&half_extents.add_scalar(-s)))),
                core: dummy,
                skin: 0.0,
                x_local_parry: Isometry3::identity(),
            },
            Shape::Cylinder { radius, half_height } => ParryShape {
                kind: ParryKind::Cylinder(Cylinder::new(half_height - s, radius - s)),
                core: dummy,
                skin: 0.0,
                // Rx(+90 deg) maps y to z.
                x_local_parry: Isometry3::from_parts(
                    Vector3::zeros().into(),
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
                ),
            },
            Shape::Capsule { a, b, radius } => ParryShape {
                kind: ParryKind::Capsule(Capsule::new(to_pvec(&a), to_pvec(&b), radius - s)),
                core: dummy,
                skin: 0.0,
                x_local_parry: Isometry3::identity(),
            },
        }
    }

    fn support_map(k: &ParryKind) -> &dyn SupportMap {
        match k {
            ParryKind::Cuboid(c) => c,
            ParryKind::Cylinder(c) => c,
            ParryKind::Capsule(c) => c,
        }
    }
}

/// Skin of the GJK cores [m] (at most a quarter of the smallest dimension).
const SKIN: f64 = 0.002;

/// Closest points / deepest penetration of two convex shapes, world frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PointContact {
    /// Point on shape a [m, world].
    pub p_a: Vector3<f64>,
    /// Point on shape b [m, world].
    pub p_b: Vector3<f64>,
    /// Unit normal pointing from a toward b (outward of a).
    pub n_ab: Vector3<f64>,
    /// Signed distance [m]: negative = penetration depth.
    pub dist: f64,
}

/// Reusable GJK/EPA workspace (parry's EPA keeps its buffers between calls, so after warm-up a
/// query allocates nothing).
pub(crate) struct Narrowphase {
    simplex: VoronoiSimplex,
    epa: EPA,
}

impl Narrowphase {
    pub(crate) fn new() -> Narrowphase {
        Narrowphase { simplex: VoronoiSimplex::new(), epa: EPA::new() }
    }

    /// Contact of shape a at `x_w_a` and shape b at `x_w_b` if their distance is below
    /// `prediction` [m].
    pub(crate) fn contact(
        &mut self,
        a: &ParryShape,
        x_w_a: &Isometry3<f64>,
        b: &ParryShape,
        x_w_b: &Isometry3<f64>,
        prediction: f64,
    ) -> Option<PointContact> {
        let pos1 = x_w_a * a.x_local_parry;
        let pos2 = x_w_b * b.x_local_parry;
        let pos12 = to_pose(&(pos1.inverse() * pos2));
        let dir = pos12.translation.try_normalize().unwrap_or(PVector::X);
        // Shallow contact: GJK on the cores (shapes shrunk by their skins), no EPA needed.
        let skin = a.skin + b.skin;
        let (c1, c2) = (ParryShape::support_map(&a.core), ParryShape::support_map(&b.core));
        self.simplex.reset(CsoPoint::from_shapes(&pos12, c1, c2, dir));
        if let GJKResult::ClosestPoints(p1, p2_in_1, n1) =
            gjk::closest_points(&pos12, c1, c2, prediction + skin, true, &mut self.simplex)
        {
            let d = (p2_in_1 - p1).dot(n1);
            if d > 1e-9 {
                let n_ab = pos1.rotation * from_pvec(n1).coords;
                let p_a = (pos1 * from_pvec(p1)).coords + n_ab * a.skin;
                let p_b = (pos1 * from_pvec(p2_in_1)).coords - n_ab * b.skin;
                return Some(PointContact { p_a, p_b, n_ab, dist: d - skin });
            }
        }
        let g1 = ParryShape::support_map(&a.kind);
        let g2 = ParryShape::support_map(&b.kind);
        self.simplex.reset(CsoPoint::from_shapes(&pos12, g1, g2, dir));
        let mut res = gjk::closest_points(&pos12, g1, g2, prediction, true, &mut self.simplex);
        if res == GJKResult::Intersection {
            res = match self.epa.closest_points(&pos12, g1, g2, &self.simplex) {
                Some((p1, p2, n)) => GJKResult::ClosestPoints(p1, p2, n),
                None => GJKResult::NoIntersection(PVector::X),
            };
        }
        match res {
            GJKResult::ClosestPoints(p1, p2_in_1, n1) => {
                let dist = (p2_in_1 - p1).dot(n1);
                let p_a = pos1 * from_pvec(p1);
                let p_b = pos1 * from_pvec(p2_in_1);
                let n_ab = pos1.rotation * from_pvec(n1).coords;
                Some(PointContact { p_a: p_a.coords, p_b: p_b.coords, n_ab, dist })
            }
            _ => None,
        }
    }
}

fn to_pvec(v: &Vector3<f64>) -> PVector {
    PVector::new(v.x, v.y, v.z)
}

fn from_pvec(v: PVector) -> nalgebra::Point3<f64> {
    nalgebra::Point3::new(v.x, v.y, v.z)
}

fn to_pose(x: &Isometry3<f64>) -> Pose {
    let q = x.rotation.quaternion();
    Pose::from_parts(to_pvec(&x.translation.vector), PRotation::from_xyzw(q.i, q.j, q.k, q.w))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cylinder_on_box_contact_is_along_z() {
        let mut np = Narrowphase::new();
        let cyl = ParryShape::new(&Shape::Cylinder { radius: 0.2, half_height: 0.01 });
        let bx = ParryShape::new(&Shape::Cuboid { half_extents: Vector3::new(0.2, 0.01, 0.024) });
        // Box top at z = 0.0; cylinder bottom at z = -0.001 (1 mm penetration).
        let x_box = Isometry3::translation(0.0, 0.0, -0.024);
        let x_cyl = Isometry3::translation(0.05, 0.0, 0.009);
        let c = np.contact(&cyl, &x_cyl, &bx, &x_box, 0.01).expect("contact");
        assert!((c.dist + 0.001).abs() < 1e-9, "dist {}", c.dist);
        assert!((c.n_ab - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-6, "{:?}", c.n_ab);
        // Separated by 2 mm.
        let x_cyl = Isometry3::translation(0.05, 0.0, 0.012);
        let c = np.contact(&cyl, &x_cyl, &bx, &x_box, 0.01).expect("contact");
        assert!((c.dist - 0.002).abs() < 1e-9, "dist {}", c.dist);
        assert!(np.contact(&cyl, &x_cyl, &bx, &x_box, 0.001).is_none());
    }
}
