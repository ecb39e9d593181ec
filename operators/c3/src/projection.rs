//! The per-knot projection of C3 onto the complementarity constraints
//! (`c3-dairlib-notes.md` 1.4):
//!
//! ```text
//! delta = argmin |delta - t|^2_W  s.t.  0 <= delta_lambda _|_ E delta_x + F delta_lambda + H delta_u + c >= 0
//! ```
//! - [`c3plus_project`]: C3+ (1.4 c), closed form per pair on `(t_lambda_j, t_eta_j)`.
//! - [`MiqpProjection`]: the paper's big-M MIQP (1.4 a) with binaries `b_j`
//!   (`0 <= lambda_j <= M (1 - b_j)`, `0 <= eta_j <= M b_j`) and a box `|delta_i| <= box`, solved
//!   exactly by depth-first branch and bound over the pairs. Node relaxations (b in [0, 1], i.e.
//!   `lambda_j, eta_j >= 0, lambda_j + eta_j <= M` for free pairs) are exact QPs
//!   (`miqp.rs`: Goldfarb-Idnani in constraint space, warm-started from the parent's optimum).
//!   Each child is bounded before it is solved by one dual step from its parent's optimum: fixing
//!   a side `a' y = b` violated by `s` raises the optimum by at least `s^2 / (2 a' H^-1 a)`
//!   (H = 2 W, the parent's multipliers kept); the branching pair is the
//!   one whose cheaper side raises this bound most, and the cheaper side is explored first. The
//!   caller's previous mode (the seed) is only a last resort at the node limit: on the tray knots
//!   the search needs 2-14 nodes, and starting the root from the seed's active set or diving
//!   along the seed's sides was measured slower (the previous call's modes are another state's).

use crate::lcs::Lcs;
use crate::miqp::{ActiveSetRecord, ETA_ZERO, FREE, LAMBDA_ZERO, NodeQp, NodeStatus, Start};

/// C3+ closed-form projection of one pair onto `{lambda, eta >= 0, lambda eta = 0}` with weights
/// `(w_lambda, w_eta) >= 0`: returns `(lambda, eta)`.
#[inline]
pub fn c3plus_project(t_lambda: f64, t_eta: f64, w_lambda: f64, w_eta: f64) -> (f64, f64) {
    if t_eta * w_eta.sqrt() > t_lambda * w_lambda.sqrt() { (0.0, t_eta.max(0.0)) } else { (t_lambda.max(0.0), 0.0) }
}

/// Status of one MIQP projection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MiqpStatus {
    /// Proven optimal.
    Optimal,
    /// Node limit hit, or a node QP did not converge: the best feasible point found is returned
    /// (feasible, not proven optimal).
    NodeLimit,
    /// No complementarity-feasible point within the box (proven, unless the search was cut short
    /// and the last-resort mode failed too).
    Infeasible,
}

/// No node / no pair.
const NONE: usize = usize::MAX;

/// Workspace of the exact MIQP projection for an LCS of dimensions (n, m, p).
#[derive(Clone, Debug)]
pub struct MiqpProjection {
    n: usize,
    m: usize,
    nz: usize,
    qp: NodeQp,
    best: Vec<f64>,
    best_state: Vec<u8>,
    node_state: Vec<u8>,
    /// DFS stack (at most m + 2 entries): pair states, bounds, parent serials, branched pair,
    /// and for the child explored last a copy of its parent's active set.
    stack_state: Vec<u8>,
    stack_bound: Vec<f64>,
    stack_parent: Vec<usize>,
    stack_pair: Vec<usize>,
    stack_has_record: Vec<bool>,
    records: Vec<ActiveSetRecord>,
    /// Big-M constant.
    pub big_m: f64,
    /// Box on every variable.
    pub box_bound: f64,
    /// Node limit.
    pub max_nodes: usize,
    /// Nodes (node QPs solved) of the last projection.
    pub nodes: usize,
    /// Node-QP iterations (constraint adds and drops) of the last projection.
    pub qp_iterations: usize,
}

impl MiqpProjection {
    pub fn new(n: usize, m: usize, p: usize, big_m: f64, box_bound: f64, max_nodes: usize) -> MiqpProjection {
        let nz = n + m + p;
        let depth = m + 2;
        MiqpProjection {
            n,
            m,
            nz,
            qp: NodeQp::new(n, m, p),
            best: vec![0.0; nz],
            best_state: vec![0; m],
            node_state: vec![0; m],
            stack_state: Vec::with_capacity(depth * m),
            stack_bound: Vec::with_capacity(depth),
            stack_parent: Vec::with_capacity(depth),
            stack_pair: Vec::with_capacity(depth),
            stack_has_record: Vec::with_capacity(depth),
            records: (0..depth).map(|_| ActiveSetRecord::with_capacity(nz)).collect(),
            big_m,
            box_bound,
            max_nodes,
            nodes: 0,
            qp_iterations: 0,
        }
    }

    /// Loads the LCS complementarity rows `[E F H]`, `c` (once per C3 call).
    pub fn set_lcs(&mut self, lcs: &Lcs) {
        let (n, m) = (self.n, self.m);
        debug_assert!(lcs.n() == n && lcs.m() == m && lcs.p() == self.nz - n - m);
        self.qp.set_k(
            |j, i| {
                if i < n {
                    lcs.e[(j, i)]
                } else if i < n + m {
                    lcs.f[(j, i - n)]
                } else {
                    lcs.h[(j, i - n - m)]
                }
            },
            lcs.c.as_slice(),
        );
    }

    /// Sets the diagonal weights `W` (nz, all > 0).
    pub fn set_weights(&mut self, w: &[f64]) {
        debug_assert!(w.len() == self.nz && w.iter().all(|v| *v > 0.0));
        self.qp.set_weights(w);
    }

    /// Pushes `node_state` with pair `pair` (if any) set to `side`.
    fn push_child(&mut self, pair: usize, side: u8, bound: f64, parent: usize, record: bool) {
        let base = self.stack_state.len();
        self.stack_state.extend_from_slice(&self.node_state);
        if pair != NONE {
            self.stack_state[base + pair] = side;
        }
        self.stack_bound.push(bound);
        self.stack_parent.push(parent);
        self.stack_pair.push(pair);
        self.stack_has_record.push(record);
        if record {
            let at = self.stack_bound.len() - 1;
            self.qp.save(&mut self.records[at]);
        }
    }

    fn take_incumbent(&mut self) {
        self.best.copy_from_slice(&self.qp.y);
        for j in 0..self.m {
            self.best_state[j] = match self.node_state[j] {
                FREE => {
                    if self.qp.lambda(j) <= self.qp.eta(j) {
                        LAMBDA_ZERO
                    } else {
                        ETA_ZERO
                    }
                }
                s => s,
            };
        }
    }

    /// Projects `target` (nz) into `out` (nz). `mode` (m, `b_j` as 0/1: 1 = `lambda_j = 0`)
    /// receives the optimal mode; if `seed`, its content on entry is the fallback mode at the node
    /// limit (the answer otherwise does not depend on it). Returns the status and the objective
    /// `|out - target|^2_W`. When the search is cut short without a feasible point, the seed's
    /// mode (or else the last relaxation rounded pair by pair) is solved as a last resort.
    pub fn project(&mut self, target: &[f64], out: &mut [f64], mode: &mut [u8], seed: bool) -> (MiqpStatus, f64) {
        let m = self.m;
        debug_assert!(target.len() == self.nz && out.len() == self.nz && mode.len() == m);
        self.qp.big_m = self.big_m;
        self.qp.box_bound = self.box_bound;
        self.qp.set_target(target);
        let mut incumbent = f64::INFINITY;
        let mut unresolved = false;
        self.nodes = 0;
        self.qp_iterations = 0;
        let tol = 1e-9;
        let prune = |bound: f64, inc: f64| bound >= inc - tol * (1.0 + inc.abs());
        // Depth-first branch and bound; `current` is the serial of the node whose optimum the
        // node QP workspace holds.
        self.stack_state.clear();
        self.stack_bound.clear();
        self.stack_parent.clear();
        self.stack_pair.clear();
        self.stack_has_record.clear();
        self.node_state.fill(FREE);
        self.push_child(NONE, FREE, 0.0, NONE, false);
        let mut current = NONE;
        let mut status = MiqpStatus::Optimal;
        while let Some(bound) = self.stack_bound.pop() {
            let base = self.stack_state.len() - m;
            self.node_state.copy_from_slice(&self.stack_state[base..]);
            self.stack_state.truncate(base);
            let parent = self.stack_parent.pop().unwrap_or(NONE);
            let pair = self.stack_pair.pop().unwrap_or(NONE);
            let has_record = self.stack_has_record.pop().unwrap_or(false);
            if prune(bound, incumbent) {
                continue;
            }
            if self.nodes >= self.max_nodes {
                status = MiqpStatus::NodeLimit;
                break;
            }
            let serial = self.nodes;
            self.nodes += 1;
            let upper_ok = pair == NONE || !self.qp.upper_active(pair);
            let start = if parent != NONE && parent == current && upper_ok {
                Start::Continue
            } else if has_record && self.qp.restore(&self.records[self.stack_bound.len()], &self.node_state) {
                if pair == NONE || !self.qp.upper_active(pair) { Start::Continue } else { Start::Cold }
            } else {
                Start::Cold
            };
            let st = self.qp.solve(&self.node_state, start);
            self.qp_iterations += self.qp.iterations;
            current = NONE;
            match st {
                NodeStatus::Solved => current = serial,
                NodeStatus::Infeasible => continue,
                NodeStatus::Unresolved => {
                    unresolved = true;
                    continue;
                }
            }
            let obj = self.qp.objective();
            if prune(obj, incumbent) {
                continue;
            }
            // Branching pair: the largest one-step dual bound of its cheaper side.
            let mut jb = NONE;
            let mut best_gain = -1.0;
            let (mut gain_l, mut gain_e) = (0.0, 0.0);
            for j in 0..m {
                if self.node_state[j] != FREE {
                    continue;
                }
                let (lam, eta) = (self.qp.lambda(j), self.qp.eta(j));
                if lam.min(eta) <= 1e-8 {
                    continue;
                }
                let gl = lam * lam / (2.0 * self.qp.gram_lambda(j));
                let ge = self.qp.gram_eta(j);
                let ge = if ge > 0.0 { eta * eta / (2.0 * ge) } else { f64::INFINITY };
                let g = gl.min(ge);
                if g > best_gain {
                    best_gain = g;
                    jb = j;
                    gain_l = gl;
                    gain_e = ge;
                }
            }
            if jb == NONE {
                incumbent = obj;
                self.take_incumbent();
                continue;
            }
            // The cheaper side is explored first (it continues from this optimum); the other is
            // pushed first with a saved copy of this optimum's active set.
            let (first, second, b_first, b_second) = if gain_l <= gain_e {
                (ETA_ZERO, LAMBDA_ZERO, obj + gain_e, obj + gain_l)
            } else {
                (LAMBDA_ZERO, ETA_ZERO, obj + gain_l, obj + gain_e)
            };
            self.push_child(jb, first, b_first, serial, true);
            self.push_child(jb, second, b_second, serial, false);
        }
        if !incumbent.is_finite() && (status == MiqpStatus::NodeLimit || unresolved) {
            // Last resort: the seed's mode, or the last relaxation rounded pair by pair.
            for j in 0..m {
                self.node_state[j] = if seed {
                    if mode[j] == 1 { LAMBDA_ZERO } else { ETA_ZERO }
                } else if self.qp.lambda(j) <= self.qp.eta(j) {
                    LAMBDA_ZERO
                } else {
                    ETA_ZERO
                };
            }
            self.nodes += 1;
            let st = self.qp.solve(&self.node_state, Start::Cold);
            self.qp_iterations += self.qp.iterations;
            if st == NodeStatus::Solved {
                incumbent = self.qp.objective();
                self.take_incumbent();
            }
        }
        if !incumbent.is_finite() {
            return (MiqpStatus::Infeasible, f64::INFINITY);
        }
        if unresolved && status == MiqpStatus::Optimal {
            status = MiqpStatus::NodeLimit;
        }
        out.copy_from_slice(&self.best);
        for j in 0..m {
            mode[j] = if self.best_state[j] == LAMBDA_ZERO { 1 } else { 0 };
        }
        (status, incumbent)
    }
}
