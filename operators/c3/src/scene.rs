//! The contact scenes of the LCS (tray on two supports, tray against a wall) and the constants of
//! the static environment.
//!
//! The bodies' masses and sizes are not here: they are the [`PlantModel`]
//! ([`crate::plant`], [`crate::object`]), read from a scene file's URDFs or the paper's values.
//! Sources of the numbers here:
//! - EE contact spheres (r = 1 mm, on the EE disk's rim, 120 degrees apart, centres 1 mm below
//!   the palm so their tops are the palm surface) and support points (x in {0.6, 0.7},
//!   y = +-0.15): `c3-dairlib-notes.md` section 2.7; the support spheres' height is chosen so that
//!   their tops are the support tops of `model_api.md` (z = 0.474), where the tray of Table I
//!   rests at z = 0.485 (the authors' LCS had a 2 mm gap there).

use nalgebra::Vector3;

use crate::plant::{EeModel, PlantModel};

/// Gravity in world, m/s^2 (`model_api.md`).
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];
/// Radius of every contact sphere (EE rim points, support points), m.
pub const CONTACT_SPHERE_RADIUS: f64 = 0.001;
/// Height of the support tops, m (`model_api.md`: supports.urdf).
pub const SUPPORT_TOP_Z: f64 = 0.474;
/// The wall face of the rotation task is the plane y = this, m (normal -y, towards the tray).
/// `models/wall.urdf`: a 0.02 m thick box centred at y = 0.31, so its face is at y = 0.30.
pub const WALL_FACE_Y_DEFAULT: f64 = 0.30;

/// Which body the first geometry of a contact pair belongs to (the second is always the tray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactBody {
    /// The EE (translation only): the sphere centre is given in the EE frame (= world-aligned).
    EndEffector,
    /// Static environment: the geometry is given in world.
    World,
}

/// Geometry A of a contact pair (A, tray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactShape {
    /// Sphere of `radius` at `center` (EE frame for the EE, world for static spheres).
    Sphere { center: Vector3<f64>, radius: f64 },
    /// Static half-space whose boundary contains `point` and whose outward normal is `normal`
    /// (world); the wall of the rotation task.
    HalfSpace { point: Vector3<f64>, normal: Vector3<f64> },
}

/// One contact pair (A, tray).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactSpec {
    pub body: ContactBody,
    pub shape: ContactShape,
    pub name: &'static str,
}

/// Which task scene (the YAML's `scene`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneKind {
    /// Tray retrieval: 3 EE contacts + 4 support contacts (paper Fig. 4).
    Supports,
    /// Rotation against a wall: 3 EE contacts + 1 wall contact (paper X-B).
    Wall,
}

/// The contact pairs of a scene; immutable, built once.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub kind: SceneKind,
    pub contacts: Vec<ContactSpec>,
}

fn ee_spheres(ee: &EeModel) -> [ContactSpec; 3] {
    let z = ee.palm_offset - CONTACT_SPHERE_RADIUS;
    let r = ee.radius;
    let (c, s) = (0.5 * r, r * (3.0f64).sqrt() / 2.0);
    let sphere = |x: f64, y: f64, name| ContactSpec {
        body: ContactBody::EndEffector,
        shape: ContactShape::Sphere { center: Vector3::new(x, y, z), radius: CONTACT_SPHERE_RADIUS },
        name,
    };
    [sphere(r, 0.0, "ee_rim_0"), sphere(-c, s, "ee_rim_1"), sphere(-c, -s, "ee_rim_2")]
}

impl Scene {
    /// Tray retrieval with the paper's EE disk ([`EeModel::paper_disk`]).
    pub fn tray_supports() -> Scene {
        Scene::tray_supports_for(&EeModel::paper_disk())
    }

    /// Tray retrieval: 7 contacts in the order EE rim 0..2 (on the rim of `ee`), support points
    /// (0.6, 0.15), (0.7, 0.15), (0.6, -0.15), (0.7, -0.15) (the authors' order: support +y first).
    pub fn tray_supports_for(ee: &EeModel) -> Scene {
        let mut contacts = ee_spheres(ee).to_vec();
        let z = SUPPORT_TOP_Z - CONTACT_SPHERE_RADIUS;
        let names = ["support_py_x060", "support_py_x070", "support_ny_x060", "support_ny_x070"];
        for (i, (y, x)) in [(0.15, 0.6), (0.15, 0.7), (-0.15, 0.6), (-0.15, 0.7)].iter().enumerate() {
            contacts.push(ContactSpec {
                body: ContactBody::World,
                shape: ContactShape::Sphere { center: Vector3::new(*x, *y, z), radius: CONTACT_SPHERE_RADIUS },
                name: names[i],
            });
        }
        Scene { kind: SceneKind::Supports, contacts }
    }

    /// Rotation task with the paper's EE disk: 3 EE contacts + the wall y = `wall_face_y`.
    pub fn tray_wall(wall_face_y: f64) -> Scene {
        Scene::tray_wall_for(&EeModel::paper_disk(), wall_face_y)
    }

    /// Rotation task: 3 EE contacts (on the rim of `ee`) + the wall y = `wall_face_y` (normal -y).
    pub fn tray_wall_for(ee: &EeModel, wall_face_y: f64) -> Scene {
        let mut contacts = ee_spheres(ee).to_vec();
        contacts.push(ContactSpec {
            body: ContactBody::World,
            shape: ContactShape::HalfSpace {
                point: Vector3::new(0.0, wall_face_y, 0.0),
                normal: Vector3::new(0.0, -1.0, 0.0),
            },
            name: "wall",
        });
        Scene { kind: SceneKind::Wall, contacts }
    }

    /// The scene of a kind with its default geometry and the paper's EE disk.
    pub fn from_kind(kind: SceneKind) -> Scene {
        Scene::for_model(kind, &PlantModel::default())
    }

    /// The scene of a kind with its default static geometry and the EE of `model` (the EE
    /// contact spheres sit on its disk's rim, their tops at its palm).
    pub fn for_model(kind: SceneKind, model: &PlantModel) -> Scene {
        match kind {
            SceneKind::Supports => Scene::tray_supports_for(&model.ee),
            SceneKind::Wall => Scene::tray_wall_for(&model.ee, WALL_FACE_Y_DEFAULT),
        }
    }

    /// The same scene with its static contact points `gap_m` lower (positive) or higher: the LCS
    /// then sees a gap between the resting tray and the supports (the authors' model had one;
    /// "sliding almost working properly, sensitive to gap", `c3-dairlib-notes.md` 7). Only
    /// world-fixed contacts move; the EE's do not.
    pub fn with_static_gap(mut self, gap_m: f64) -> Scene {
        for c in self.contacts.iter_mut().filter(|c| c.body == ContactBody::World) {
            if let ContactShape::Sphere { center, .. } = &mut c.shape {
                center.z -= gap_m;
            }
        }
        self
    }

    /// Number of contact pairs.
    pub fn num_contacts(&self) -> usize {
        self.contacts.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_static_gap_lowers_the_supports_only() {
        let (a, b) = (Scene::tray_supports(), Scene::tray_supports().with_static_gap(0.002));
        let mut moved = 0;
        for (x, y) in a.contacts.iter().zip(&b.contacts) {
            let (ContactShape::Sphere { center: ca, .. }, ContactShape::Sphere { center: cb, .. }) =
                (&x.shape, &y.shape)
            else {
                continue;
            };
            let dz = if x.body == ContactBody::World { 0.002 } else { 0.0 };
            moved += (x.body == ContactBody::World) as usize;
            assert!((ca.z - cb.z - dz).abs() < 1e-15, "{}", x.name);
        }
        assert_eq!(moved, 4, "the four support points");
    }
}
