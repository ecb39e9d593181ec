//! The node QP of the MIQP projection's branch and bound ([`crate::projection::MiqpProjection`]):
//!
//! ```text
//! min  sum_i w_i (y_i - t_i)^2          y = delta = [x (n); lambda (m); u (p)], nz = n + m + p
//! s.t. per pair j, by its state:
//!        free:        lambda_j >= 0,  eta_j >= 0,  lambda_j + eta_j <= M
//!        lambda zero: lambda_j  = 0,  0 <= eta_j <= M
//!        eta zero:    eta_j     = 0,  0 <= lambda_j <= M
//!      |y_i| <= box                    with eta = K y + c, K = [E F H] (m x nz)
//! ```
//! solved exactly by the dual active-set method of Goldfarb and Idnani, written in the space of
//! the constraints: every constraint row is `alpha e_a + beta K_j` (a unit row, a row of `K`, or
//! both), so the Gram entries `a_r' H^-1 a_s` (H = 2 W) are O(1) look-ups into `K W^-1 / 2` and
//! `K W^-1 K' / 2`, built once per LCS. The active set's `S = A_W H^-1 A_W'` is kept as a Cholesky
//! factor, appended on add and Givens-downdated on drop. A node can start cold (from `y = t`),
//! continue from its parent's optimum (the parent's constraints plus the new equality: the
//! parent's multipliers are dual feasible for the child) or restore a saved parent active set.
//! No allocation after `new`.

/// Pair states of a branch-and-bound node.
pub(crate) const FREE: u8 = 0;
/// `b_j = 1`: `lambda_j = 0`, `0 <= eta_j <= M`.
pub(crate) const LAMBDA_ZERO: u8 = 1;
/// `b_j = 0`: `eta_j = 0`, `0 <= lambda_j <= M`.
pub(crate) const ETA_ZERO: u8 = 2;

const NONE: usize = usize::MAX;

/// Outcome of one node QP.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum NodeStatus {
    Solved,
    Infeasible,
    /// Iteration limit, or an equality found dependent and later violated: not proven.
    Unresolved,
}

/// A constraint row `ucoef e_ua + kcoef K_kj`, `row . y >= rhs` (or `==`).
#[derive(Clone, Copy, Debug)]
struct Row {
    ua: usize,
    ucoef: f64,
    kj: usize,
    kcoef: f64,
    rhs: f64,
}

impl Row {
    fn scaled(self, s: f64) -> Row {
        Row { ucoef: s * self.ucoef, kcoef: s * self.kcoef, rhs: s * self.rhs, ..self }
    }
}

/// A saved active set (ids, orientation signs, multipliers).
#[derive(Clone, Debug)]
pub(crate) struct ActiveSetRecord {
    ids: Vec<usize>,
    sign: Vec<f64>,
    mult: Vec<f64>,
}

impl ActiveSetRecord {
    pub(crate) fn with_capacity(cap: usize) -> ActiveSetRecord {
        ActiveSetRecord { ids: Vec::with_capacity(cap), sign: Vec::with_capacity(cap), mult: Vec::with_capacity(cap) }
    }
}

/// How a node solve starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Start {
    /// From the unconstrained minimiser `y = t`.
    Cold,
    /// From the workspace's current optimum (the parent's).
    Continue,
}

/// Workspace of the node QP. Constraint ids: `j` lambda row, `m + j` eta row, `2 m + j` upper
/// (big-M) row of pair `j`; `3 m + i` `y_i >= -box`, `3 m + nz + i` `-y_i >= -box`.
#[derive(Clone, Debug)]
pub(crate) struct NodeQp {
    n: usize,
    m: usize,
    nz: usize,
    cap: usize,
    /// `K` row-major (m x nz).
    k: Vec<f64>,
    /// `K_ji / (2 w_i)` row-major (m x nz).
    kw: Vec<f64>,
    /// `K W^-1 K' / 2` row-major (m x m).
    kwk: Vec<f64>,
    c: Vec<f64>,
    w: Vec<f64>,
    winv: Vec<f64>,
    pub(crate) big_m: f64,
    pub(crate) box_bound: f64,
    target: Vec<f64>,
    /// `K t`.
    kt: Vec<f64>,
    /// Current primal iterate and `K y` (without `c`).
    pub(crate) y: Vec<f64>,
    ky: Vec<f64>,
    active: Vec<usize>,
    /// The active rows, oriented (cached: fixed while a row is active).
    rows: Vec<Row>,
    sign: Vec<f64>,
    mult: Vec<f64>,
    is_eq: Vec<bool>,
    in_active: Vec<bool>,
    /// Cholesky factor of `S`, row-major cap x cap, lower.
    l: Vec<f64>,
    g: Vec<f64>,
    r: Vec<f64>,
    fwd: Vec<f64>,
    z: Vec<f64>,
    kz: Vec<f64>,
    /// Iterations of the last solve (adds, drops).
    pub(crate) iterations: usize,
    /// Iteration limit per solve.
    pub(crate) max_iterations: usize,
    /// Feasibility tolerance on `row . y - rhs`.
    pub(crate) tol_feas: f64,
}

impl NodeQp {
    pub(crate) fn new(n: usize, m: usize, p: usize) -> NodeQp {
        let nz = n + m + p;
        let cap = nz;
        let ncons = 3 * m + 2 * nz;
        NodeQp {
            n,
            m,
            nz,
            cap,
            k: vec![0.0; m * nz],
            kw: vec![0.0; m * nz],
            kwk: vec![0.0; m * m],
            c: vec![0.0; m],
            w: vec![1.0; nz],
            winv: vec![0.5; nz],
            big_m: 1.0e5,
            box_bound: 100.0,
            target: vec![0.0; nz],
            kt: vec![0.0; m],
            y: vec![0.0; nz],
            ky: vec![0.0; m],
            active: Vec::with_capacity(cap),
            rows: Vec::with_capacity(cap),
            sign: Vec::with_capacity(cap),
            mult: Vec::with_capacity(cap),
            is_eq: Vec::with_capacity(cap),
            in_active: vec![false; ncons],
            l: vec![0.0; cap * cap],
            g: vec![0.0; cap],
            r: vec![0.0; cap],
            fwd: vec![0.0; cap],
            z: vec![0.0; nz],
            kz: vec![0.0; m],
            iterations: 0,
            max_iterations: 20 * (3 * m + 2 * nz),
            tol_feas: 1e-9,
        }
    }

    /// Loads `K` (m x nz, by element) and `c` (m); then rebuilds the Gram blocks.
    pub(crate) fn set_k(&mut self, kij: impl Fn(usize, usize) -> f64, c: &[f64]) {
        for j in 0..self.m {
            for i in 0..self.nz {
                self.k[j * self.nz + i] = kij(j, i);
            }
        }
        self.c.copy_from_slice(c);
        self.gram_blocks();
    }

    /// Sets `W` (nz, all > 0); then rebuilds the Gram blocks.
    pub(crate) fn set_weights(&mut self, w: &[f64]) {
        self.w.copy_from_slice(w);
        for (wi, v) in self.winv.iter_mut().zip(w) {
            *wi = 0.5 / v;
        }
        self.gram_blocks();
    }

    fn gram_blocks(&mut self) {
        let (m, nz) = (self.m, self.nz);
        for j in 0..m {
            for i in 0..nz {
                self.kw[j * nz + i] = self.k[j * nz + i] * self.winv[i];
            }
        }
        for j in 0..m {
            for l in 0..=j {
                let mut s = 0.0;
                for i in 0..nz {
                    s += self.kw[j * nz + i] * self.k[l * nz + i];
                }
                self.kwk[j * m + l] = s;
                self.kwk[l * m + j] = s;
            }
        }
    }

    /// Sets the target `t` (nz) of the following solves (after [`Self::set_k`]).
    pub(crate) fn set_target(&mut self, t: &[f64]) {
        self.target.copy_from_slice(t);
        self.y.copy_from_slice(t);
        self.ky_from_y();
        self.kt.copy_from_slice(&self.ky);
    }

    /// `y = t`, `K y = K t`.
    fn reset_to_target(&mut self) {
        self.y.copy_from_slice(&self.target);
        self.ky.copy_from_slice(&self.kt);
    }

    /// `eta_j` at the current iterate.
    #[inline]
    pub(crate) fn eta(&self, j: usize) -> f64 {
        self.ky[j] + self.c[j]
    }

    /// `lambda_j` at the current iterate.
    #[inline]
    pub(crate) fn lambda(&self, j: usize) -> f64 {
        self.y[self.n + j]
    }

    /// `a' H^-1 a` of the lambda row of pair `j`.
    #[inline]
    pub(crate) fn gram_lambda(&self, j: usize) -> f64 {
        self.winv[self.n + j]
    }

    /// `a' H^-1 a` of the eta row of pair `j`.
    #[inline]
    pub(crate) fn gram_eta(&self, j: usize) -> f64 {
        self.kwk[j * self.m + j]
    }

    /// `sum_i w_i (y_i - t_i)^2` at the current iterate.
    pub(crate) fn objective(&self) -> f64 {
        let mut s = 0.0;
        for i in 0..self.nz {
            let e = self.y[i] - self.target[i];
            s += self.w[i] * e * e;
        }
        s
    }

    /// Whether the upper (big-M) row of pair `j` is active (its definition depends on the state).
    pub(crate) fn upper_active(&self, j: usize) -> bool {
        self.in_active[2 * self.m + j]
    }

    fn row(&self, id: usize, state: &[u8]) -> Row {
        let (n, m) = (self.n, self.m);
        let none = Row { ua: NONE, ucoef: 0.0, kj: NONE, kcoef: 0.0, rhs: 0.0 };
        if id < m {
            Row { ua: n + id, ucoef: 1.0, ..none }
        } else if id < 2 * m {
            let j = id - m;
            Row { kj: j, kcoef: 1.0, rhs: -self.c[j], ..none }
        } else if id < 3 * m {
            let j = id - 2 * m;
            match state[j] {
                FREE => Row { ua: n + j, ucoef: -1.0, kj: j, kcoef: -1.0, rhs: self.c[j] - self.big_m },
                LAMBDA_ZERO => Row { kj: j, kcoef: -1.0, rhs: self.c[j] - self.big_m, ..none },
                _ => Row { ua: n + j, ucoef: -1.0, rhs: -self.big_m, ..none },
            }
        } else if id < 3 * m + self.nz {
            Row { ua: id - 3 * m, ucoef: 1.0, rhs: -self.box_bound, ..none }
        } else {
            Row { ua: id - 3 * m - self.nz, ucoef: -1.0, rhs: -self.box_bound, ..none }
        }
    }

    fn is_equality(&self, id: usize, state: &[u8]) -> bool {
        let m = self.m;
        (id < m && state[id] == LAMBDA_ZERO) || (id >= m && id < 2 * m && state[id - m] == ETA_ZERO)
    }

    #[inline]
    fn gram(&self, a: &Row, b: &Row) -> f64 {
        let mut s = 0.0;
        if a.ua != NONE {
            if b.ua == a.ua {
                s += a.ucoef * b.ucoef * self.winv[a.ua];
            }
            if b.kj != NONE {
                s += a.ucoef * b.kcoef * self.kw[b.kj * self.nz + a.ua];
            }
        }
        if a.kj != NONE {
            if b.ua != NONE {
                s += a.kcoef * b.ucoef * self.kw[a.kj * self.nz + b.ua];
            }
            if b.kj != NONE {
                s += a.kcoef * b.kcoef * self.kwk[a.kj * self.m + b.kj];
            }
        }
        s
    }

    /// `row . y - rhs` at the current iterate.
    #[inline]
    fn slack(&self, a: &Row) -> f64 {
        let mut s = -a.rhs;
        if a.ua != NONE {
            s += a.ucoef * self.y[a.ua];
        }
        if a.kj != NONE {
            s += a.kcoef * self.ky[a.kj];
        }
        s
    }

    #[inline]
    fn active_row(&self, q: usize, _state: &[u8]) -> Row {
        self.rows[q]
    }

    fn push_active(&mut self, id: usize, sign: f64, mult: f64, eq: bool, state: &[u8]) {
        let row = self.row(id, state).scaled(sign);
        self.active.push(id);
        self.rows.push(row);
        self.sign.push(sign);
        self.mult.push(mult);
        self.is_eq.push(eq);
        self.in_active[id] = true;
    }

    /// Adds `coef * H^-1 a` to `z` and `coef * K H^-1 a` to `kz`.
    fn accumulate(&mut self, a: &Row, coef: f64) {
        let (m, nz) = (self.m, self.nz);
        if a.ua != NONE {
            let s = coef * a.ucoef;
            self.z[a.ua] += s * self.winv[a.ua];
            for j in 0..m {
                self.kz[j] += s * self.kw[j * nz + a.ua];
            }
        }
        if a.kj != NONE {
            let s = coef * a.kcoef;
            let base = a.kj * nz;
            for i in 0..nz {
                self.z[i] += s * self.kw[base + i];
            }
            let base = a.kj * m;
            for j in 0..m {
                self.kz[j] += s * self.kwk[base + j];
            }
        }
    }

    fn clear_active(&mut self) {
        for &a in &self.active {
            self.in_active[a] = false;
        }
        self.active.clear();
        self.rows.clear();
        self.sign.clear();
        self.mult.clear();
        self.is_eq.clear();
    }

    /// Drops active position `pos`: removes row/column `pos` of `S` by Givens rotations on `L`.
    fn drop_active(&mut self, pos: usize) {
        let k = self.active.len();
        let cap = self.cap;
        let id = self.active.remove(pos);
        self.rows.remove(pos);
        self.in_active[id] = false;
        self.sign.remove(pos);
        self.mult.remove(pos);
        self.is_eq.remove(pos);
        let l = &mut self.l;
        for i in pos..k - 1 {
            for j in 0..=(i + 1) {
                l[i * cap + j] = l[(i + 1) * cap + j];
            }
        }
        for i in pos..k - 1 {
            let a = l[i * cap + i];
            let b = l[i * cap + i + 1];
            let rr = a.hypot(b);
            if rr == 0.0 {
                continue;
            }
            let (cs, sn) = (a / rr, b / rr);
            for row in i..k - 1 {
                let x = l[row * cap + i];
                let w = l[row * cap + i + 1];
                l[row * cap + i] = cs * x + sn * w;
                l[row * cap + i + 1] = -sn * x + cs * w;
            }
            if l[i * cap + i] < 0.0 {
                for row in i..k - 1 {
                    l[row * cap + i] = -l[row * cap + i];
                }
            }
        }
    }

    /// `fwd = L^-1 g`, `r = L^-T fwd` over the first `k` entries.
    fn solve_s(&mut self, k: usize) {
        let cap = self.cap;
        for i in 0..k {
            let mut s = self.g[i];
            for j in 0..i {
                s -= self.l[i * cap + j] * self.fwd[j];
            }
            self.fwd[i] = s / self.l[i * cap + i];
        }
        for i in (0..k).rev() {
            let mut s = self.fwd[i];
            for j in (i + 1)..k {
                s -= self.l[j * cap + i] * self.r[j];
            }
            self.r[i] = s / self.l[i * cap + i];
        }
    }

    /// Adds constraint `id` with orientation `sign` (its slack must be <= 0 or it is violated):
    /// Goldfarb-Idnani step with partial steps dropping blocking inequalities.
    fn add_constraint(&mut self, id: usize, sign: f64, eq: bool, state: &[u8]) -> Result<(), NodeStatus> {
        let ap = self.row(id, state).scaled(sign);
        let gpp = self.gram(&ap, &ap);
        let mut up = 0.0;
        loop {
            self.iterations += 1;
            if self.iterations > self.max_iterations {
                return Err(NodeStatus::Unresolved);
            }
            let k = self.active.len();
            for q in 0..k {
                let aq = self.active_row(q, state);
                self.g[q] = self.gram(&aq, &ap);
            }
            self.solve_s(k);
            let mut apz = gpp;
            for q in 0..k {
                apz -= self.g[q] * self.r[q];
            }
            let mut t1 = f64::INFINITY;
            let mut jmin = NONE;
            for q in 0..k {
                if !self.is_eq[q] && self.r[q] > 1e-14 {
                    let t = self.mult[q] / self.r[q];
                    if t < t1 {
                        t1 = t;
                        jmin = q;
                    }
                }
            }
            let s = self.slack(&ap);
            if apz <= 1e-11 * gpp.max(1e-300) || k >= self.cap {
                // a_p depends on the active rows: only a dual step is possible.
                if jmin == NONE {
                    if eq && s.abs() <= self.tol_feas {
                        return Ok(());
                    }
                    return Err(NodeStatus::Infeasible);
                }
                for q in 0..k {
                    self.mult[q] -= t1 * self.r[q];
                }
                up += t1;
                self.drop_active(jmin);
                continue;
            }
            let t2 = (-s / apz).max(0.0);
            let t = t1.min(t2);
            if t > 0.0 {
                self.z.fill(0.0);
                self.kz.fill(0.0);
                self.accumulate(&ap, 1.0);
                for q in 0..k {
                    let rq = self.r[q];
                    if rq != 0.0 {
                        let aq = self.active_row(q, state);
                        self.accumulate(&aq, -rq);
                    }
                }
                for i in 0..self.nz {
                    self.y[i] += t * self.z[i];
                }
                for j in 0..self.m {
                    self.ky[j] += t * self.kz[j];
                }
                for q in 0..k {
                    self.mult[q] -= t * self.r[q];
                }
                up += t;
            }
            if t2 <= t1 {
                let cap = self.cap;
                for q in 0..k {
                    self.l[k * cap + q] = self.fwd[q];
                }
                self.l[k * cap + k] = apz.sqrt();
                self.push_active(id, sign, up, eq, state);
                return Ok(());
            }
            self.drop_active(jmin);
        }
    }

    /// Saves the current active set.
    pub(crate) fn save(&self, rec: &mut ActiveSetRecord) {
        rec.ids.clear();
        rec.sign.clear();
        rec.mult.clear();
        rec.ids.extend_from_slice(&self.active);
        rec.sign.extend_from_slice(&self.sign);
        rec.mult.extend_from_slice(&self.mult);
    }

    /// Restores a saved active set (a parent's optimum) for the node `state`: rebuilds `y`, `K y`
    /// and the factor. Returns false (workspace cleared) if the record does not fit the state or
    /// the factor is not positive definite.
    pub(crate) fn restore(&mut self, rec: &ActiveSetRecord, state: &[u8]) -> bool {
        self.clear_active();
        self.reset_to_target();
        self.z.fill(0.0);
        self.kz.fill(0.0);
        for q in 0..rec.ids.len() {
            let id = rec.ids[q];
            self.push_active(id, rec.sign[q], rec.mult[q], self.is_equality(id, state), state);
            let a = self.rows[q];
            self.accumulate(&a, rec.mult[q]);
        }
        for i in 0..self.nz {
            self.y[i] += self.z[i];
        }
        for j in 0..self.m {
            self.ky[j] += self.kz[j];
        }
        let ok = self.refactor(state);
        if !ok {
            self.clear_active();
        }
        ok
    }

    fn ky_from_y(&mut self) {
        for j in 0..self.m {
            let base = j * self.nz;
            let mut s = 0.0;
            for i in 0..self.nz {
                s += self.k[base + i] * self.y[i];
            }
            self.ky[j] = s;
        }
    }

    fn refactor(&mut self, state: &[u8]) -> bool {
        let k = self.active.len();
        let cap = self.cap;
        for i in 0..k {
            let ai = self.active_row(i, state);
            for j in 0..=i {
                let aj = self.active_row(j, state);
                let mut s = self.gram(&ai, &aj);
                for t in 0..j {
                    s -= self.l[i * cap + t] * self.l[j * cap + t];
                }
                if i == j {
                    if s <= 1e-13 * self.gram(&ai, &ai) {
                        return false;
                    }
                    self.l[i * cap + i] = s.sqrt();
                } else {
                    self.l[i * cap + j] = s / self.l[j * cap + j];
                }
            }
        }
        true
    }

    /// The most violated inequality that is not active (`NONE` if all hold within `tol_feas`).
    /// Slacks by row kind: `lambda_j`, `eta_j`, the upper row (`M - lambda_j - eta_j` free,
    /// `M - eta_j` lambda zero, `M - lambda_j` eta zero), `y_i + box`, `box - y_i`.
    fn most_violated(&self, state: &[u8]) -> usize {
        let (n, m, nz) = (self.n, self.m, self.nz);
        let mut p = NONE;
        let mut smin = -self.tol_feas;
        let mut consider = |id: usize, s: f64, p: &mut usize| {
            if s < smin && !self.in_active[id] {
                smin = s;
                *p = id;
            }
        };
        for j in 0..m {
            let (lam, eta) = (self.y[n + j], self.ky[j] + self.c[j]);
            let st = state[j];
            if st != LAMBDA_ZERO {
                consider(j, lam, &mut p);
            }
            if st != ETA_ZERO {
                consider(m + j, eta, &mut p);
            }
            let up = match st {
                FREE => self.big_m - lam - eta,
                LAMBDA_ZERO => self.big_m - eta,
                _ => self.big_m - lam,
            };
            consider(2 * m + j, up, &mut p);
        }
        let b = self.box_bound;
        for i in 0..nz {
            let yi = self.y[i];
            if yi.abs() > b {
                consider(3 * m + i, yi + b, &mut p);
                consider(3 * m + nz + i, b - yi, &mut p);
            }
        }
        p
    }

    /// Solves the node `state`. With [`Start::Continue`] the workspace must hold an optimum of a
    /// node whose constraints the node's include (a parent), with the same upper rows active.
    pub(crate) fn solve(&mut self, state: &[u8], start: Start) -> NodeStatus {
        self.iterations = 0;
        if start == Start::Cold {
            self.clear_active();
            self.reset_to_target();
        }
        let m = self.m;
        // Equalities: mark those already active, add the others.
        for j in 0..m {
            let id = match state[j] {
                LAMBDA_ZERO => j,
                ETA_ZERO => m + j,
                _ => continue,
            };
            if self.in_active[id] {
                if let Some(q) = self.active.iter().position(|&a| a == id) {
                    self.is_eq[q] = true;
                }
                continue;
            }
            let a = self.row(id, state);
            let sign = if self.slack(&a) > 0.0 { -1.0 } else { 1.0 };
            if let Err(st) = self.add_constraint(id, sign, true, state) {
                return st;
            }
        }
        loop {
            let p = self.most_violated(state);
            if p == NONE {
                // Equalities skipped as dependent must still hold.
                for j in 0..m {
                    let id = match state[j] {
                        LAMBDA_ZERO => j,
                        ETA_ZERO => m + j,
                        _ => continue,
                    };
                    if !self.in_active[id] && self.slack(&self.row(id, state)).abs() > 1e3 * self.tol_feas {
                        return NodeStatus::Unresolved;
                    }
                }
                return NodeStatus::Solved;
            }
            if let Err(st) = self.add_constraint(p, 1.0, false, state) {
                return st;
            }
        }
    }
}
