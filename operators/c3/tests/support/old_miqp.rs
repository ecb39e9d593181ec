//! The previous MIQP projection (depth-first branch and bound whose node relaxations are cold
//! solves of the crate's generic dual active-set QP, `dual_qp.rs`), kept as a reference for the
//! new one: same problem, same answers, a different node solver.
#![allow(dead_code)]
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};

use palmflow_c3::dual_qp::{DualActiveSet, DualProblem, DualStatus};
use palmflow_c3::lcs::Lcs;
use palmflow_c3::projection::MiqpStatus;

/// Pair state in a branch-and-bound node.
const FREE: u8 = 0;
/// `b_j = 1`: `lambda_j = 0`, `0 <= eta_j <= M`.
const LAMBDA_ZERO: u8 = 1;
/// `b_j = 0`: `eta_j = 0`, `0 <= lambda_j <= M`.
const ETA_ZERO: u8 = 2;

/// The node QP seen by the dual active-set method. Variables `delta = [x (n); lambda (m); u (p)]`.
/// Constraint ids: `3 j` (lambda_j >= 0 or == 0), `3 j + 1` (eta_j >= 0 or == 0),
/// `3 j + 2` (upper: lambda_j + eta_j <= M, or the one that is not fixed <= M), then the box
/// `2 i` (`delta_i >= -box`), `2 i + 1` (`-delta_i >= -box`) from `3 m`.
struct NodeQp<'a> {
    k: &'a DMatrix<f64>, // m x nz, [E F H]
    c: &'a DVector<f64>,
    winv: &'a [f64], // 1 / (2 W_ii)
    n: usize,
    m: usize,
    big_m: f64,
    box_bound: f64,
    state: &'a [u8],
}

impl NodeQp<'_> {
    #[inline]
    fn eta_dot(&self, j: usize, v: &[f64]) -> f64 {
        let mut s = 0.0;
        for (i, vi) in v.iter().enumerate() {
            s += self.k[(j, i)] * vi;
        }
        s
    }
}

impl DualProblem for NodeQp<'_> {
    fn num_constraints(&self) -> usize {
        3 * self.m + 2 * self.winv.len()
    }
    fn is_equality(&self, i: usize) -> bool {
        if i < 3 * self.m {
            let (j, r) = (i / 3, i % 3);
            (r == 0 && self.state[j] == LAMBDA_ZERO) || (r == 1 && self.state[j] == ETA_ZERO)
        } else {
            false
        }
    }
    fn row_dot(&self, i: usize, v: &[f64]) -> f64 {
        if i < 3 * self.m {
            let (j, r) = (i / 3, i % 3);
            match r {
                0 => v[self.n + j],
                1 => self.eta_dot(j, v),
                _ => match self.state[j] {
                    FREE => -v[self.n + j] - self.eta_dot(j, v),
                    LAMBDA_ZERO => -self.eta_dot(j, v),
                    _ => -v[self.n + j],
                },
            }
        } else {
            let b = i - 3 * self.m;
            let s = if b.is_multiple_of(2) { 1.0 } else { -1.0 };
            s * v[b / 2]
        }
    }
    fn rhs(&self, i: usize) -> f64 {
        if i < 3 * self.m {
            let (j, r) = (i / 3, i % 3);
            match r {
                0 => 0.0,
                1 => -self.c[j],
                _ => match self.state[j] {
                    FREE | LAMBDA_ZERO => self.c[j] - self.big_m,
                    _ => -self.big_m,
                },
            }
        } else {
            -self.box_bound
        }
    }
    fn z_row(&mut self, i: usize, out: &mut [f64]) {
        out.fill(0.0);
        if i < 3 * self.m {
            let (j, r) = (i / 3, i % 3);
            let lam = self.n + j;
            match r {
                0 => out[lam] = self.winv[lam],
                1 => {
                    for (t, o) in out.iter_mut().enumerate() {
                        *o = self.k[(j, t)] * self.winv[t];
                    }
                }
                _ => {
                    if self.state[j] != ETA_ZERO {
                        for (t, o) in out.iter_mut().enumerate() {
                            *o = -self.k[(j, t)] * self.winv[t];
                        }
                    }
                    if self.state[j] != LAMBDA_ZERO {
                        out[lam] -= self.winv[lam];
                    }
                }
            }
        } else {
            let b = i - 3 * self.m;
            let s = if b.is_multiple_of(2) { 1.0 } else { -1.0 };
            out[b / 2] = s * self.winv[b / 2];
        }
    }
}

/// Workspace of the exact MIQP projection for an LCS of dimensions (n, m, p).
#[derive(Clone, Debug)]
pub struct DasMiqp {
    n: usize,
    m: usize,
    nz: usize,
    kmat: DMatrix<f64>,
    c: DVector<f64>,
    w: Vec<f64>,
    winv: Vec<f64>,
    target: Vec<f64>,
    y: Vec<f64>,
    best: Vec<f64>,
    best_state: Vec<u8>,
    node_state: Vec<u8>,
    stack: Vec<u8>,
    stack_bound: Vec<f64>,
    das: DualActiveSet,
    /// Big-M constant.
    pub big_m: f64,
    /// Box on every variable.
    pub box_bound: f64,
    /// Node limit.
    pub max_nodes: usize,
    /// Nodes of the last projection.
    pub nodes: usize,
}

impl DasMiqp {
    pub fn new(n: usize, m: usize, p: usize, big_m: f64, box_bound: f64, max_nodes: usize) -> DasMiqp {
        let nz = n + m + p;
        let ncons = 3 * m + 2 * nz;
        DasMiqp {
            n,
            m,
            nz,
            kmat: DMatrix::zeros(m, nz),
            c: DVector::zeros(m),
            w: vec![0.0; nz],
            winv: vec![0.0; nz],
            target: vec![0.0; nz],
            y: vec![0.0; nz],
            best: vec![0.0; nz],
            best_state: vec![0; m],
            node_state: vec![0; m],
            stack: Vec::with_capacity((2 * m + 2) * m),
            stack_bound: Vec::with_capacity(2 * m + 2),
            das: DualActiveSet::new(nz, ncons, nz),
            big_m,
            box_bound,
            max_nodes,
            nodes: 0,
        }
    }

    /// Loads the LCS complementarity rows `[E F H]`, `c` (once per C3 call).
    pub fn set_lcs(&mut self, lcs: &Lcs) {
        let (n, m) = (self.n, self.m);
        let p = self.nz - n - m;
        self.kmat.columns_mut(0, n).copy_from(&lcs.e);
        self.kmat.columns_mut(n, m).copy_from(&lcs.f);
        self.kmat.columns_mut(n + m, p).copy_from(&lcs.h);
        self.c.copy_from(&lcs.c);
    }

    /// Sets the diagonal weights `W` (nz, all > 0).
    pub fn set_weights(&mut self, w: &[f64]) {
        self.w.copy_from_slice(w);
        for (wi, v) in self.winv.iter_mut().zip(w) {
            *wi = 0.5 / v;
        }
    }

    fn eta(&self, j: usize, v: &[f64]) -> f64 {
        let mut s = self.c[j];
        for (i, vi) in v.iter().enumerate() {
            s += self.kmat[(j, i)] * vi;
        }
        s
    }

    fn objective(&self, v: &[f64]) -> f64 {
        let mut s = 0.0;
        for i in 0..self.nz {
            let e = v[i] - self.target[i];
            s += self.w[i] * e * e;
        }
        s
    }

    /// Solves the relaxation of the node in `node_state` into `y`; returns the objective.
    fn relax(&mut self) -> Option<f64> {
        self.y.copy_from_slice(&self.target);
        let mut prob = NodeQp {
            k: &self.kmat,
            c: &self.c,
            winv: &self.winv,
            n: self.n,
            m: self.m,
            big_m: self.big_m,
            box_bound: self.box_bound,
            state: &self.node_state,
        };
        let max_iter = 20 * (3 * self.m + 2 * self.nz);
        match self.das.solve(&mut prob, &mut self.y, max_iter) {
            DualStatus::Solved => Some(self.objective(&self.y)),
            _ => None,
        }
    }

    /// Projects `target` (nz) into `out` (nz). `mode` (m, `b_j` as 0/1) receives the optimal mode;
    /// if `seed`, its content on entry seeds the incumbent (warm start). Returns the status and
    /// the objective.
    pub fn project(&mut self, target: &[f64], out: &mut [f64], mode: &mut [u8], seed: bool) -> (MiqpStatus, f64) {
        let m = self.m;
        self.target.copy_from_slice(target);
        let mut incumbent = f64::INFINITY;
        self.nodes = 0;
        let tol = 1e-9;
        // Seed incumbent from the warm-start mode.
        if seed {
            for j in 0..m {
                self.node_state[j] = if mode[j] == 1 { LAMBDA_ZERO } else { ETA_ZERO };
            }
            self.nodes += 1;
            if let Some(obj) = self.relax() {
                incumbent = obj;
                self.best.copy_from_slice(&self.y);
                self.best_state.copy_from_slice(&self.node_state);
            }
        }
        // Depth-first branch and bound.
        self.stack.clear();
        self.stack_bound.clear();
        self.stack.extend(std::iter::repeat_n(FREE, m));
        self.stack_bound.push(0.0);
        let mut status = MiqpStatus::Optimal;
        while let Some(bound) = self.stack_bound.pop() {
            let base = self.stack.len() - m;
            self.node_state.copy_from_slice(&self.stack[base..]);
            self.stack.truncate(base);
            if bound >= incumbent - tol * (1.0 + incumbent.abs()) {
                continue;
            }
            if self.nodes >= self.max_nodes {
                status = MiqpStatus::NodeLimit;
                break;
            }
            self.nodes += 1;
            let obj = match self.relax() {
                Some(o) => o,
                None => continue,
            };
            if obj >= incumbent - tol * (1.0 + incumbent.abs()) {
                continue;
            }
            // Most violated free pair.
            let mut jb = usize::MAX;
            let mut viol = 1e-8;
            let mut lam_b = 0.0;
            let mut eta_b = 0.0;
            for j in 0..m {
                if self.node_state[j] != FREE {
                    continue;
                }
                let lam = self.y[self.n + j];
                let eta = self.eta(j, &self.y);
                let v = lam.min(eta);
                if v > viol {
                    viol = v;
                    jb = j;
                    lam_b = lam;
                    eta_b = eta;
                }
            }
            if jb == usize::MAX {
                incumbent = obj;
                self.best.copy_from_slice(&self.y);
                for j in 0..m {
                    self.best_state[j] = match self.node_state[j] {
                        LAMBDA_ZERO => LAMBDA_ZERO,
                        ETA_ZERO => ETA_ZERO,
                        _ => {
                            if self.y[self.n + j] <= self.eta(j, &self.y) {
                                LAMBDA_ZERO
                            } else {
                                ETA_ZERO
                            }
                        }
                    };
                }
                continue;
            }
            // Push the less promising child first (explored last).
            let (first, second) = if lam_b <= eta_b { (ETA_ZERO, LAMBDA_ZERO) } else { (LAMBDA_ZERO, ETA_ZERO) };
            for child in [first, second] {
                let start = self.stack.len();
                for j in 0..m {
                    self.stack.push(self.node_state[j]);
                }
                self.stack[start + jb] = child;
                self.stack_bound.push(obj);
            }
        }
        if !incumbent.is_finite() {
            return (MiqpStatus::Infeasible, f64::INFINITY);
        }
        out.copy_from_slice(&self.best);
        for j in 0..m {
            mode[j] = if self.best_state[j] == LAMBDA_ZERO { 1 } else { 0 };
        }
        (status, incumbent)
    }
}
