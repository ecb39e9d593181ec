//! palmflow-osc: the 1 kHz operational space controller (OSC) of the paper (eq. 13-16).
//!
//! Each cycle solves, over joint accelerations `qdd` (7), joint torques `u` (7) and the EE force
//! `lambda` (3, the force the EE exerts on the environment, world frame):
//!
//! ```text
//! min  ||lambda - lambda_des||^2_{W_lambda} + sum_i ||J_i qdd + Jdot_i v - ydd_cmd,i||^2_{W_i}
//!      + 1/2 w_acc ||qdd||^2
//! s.t. M(q) qdd + C(q, v) v + g(q) = u - J_ee^T lambda,    u_min <= u <= u_max
//! ydd_cmd,i = ydd_des,i + Kp_i (y_des,i - y_i) + Kd_i (ydot_des,i - ydot_i)
//! ```
//!
//! See [`qp`] for the problem and its sign convention, [`dense`] for the exact fast solver and
//! [`clarabel_backend`] for the interior-point oracle.

// Index loops mirror the linear algebra (rows, columns, working sets) more clearly than iterators.
#![allow(clippy::needless_range_loop)]

pub mod clarabel_backend;
pub mod dense;
pub mod qp;

pub use clarabel_backend::{ClarabelAccuracy, ClarabelSolver};
pub use dense::DenseSolver;
pub use qp::{BoundState, Matrix3x7, Matrix7, NF, NV, OscQp, QpSolution, QpStatus, Vector7};
