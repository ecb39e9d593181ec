//! The simple model's constants and the contact scenes (tray on two supports, tray against a wall).
//!
//! Sources (one place for every number the LCS uses):
//! - masses and sizes: paper Table II and `notes/model_api.md` (EE disk 0.37 kg, radius 0.0725 m,
//!   thickness 0.01 m, palm surface at z = +0.005 m in the `ee_disk` frame; tray 1 kg, radius 0.228 m,
//!   height 0.022 m, frame origin at the centre of its bounding cylinder);
//! - the tray of the LCS is a uniform solid cylinder (paper VI-A: "We model the tray as a cylinder
//!   with uniform density"), so its COM is the frame origin (the sim's tray has its true COM);
//! - EE contact spheres (r = 1 mm, on the rim, 120 degrees apart, centres 4 mm above the disk
//!   centre so their tops are the palm surface) and support points (x in {0.6, 0.7}, y = +-0.15):
//!   `c3-dairlib-notes.md` section 2.7; the support spheres' height is chosen so that their tops
//!   are the support tops of `model_api.md` (z = 0.474), where the tray of Table I rests at
//!   z = 0.485 (the authors' LCS had a 2 mm gap there).

use nalgebra::Vector3;

/// Gravity in world, m/s^2 (`model_api.md`).
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];
/// EE (disk) mass, kg.
pub const EE_MASS: f64 = 0.37;
/// EE disk radius, m.
pub const EE_RADIUS: f64 = 0.0725;
/// Height of the palm surface above the EE origin (disk centre), m.
pub const EE_PALM_OFFSET: f64 = 0.005;
/// Tray mass, kg.
pub const TRAY_MASS: f64 = 1.0;
/// Tray radius, m.
pub const TRAY_RADIUS: f64 = 0.228;
/// Tray total height (bounding cylinder), m; the frame origin is at half this height.
pub const TRAY_HEIGHT: f64 = 0.022;
/// Radius of every contact sphere (EE rim points, support points), m.
pub const CONTACT_SPHERE_RADIUS: f64 = 0.001;
/// Height of the support tops, m (`model_api.md`: supports.urdf).
pub const SUPPORT_TOP_Z: f64 = 0.474;
/// The wall face of the rotation task is the plane y = this, m (normal -y, towards the tray).
/// `models/wall.urdf`: a 0.02 m thick box centred at y = 0.31, so its face is at y = 0.30.
pub const WALL_FACE_Y_DEFAULT: f64 = 0.30;

/// Principal inertia of the uniform cylinder tray about its COM (= frame origin), kg m^2,
/// `[Ixx, Iyy, Izz]` in the tray frame (z = plate normal).
pub fn tray_inertia_diag() -> [f64; 3] {
    let r2 = TRAY_RADIUS * TRAY_RADIUS;
    let h2 = TRAY_HEIGHT * TRAY_HEIGHT;
    let ixx = TRAY_MASS * (3.0 * r2 + h2) / 12.0;
    [ixx, ixx, 0.5 * TRAY_MASS * r2]
}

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

fn ee_spheres() -> [ContactSpec; 3] {
    let z = EE_PALM_OFFSET - CONTACT_SPHERE_RADIUS;
    let r = EE_RADIUS;
    let (c, s) = (0.5 * r, r * (3.0f64).sqrt() / 2.0);
    let sphere = |x: f64, y: f64, name| ContactSpec {
        body: ContactBody::EndEffector,
        shape: ContactShape::Sphere { center: Vector3::new(x, y, z), radius: CONTACT_SPHERE_RADIUS },
        name,
    };
    [sphere(r, 0.0, "ee_rim_0"), sphere(-c, s, "ee_rim_1"), sphere(-c, -s, "ee_rim_2")]
}

impl Scene {
    /// Tray retrieval: 7 contacts in the order EE rim 0..2, support points
    /// (0.6, 0.15), (0.7, 0.15), (0.6, -0.15), (0.7, -0.15) (the authors' order: support +y first).
    pub fn tray_supports() -> Scene {
        let mut contacts = ee_spheres().to_vec();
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

    /// Rotation task: 3 EE contacts + the wall y = `wall_face_y` (normal -y).
    pub fn tray_wall(wall_face_y: f64) -> Scene {
        let mut contacts = ee_spheres().to_vec();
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

    /// The scene of a kind with its default geometry.
    pub fn from_kind(kind: SceneKind) -> Scene {
        match kind {
            SceneKind::Supports => Scene::tray_supports(),
            SceneKind::Wall => Scene::tray_wall(WALL_FACE_Y_DEFAULT),
        }
    }

    /// Number of contact pairs.
    pub fn num_contacts(&self) -> usize {
        self.contacts.len()
    }
}
