//! palmflow-model: rigid-body kinematics and dynamics of a fixed-base robot loaded from URDF.
//!
//! # The problem
//!
//! For a tree of rigid bodies with joint positions `q` (nq), velocities `v = qd` (nv) and
//! accelerations `qdd` (nv), the joint-space equations of motion are
//!
//! ```text
//! M(q) qdd + C(q, v) v + g(q) = tau + J(q)^T f
//! ```
//!
//! with `M` the mass matrix (nv x nv, armature on its diagonal), `C(q, v) v + g(q)` the
//! nonlinear effects (Coriolis/centrifugal and gravity), `tau` the joint torques (nv) and `f` an
//! external wrench on a body with its Jacobian `J` (6 x nv). The crate computes
//!
//! * [`forward_kinematics`]: `world_X_body` for every body, and through the returned
//!   [`Kinematics`] the pose of any frame, point Jacobians `J` (6 x nv) in
//!   [`ReferenceFrame::Local`], [`ReferenceFrame::World`] or
//!   [`ReferenceFrame::LocalWorldAligned`], frame velocities `J v` and the acceleration bias
//!   `Jdot v`;
//! * [`rnea()`] gives `tau = M qdd + C v + g` (inverse dynamics), [`nonlinear_effects`]: `C v + g`,
//!   [`gravity`]: `g`;
//! * [`crba()`] gives `M(q)`;
//! * [`aba()`] gives `qdd = M^-1 (tau - C v - g)` (forward dynamics).
//!
//! # Conventions
//!
//! SI units. The world frame is the URDF root link's frame (for the Panda `panda_link0`);
//! gravity is `[0, 0, -9.81]` m/s^2 in it. Spatial vectors and the rows of Jacobians have the
//! **linear part first** (rows 0..3), angular second (3..6). Generalised coordinates are one per
//! moving joint (revolute, continuous: angle in rad; prismatic: m), in depth-first order from
//! the root ([`Model::joint_names`]); `nq == nv`. Rotations map frame coordinates to world
//! coordinates (their columns are the frame axes in world). Names follow the monogram style:
//! `p_w_ee` is the position of the EE from the world origin in world coordinates.
//!
//! # Call order: Model, Data, Kinematics
//!
//! A [`Model`] is built once from a URDF ([`Model::from_urdf_file`]) and never changes; a
//! [`Data`] workspace is made once from it ([`Data::new`]) and holds every buffer, so after
//! that no call allocates. Each algorithm takes `(&Model, &mut Data, inputs...)` and returns a
//! reference into the `Data` holding its result. Frame queries need filled kinematics, which
//! the types enforce: [`forward_kinematics`] returns a [`Kinematics`] borrowing the `Data`, and
//! Jacobians, frame poses, velocities and `Jdot v` are methods of it.
//!
//! ```
//! use palmflow_model::{forward_kinematics, crba, Data, Model, ReferenceFrame};
//! use nalgebra::{Matrix6xX, Vector3};
//! # let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/panda_arm.urdf");
//! let model = Model::from_urdf_file(&path)?;
//! let mut data = Data::new(&model);
//! let ee = model.frame("panda_link8")?;
//! let q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
//! let v = [0.0; 7];
//! let mut j_w_ee = Matrix6xX::zeros(model.nv());
//! let mut kin = forward_kinematics(&model, &mut data, &q, &v)?;
//! let p_w_ee = kin.frame_position(ee);
//! kin.point_jacobian(ee, &Vector3::zeros(), ReferenceFrame::LocalWorldAligned, &mut j_w_ee);
//! let m = crba(&model, &mut data, &q)?; // the kinematics borrow has ended here
//! assert!(m[(0, 0)] > 0.0 && p_w_ee.z > 0.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Wrong slice lengths are [`ModelError::Dimension`] errors, never panics. URDF parsing lives in
//! its own module (`urdf`), apart from the dynamics core ([`spatial`], [`kinematics`], [`mod@rnea`],
//! [`mod@crba`], [`mod@aba`]).

pub mod aba;
pub mod crba;
pub mod data;
pub mod error;
pub mod kinematics;
pub mod model;
pub mod rnea;
pub mod spatial;
mod urdf;

pub use aba::aba;
pub use crba::crba;
pub use data::Data;
pub use error::ModelError;
pub use kinematics::{Kinematics, ReferenceFrame, forward_kinematics};
pub use model::{CollisionGeometry, Frame, FrameId, JointLimits, JointType, Model, PANDA_REFLECTED_INERTIA, Shape};
pub use rnea::{gravity, nonlinear_effects, rnea};
pub use spatial::{Force, Inertia, Motion, Transform};
