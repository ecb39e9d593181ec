//! The OSC quadratic program (paper eq. 14-16) for one control cycle, and its solution.
//!
//! Decision variables: joint accelerations `qdd` (nv = 7), joint torques `u` (7) and the EE force
//! `lambda` (3, world frame, newton). Sign convention: `lambda` is the force the EE exerts ON the
//! environment (the tray), the same quantity as the C3 input `u_lcs`; the environment pushes back
//! on the EE with `-lambda`. So the dynamics constraint reads
//!
//! ```text
//! M(q) qdd + h(q, v) = u - J_lambda^T lambda          h = C(q, v) v + g(q)
//! ```
//!
//! (the issue's `M qdd + C v + g = u + J^T f` with `f = -lambda` the force on the EE), and
//! holding an object of weight `m g` needs `lambda = [0, 0, +m g]`, i.e. `u = ... + J^T lambda`.
//!
//! Cost: the task terms `sum_i ||J_i qdd + Jdot_i v - ydd_cmd,i||^2_{W_i}` plus the regularization
//! `1/2 w_acc ||qdd||^2`, accumulated by [`OscQp::add_task`] into `1/2 qdd^T H qdd + f^T qdd + c`,
//! plus the force term `||lambda - lambda_des||^2_{W_lambda}`. Constraints: the dynamics and `u_min <= u <= u_max`.
//! With the force objective disabled, `lambda` is fixed to zero (it then appears nowhere), as the
//! paper's authors do (the force term enters the dynamics only with a nonzero weight).

use nalgebra::{SMatrix, SVector, Vector3};

/// Number of arm joints (velocity dimension) the OSC is built for (Franka Panda).
pub const NV: usize = 7;
/// Dimension of the EE force `lambda`.
pub const NF: usize = 3;

/// 7 x 7 matrix (mass matrix, cost Hessian).
pub type Matrix7 = SMatrix<f64, NV, NV>;
/// Vector of dimension nv = 7.
pub type Vector7 = SVector<f64, NV>;
/// 3 x 7 matrix (translational Jacobian).
pub type Matrix3x7 = SMatrix<f64, NF, NV>;

/// The QP data of one cycle. Fill the dynamics, reset the cost with [`OscQp::clear_cost`], add
/// the objectives with [`OscQp::add_task`] and [`OscQp::add_acceleration_regularization`].
#[derive(Clone, Debug, PartialEq)]
pub struct OscQp {
    /// Joint-space mass matrix M(q) (7 x 7, symmetric positive definite), kg m^2.
    pub mass_matrix: Matrix7,
    /// Bias h(q, v) = C(q, v) v + g(q) (7), N m.
    pub bias: Vector7,
    /// Translational Jacobian of the EE force point, world axes (3 x 7), m.
    pub j_lambda: Matrix3x7,
    /// Whether `lambda` is a decision variable (force objective on); otherwise `lambda = 0`.
    pub force_enabled: bool,
    /// Desired EE force on the environment, world frame (3), N.
    pub lambda_des: Vector3<f64>,
    /// Diagonal of W_lambda (3), 1/N^2 (relative weight). Used only with `force_enabled`.
    pub w_lambda: Vector3<f64>,
    /// Hessian H of the joint-acceleration cost `1/2 qdd^T H qdd + f^T qdd + c` (7 x 7).
    pub cost_hessian: Matrix7,
    /// Gradient f of the joint-acceleration cost (7).
    pub cost_gradient: Vector7,
    /// Constant c of the joint-acceleration cost.
    pub cost_constant: f64,
    /// Lower torque bounds u_min (7), N m.
    pub u_min: Vector7,
    /// Upper torque bounds u_max (7), N m.
    pub u_max: Vector7,
}

impl Default for OscQp {
    fn default() -> Self {
        Self {
            mass_matrix: Matrix7::identity(),
            bias: Vector7::zeros(),
            j_lambda: Matrix3x7::zeros(),
            force_enabled: false,
            lambda_des: Vector3::zeros(),
            w_lambda: Vector3::zeros(),
            cost_hessian: Matrix7::zeros(),
            cost_gradient: Vector7::zeros(),
            cost_constant: 0.0,
            u_min: Vector7::repeat(-f64::INFINITY),
            u_max: Vector7::repeat(f64::INFINITY),
        }
    }
}

impl OscQp {
    /// Resets the joint-acceleration cost to zero.
    pub fn clear_cost(&mut self) {
        self.cost_hessian.fill(0.0);
        self.cost_gradient.fill(0.0);
        self.cost_constant = 0.0;
    }

    /// Adds the tracking objective `||J qdd + jdot_v - ydd_cmd||^2_W`, W = diag(`w`).
    /// `j`: R x 7 task Jacobian; `jdot_v`, `ydd_cmd`, `w`: R.
    pub fn add_task<const R: usize>(
        &mut self,
        j: &SMatrix<f64, R, NV>,
        jdot_v: &SVector<f64, R>,
        ydd_cmd: &SVector<f64, R>,
        w: &SVector<f64, R>,
    ) {
        let mut wj = *j;
        for r in 0..R {
            wj.row_mut(r).scale_mut(w[r]);
        }
        let e = jdot_v - ydd_cmd;
        // H += 2 J^T W J ; f += 2 J^T W e ; c += e^T W e
        self.cost_hessian.gemm_tr(2.0, j, &wj, 1.0);
        self.cost_gradient.gemv_tr(2.0, &wj, &e, 1.0);
        self.cost_constant += e.component_mul(&e).dot(w);
    }

    /// Adds `1/2 w ||qdd||^2` (w >= 0, 1/s^4 relative weight), which makes the cost strictly convex
    /// even where the task Jacobians lose rank.
    pub fn add_acceleration_regularization(&mut self, w: f64) {
        for i in 0..NV {
            self.cost_hessian[(i, i)] += w;
        }
    }

    /// The QP objective (eq. 14 plus regularization) at `(qdd, lambda)`; `lambda` is ignored when
    /// the force objective is disabled.
    pub fn objective(&self, qdd: &Vector7, lambda: &Vector3<f64>) -> f64 {
        let mut obj = 0.5 * qdd.dot(&(self.cost_hessian * qdd)) + self.cost_gradient.dot(qdd) + self.cost_constant;
        if self.force_enabled {
            let d = lambda - self.lambda_des;
            obj += d.component_mul(&d).dot(&self.w_lambda);
        }
        obj
    }

    /// Infinity norm of the dynamics residual `M qdd + h - u + J^T lambda`.
    pub fn dynamics_residual(&self, s: &QpSolution) -> f64 {
        (self.mass_matrix * s.qdd + self.bias - s.u + self.j_lambda.transpose() * s.lambda).amax()
    }
}

/// Outcome of a QP solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum QpStatus {
    /// No solve has run yet.
    #[default]
    NotSolved,
    /// Optimal to the solver's tolerance.
    Solved,
    /// The interior-point backend stopped at reduced accuracy (usable).
    ReducedAccuracy,
    /// The iteration limit stopped the solve; the solution must not be used.
    MaxIterations,
    /// Infeasible problem reported (cannot happen with `u_min <= u_max`; listed for the backend).
    Infeasible,
    /// Factorization failure, non-finite data or result; the solution must not be used.
    NumericalError,
}

impl QpStatus {
    /// True when the solution may be sent to the robot (still check it is finite).
    pub fn is_usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::ReducedAccuracy)
    }
}

/// Which torque bound is active for one joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum BoundState {
    /// Strictly inside the bounds.
    #[default]
    Free,
    /// `u_i = u_min,i`.
    Lower,
    /// `u_i = u_max,i`.
    Upper,
}

/// Solution of one QP solve.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct QpSolution {
    /// Joint accelerations (7), rad/s^2.
    pub qdd: Vector7,
    /// Joint torques (7), N m (total, including gravity).
    pub u: Vector7,
    /// EE force on the environment (3), N; zero when the force objective is off.
    pub lambda: Vector3<f64>,
    /// Solve outcome.
    pub status: QpStatus,
    /// Iterations: active-set subproblem solves (dense) or interior-point iterations (clarabel).
    pub iterations: u32,
    /// Active torque bound per joint.
    pub active: [BoundState; NV],
    /// Objective value [`OscQp::objective`] at the solution.
    pub objective: f64,
}

impl QpSolution {
    /// Number of joints at a torque bound.
    pub fn active_count(&self) -> usize {
        self.active.iter().filter(|b| **b != BoundState::Free).count()
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.qdd.iter().chain(self.u.iter()).chain(self.lambda.iter()).all(|x| x.is_finite())
            && self.objective.is_finite()
    }
}
