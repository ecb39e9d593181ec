//! Fast QP backend: Riccati recursion on the horizon for the equality-constrained QP, with the
//! input and state bounds handled exactly by the dual active-set method of [`crate::dual_qp`].
//!
//! Stage variables `v_k = [lambda_k; u_k]` (nv = m + p), dynamics `x_{k+1} = A x_k + Bt v_k + d`
//! with `Bt = [D, B]`. For C3+, `eta_k = E x_k + Ft v_k + c` (`Ft = [F, H]`) is eliminated: its
//! consensus term adds `2 g E'GE`, `2 g Ft'GFt`, `2 g Ft'GE` to the stage Hessian. The backward
//! pass factors `Quu_k` (Cholesky) once per QP; every further solve (the unconstrained optimum
//! and the `Z a_i` columns of the active-set method) is one affine backward/forward pass.
//! No allocation after [`RiccatiQp::new`].

use nalgebra::{DMatrix, DVector};

use crate::dual_qp::{DualActiveSet, DualProblem, DualStatus};
use crate::lcs::Lcs;
use crate::linalg::{cholesky_in_place, cholesky_solve_mat, cholesky_solve_vec, gemm_nn, gemm_tn, symmetrize};
use crate::qp::{Consensus, QpInput, QpSolution, QpStatus, QpWeights, fill_eta};

/// One bound of the active-set method: `sign * y[var] >= rhs`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Bound {
    var: usize,
    sign: f64,
    rhs: f64,
}

#[derive(Clone, Debug)]
struct Factor {
    n: usize,
    nv: usize,
    nh: usize,
    a: DMatrix<f64>,
    bt: DMatrix<f64>,
    d: DVector<f64>,
    p: Vec<DMatrix<f64>>,
    k: Vec<DMatrix<f64>>,
    qux: Vec<DMatrix<f64>>,
    lquu: Vec<DMatrix<f64>>,
    // linear terms: hx (n x (N+1)), hv (nv x N)
    hx: DMatrix<f64>,
    hv: DMatrix<f64>,
    pvec: DMatrix<f64>,
    kff: DMatrix<f64>,
    s: DVector<f64>,
    xk: DVector<f64>,
    xn: DVector<f64>,
    vk: DVector<f64>,
}

impl Factor {
    /// Affine pass: fills `y = [x_1..x_N, v_0..v_{N-1}]` for linear terms `hx, hv`, start `x0`
    /// (zero if `None`) and the affine dynamics term if `with_d`.
    fn affine(&mut self, x0: Option<&DVector<f64>>, with_d: bool, y: &mut [f64]) {
        let (n, nv, nh) = (self.n, self.nv, self.nh);
        self.pvec.column_mut(nh).copy_from(&self.hx.column(nh));
        for k in (0..nh).rev() {
            self.s.copy_from(&self.pvec.column(k + 1));
            if with_d {
                self.s.gemv(1.0, &self.p[k + 1], &self.d, 1.0);
            }
            let mut kff = self.kff.column_mut(k);
            kff.copy_from(&self.hv.column(k));
            kff.gemv_tr(1.0, &self.bt, &self.s, 1.0);
            cholesky_solve_vec(&self.lquu[k], kff.as_view_mut());
            kff.neg_mut();
            let mut pk = self.pvec.column_mut(k);
            pk.copy_from(&self.hx.column(k));
            pk.gemv_tr(1.0, &self.a, &self.s, 1.0);
            pk.gemv_tr(1.0, &self.qux[k], &self.kff.column(k), 1.0);
        }
        match x0 {
            Some(x) => self.xk.copy_from(x),
            None => self.xk.fill(0.0),
        }
        for k in 0..nh {
            self.vk.copy_from(&self.kff.column(k));
            self.vk.gemv(1.0, &self.k[k], &self.xk, 1.0);
            if with_d {
                self.xn.copy_from(&self.d);
            } else {
                self.xn.fill(0.0);
            }
            self.xn.gemv(1.0, &self.a, &self.xk, 1.0);
            self.xn.gemv(1.0, &self.bt, &self.vk, 1.0);
            y[nh * n + k * nv..nh * n + (k + 1) * nv].copy_from_slice(self.vk.as_slice());
            y[k * n..(k + 1) * n].copy_from_slice(self.xn.as_slice());
            self.xk.copy_from(&self.xn);
        }
    }
}

struct BoundProblem<'a> {
    f: &'a mut Factor,
    bounds: &'a [Bound],
}

impl DualProblem for BoundProblem<'_> {
    fn num_constraints(&self) -> usize {
        self.bounds.len()
    }
    fn is_equality(&self, _i: usize) -> bool {
        false
    }
    fn row_dot(&self, i: usize, v: &[f64]) -> f64 {
        self.bounds[i].sign * v[self.bounds[i].var]
    }
    fn rhs(&self, i: usize) -> f64 {
        self.bounds[i].rhs
    }
    fn z_row(&mut self, i: usize, out: &mut [f64]) {
        // Z r: minimiser of 1/2 y'Hy - r'y with homogeneous dynamics; r = sign e_var.
        let b = self.bounds[i];
        self.f.hx.fill(0.0);
        self.f.hv.fill(0.0);
        let (n, nh) = (self.f.n, self.f.nh);
        if b.var < nh * n {
            let k = b.var / n + 1;
            self.f.hx[(b.var % n, k)] = -b.sign;
        } else {
            let j = b.var - nh * n;
            self.f.hv[(j % self.f.nv, j / self.f.nv)] = -b.sign;
        }
        self.f.affine(None, false, out);
    }
}

/// The Riccati + dual active-set QP backend.
#[derive(Clone, Debug)]
pub struct RiccatiQp {
    f: Factor,
    m: usize,
    p: usize,
    consensus: Consensus,
    // LCS-dependent C3+ products (unscaled by g): E'GE, Ft'GFt, Ft'GE, and Ft = [F, H].
    ft: DMatrix<f64>,
    ge_e: DMatrix<f64>,
    ete: DMatrix<f64>,
    ftf: DMatrix<f64>,
    fte: DMatrix<f64>,
    cres: DVector<f64>,
    hxx: DMatrix<f64>,
    hvv: DMatrix<f64>,
    hvx: DMatrix<f64>,
    pb: DMatrix<f64>,
    pa: DMatrix<f64>,
    quu: DMatrix<f64>,
    bounds: Vec<Bound>,
    hx0: DMatrix<f64>,
    hv0: DMatrix<f64>,
    y: Vec<f64>,
    das: DualActiveSet,
    /// Iterations of the active-set method in the last solve.
    pub active_set_iterations: usize,
    /// Active bounds in the last solve.
    pub active_bounds: usize,
}

impl RiccatiQp {
    /// Workspace for an LCS of dimensions (n, m, p) and the weights' horizon and bounds.
    pub fn new(n: usize, m: usize, p: usize, w: &QpWeights) -> RiccatiQp {
        let nh = w.horizon;
        let nv = m + p;
        let mut bounds = Vec::new();
        for k in 0..nh {
            for i in 0..p {
                let var = nh * n + k * nv + m + i;
                bounds.push(Bound { var, sign: 1.0, rhs: w.u_min[i] });
                bounds.push(Bound { var, sign: -1.0, rhs: -w.u_max[i] });
            }
        }
        for k in 1..nh {
            for sb in &w.state_bounds {
                let var = (k - 1) * n + sb.index;
                bounds.push(Bound { var, sign: 1.0, rhs: sb.lo });
                bounds.push(Bound { var, sign: -1.0, rhs: -sb.hi });
            }
        }
        let dim = nh * (n + nv);
        let nb = bounds.len();
        let f = Factor {
            n,
            nv,
            nh,
            a: DMatrix::zeros(n, n),
            bt: DMatrix::zeros(n, nv),
            d: DVector::zeros(n),
            p: vec![DMatrix::zeros(n, n); nh + 1],
            k: vec![DMatrix::zeros(nv, n); nh],
            qux: vec![DMatrix::zeros(nv, n); nh],
            lquu: vec![DMatrix::zeros(nv, nv); nh],
            hx: DMatrix::zeros(n, nh + 1),
            hv: DMatrix::zeros(nv, nh),
            pvec: DMatrix::zeros(n, nh + 1),
            kff: DMatrix::zeros(nv, nh),
            s: DVector::zeros(n),
            xk: DVector::zeros(n),
            xn: DVector::zeros(n),
            vk: DVector::zeros(nv),
        };
        RiccatiQp {
            f,
            m,
            p,
            consensus: w.consensus,
            ft: DMatrix::zeros(m, nv),
            ge_e: DMatrix::zeros(m, n),
            ete: DMatrix::zeros(n, n),
            ftf: DMatrix::zeros(nv, nv),
            fte: DMatrix::zeros(nv, n),
            cres: DVector::zeros(m),
            hxx: DMatrix::zeros(n, n),
            hvv: DMatrix::zeros(nv, nv),
            hvx: DMatrix::zeros(nv, n),
            pb: DMatrix::zeros(n, nv),
            pa: DMatrix::zeros(n, n),
            quu: DMatrix::zeros(nv, nv),
            bounds,
            hx0: DMatrix::zeros(n, nh + 1),
            hv0: DMatrix::zeros(nv, nh),
            y: vec![0.0; dim],
            das: DualActiveSet::new(dim, nb, nb / 2 + 1),
            active_set_iterations: 0,
            active_bounds: 0,
        }
    }

    /// Loads the LCS (once per C3 call): copies A, [D, B], d and forms the C3+ products.
    pub fn set_lcs(&mut self, lcs: &Lcs, w: &QpWeights) {
        let (m, p) = (self.m, self.p);
        self.f.a.copy_from(&lcs.a);
        self.f.bt.columns_mut(0, m).copy_from(&lcs.d);
        self.f.bt.columns_mut(m, p).copy_from(&lcs.b);
        self.f.d.copy_from(&lcs.d_aff);
        if self.consensus == Consensus::C3Plus {
            self.ft.columns_mut(0, m).copy_from(&lcs.f);
            self.ft.columns_mut(m, p).copy_from(&lcs.h);
            // ge_e = diag(g_eta) E ; ete = E' ge_e ; fte = Ft' ge_e ; ftf = Ft' diag(g_eta) Ft.
            self.ge_e.copy_from(&lcs.e);
            for i in 0..m {
                self.ge_e.row_mut(i).scale_mut(w.g_eta[i]);
            }
            gemm_tn(&mut self.ete, 1.0, &lcs.e, &self.ge_e, 0.0);
            gemm_tn(&mut self.fte, 1.0, &self.ft, &self.ge_e, 0.0);
            // ftf via a scaled copy of Ft in ge_e-sized buffer: reuse quu-free path.
            self.ftf.fill(0.0);
            for i in 0..m {
                let gi = w.g_eta[i];
                for a in 0..(m + p) {
                    let fa = self.ft[(i, a)] * gi;
                    if fa == 0.0 {
                        continue;
                    }
                    for b in 0..(m + p) {
                        self.ftf[(a, b)] += fa * self.ft[(i, b)];
                    }
                }
            }
        }
    }

    fn stage_hessian(&mut self, w: &QpWeights, g: f64, disc: f64) {
        let (n, m, p) = (self.f.n, self.m, self.p);
        self.hxx.fill(0.0);
        self.hvv.fill(0.0);
        self.hvx.fill(0.0);
        for i in 0..n {
            self.hxx[(i, i)] = 2.0 * disc * w.q[i];
        }
        for i in 0..m {
            self.hvv[(i, i)] = 2.0 * g * w.g_lambda[i];
        }
        for i in 0..p {
            self.hvv[(m + i, m + i)] = 2.0 * disc * w.r[i];
        }
        match self.consensus {
            Consensus::Full => {
                for i in 0..n {
                    self.hxx[(i, i)] += 2.0 * g * w.g_x[i];
                }
                for i in 0..p {
                    self.hvv[(m + i, m + i)] += 2.0 * g * w.g_u[i];
                }
            }
            Consensus::C3Plus => {
                let s = 2.0 * g;
                self.hxx.zip_apply(&self.ete, |a, b| *a += s * b);
                self.hvv.zip_apply(&self.ftf, |a, b| *a += s * b);
                self.hvx.zip_apply(&self.fte, |a, b| *a += s * b);
            }
        }
    }

    /// Solves the QP (after [`Self::set_lcs`] with the same LCS).
    pub fn solve(&mut self, w: &QpWeights, inp: &QpInput, sol: &mut QpSolution) -> QpStatus {
        let (n, m, p, nh) = (self.f.n, self.m, self.p, self.f.nh);
        let g = inp.g_scale;
        // Backward factorisation.
        let mut disc_n = 1.0;
        for _ in 0..nh {
            disc_n *= w.gamma;
        }
        self.f.p[nh].fill(0.0);
        for i in 0..n {
            self.f.p[nh][(i, i)] = 2.0 * disc_n * w.q[i];
        }
        for k in (0..nh).rev() {
            let disc = w.gamma.powi(k as i32);
            self.stage_hessian(w, g, disc);
            let (head, tail) = self.f.p.split_at_mut(k + 1);
            let pn = &tail[0];
            gemm_nn(&mut self.pb, 1.0, pn, &self.f.bt, 0.0);
            gemm_nn(&mut self.pa, 1.0, pn, &self.f.a, 0.0);
            self.quu.copy_from(&self.hvv);
            gemm_tn(&mut self.quu, 1.0, &self.f.bt, &self.pb, 1.0);
            symmetrize(&mut self.quu);
            let qux = &mut self.f.qux[k];
            qux.copy_from(&self.hvx);
            gemm_tn(qux, 1.0, &self.f.bt, &self.pa, 1.0);
            let pk = &mut head[k];
            pk.copy_from(&self.hxx);
            gemm_tn(pk, 1.0, &self.f.a, &self.pa, 1.0);
            let l = &mut self.f.lquu[k];
            l.copy_from(&self.quu);
            if !cholesky_in_place(l) {
                return QpStatus::NumericalError;
            }
            let kk = &mut self.f.k[k];
            kk.copy_from(qux);
            cholesky_solve_mat(l, kk);
            kk.neg_mut();
            gemm_tn(pk, 1.0, qux, kk, 1.0);
            symmetrize(pk);
        }
        // Linear terms.
        let mut disc = 1.0;
        for k in 0..=nh {
            for i in 0..n {
                let mut h = -2.0 * disc * w.q[i] * inp.x_des[i];
                if k < nh && self.consensus == Consensus::Full {
                    h -= 2.0 * g * w.g_x[i] * inp.t_x[(i, k)];
                }
                self.hx0[(i, k)] = h;
            }
            if k < nh {
                for i in 0..m {
                    self.hv0[(i, k)] = -2.0 * g * w.g_lambda[i] * inp.t_lambda[(i, k)];
                }
                for i in 0..p {
                    let mut h = -2.0 * disc * w.r[i] * inp.u_bar[(i, k)];
                    if self.consensus == Consensus::Full {
                        h -= 2.0 * g * w.g_u[i] * inp.t_u[(i, k)];
                    }
                    self.hv0[(m + i, k)] = h;
                }
                if self.consensus == Consensus::C3Plus {
                    // + 2 g [E; Ft]' G (c - t_eta)
                    for i in 0..m {
                        self.cres[i] = 2.0 * g * w.g_eta[i] * (inp.lcs.c[i] - inp.t_eta[(i, k)]);
                    }
                    self.hx0.column_mut(k).gemv_tr(1.0, &inp.lcs.e, &self.cres, 1.0);
                    self.hv0.column_mut(k).gemv_tr(1.0, &self.ft, &self.cres, 1.0);
                }
            }
            disc *= w.gamma;
        }
        self.f.hx.copy_from(&self.hx0);
        self.f.hv.copy_from(&self.hv0);
        self.f.affine(Some(inp.x0), true, &mut self.y);
        if !self.y.iter().all(|v| v.is_finite()) {
            return QpStatus::NumericalError;
        }
        let mut prob = BoundProblem { f: &mut self.f, bounds: &self.bounds };
        let max_iter = 20 * (self.bounds.len() + 1);
        let status = self.das.solve(&mut prob, &mut self.y, max_iter);
        self.active_set_iterations = self.das.iterations;
        self.active_bounds = self.das.active().len();
        let st = match status {
            DualStatus::Solved => QpStatus::Solved,
            DualStatus::Infeasible => QpStatus::Infeasible,
            DualStatus::MaxIterations => QpStatus::MaxIterations,
        };
        if st != QpStatus::Solved {
            return st;
        }
        // Unpack.
        sol.x.column_mut(0).copy_from(inp.x0);
        let nv = m + p;
        for k in 0..nh {
            for i in 0..n {
                sol.x[(i, k + 1)] = self.y[k * n + i];
            }
            for i in 0..m {
                sol.lambda[(i, k)] = self.y[nh * n + k * nv + i];
            }
            for i in 0..p {
                sol.u[(i, k)] = self.y[nh * n + k * nv + m + i];
            }
        }
        fill_eta(inp.lcs, sol);
        if sol.is_finite() { QpStatus::Solved } else { QpStatus::NumericalError }
    }
}
