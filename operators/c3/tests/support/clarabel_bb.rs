//! Oracles for the MIQP projection that share no code with it: one clarabel QP per node or mode,
//! brute-force enumeration of all `2^m` modes, and a best-first branch and bound over clarabel
//! relaxations (most violated pair first), optionally with a cutoff (then it searches only for a
//! point better than the cutoff, which proves a candidate optimal when none is found).
#![allow(dead_code)]
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use palmflow_c3::lcs::Lcs;

use crate::common::clarabel_qp;

/// Pair state: both sides free (relaxation), `lambda = 0`, `eta = 0`.
pub const FREE: u8 = 0;
pub const LAMBDA_ZERO: u8 = 1;
pub const ETA_ZERO: u8 = 2;

/// One projection problem `min |y - t|^2_W, 0 <= lambda _|_ K y + c >= 0` with the big-M rows and
/// the box, `y = [x (n); lambda (m); u (p)]`.
#[derive(Clone, Debug)]
pub struct Instance {
    pub n: usize,
    pub m: usize,
    pub p: usize,
    pub k: DMatrix<f64>,
    pub c: DVector<f64>,
    pub w: Vec<f64>,
    pub t: Vec<f64>,
    pub big_m: f64,
    pub box_bound: f64,
}

impl Instance {
    pub fn from_lcs(lcs: &Lcs, w: &[f64], t: &[f64], big_m: f64, box_bound: f64) -> Instance {
        let (n, m, p) = (lcs.n(), lcs.m(), lcs.p());
        let mut k = DMatrix::zeros(m, n + m + p);
        k.columns_mut(0, n).copy_from(&lcs.e);
        k.columns_mut(n, m).copy_from(&lcs.f);
        k.columns_mut(n + m, p).copy_from(&lcs.h);
        Instance { n, m, p, k, c: lcs.c.clone(), w: w.to_vec(), t: t.to_vec(), big_m, box_bound }
    }

    pub fn nz(&self) -> usize {
        self.n + self.m + self.p
    }

    /// The same problem keeping complementarity on `pairs` only: the other pairs' lambdas become
    /// plain variables (appended to x). Variables are reordered, nothing else changes.
    pub fn reduced(&self, pairs: &[usize]) -> Instance {
        let (n, m) = (self.n, self.m);
        let mut perm: Vec<usize> = (0..n).collect();
        perm.extend((0..m).filter(|j| !pairs.contains(j)).map(|j| n + j));
        perm.extend(pairs.iter().map(|j| n + j));
        perm.extend(n + m..self.nz());
        let k = DMatrix::from_fn(pairs.len(), self.nz(), |r, col| self.k[(pairs[r], perm[col])]);
        Instance {
            n: n + m - pairs.len(),
            m: pairs.len(),
            p: self.p,
            k,
            c: DVector::from_iterator(pairs.len(), pairs.iter().map(|&j| self.c[j])),
            w: perm.iter().map(|&i| self.w[i]).collect(),
            t: perm.iter().map(|&i| self.t[i]).collect(),
            big_m: self.big_m,
            box_bound: self.box_bound,
        }
    }

    /// The instance's LCS (only E, F, H, c are meaningful).
    pub fn lcs(&self) -> Lcs {
        let (n, m, p) = (self.n, self.m, self.p);
        let mut l = Lcs::zeros(n, m, p, 0.1);
        l.e = self.k.columns(0, n).into_owned();
        l.f = self.k.columns(n, m).into_owned();
        l.h = self.k.columns(n + m, p).into_owned();
        l.c = self.c.clone();
        l
    }

    pub fn objective(&self, y: &[f64]) -> f64 {
        y.iter().zip(&self.t).zip(&self.w).map(|((y, t), w)| w * (y - t) * (y - t)).sum()
    }

    pub fn eta(&self, y: &[f64]) -> DVector<f64> {
        &self.k * DVector::from_column_slice(y) + &self.c
    }

    /// Largest violation of complementarity, the big-M rows and the box at `y`.
    pub fn violation(&self, y: &[f64]) -> f64 {
        let eta = self.eta(y);
        let mut v: f64 = 0.0;
        for j in 0..self.m {
            let l = y[self.n + j];
            v = v.max(-l).max(-eta[j]).max(l.min(eta[j])).max(l - self.big_m).max(eta[j] - self.big_m);
        }
        for yi in y {
            v = v.max(yi.abs() - self.box_bound);
        }
        v
    }

    /// The node QP of `state` by clarabel: `(y, objective)`.
    pub fn node_qp(&self, state: &[u8]) -> Option<(DVector<f64>, f64)> {
        let (n, m, nz) = (self.n, self.m, self.nz());
        let pm = DMatrix::from_diagonal(&DVector::from_iterator(nz, self.w.iter().map(|w| 2.0 * w)));
        let q = DVector::from_iterator(nz, self.w.iter().zip(&self.t).map(|(w, t)| -2.0 * w * t));
        let cst: f64 = self.w.iter().zip(&self.t).map(|(w, t)| w * t * t).sum();
        let neq = state.iter().filter(|s| **s != FREE).count();
        let mut aeq = DMatrix::zeros(neq, nz);
        let mut beq = DVector::zeros(neq);
        let nin = 3 * m + 2 * nz;
        let mut ain = DMatrix::zeros(nin, nz);
        let mut bin = DVector::zeros(nin);
        let mut e = 0;
        for j in 0..m {
            let kj = self.k.row(j);
            match state[j] {
                FREE => {
                    ain[(3 * j, n + j)] = -1.0; // lambda >= 0
                    ain.row_mut(3 * j + 1).copy_from(&(-kj)); // eta >= 0
                    bin[3 * j + 1] = self.c[j];
                    ain.row_mut(3 * j + 2).copy_from(&kj); // lambda + eta <= M
                    ain[(3 * j + 2, n + j)] += 1.0;
                    bin[3 * j + 2] = self.big_m - self.c[j];
                }
                LAMBDA_ZERO => {
                    aeq[(e, n + j)] = 1.0;
                    ain.row_mut(3 * j + 1).copy_from(&(-kj));
                    bin[3 * j + 1] = self.c[j];
                    ain.row_mut(3 * j + 2).copy_from(&kj);
                    bin[3 * j + 2] = self.big_m - self.c[j];
                    e += 1;
                }
                _ => {
                    aeq.row_mut(e).copy_from(&kj);
                    beq[e] = -self.c[j];
                    ain[(3 * j, n + j)] = -1.0;
                    ain[(3 * j + 2, n + j)] = 1.0;
                    bin[3 * j + 2] = self.big_m;
                    e += 1;
                }
            }
        }
        for i in 0..nz {
            ain[(3 * m + 2 * i, i)] = 1.0;
            bin[3 * m + 2 * i] = self.box_bound;
            ain[(3 * m + 2 * i + 1, i)] = -1.0;
            bin[3 * m + 2 * i + 1] = self.box_bound;
        }
        clarabel_qp(&pm, &q, &aeq, &beq, &ain, &bin).map(|(y, obj)| (y, obj + cst))
    }

    /// All `2^m` modes, each a clarabel QP: `(best objective, argmin)`.
    pub fn brute_force(&self) -> (f64, DVector<f64>) {
        let m = self.m;
        let mut best = (f64::INFINITY, DVector::zeros(self.nz()));
        let mut state = vec![FREE; m];
        for mode in 0..(1u32 << m) {
            for j in 0..m {
                state[j] = if mode & (1 << j) != 0 { LAMBDA_ZERO } else { ETA_ZERO };
            }
            if let Some((y, obj)) = self.node_qp(&state)
                && obj < best.0
            {
                best = (obj, y);
            }
        }
        best
    }
}

/// Result of [`clarabel_branch_and_bound`].
pub struct BbResult {
    /// Best objective found below the cutoff (infinite if none).
    pub objective: f64,
    pub y: Option<DVector<f64>>,
    pub nodes: usize,
    /// Whether the search finished within the node limit.
    pub complete: bool,
}

/// Best-first branch and bound over clarabel relaxations, branching on the most violated pair
/// (`min(lambda_j, eta_j)`), leaves re-solved with their mode fixed. Only points better than
/// `cutoff - tol (1 + |cutoff|)` are searched for (`cutoff = inf`: plain B&B).
pub fn clarabel_branch_and_bound(inst: &Instance, cutoff: f64, tol: f64, max_nodes: usize) -> BbResult {
    let (n, m) = (inst.n, inst.m);
    let mut best = BbResult { objective: f64::INFINITY, y: None, nodes: 0, complete: true };
    let bar = |best: f64| best.min(cutoff) - tol * (1.0 + best.min(cutoff).abs());
    let mut open: Vec<(f64, Vec<u8>)> = vec![(f64::NEG_INFINITY, vec![FREE; m])];
    while !open.is_empty() {
        let (i, _) = open.iter().enumerate().min_by(|a, b| a.1.0.partial_cmp(&b.1.0).unwrap()).unwrap();
        let (bound, state) = open.swap_remove(i);
        if bound >= bar(best.objective) {
            continue;
        }
        if best.nodes >= max_nodes {
            best.complete = false;
            break;
        }
        best.nodes += 1;
        let Some((y, obj)) = inst.node_qp(&state) else { continue };
        if obj >= bar(best.objective) {
            continue;
        }
        let eta = inst.eta(y.as_slice());
        let mut jb = usize::MAX;
        let mut viol = 1e-7;
        for j in 0..m {
            let v = y[n + j].min(eta[j]);
            if state[j] == FREE && v > viol {
                viol = v;
                jb = j;
            }
        }
        if jb == usize::MAX {
            // Complementary up to the solver's accuracy: fix the mode and re-solve.
            let mut leaf = state.clone();
            for j in 0..m {
                if leaf[j] == FREE {
                    leaf[j] = if y[n + j] <= eta[j] { LAMBDA_ZERO } else { ETA_ZERO };
                }
            }
            if let Some((yl, ol)) = inst.node_qp(&leaf)
                && ol < best.objective
            {
                best.objective = ol;
                best.y = Some(yl);
            }
            continue;
        }
        for side in [LAMBDA_ZERO, ETA_ZERO] {
            let mut child = state.clone();
            child[jb] = side;
            open.push((obj, child));
        }
    }
    best
}
