//! The OSC QP in its original 17-variable form `x = [qdd; u; lambda]`, solved by the Clarabel
//! interior-point solver: the test oracle for [`crate::dense::DenseSolver`] and a selectable
//! backend. It builds a new Clarabel solver per call, so unlike the dense path it allocates.
//!
//! Clarabel form: `min 1/2 x^T P x + q^T x` s.t. `A x + s = b`, `s` in cones:
//! - zero cone (7): `M qdd - u + J^T lambda = -h` (the dynamics, see [`crate::qp`]);
//! - zero cone (3, only with the force objective off): `lambda = 0`;
//! - nonnegative cone: `u <= u_max`, `-u <= -u_min` (rows with infinite bounds are omitted).

use crate::qp::{BoundState, NF, NV, OscQp, QpSolution, QpStatus};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::Vector3;

const NX: usize = 2 * NV + NF;
const IQ: usize = 0; // qdd offset in x
const IU: usize = NV; // u offset
const IL: usize = 2 * NV; // lambda offset

/// Accuracy preset of the Clarabel backend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ClarabelAccuracy {
    /// Clarabel's default tolerances (1e-8), for use as a controller backend.
    Default,
    /// Tight tolerances for use as a test oracle: 1e-12, and if Clarabel stops short of that
    /// (reduced accuracy), 1e-10, then its defaults.
    Oracle,
}

/// Clarabel backend. Holds only its settings; every solve builds a fresh problem.
#[derive(Clone, Debug)]
pub struct ClarabelSolver {
    accuracy: ClarabelAccuracy,
}

impl ClarabelSolver {
    /// A backend with the given accuracy preset.
    pub fn new(accuracy: ClarabelAccuracy) -> Self {
        Self { accuracy }
    }

    fn settings(tol: Option<f64>) -> DefaultSettings<f64> {
        let mut b = DefaultSettingsBuilder::default();
        b.verbose(false).max_iter(200);
        if let Some(tol) = tol {
            b.tol_gap_abs(tol).tol_gap_rel(tol).tol_feas(tol).tol_ktratio(1e-9);
        }
        b.build().expect("valid clarabel settings")
    }

    /// Solves `qp` into `out` (status, iterations, solution, active bounds inferred with a
    /// 1e-7 relative tolerance).
    pub fn solve(&mut self, qp: &OscQp, out: &mut QpSolution) {
        let ladder: &[Option<f64>] = match self.accuracy {
            ClarabelAccuracy::Default => &[None],
            ClarabelAccuracy::Oracle => &[Some(1e-12), Some(1e-10), None],
        };
        let mut iterations = 0;
        for &tol in ladder {
            Self::solve_with(qp, out, Self::settings(tol));
            iterations += out.iterations;
            if out.status == QpStatus::Solved {
                break;
            }
        }
        out.iterations = iterations;
    }

    fn solve_with(qp: &OscQp, out: &mut QpSolution, settings: DefaultSettings<f64>) {
        // P (upper triangle), q.
        let mut p = DenseCols::new(NX, NX);
        let mut q = vec![0.0; NX];
        for j in 0..NV {
            for i in 0..=j {
                p.set(IQ + i, IQ + j, qp.cost_hessian[(i, j)]);
            }
            q[IQ + j] = qp.cost_gradient[j];
        }
        if qp.force_enabled {
            for i in 0..NF {
                p.set(IL + i, IL + i, 2.0 * qp.w_lambda[i]);
                q[IL + i] = -2.0 * qp.w_lambda[i] * qp.lambda_des[i];
            }
        }
        // A, b, cones.
        let n_eq = NV + if qp.force_enabled { 0 } else { NF };
        let upper: Vec<usize> = (0..NV).filter(|&i| qp.u_max[i].is_finite()).collect();
        let lower: Vec<usize> = (0..NV).filter(|&i| qp.u_min[i].is_finite()).collect();
        let m = n_eq + upper.len() + lower.len();
        let mut a = DenseCols::new(m, NX);
        let mut b = vec![0.0; m];
        for i in 0..NV {
            for j in 0..NV {
                a.set(i, IQ + j, qp.mass_matrix[(i, j)]);
            }
            a.set(i, IU + i, -1.0);
            for j in 0..NF {
                a.set(i, IL + j, qp.j_lambda[(j, i)]);
            }
            b[i] = -qp.bias[i];
        }
        let mut row = NV;
        if !qp.force_enabled {
            for j in 0..NF {
                a.set(row, IL + j, 1.0);
                row += 1;
            }
        }
        for &i in &upper {
            a.set(row, IU + i, 1.0);
            b[row] = qp.u_max[i];
            row += 1;
        }
        for &i in &lower {
            a.set(row, IU + i, -1.0);
            b[row] = -qp.u_min[i];
            row += 1;
        }
        let cones = [SupportedConeT::ZeroConeT(n_eq), SupportedConeT::NonnegativeConeT(upper.len() + lower.len())];
        let cones: &[SupportedConeT<f64>] = if upper.len() + lower.len() == 0 { &cones[..1] } else { &cones };

        let mut solver = match DefaultSolver::new(&p.to_csc(), &q, &a.to_csc(), &b, cones, settings) {
            Ok(s) => s,
            Err(_) => {
                out.status = QpStatus::NumericalError;
                out.iterations = 0;
                return;
            }
        };
        solver.solve();
        let sol = &solver.solution;
        out.iterations = sol.iterations;
        out.status = match sol.status {
            SolverStatus::Solved => QpStatus::Solved,
            SolverStatus::AlmostSolved => QpStatus::ReducedAccuracy,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            SolverStatus::PrimalInfeasible
            | SolverStatus::DualInfeasible
            | SolverStatus::AlmostPrimalInfeasible
            | SolverStatus::AlmostDualInfeasible => QpStatus::Infeasible,
            _ => QpStatus::NumericalError,
        };
        let x = &sol.x;
        for i in 0..NV {
            out.qdd[i] = x[IQ + i];
            out.u[i] = x[IU + i];
            let tol = |bound: f64| 1e-7 * (1.0 + bound.abs());
            out.active[i] = if (x[IU + i] - qp.u_max[i]).abs() <= tol(qp.u_max[i]) {
                BoundState::Upper
            } else if (x[IU + i] - qp.u_min[i]).abs() <= tol(qp.u_min[i]) {
                BoundState::Lower
            } else {
                BoundState::Free
            };
        }
        out.lambda = if qp.force_enabled { Vector3::new(x[IL], x[IL + 1], x[IL + 2]) } else { Vector3::zeros() };
        out.objective = qp.objective(&out.qdd, &out.lambda);
        if out.status.is_usable() && !out.is_finite() {
            out.status = QpStatus::NumericalError;
        }
    }
}

/// Small dense column-major builder for CSC matrices (drops exact zeros).
struct DenseCols {
    m: usize,
    n: usize,
    v: Vec<f64>,
}

impl DenseCols {
    fn new(m: usize, n: usize) -> Self {
        Self { m, n, v: vec![0.0; m * n] }
    }
    fn set(&mut self, i: usize, j: usize, x: f64) {
        self.v[j * self.m + i] = x;
    }
    fn to_csc(&self) -> CscMatrix<f64> {
        let mut colptr = Vec::with_capacity(self.n + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for j in 0..self.n {
            for i in 0..self.m {
                let x = self.v[j * self.m + i];
                if x != 0.0 {
                    rowval.push(i);
                    nzval.push(x);
                }
            }
            colptr.push(rowval.len());
        }
        CscMatrix::new(self.m, self.n, colptr, rowval, nzval)
    }
}
