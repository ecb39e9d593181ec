//! palmflow-osc: the 1 kHz operational space controller (OSC) of the paper (eq. 13-16).
//!
//! Each cycle ([`Osc::tick`]) solves, over joint accelerations `qdd` (7), joint torques `u` (7)
//! and the EE force `lambda` (3, the force the EE exerts on the environment, world frame):
//!
//! ```text
//! min  ||lambda - lambda_des||^2_{W_lambda} + sum_i ||J_i qdd + Jdot_i v - ydd_cmd,i||^2_{W_i}
//!      + 1/2 w_acc ||qdd||^2
//! s.t. M(q) qdd + C(q, v) v + g(q) = u - J_ee^T lambda,    u_min <= u <= u_max
//! ydd_cmd,i = ydd_des,i + Kp_i (y_des,i - y_i) + Kd_i (ydot_des,i - ydot_i)
//! ```
//!
//! with the objectives i: EE position (the origin of the `ee_disk` frame, tracking the
//! [`EeReference`] of the tick: position, velocity, acceleration; command clamped to an
//! acceleration bound), EE orientation (flat: identity
//! quaternion, zero angular velocity), one joint held at a fixed angle (joint 2 at 1.6 rad,
//! elbow down), and the EE force `lambda_des` from the reference (switchable off,
//! [`ForceObjective::enabled`]). The command is the total joint torque `u`, gravity included
//! (the Franka adds gravity itself: its franka_io backend subtracts it, not the OSC). The OSC has no spline and no hold of its own: the trajectory operator samples the
//! plan and decides when to hold; a tick without a (finite) reference only damps the EE
//! ([`ReferenceMode::Damp`]). A failed QP never reaches the robot: the previous command is
//! repeated and the failure counted ([`OscDiagnostics`]).
//!
//! ```
//! use palmflow_osc::{EeReference, JointState, Osc, OscParams, OscStatus};
//! # let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
//! #     .join("../../models/panda_with_disk.urdf");
//! let model = palmflow_model::Model::from_urdf_file(&path)?;
//! let mut osc = Osc::new(model, OscParams::default())?;
//! // Hold the EE at the paper's start position, pushing up with 9.81 N (a 1 kg tray).
//! let reference = EeReference::at([0.55, 0.0, 0.45], [0.0, 0.0, 9.81]);
//! let state = JointState { q: [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81], v: [0.0; 7] };
//! let out = osc.tick(&state, Some(&reference)); // every tick: that tick's reference
//! assert_eq!(out.status, OscStatus::Solved);
//! let tau = out.tau; // N m, to the robot
//! # assert!(tau.iter().all(|t| t.is_finite()));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! `lambda_des` is the force on the environment only: the model already carries the EE disk, so
//! a C3 input `u_lcs` that includes the disk's own weight (as in the paper authors' LCS, about
//! 3.6 N) counts it twice unless the producer subtracts `m_ee g` (the paper's code does not).
//!
//! See [`qp`] for the QP data and its sign convention, [`dense`] for the exact fast solver
//! (dynamics eliminated, active-set loop on the torque box) and [`clarabel_backend`] for the
//! interior-point oracle and alternative backend.

// Index loops mirror the linear algebra (rows, columns, working sets) more clearly than iterators.
#![allow(clippy::needless_range_loop)]

pub mod clarabel_backend;
pub mod controller;
pub mod dense;
pub mod error;
#[cfg(feature = "operator")]
pub mod operator;
pub mod params;
pub mod qp;

pub use clarabel_backend::{ClarabelAccuracy, ClarabelSolver};
pub use controller::{EeReference, JointState, Osc, OscDiagnostics, OscOutput, OscStatus, ReferenceMode};
pub use dense::DenseSolver;
pub use error::OscError;
pub use params::{ForceObjective, JointObjective, OscParams, SolverKind, TaskGains};
pub use qp::{BoundState, Matrix3x7, Matrix7, NF, NV, OscQp, QpSolution, QpStatus, Vector7};
