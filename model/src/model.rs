//! The immutable kinematic tree: bodies, joints, inertias, frames and collision geometry.

use std::path::Path;

use nalgebra::{Matrix6, Vector3};

use crate::error::ModelError;
use crate::spatial::{Inertia, Motion, Transform, rotation_about_axis};

/// Reflected rotor inertia (armature) of the Franka Panda joints 1..7 \[kg m^2\]:
/// `N^2 * I_rotor` with gear ratio `N = 100` and the rotor inertias 6.05721456e-5 (joints 1, 2),
/// 4.62474144e-5 (3, 4) and 2.05544064e-5 (5, 6, 7) kg m^2 that Drake's `drake_models`
/// Panda URDF carries (`drake:rotor_inertia`, `drake:gear_ratio`). The paper's OSC uses "the
/// mass matrix with approximated reflected inertia terms"; pass this to
/// [`Model::with_armature`]. The Pinocchio oracle values (and `panda_arm.urdf`) exclude it.
pub const PANDA_REFLECTED_INERTIA: [f64; 7] =
    [0.605721456, 0.605721456, 0.462474144, 0.462474144, 0.205544064, 0.205544064, 0.205544064];

/// Handle of a frame (any URDF link) of one [`Model`]; valid only for the model that made it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameId(pub(crate) usize);

impl FrameId {
    /// Index of the frame in [`Model::frames`].
    pub fn index(self) -> usize {
        self.0
    }
}

/// Kind of a moving joint (one degree of freedom each; fixed joints are merged away).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Rotation about the joint axis, position limited.
    Revolute,
    /// Rotation about the joint axis, unlimited; its coordinate is the angle (nq = nv = 1).
    Continuous,
    /// Translation along the joint axis.
    Prismatic,
}

/// Joint limits from the URDF `<limit>` elements, one entry per joint in [`Model::joint_names`]
/// order (length nv). Continuous joints have infinite position limits; a continuous joint
/// without `<limit>` has infinite velocity and effort limits.
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit \[rad or m\].
    pub lower: Vec<f64>,
    /// Upper position limit \[rad or m\].
    pub upper: Vec<f64>,
    /// Velocity limit \[rad/s or m/s\].
    pub velocity: Vec<f64>,
    /// Effort limit \[N m or N\].
    pub effort: Vec<f64>,
}

/// A named frame: a URDF link, rigidly attached to one body of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    /// The URDF link name.
    pub name: String,
    /// Index of the body it is attached to: 0 is the fixed base, `k >= 1` the body moved by
    /// joint `k - 1` (the k-th entry of [`Model::joint_names`]).
    pub body: usize,
    /// `body_X_frame`: placement of the frame in its body's frame (the body frame is the frame
    /// of the link that starts the body, i.e. the child link of its moving joint).
    pub placement: Transform,
}

/// A primitive collision shape of a URDF `<collision>` element, in its own geometry frame
/// (box and cylinder centred on the origin, cylinder axis = z, as in URDF).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Full side lengths along x, y, z \[m\].
    Box {
        /// `[x, y, z]` extents \[m\].
        size: Vector3<f64>,
    },
    /// A cylinder along z.
    Cylinder {
        /// Radius \[m\].
        radius: f64,
        /// Length along z \[m\].
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius \[m\].
        radius: f64,
    },
    /// A capsule along z (URDF 1.2).
    Capsule {
        /// Radius \[m\].
        radius: f64,
        /// Length of the cylindrical part along z \[m\].
        length: f64,
    },
    /// A mesh file (not loaded: the model crate needs no meshes).
    Mesh {
        /// The file name as written in the URDF (e.g. `package://...`).
        filename: String,
    },
}

/// A `<collision>` element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct CollisionGeometry {
    /// The link it belongs to.
    pub link: String,
    /// The link's frame.
    pub frame: FrameId,
    /// `link_X_geometry`: the `<origin>` of the collision element.
    pub origin: Transform,
    /// The shape.
    pub shape: Shape,
}

/// The motion of one moving joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum JointMotion {
    /// Rotation about a unit axis (in the joint = child body frame).
    Revolute(Vector3<f64>),
    /// Translation along a unit axis (in the joint = child body frame).
    Prismatic(Vector3<f64>),
}

impl JointMotion {
    /// `S`: the joint's motion subspace (6 x 1) in the child body frame.
    #[inline]
    pub(crate) fn subspace(&self) -> Motion {
        match self {
            JointMotion::Revolute(a) => Motion::new(Vector3::zeros(), *a),
            JointMotion::Prismatic(a) => Motion::new(*a, Vector3::zeros()),
        }
    }

    /// `parent_X_child` for joint position `q` given the joint origin `parent_X_joint`.
    #[inline]
    pub(crate) fn placement(&self, origin: &Transform, q: f64) -> Transform {
        match self {
            JointMotion::Revolute(a) => {
                let r = rotation_about_axis(a, q);
                Transform::new(origin.rot * r, origin.trans)
            }
            JointMotion::Prismatic(a) => Transform::new(origin.rot, origin.trans + origin.rot * (a * q)),
        }
    }
}

/// The immutable robot model: a kinematic tree of rigid bodies connected by 1-DOF joints
/// (fixed joints merged into their parent body), built once from a URDF.
///
/// Bodies are numbered in depth-first order from the root: body 0 is the fixed base (the URDF
/// root link and everything welded to it), body `k >= 1` is moved by joint `k - 1`, and every
/// body's parent has a smaller index. The generalised coordinates are one per joint in that
/// order (`nq == nv`), which for the Panda is `panda_joint1..7`.
#[derive(Clone, Debug)]
pub struct Model {
    pub(crate) name: String,
    /// Per body (index 0 = base, unused there): parent body index.
    pub(crate) parents: Vec<usize>,
    /// Per body: the joint's motion (index 0 unused).
    pub(crate) motions: Vec<JointMotion>,
    /// Per body: `parent_body_X_joint` at q = 0 (index 0 unused).
    pub(crate) origins: Vec<Transform>,
    /// Per body: spatial inertia in the body frame, merged links included.
    pub(crate) inertias: Vec<Inertia>,
    /// Per body: the same as 6 x 6 matrices (for ABA).
    pub(crate) inertia_matrices: Vec<Matrix6<f64>>,
    pub(crate) joint_names: Vec<String>,
    pub(crate) joint_types: Vec<JointType>,
    pub(crate) limits: JointLimits,
    pub(crate) armature: Vec<f64>,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) frames: Vec<Frame>,
    /// Per frame: the link's own `<inertial>` in the link frame, if it has one.
    pub(crate) link_inertials: Vec<Option<Inertia>>,
    pub(crate) collisions: Vec<CollisionGeometry>,
}

impl Model {
    /// Loads a URDF file; see [`Model::from_urdf_str`].
    pub fn from_urdf_file(path: &Path) -> Result<Model, ModelError> {
        let xml =
            std::fs::read_to_string(path).map_err(|source| ModelError::Io { path: path.to_path_buf(), source })?;
        Self::from_urdf_str(&xml)
    }

    /// Builds the model from URDF text: revolute, continuous, prismatic and fixed joints;
    /// fixed joints are merged into their parent body (their inertia added, their links kept as
    /// frames). Gravity is `[0, 0, -9.81]` m/s^2 in the root link's frame; no armature.
    pub fn from_urdf_str(xml: &str) -> Result<Model, ModelError> {
        crate::urdf::build_model(xml)
    }

    /// Adds reflected rotor inertia (armature) to the mass matrix diagonal: one value per joint
    /// in [`Model::joint_names`] order (length nv), kg m^2 for revolute joints, kg for
    /// prismatic ones, each finite and >= 0. Replaces any armature set before. E.g.
    /// [`PANDA_REFLECTED_INERTIA`].
    pub fn with_armature(mut self, armature: &[f64]) -> Result<Model, ModelError> {
        if armature.len() != self.nv() {
            return Err(ModelError::Dimension { what: "armature (nv)", expected: self.nv(), found: armature.len() });
        }
        for (name, &value) in self.joint_names.iter().zip(armature) {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ModelError::BadArmature { joint: name.clone(), value });
            }
        }
        self.armature.copy_from_slice(armature);
        Ok(self)
    }

    /// Replaces the gravity vector (world = root link frame) \[m/s^2\]; default `[0, 0, -9.81]`.
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Model {
        self.gravity = gravity;
        self
    }

    /// The URDF `<robot name>`.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of position coordinates (equals [`Model::nv`]: every joint has one coordinate).
    pub fn nq(&self) -> usize {
        self.joint_names.len()
    }

    /// Number of velocity coordinates (moving joints).
    pub fn nv(&self) -> usize {
        self.joint_names.len()
    }

    /// Number of bodies including the fixed base (nv + 1).
    pub fn nbodies(&self) -> usize {
        self.parents.len()
    }

    /// Moving joint names, in coordinate order (length nv).
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Moving joint types, in coordinate order (length nv).
    pub fn joint_types(&self) -> &[JointType] {
        &self.joint_types
    }

    /// Joint limits (each length nv).
    pub fn limits(&self) -> &JointLimits {
        &self.limits
    }

    /// Armature per joint (length nv), zeros unless set by [`Model::with_armature`].
    pub fn armature(&self) -> &[f64] {
        &self.armature
    }

    /// Gravity in the world (root link) frame \[m/s^2\].
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Looks up a frame (any URDF link, including links merged by fixed joints) by name.
    /// The error lists the frames that exist.
    pub fn frame(&self, name: &str) -> Result<FrameId, ModelError> {
        self.frames.iter().position(|f| f.name == name).map(FrameId).ok_or_else(|| ModelError::UnknownFrame {
            name: name.to_string(),
            known: self.frames.iter().map(|f| f.name.clone()).collect(),
        })
    }

    /// All frames, in URDF depth-first order (the root link first).
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The frame behind an id.
    pub fn frame_info(&self, f: FrameId) -> &Frame {
        &self.frames[f.0]
    }

    /// Name of the root link (the fixed base, world frame).
    pub fn root_link(&self) -> &str {
        &self.frames[0].name
    }

    /// Sum of the masses of the moving bodies \[kg\] (excludes the fixed base and links welded
    /// to it, as Pinocchio's `computeTotalMass`); 16.062132 kg for `panda_arm.urdf`.
    pub fn total_mass(&self) -> f64 {
        self.inertias.iter().skip(1).map(|i| i.mass).sum()
    }

    /// Spatial inertia of body `k` (0 = base) in its body frame, merged links included.
    pub fn body_inertia(&self, body: usize) -> &Inertia {
        &self.inertias[body]
    }

    /// The link's own `<inertial>` (mass, centre of mass and inertia about it, in the link
    /// frame), before any merging; `Ok(None)` if the link has no `<inertial>`.
    pub fn link_inertial(&self, link: &str) -> Result<Option<Inertia>, ModelError> {
        let f = self.frame(link)?;
        Ok(self.link_inertials[f.0])
    }

    /// Every `<collision>` element of every link, in URDF order.
    pub fn collisions(&self) -> &[CollisionGeometry] {
        &self.collisions
    }

    /// Checks a slice length against a model dimension.
    #[inline]
    pub(crate) fn check_len(&self, what: &'static str, x: &[f64], expected: usize) -> Result<(), ModelError> {
        if x.len() == expected { Ok(()) } else { Err(ModelError::Dimension { what, expected, found: x.len() }) }
    }
}
