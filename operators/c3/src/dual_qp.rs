//! Exact dual active-set method (Goldfarb-Idnani, range-space form) for strictly convex QPs
//!
//! ```text
//! min 1/2 y' H y + h' y   s.t.  C y = b0 (implicit),  a_i' y  = b_i (i equality),
//!                                                     a_i' y >= b_i (i inequality)
//! ```
//! The problem supplies `Z`, the inverse of `H` on the null space of the implicit equalities
//! (`Z r = argmin 1/2 y'Hy - r'y s.t. C y = 0`), and the start point `y` = the minimiser without
//! the `a_i` constraints. With active set `W` and multipliers `u_W >= 0` the iterate is
//! `y = y_0 + Z A_W' u_W`; a violated constraint `p` is added by moving along
//! `z = Z a_p - Z A_W' S^-1 A_W Z a_p`, `S = A_W Z A_W'` (dense, Cholesky-updated), dropping
//! blocking constraints on the way (partial steps). Finite termination with the exact solution,
//! or `Infeasible` when a violated constraint cannot be added. No allocation after `new`.

use nalgebra::DMatrix;

/// The problem interface of [`DualActiveSet::solve`].
pub trait DualProblem {
    /// Number of `a_i` constraints.
    fn num_constraints(&self) -> usize;
    /// Whether constraint `i` is an equality.
    fn is_equality(&self, i: usize) -> bool;
    /// `a_i' v`.
    fn row_dot(&self, i: usize, v: &[f64]) -> f64;
    /// `b_i`.
    fn rhs(&self, i: usize) -> f64;
    /// `out = Z a_i`.
    fn z_row(&mut self, i: usize, out: &mut [f64]);
}

/// Outcome of a dual active-set solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DualStatus {
    Solved,
    Infeasible,
    MaxIterations,
}

/// Workspace of the dual active-set method.
#[derive(Clone, Debug)]
pub struct DualActiveSet {
    dim: usize,
    cap: usize,
    active: Vec<usize>,
    mult: Vec<f64>,
    cols: DMatrix<f64>,
    l: DMatrix<f64>,
    zeta: Vec<f64>,
    z: Vec<f64>,
    r: Vec<f64>,
    tmp: Vec<f64>,
    is_active: Vec<bool>,
    /// Feasibility tolerance on `a_i' y - b_i`.
    pub tol_feas: f64,
    /// Iterations of the last solve.
    pub iterations: usize,
}

impl DualActiveSet {
    /// `dim` variables, at most `num_constraints` constraints, at most `active_cap` active at once.
    pub fn new(dim: usize, num_constraints: usize, active_cap: usize) -> DualActiveSet {
        let cap = active_cap.min(dim).max(1);
        DualActiveSet {
            dim,
            cap,
            active: Vec::with_capacity(cap),
            mult: Vec::with_capacity(cap),
            cols: DMatrix::zeros(dim, cap),
            l: DMatrix::zeros(cap, cap),
            zeta: vec![0.0; dim],
            z: vec![0.0; dim],
            r: vec![0.0; cap],
            tmp: vec![0.0; cap],
            is_active: vec![false; num_constraints],
            tol_feas: 1e-9,
            iterations: 0,
        }
    }

    /// Active constraint ids of the last solve.
    pub fn active(&self) -> &[usize] {
        &self.active
    }

    /// Multipliers aligned with [`Self::active`].
    pub fn multipliers(&self) -> &[f64] {
        &self.mult
    }

    fn solve_s(&mut self, rhs_len: usize) {
        // Solve L L' r = r (in place) for the leading rhs_len block.
        let k = rhs_len;
        for i in 0..k {
            let mut s = self.r[i];
            for j in 0..i {
                s -= self.l[(i, j)] * self.r[j];
            }
            self.r[i] = s / self.l[(i, i)];
        }
        for i in (0..k).rev() {
            let mut s = self.r[i];
            for j in (i + 1)..k {
                s -= self.l[(j, i)] * self.r[j];
            }
            self.r[i] = s / self.l[(i, i)];
        }
    }

    fn refactor<P: DualProblem>(&mut self, prob: &P) -> bool {
        let k = self.active.len();
        for i in 0..k {
            for j in 0..=i {
                let col = self.cols.column(j);
                let mut s = prob.row_dot(self.active[i], col.as_slice());
                for t in 0..j {
                    s -= self.l[(i, t)] * self.l[(j, t)];
                }
                if i == j {
                    if s <= 0.0 {
                        return false;
                    }
                    self.l[(i, i)] = s.sqrt();
                } else {
                    self.l[(i, j)] = s / self.l[(j, j)];
                }
            }
        }
        true
    }

    fn drop_active<P: DualProblem>(&mut self, pos: usize, prob: &P) -> bool {
        let id = self.active.remove(pos);
        self.mult.remove(pos);
        self.is_active[id] = false;
        let k = self.active.len();
        for j in pos..k {
            for i in 0..self.dim {
                self.cols[(i, j)] = self.cols[(i, j + 1)];
            }
        }
        self.refactor(prob)
    }

    /// Computes `zeta = Z a_p`, `r = S^-1 A_W zeta`, `z = zeta - cols r`; returns `a_p' z`.
    fn directions<P: DualProblem>(&mut self, prob: &mut P, p: usize, recompute_zeta: bool) -> f64 {
        if recompute_zeta {
            prob.z_row(p, &mut self.zeta);
        }
        let k = self.active.len();
        for j in 0..k {
            self.r[j] = prob.row_dot(self.active[j], &self.zeta);
            self.tmp[j] = self.r[j];
        }
        self.solve_s(k);
        self.z.copy_from_slice(&self.zeta);
        for j in 0..k {
            let rj = self.r[j];
            if rj != 0.0 {
                for i in 0..self.dim {
                    self.z[i] -= rj * self.cols[(i, j)];
                }
            }
        }
        prob.row_dot(p, &self.z)
    }

    fn add_active(&mut self, p: usize, mult: f64, apz: f64) -> bool {
        let k = self.active.len();
        if k >= self.cap {
            return false;
        }
        // New row of L: l = L^-1 s with s = A_W zeta (kept in tmp), diagonal sqrt(apz).
        for i in 0..k {
            let mut s = self.tmp[i];
            for j in 0..i {
                s -= self.l[(i, j)] * self.l[(k, j)];
            }
            self.l[(k, i)] = s / self.l[(i, i)];
        }
        self.l[(k, k)] = apz.sqrt();
        for i in 0..self.dim {
            self.cols[(i, k)] = self.zeta[i];
        }
        self.active.push(p);
        self.mult.push(mult);
        self.is_active[p] = true;
        true
    }

    /// Solves the QP; `y` holds the minimiser without the `a_i` constraints on entry and the
    /// solution on exit.
    pub fn solve<P: DualProblem>(&mut self, prob: &mut P, y: &mut [f64], max_iter: usize) -> DualStatus {
        debug_assert_eq!(y.len(), self.dim);
        for &a in &self.active {
            self.is_active[a] = false;
        }
        self.active.clear();
        self.mult.clear();
        self.iterations = 0;
        let nc = prob.num_constraints();
        debug_assert!(nc <= self.is_active.len());
        let dep_tol = 1e-12;
        // Equalities first (full steps; multipliers free).
        for p in 0..nc {
            if !prob.is_equality(p) {
                continue;
            }
            self.iterations += 1;
            let apz = self.directions(prob, p, true);
            let s = prob.row_dot(p, y) - prob.rhs(p);
            if apz <= dep_tol {
                if s.abs() > self.tol_feas {
                    return DualStatus::Infeasible;
                }
                continue;
            }
            let t = -s / apz;
            for i in 0..self.dim {
                y[i] += t * self.z[i];
            }
            for j in 0..self.active.len() {
                self.mult[j] -= t * self.r[j];
            }
            if !self.add_active(p, t, apz) {
                return DualStatus::Infeasible;
            }
        }
        loop {
            if self.iterations >= max_iter {
                return DualStatus::MaxIterations;
            }
            // Most violated inequality.
            let mut p = usize::MAX;
            let mut smin = -self.tol_feas;
            for i in 0..nc {
                if self.is_active[i] || prob.is_equality(i) {
                    continue;
                }
                let s = prob.row_dot(i, y) - prob.rhs(i);
                if s < smin {
                    smin = s;
                    p = i;
                }
            }
            if p == usize::MAX {
                return DualStatus::Solved;
            }
            let mut up = 0.0;
            let mut recompute = true;
            loop {
                self.iterations += 1;
                if self.iterations > max_iter {
                    return DualStatus::MaxIterations;
                }
                let apz = self.directions(prob, p, recompute);
                recompute = false;
                // Partial (dual) step limit over active inequalities.
                let mut t1 = f64::INFINITY;
                let mut jmin = usize::MAX;
                for j in 0..self.active.len() {
                    if prob.is_equality(self.active[j]) {
                        continue;
                    }
                    if self.r[j] > 1e-14 {
                        let t = self.mult[j] / self.r[j];
                        if t < t1 {
                            t1 = t;
                            jmin = j;
                        }
                    }
                }
                let s = prob.row_dot(p, y) - prob.rhs(p);
                let zz: f64 = self.z.iter().map(|v| v * v).sum::<f64>();
                let dependent = apz <= dep_tol * (1.0 + zz.sqrt());
                if dependent {
                    if jmin == usize::MAX {
                        return DualStatus::Infeasible;
                    }
                    let t = t1;
                    for j in 0..self.active.len() {
                        self.mult[j] -= t * self.r[j];
                    }
                    up += t;
                    if !self.drop_active(jmin, prob) {
                        return DualStatus::Infeasible;
                    }
                    continue;
                }
                let t2 = (-s / apz).max(0.0);
                let t = t1.min(t2);
                for i in 0..self.dim {
                    y[i] += t * self.z[i];
                }
                for j in 0..self.active.len() {
                    self.mult[j] -= t * self.r[j];
                }
                up += t;
                if t2 <= t1 {
                    if !self.add_active(p, up, apz) {
                        return DualStatus::Infeasible;
                    }
                    break;
                }
                if !self.drop_active(jmin, prob) {
                    return DualStatus::Infeasible;
                }
            }
        }
    }
}
