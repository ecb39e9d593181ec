//! The QP step of C3 (`c3-dairlib-notes.md` 1.3, C3+ variant 1.4 c):
//!
//! ```text
//! min  sum_{k=0}^{N} |x_k - x_d|^2_{Q_k} + sum_{k<N} |u_k - u_bar_k|^2_{R_k} + sum_{k<N} consensus_k
//! s.t. x_0 = x0,  x_{k+1} = A x_k + B u_k + D lambda_k + d,
//!      (C3+) eta_k = E x_k + F lambda_k + H u_k + c,
//!      u_min <= u_k <= u_max (k < N),  lo_i <= x_k[i] <= hi_i (k = 1..N-1, state bounds)
//! ```
//! `consensus_k = |x_k - t_x|^2_{g Gx} + |lambda_k - t_l|^2_{g Gl} + |u_k - t_u|^2_{g Gu}` (MIQP
//! variant: three diagonal blocks) or `|lambda_k - t_l|^2_{g Gl} + |eta_k - t_e|^2_{g Ge}` (C3+),
//! `t = delta - w` and `g` the current rho factor. lambda is free in the QP.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::{DMatrix, DVector};

use crate::lcs::Lcs;

/// Which consensus term the QP has.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Consensus {
    /// `[x; lambda; u]` blocks (for the MIQP projection).
    Full,
    /// `[lambda; eta]` blocks with `eta` defined by the LCS (C3+).
    C3Plus,
}

/// Outcome of one QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum QpStatus {
    Solved,
    Infeasible,
    MaxIterations,
    NumericalError,
}

/// A bound `lo <= x_k[index] <= hi` on knots 1..N-1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateBound {
    pub index: usize,
    pub lo: f64,
    pub hi: f64,
}

/// Fixed data of the QP step (the parts that do not change within one C3 call except `g`/targets).
#[derive(Clone, Debug)]
pub struct QpWeights {
    /// Horizon N.
    pub horizon: usize,
    /// `diag(Q)` (n).
    pub q: DVector<f64>,
    /// `diag(R)` (p).
    pub r: DVector<f64>,
    /// Discount gamma.
    pub gamma: f64,
    /// Consensus diagonals (before the rho factor).
    pub g_x: DVector<f64>,
    pub g_lambda: DVector<f64>,
    pub g_u: DVector<f64>,
    pub g_eta: DVector<f64>,
    pub u_min: DVector<f64>,
    pub u_max: DVector<f64>,
    pub state_bounds: Vec<StateBound>,
    pub consensus: Consensus,
}

/// Per-QP inputs.
#[derive(Clone, Copy, Debug)]
pub struct QpInput<'a> {
    pub lcs: &'a Lcs,
    pub x0: &'a DVector<f64>,
    pub x_des: &'a DVector<f64>,
    /// Previous solve's inputs `u_bar` (p x N).
    pub u_bar: &'a DMatrix<f64>,
    /// Consensus factor (rho^i).
    pub g_scale: f64,
    /// Consensus targets `delta - w` (x: n x N, lambda: m x N, u: p x N, eta: m x N).
    pub t_x: &'a DMatrix<f64>,
    pub t_lambda: &'a DMatrix<f64>,
    pub t_u: &'a DMatrix<f64>,
    pub t_eta: &'a DMatrix<f64>,
}

/// QP solution, knot k in column k.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution {
    /// n x (N+1).
    pub x: DMatrix<f64>,
    /// m x N.
    pub lambda: DMatrix<f64>,
    /// p x N.
    pub u: DMatrix<f64>,
    /// m x N: `E x + F lambda + H u + c` at the solution.
    pub eta: DMatrix<f64>,
}

impl QpSolution {
    pub fn zeros(n: usize, m: usize, p: usize, horizon: usize) -> QpSolution {
        QpSolution {
            x: DMatrix::zeros(n, horizon + 1),
            lambda: DMatrix::zeros(m, horizon),
            u: DMatrix::zeros(p, horizon),
            eta: DMatrix::zeros(m, horizon),
        }
    }
    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.x.iter().chain(self.lambda.iter()).chain(self.u.iter()).chain(self.eta.iter()).all(|v| v.is_finite())
    }
    /// The QP objective (for tests and comparisons).
    pub fn objective(&self, w: &QpWeights, inp: &QpInput) -> f64 {
        let n_h = w.horizon;
        let mut j = 0.0;
        let mut disc = 1.0;
        for k in 0..=n_h {
            for i in 0..w.q.len() {
                let e = self.x[(i, k)] - inp.x_des[i];
                j += disc * w.q[i] * e * e;
            }
            if k < n_h {
                for i in 0..w.r.len() {
                    let e = self.u[(i, k)] - inp.u_bar[(i, k)];
                    j += disc * w.r[i] * e * e;
                }
                let g = inp.g_scale;
                for i in 0..w.g_lambda.len() {
                    let e = self.lambda[(i, k)] - inp.t_lambda[(i, k)];
                    j += g * w.g_lambda[i] * e * e;
                }
                match w.consensus {
                    Consensus::Full => {
                        for i in 0..w.g_x.len() {
                            let e = self.x[(i, k)] - inp.t_x[(i, k)];
                            j += g * w.g_x[i] * e * e;
                        }
                        for i in 0..w.g_u.len() {
                            let e = self.u[(i, k)] - inp.t_u[(i, k)];
                            j += g * w.g_u[i] * e * e;
                        }
                    }
                    Consensus::C3Plus => {
                        for i in 0..w.g_eta.len() {
                            let e = self.eta[(i, k)] - inp.t_eta[(i, k)];
                            j += g * w.g_eta[i] * e * e;
                        }
                    }
                }
            }
            disc *= w.gamma;
        }
        j
    }
}

/// Fills `eta_k = E x_k + F lambda_k + H u_k + c` for all knots.
pub fn fill_eta(lcs: &Lcs, sol: &mut QpSolution) {
    let n_h = sol.u.ncols();
    for k in 0..n_h {
        let mut col = sol.eta.column_mut(k);
        col.copy_from(&lcs.c);
        col.gemv(1.0, &lcs.e, &sol.x.column(k), 1.0);
        col.gemv(1.0, &lcs.f, &sol.lambda.column(k), 1.0);
        col.gemv(1.0, &lcs.h, &sol.u.column(k), 1.0);
    }
}

/// Clarabel backend: the sparse QP over `[x_0..x_N, lambda_0.., u_0.., (eta_0..)]` (allocates).
#[derive(Clone, Debug, Default)]
pub struct ClarabelQp {
    /// Clarabel iterations of the last solve.
    pub iterations: u32,
}

struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
    }
    fn to_csc(&self, m: usize, n: usize) -> CscMatrix<f64> {
        let mut idx: Vec<usize> = (0..self.vals.len()).collect();
        idx.sort_by_key(|&i| (self.cols[i], self.rows[i]));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(idx.len());
        let mut nzval = Vec::with_capacity(idx.len());
        let mut last: Option<(usize, usize)> = None;
        for &i in &idx {
            let key = (self.cols[i], self.rows[i]);
            if last == Some(key) {
                *nzval.last_mut().unwrap() += self.vals[i];
                continue;
            }
            last = Some(key);
            rowval.push(self.rows[i]);
            nzval.push(self.vals[i]);
            colptr[self.cols[i] + 1] += 1;
        }
        for j in 0..n {
            colptr[j + 1] += colptr[j];
        }
        CscMatrix::new(m, n, colptr, rowval, nzval)
    }
}

impl ClarabelQp {
    /// Solves the QP step with clarabel.
    pub fn solve(&mut self, w: &QpWeights, inp: &QpInput, sol: &mut QpSolution) -> QpStatus {
        let lcs = inp.lcs;
        let (n, m, p, nh) = (lcs.n(), lcs.m(), lcs.p(), w.horizon);
        let plus = w.consensus == Consensus::C3Plus;
        let ix = |k: usize, i: usize| k * n + i;
        let il = |k: usize, i: usize| (nh + 1) * n + k * m + i;
        let iu = |k: usize, i: usize| (nh + 1) * n + nh * m + k * p + i;
        let ie = |k: usize, i: usize| (nh + 1) * n + nh * (m + p) + k * m + i;
        let nvar = (nh + 1) * n + nh * (m + p) + if plus { nh * m } else { 0 };
        let mut pd = vec![0.0; nvar];
        let mut q = vec![0.0; nvar];
        let g = inp.g_scale;
        let mut disc = 1.0;
        for k in 0..=nh {
            for i in 0..n {
                let mut wq = disc * w.q[i];
                let mut lin = -2.0 * disc * w.q[i] * inp.x_des[i];
                if k < nh && !plus {
                    wq += g * w.g_x[i];
                    lin -= 2.0 * g * w.g_x[i] * inp.t_x[(i, k)];
                }
                pd[ix(k, i)] = 2.0 * wq;
                q[ix(k, i)] = lin;
            }
            if k < nh {
                for i in 0..m {
                    pd[il(k, i)] = 2.0 * g * w.g_lambda[i];
                    q[il(k, i)] = -2.0 * g * w.g_lambda[i] * inp.t_lambda[(i, k)];
                    if plus {
                        pd[ie(k, i)] = 2.0 * g * w.g_eta[i];
                        q[ie(k, i)] = -2.0 * g * w.g_eta[i] * inp.t_eta[(i, k)];
                    }
                }
                for i in 0..p {
                    let mut wu = disc * w.r[i];
                    let mut lin = -2.0 * disc * w.r[i] * inp.u_bar[(i, k)];
                    if !plus {
                        wu += g * w.g_u[i];
                        lin -= 2.0 * g * w.g_u[i] * inp.t_u[(i, k)];
                    }
                    pd[iu(k, i)] = 2.0 * wu;
                    q[iu(k, i)] = lin;
                }
            }
            disc *= w.gamma;
        }
        let mut pt = Triplets { rows: vec![], cols: vec![], vals: vec![] };
        for (i, v) in pd.iter().enumerate() {
            pt.push(i, i, *v);
        }
        // Equalities.
        let mut at = Triplets { rows: vec![], cols: vec![], vals: vec![] };
        let mut b = vec![];
        let mut row = 0;
        for i in 0..n {
            at.push(row, ix(0, i), 1.0);
            b.push(inp.x0[i]);
            row += 1;
        }
        for k in 0..nh {
            for i in 0..n {
                at.push(row, ix(k + 1, i), 1.0);
                for j in 0..n {
                    at.push(row, ix(k, j), -lcs.a[(i, j)]);
                }
                for j in 0..m {
                    at.push(row, il(k, j), -lcs.d[(i, j)]);
                }
                for j in 0..p {
                    at.push(row, iu(k, j), -lcs.b[(i, j)]);
                }
                b.push(lcs.d_aff[i]);
                row += 1;
            }
        }
        if plus {
            for k in 0..nh {
                for i in 0..m {
                    at.push(row, ie(k, i), 1.0);
                    for j in 0..n {
                        at.push(row, ix(k, j), -lcs.e[(i, j)]);
                    }
                    for j in 0..m {
                        at.push(row, il(k, j), -lcs.f[(i, j)]);
                    }
                    for j in 0..p {
                        at.push(row, iu(k, j), -lcs.h[(i, j)]);
                    }
                    b.push(lcs.c[i]);
                    row += 1;
                }
            }
        }
        let n_eq = row;
        // Inequalities A y + s = b, s >= 0.
        for k in 0..nh {
            for i in 0..p {
                at.push(row, iu(k, i), 1.0);
                b.push(w.u_max[i]);
                row += 1;
                at.push(row, iu(k, i), -1.0);
                b.push(-w.u_min[i]);
                row += 1;
            }
        }
        for k in 1..nh {
            for sb in &w.state_bounds {
                at.push(row, ix(k, sb.index), 1.0);
                b.push(sb.hi);
                row += 1;
                at.push(row, ix(k, sb.index), -1.0);
                b.push(-sb.lo);
                row += 1;
            }
        }
        let n_in = row - n_eq;
        let mut cones = vec![SupportedConeT::ZeroConeT(n_eq)];
        if n_in > 0 {
            cones.push(SupportedConeT::NonnegativeConeT(n_in));
        }
        let settings = match DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .max_iter(200)
            .build()
        {
            Ok(s) => s,
            Err(_) => return QpStatus::NumericalError,
        };
        let pm = pt.to_csc(nvar, nvar);
        let am = at.to_csc(row, nvar);
        let mut solver = match DefaultSolver::new(&pm, &q, &am, &b, &cones, settings) {
            Ok(s) => s,
            Err(_) => return QpStatus::NumericalError,
        };
        solver.solve();
        self.iterations = solver.solution.iterations;
        let status = match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => QpStatus::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => QpStatus::Infeasible,
            SolverStatus::MaxIterations | SolverStatus::MaxTime => QpStatus::MaxIterations,
            _ => QpStatus::NumericalError,
        };
        if status != QpStatus::Solved {
            return status;
        }
        let y = &solver.solution.x;
        for k in 0..=nh {
            for i in 0..n {
                sol.x[(i, k)] = y[ix(k, i)];
            }
        }
        for k in 0..nh {
            for i in 0..m {
                sol.lambda[(i, k)] = y[il(k, i)];
            }
            for i in 0..p {
                sol.u[(i, k)] = y[iu(k, i)];
            }
        }
        fill_eta(lcs, sol);
        if sol.is_finite() { QpStatus::Solved } else { QpStatus::NumericalError }
    }
}
