//! Exact dense solver for the OSC QP: eliminate the dynamics, then an exact primal active-set
//! method on the torque box.
//!
//! Because M(q) is invertible, the dynamics `M qdd + h = u - J^T lambda` give
//! `qdd = M^{-1} (u - h - J^T lambda)`: an affine map of `y = [u; lambda]`. Substituting it turns
//! the QP into `min 1/2 y^T P y + c^T y` subject to the *bounds* `u_min <= u <= u_max` only
//! (lambda free, or fixed at 0 when the force objective is off), with
//!
//! ```text
//! G = [M^{-1}, -M^{-1} J^T],  g0 = -M^{-1} h,  qdd = G y + g0
//! P = G^T H G + diag(0, 2 W_lambda),  c = G^T (H g0 + f) - [0; 2 W_lambda lambda_des]
//! ```
//!
//! P is positive definite whenever H is (the regularization guarantees it). A bound-constrained
//! strictly convex QP is solved exactly by the primal active-set method: each iteration solves the
//! equality-constrained subproblem with the working-set variables fixed at their bounds (a
//! Cholesky solve of the free block of P, at most 10 x 10), steps towards it until a bound blocks,
//! and releases the bound with the most negative multiplier once the subproblem minimizer is
//! reached. It terminates in finitely many iterations at the exact optimum (up to rounding); the
//! previous cycle's active set warm-starts it, so a steady cycle takes one subproblem solve.

use crate::qp::{BoundState, NF, NV, OscQp, QpSolution, QpStatus, Vector7};
use nalgebra::{SMatrix, SVector, Vector3};

/// Number of reduced variables y = [u; lambda].
const NY: usize = NV + NF;

/// Workspace and warm start of the dense active-set solver. Allocation-free after `new`.
#[derive(Clone, Debug)]
pub struct DenseSolver {
    max_iterations: u32,
    warm: [BoundState; NV],
    p: SMatrix<f64, NY, NY>,
    c: SVector<f64, NY>,
    y: SVector<f64, NY>,
    y_star: SVector<f64, NY>,
    lo: SVector<f64, NY>,
    hi: SVector<f64, NY>,
}

impl DenseSolver {
    /// A solver that gives up with [`QpStatus::MaxIterations`] after `max_iterations` subproblem
    /// solves (the exact method needs at most a few per active-set change; 50 is plenty).
    pub fn new(max_iterations: u32) -> Self {
        Self {
            max_iterations,
            warm: [BoundState::Free; NV],
            p: SMatrix::zeros(),
            c: SVector::zeros(),
            y: SVector::zeros(),
            y_star: SVector::zeros(),
            lo: SVector::zeros(),
            hi: SVector::zeros(),
        }
    }

    /// Forgets the warm-start active set (all bounds inactive).
    pub fn reset_warm_start(&mut self) {
        self.warm = [BoundState::Free; NV];
    }

    /// Solves `qp` into `out`. On failure `out.status` says why and the other fields are not to
    /// be used. Allocation-free.
    pub fn solve(&mut self, qp: &OscQp, out: &mut QpSolution) {
        out.iterations = 0;
        let status = self.solve_inner(qp, out);
        out.status = status;
        if status == QpStatus::Solved && out.is_finite() {
            self.warm = out.active;
        } else {
            if status == QpStatus::Solved {
                out.status = QpStatus::NumericalError;
            }
            self.reset_warm_start();
        }
    }

    fn solve_inner(&mut self, qp: &OscQp, out: &mut QpSolution) -> QpStatus {
        let Some(chol_m) = nalgebra::Cholesky::new(qp.mass_matrix) else {
            return QpStatus::NumericalError;
        };
        let minv = chol_m.inverse();
        let k = chol_m.solve(&qp.j_lambda.transpose()); // M^{-1} J^T, 7 x 3
        let g0 = -chol_m.solve(&qp.bias); // -M^{-1} h
        let h = &qp.cost_hessian;
        let hm = h * minv; // H M^{-1}
        let r = h * g0 + qp.cost_gradient;

        let n = if qp.force_enabled { NY } else { NV };
        let mut p_uu = minv * hm;
        p_uu = (p_uu + p_uu.transpose()) * 0.5;
        self.p.fill(0.0);
        self.c.fill(0.0);
        self.p.fixed_view_mut::<NV, NV>(0, 0).copy_from(&p_uu);
        self.c.fixed_rows_mut::<NV>(0).copy_from(&(minv * r));
        if qp.force_enabled {
            let p_ul = -(hm.transpose() * k); // -M^{-1} H M^{-1} J^T
            let mut p_ll = k.transpose() * h * k;
            for i in 0..NF {
                p_ll[(i, i)] += 2.0 * qp.w_lambda[i];
            }
            p_ll = (p_ll + p_ll.transpose()) * 0.5;
            self.p.fixed_view_mut::<NV, NF>(0, NV).copy_from(&p_ul);
            self.p.fixed_view_mut::<NF, NV>(NV, 0).copy_from(&p_ul.transpose());
            self.p.fixed_view_mut::<NF, NF>(NV, NV).copy_from(&p_ll);
            let c_l = -(k.transpose() * r) - 2.0 * qp.w_lambda.component_mul(&qp.lambda_des);
            self.c.fixed_rows_mut::<NF>(NV).copy_from(&c_l);
        }
        if !self.p.iter().chain(self.c.iter()).all(|x| x.is_finite()) {
            return QpStatus::NumericalError;
        }
        for i in 0..NV {
            self.lo[i] = qp.u_min[i];
            self.hi[i] = qp.u_max[i];
        }
        for i in NV..NY {
            self.lo[i] = f64::NEG_INFINITY;
            self.hi[i] = f64::INFINITY;
        }

        let mut state = self.warm;
        let status = self.active_set(n, &mut state, &mut out.iterations);
        if status != QpStatus::Solved {
            return status;
        }

        let u: Vector7 = self.y.fixed_rows::<NV>(0).into_owned();
        let lambda: Vector3<f64> =
            if qp.force_enabled { self.y.fixed_rows::<NF>(NV).into_owned() } else { Vector3::zeros() };
        out.u = u;
        out.lambda = lambda;
        out.qdd = minv * u - k * lambda + g0;
        out.active = state;
        out.objective = qp.objective(&out.qdd, &out.lambda);
        QpStatus::Solved
    }

    /// Primal active-set loop over the first `n` variables of y (the first NV bounded).
    fn active_set(&mut self, n: usize, state: &mut [BoundState; NV], iters: &mut u32) -> QpStatus {
        let scale = 1.0 + self.c.rows(0, n).amax();
        let tol_dual = 1e-11 * scale;

        // Start: subproblem of the warm working set, clamped into the box.
        if !self.solve_subproblem(n, state) {
            return QpStatus::NumericalError;
        }
        *iters += 1;
        self.y.copy_from(&self.y_star);
        let mut at_minimizer = true;
        for i in 0..NV {
            if state[i] == BoundState::Free {
                if self.y[i] < self.lo[i] {
                    self.y[i] = self.lo[i];
                    state[i] = BoundState::Lower;
                    at_minimizer = false;
                } else if self.y[i] > self.hi[i] {
                    self.y[i] = self.hi[i];
                    state[i] = BoundState::Upper;
                    at_minimizer = false;
                }
            }
        }

        loop {
            if at_minimizer {
                // Multipliers of the working bounds: gradient g = P y + c; lower needs g >= 0,
                // upper needs g <= 0. Release the most violated one.
                let mut worst = -tol_dual;
                let mut release = None;
                for i in 0..NV {
                    let mut g_i = self.c[i];
                    for j in 0..n {
                        g_i += self.p[(i, j)] * self.y[j];
                    }
                    let mu = match state[i] {
                        BoundState::Free => continue,
                        BoundState::Lower => g_i,
                        BoundState::Upper => -g_i,
                    };
                    if mu < worst {
                        worst = mu;
                        release = Some(i);
                    }
                }
                match release {
                    None => return QpStatus::Solved,
                    Some(i) => state[i] = BoundState::Free,
                }
                at_minimizer = false;
            }
            if *iters >= self.max_iterations {
                return QpStatus::MaxIterations;
            }
            if !self.solve_subproblem(n, state) {
                return QpStatus::NumericalError;
            }
            *iters += 1;
            // Ratio test along y -> y_star over free bounded variables.
            let mut alpha = 1.0;
            let mut block = None;
            for i in 0..NV {
                if state[i] != BoundState::Free {
                    continue;
                }
                let (ys, y) = (self.y_star[i], self.y[i]);
                if ys > self.hi[i] {
                    let a = (self.hi[i] - y) / (ys - y);
                    if a < alpha {
                        alpha = a;
                        block = Some((i, BoundState::Upper));
                    }
                } else if ys < self.lo[i] {
                    let a = (self.lo[i] - y) / (ys - y);
                    if a < alpha {
                        alpha = a;
                        block = Some((i, BoundState::Lower));
                    }
                }
            }
            match block {
                None => {
                    self.y.copy_from(&self.y_star);
                    at_minimizer = true;
                }
                Some((b, bound)) => {
                    let alpha = alpha.clamp(0.0, 1.0);
                    for i in 0..n {
                        self.y[i] += alpha * (self.y_star[i] - self.y[i]);
                    }
                    for i in 0..NV {
                        self.y[i] = self.y[i].clamp(self.lo[i], self.hi[i]);
                    }
                    state[b] = bound;
                    self.y[b] = if bound == BoundState::Upper { self.hi[b] } else { self.lo[b] };
                }
            }
        }
    }

    /// Minimizes over the free variables with the working-set ones fixed at their bounds; writes
    /// `y_star`. False if the free block of P is not positive definite.
    fn solve_subproblem(&mut self, n: usize, state: &[BoundState; NV]) -> bool {
        let mut free = [0usize; NY];
        let mut nf = 0;
        for i in 0..n {
            let s = if i < NV { state[i] } else { BoundState::Free };
            match s {
                BoundState::Free => {
                    free[nf] = i;
                    nf += 1;
                }
                BoundState::Lower => self.y_star[i] = self.lo[i],
                BoundState::Upper => self.y_star[i] = self.hi[i],
            }
        }
        // Dense Cholesky of P_FF (nf x nf) and rhs = -(c_F + P_FW y_W), in fixed arrays.
        let mut l = [[0.0f64; NY]; NY];
        let mut rhs = [0.0f64; NY];
        for a in 0..nf {
            let i = free[a];
            let mut r = -self.c[i];
            for j in 0..n {
                let fixed = j < NV && state[j] != BoundState::Free;
                if fixed {
                    r -= self.p[(i, j)] * self.y_star[j];
                }
            }
            rhs[a] = r;
            for b in 0..=a {
                l[a][b] = self.p[(i, free[b])];
            }
        }
        for a in 0..nf {
            for b in 0..=a {
                let mut s = l[a][b];
                for k in 0..b {
                    s -= l[a][k] * l[b][k];
                }
                if a == b {
                    if s <= 0.0 || !s.is_finite() {
                        return false;
                    }
                    l[a][a] = s.sqrt();
                } else {
                    l[a][b] = s / l[b][b];
                }
            }
        }
        // Forward then backward substitution.
        for a in 0..nf {
            let mut s = rhs[a];
            for k in 0..a {
                s -= l[a][k] * rhs[k];
            }
            rhs[a] = s / l[a][a];
        }
        for a in (0..nf).rev() {
            let mut s = rhs[a];
            for k in a + 1..nf {
                s -= l[k][a] * rhs[k];
            }
            rhs[a] = s / l[a][a];
        }
        for a in 0..nf {
            self.y_star[free[a]] = rhs[a];
        }
        true
    }
}
