//! palmflow-sim: the physics simulator that stands in for the real world.
//!
//! # The problem
//!
//! A torque-controlled 7-DOF arm (joint positions `q`, velocities `v`, torques `tau`, dynamics
//! `M(q) qdd + b(q, v) = tau + J_arm^T f` from `palmflow_model`) carries the EE disk welded to its
//! flange; the tray is a free rigid body (pose, twist); supports, a wall and a floor are static
//! boxes. Contacts between the disk and the tray, the tray and the statics, the disk and the
//! statics, and coarse link capsules and the statics obey rigid unilateral contact with Coulomb
//! friction on the exact circular cone. [`Sim::step`] advances one control period `dt_s`
//! (1 ms, optional substeps `h = dt_s / substeps`) under a held torque command. External wrenches
//! on the tray (a scene's perturbations, or pushes added at run time, [`push`]) act on whole
//! substeps, so their impulse is exact.
//!
//! # Formulation (and why)
//!
//! Velocity-level time stepping (Stewart-Trinkle / Moreau, semi-implicit): with generalised
//! velocities `u = [v_arm (7); v_com, omega (6) per free body]`, block-diagonal `M`,
//! contact Jacobians `J` (3 rows per point: normal, two tangents) and impulses `lambda`,
//!
//! ```text
//! u+ = u_free + M^-1 J^T lambda,   u_free = u + h M^-1 (tau - b)   (arm)
//!                                        = Simo-Wong free rotation + h g   (free bodies)
//! 0 <= lambda_n _|_ J_n u+ - b_n >= 0,   b_n = -gap/h (open) or -erp gap/h (penetration)
//! |lambda_t| <= mu lambda_n,  lambda_t = -mu lambda_n v_t/|v_t| if v_t != 0 (slip), v_t = 0 (stick)
//! q += h u+ (quaternion exponential for orientations)
//! ```
//!
//! solved jointly for arm + tray through the Delassus operator `W = J M^-1 J^T` by projected
//! Gauss-Seidel ([`solver`]): per contact, the normal row solved exactly, then an isotropic step on
//! the tangential block projected on the disc `|lambda_t| <= mu lambda_n` (so a sliding contact's
//! friction is exactly opposite its slip, maximal dissipation), warm-started by feature id.
//! Why this formulation: impulses make stick exact (a sticking contact has zero slip velocity at the
//! solution, no spring-damper creep) and keep the step rigid at 1 ms without stiff penalty springs;
//! the non-associated Coulomb law (not the convex/Anitescu relaxation the MPC uses) avoids the
//! spurious normal lift of the relaxation during sliding; the circular cone avoids the 4-ray
//! pyramid's direction-dependent friction; the joint solve couples the palm contacts with the arm's
//! inertia (a floating EE would be the MPC's simplification). Speculative contacts (gap below
//! `margin`) close exactly without overshoot, so resting contacts sit at zero gap with no jitter.
//! PGS accuracy is controlled by a tolerance on the velocity correction per sweep (default 1e-7 m/s) and an
//! iteration limit; its status is reported per step ([`StepStats`]).
//!
//! Surface contact ([`manifold`]): parry3d-f64 GJK/EPA ([`geometry`], the one glam boundary)
//! picks the touching features; the patch between two faces (disk palm and tray bottom, tray bottom
//! and a support top) is built in closed form from the extreme points of the intersection of the
//! two regions (polygon corners, edge crossings, points on bounding arcs, the exact pivot point
//! when tilted), so the tray rests flat and pivots on its rim or a support's edge. Those points
//! carry the patch's normal force; its friction is spread over the contact area by friction
//! samples bounded by shares of the patch's normal impulse (a pressure field centred on the normal
//! forces' centre of pressure), so a disc patch under uniform pressure twists at `2/3 mu N R`, not
//! the rim's `mu N R`, while the translational limit stays `mu N`.
//!
//! The arm's joint limits are unilateral constraints in the same solve (stops). The simulator
//! applies the torque it is given: Franka limits (torque, rate, velocity) are enforced by
//! `palmflow-franka-io` in front of it. Everything is deterministic for a given scene and command
//! sequence, and [`Sim::step`] allocates nothing.

mod arm;
pub mod body;
pub mod camera;
pub mod error;
pub mod geometry;
pub mod manifold;
pub mod mocap;
#[cfg(feature = "operator")]
pub mod operator;
pub mod push;
pub mod scene;
pub mod solver;
pub mod world;

pub use body::MassProperties;
pub use error::{FieldIssue, SimError};
pub use geometry::Shape;
pub use push::{Push, PushTrigger};
pub use scene::{Payload, TrayEdit, load_payloads};
pub use solver::{NV, SolveStats, SolveStatus, SolverParams};
pub use world::{
    ArmConfig, BodyConfig, ContactPair, ContactPointReport, Geom, GeomKind, MAX_CONSTRAINTS, Owner, PairReport,
    ScheduledWrench, Sim, SimConfig, StepStats,
};
