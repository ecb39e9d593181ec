//! Contact impulse solver: projected Gauss-Seidel on the Delassus operator with the exact
//! circular Coulomb cone.
//!
//! Unknowns: one impulse `lambda_i = (lambda_n, lambda_t1, lambda_t2)` [N s] per contact point in
//! its frame (normal from body b to body a, two tangents), one scalar per joint-limit row.
//! With generalised velocities `u = u_free + M^-1 J^T lambda` (arm joints and free-body twists,
//! `M` block diagonal: the arm's CRBA matrix and each body's `diag(m I, I_w)`), each contact must
//! satisfy the Signorini-Coulomb conditions at the end of the step:
//! - `0 <= lambda_n  _|_  v_n - b_n >= 0` with `b_n = -gap/h` for an open gap (speculative contact:
//!   the gap may close in this step, no more) and `b_n = -erp gap/h` for a penetration;
//! - `|lambda_t| <= mu lambda_n`, and `v_t = 0` (stick) or `lambda_t = -mu lambda_n v_t/|v_t|`
//!   (slip, maximal dissipation).
//!
//! This is the true (non-associated) Coulomb NCP, not the convex relaxation with its spurious normal
//! lift. Each Gauss-Seidel sweep solves contact i's normal row exactly for the current other
//! impulses, then takes an isotropic step `lambda_t - v_t / w_t` on its tangential block
//! (`w_t` = largest eigenvalue of the 2x2 block) and projects it on the disc of radius
//! `mu lambda_n` (the exact cone cross-section, no pyramid); the isotropic step makes the
//! fixed point of a sliding contact satisfy maximal dissipation exactly (friction opposite to the
//! slip velocity). At a fixed point every contact satisfies
//! the conditions above, in particular a sticking contact has exactly zero slip velocity (no creep
//! from a regularisation). Impulses are warm-started from the previous step by feature id; the
//! sweeps stop when the largest velocity correction of a sweep is below `tolerance` or after
//! `max_iterations`. (A velocity measure, not an impulse one: a statically indeterminate patch has
//! non-unique impulses that may wander along the null space of `W` without changing velocities.)
//!
//! A face-face patch ([`crate::manifold`]) splits the two roles: its extreme points are
//! `PatchNormal` rows (normal row only), its friction samples `PatchFriction` rows (tangential
//! rows only) with the bound `|lambda_t,k| <= mu w_k N_p`, where `N_p` is the sum of the patch's
//! current normal impulses and `w_k` the sample's pressure share (`sum w_k = 1`). The same
//! isotropic step and disc projection apply, so translation sticks and slides exactly as a point
//! contact with `mu N_p`, while the twisting limit is that of the sampled pressure field. The
//! shares are the cells' area shares `a_k` tilted to `w_k ~ a_k exp(gamma . (x_k - x_bar))` whose
//! centre `sum w_k x_k` is the centre of pressure of the patch's normal impulses: the friction of a
//! sliding patch acts where its normal force does (no spurious yaw moment), and a patch pressed
//! flat and centred has uniform pressure (`gamma = 0`). `gamma` takes one warm-started Newton step
//! at the warm start and at each of the first `REWEIGHT_SWEEPS` sweeps, then the shares are fixed:
//! updating them at every sweep couples them to the statically indeterminate (wandering) normal
//! distribution and keeps the sweeps from converging.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Joints of the arm.
pub const NV: usize = 7;

pub type ArmVec = SVector<f64, NV>;
pub type Twist = SVector<f64, 6>;

/// Parameters of the impulse solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams {
    /// Maximum Gauss-Seidel sweeps per step. Default 200.
    pub max_iterations: usize,
    /// Stop when the largest velocity correction of a sweep (`W_ii * delta lambda_i`, per row) is
    /// below this [m/s]. Default 1e-7 (1e-10 m of position per 1 ms step).
    pub tolerance: f64,
    /// Fraction of a penetration removed per step (Baumgarte-like, velocity level). Default 0.2.
    pub erp: f64,
    /// Contacts are generated for gaps below this [m] (speculative contacts). Default 0.005.
    pub margin: f64,
    /// Over-relaxation of each Gauss-Seidel update (1 = plain PGS). Default 1.0.
    pub relaxation: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams { max_iterations: 200, tolerance: 1e-7, erp: 0.2, margin: 0.005, relaxation: 1.0 }
    }
}

/// Outcome of one impulse solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SolveStatus {
    /// No constraint was active.
    #[default]
    NoContact,
    /// Converged within the tolerance.
    Converged,
    /// Stopped at the iteration limit (impulses still consistent, last change above tolerance).
    MaxIterations,
}

/// A body side of a constraint: a free body index and its 3x6 Jacobian block (rows n, t1, t2).
#[derive(Clone, Copy, Debug)]
pub(crate) struct BodyBlock {
    pub body: usize,
    pub j: SMatrix<f64, 3, 6>,
    pub minv_jt: SMatrix<f64, 6, 3>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum RowKind {
    /// Frictional contact with coefficient mu (3 rows).
    Contact,
    /// One unilateral row (joint limit), row 0 only.
    Unilateral,
    /// Normal row only of a face-face patch's point; its impulse adds to the patch's `N_p`.
    PatchNormal,
    /// Tangential rows only of a patch's friction sample, bound `mu weight N_p`.
    PatchFriction,
}

/// One constraint (contact point or joint-limit row).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Constraint {
    pub kind: RowKind,
    pub mu: f64,
    /// Area share of a `PatchFriction` row's cell in its patch (1 otherwise).
    pub weight: f64,
    /// Pressure share of its patch's normal impulse a `PatchFriction` row may use (set by the solver).
    pub share: f64,
    /// Warm-start key (pair, feature) or limit id.
    pub key: u64,
    /// Index of the contact pair for reporting and of its patch (u16::MAX for limits).
    pub pair: u16,
    pub bias: f64,
    pub has_arm: bool,
    pub j_arm: SMatrix<f64, 3, NV>,
    pub minv_jt_arm: SMatrix<f64, NV, 3>,
    pub n_bodies: usize,
    pub bodies: [BodyBlock; 2],
    /// Delassus block J_i M^-1 J_i^T.
    pub w: Matrix3<f64>,
    /// Largest eigenvalue of the tangential 2x2 block of `w` (isotropic step size).
    pub w_t: f64,
    pub lambda: Vector3<f64>,
    // Geometry for reports.
    pub n: Vector3<f64>,
    pub t1: Vector3<f64>,
    pub t2: Vector3<f64>,
    pub p_a: Vector3<f64>,
    pub p_b: Vector3<f64>,
    pub gap: f64,
}

impl Constraint {
    pub fn empty() -> Constraint {
        let bb = BodyBlock { body: 0, j: SMatrix::zeros(), minv_jt: SMatrix::zeros() };
        Constraint {
            kind: RowKind::Contact,
            mu: 0.0,
            weight: 1.0,
            share: 1.0,
            key: 0,
            pair: 0,
            bias: 0.0,
            has_arm: false,
            j_arm: SMatrix::zeros(),
            minv_jt_arm: SMatrix::zeros(),
            n_bodies: 0,
            bodies: [bb; 2],
            w: Matrix3::zeros(),
            w_t: 0.0,
            lambda: Vector3::zeros(),
            n: Vector3::z(),
            t1: Vector3::x(),
            t2: Vector3::y(),
            p_a: Vector3::zeros(),
            p_b: Vector3::zeros(),
            gap: 0.0,
        }
    }

    /// Fills the Delassus block from the Jacobians and `M^-1 J^T` columns.
    pub fn finish(&mut self) {
        let mut w = Matrix3::zeros();
        if self.has_arm {
            w += self.j_arm * self.minv_jt_arm;
        }
        for b in &self.bodies[..self.n_bodies] {
            w += b.j * b.minv_jt;
        }
        // Regularise degenerate blocks (e.g. a point on the arm's rotation axis) minimally.
        for i in 0..3 {
            w[(i, i)] = w[(i, i)].max(1e-12);
        }
        self.w = w;
        // lambda_max of the symmetric tangential block [[a, b], [b, c]].
        let (a, b, c) = (w[(1, 1)], 0.5 * (w[(1, 2)] + w[(2, 1)]), w[(2, 2)]);
        self.w_t = 0.5 * (a + c) + (0.25 * (a - c) * (a - c) + b * b).sqrt();
    }

    #[inline]
    fn velocity(&self, arm_v: &ArmVec, body_v: &[Twist]) -> Vector3<f64> {
        let mut u = if self.has_arm { self.j_arm * arm_v } else { Vector3::zeros() };
        for b in &self.bodies[..self.n_bodies] {
            u += b.j * body_v[b.body];
        }
        u
    }

    #[inline]
    fn apply(&self, d: &Vector3<f64>, arm_v: &mut ArmVec, body_v: &mut [Twist]) {
        if self.has_arm {
            *arm_v += self.minv_jt_arm * d;
        }
        for b in &self.bodies[..self.n_bodies] {
            body_v[b.body] += b.minv_jt * d;
        }
    }
}

/// Tangent basis orthonormal to unit `n`, deterministic.
pub(crate) fn tangents(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let a = if n.x.abs() < 0.57 {
        Vector3::x()
    } else if n.y.abs() < 0.57 {
        Vector3::y()
    } else {
        Vector3::z()
    };
    let t1 = n.cross(&a).normalize();
    let t2 = n.cross(&t1);
    (t1, t2)
}

/// Per-patch state of a face-face patch (index = contact pair): its samples' geometry, set when
/// the constraints are built, and the solver's running sums.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PatchState {
    /// Area-weighted centroid of the friction samples [m, world].
    pub x_bar: Vector3<f64>,
    /// Largest tilt `|gamma|` [1/m] (`GAMMA_MAX` over the samples' rms radius).
    pub gamma_max: f64,
    /// Patch normal.
    pub n: Vector3<f64>,
    /// Sum of the patch's normal impulses [N s].
    pub n_sum: f64,
    /// Pressure tilt (kept across steps as the Newton warm start) [1/m].
    gamma: Vector3<f64>,
    /// Sums of normal impulse times point [N s m], and of the tilted shares: `z`, first and
    /// second moments.
    m_sum: Vector3<f64>,
    z: f64,
    s1: Vector3<f64>,
    s2: Matrix3<f64>,
}

/// Sweeps of a solve that start with a Newton step on the patches' pressure tilt; later sweeps
/// keep the shares fixed so that they converge.
const REWEIGHT_SWEEPS: usize = 8;

/// Bound on the exponent of the pressure tilt over the samples' rms radius.
const GAMMA_MAX: f64 = 30.0;

impl Default for PatchState {
    fn default() -> Self {
        PatchState {
            x_bar: Vector3::zeros(),
            gamma_max: 0.0,
            n: Vector3::z(),
            n_sum: 0.0,
            gamma: Vector3::zeros(),
            m_sum: Vector3::zeros(),
            z: 0.0,
            s1: Vector3::zeros(),
            s2: Matrix3::zeros(),
        }
    }
}

impl PatchState {
    /// Sets the geometry from the samples `(x_k, a_k)` (area shares summing to 1) and normal `n`.
    pub fn set_geometry(&mut self, samples: impl Iterator<Item = (Vector3<f64>, f64)> + Clone, n: Vector3<f64>) {
        let x_bar = samples.clone().fold(Vector3::zeros(), |acc, (x, a)| acc + x * a);
        let r2: f64 = samples.map(|(x, a)| (x - x_bar).norm_squared() * a).sum();
        self.x_bar = x_bar;
        self.gamma_max = GAMMA_MAX / r2.sqrt().max(1e-6);
        self.n = n;
    }

    fn tilt(&self, x: &Vector3<f64>) -> f64 {
        self.gamma.dot(&(x - self.x_bar)).exp()
    }
}

/// Recomputes each patch's normal sum and the friction samples' pressure shares from the current
/// normal impulses: `w_k ~ a_k exp(gamma . (x_k - x_bar))` (the least-biased tilt of the area
/// shares with a given centre), `gamma` advanced by one Newton step toward
/// `sum w_k x_k = centre of pressure` (warm-started, so it converges over the steps).
fn reweight(cs: &mut [Constraint], patches: &mut [PatchState]) {
    for p in patches.iter_mut() {
        p.n_sum = 0.0;
        p.m_sum = Vector3::zeros();
        p.z = 0.0;
        p.s1 = Vector3::zeros();
        p.s2 = Matrix3::zeros();
    }
    let mut any = false;
    for c in cs.iter() {
        match c.kind {
            RowKind::PatchNormal => {
                let p = &mut patches[c.pair as usize];
                p.n_sum += c.lambda.x;
                p.m_sum += c.p_a * c.lambda.x;
            }
            RowKind::PatchFriction => {
                let p = &mut patches[c.pair as usize];
                let e = c.weight * p.tilt(&c.p_a);
                let d = c.p_a - p.x_bar;
                p.z += e;
                p.s1 += d * e;
                p.s2 += d * d.transpose() * e;
                any = true;
            }
            _ => {}
        }
    }
    if !any {
        return;
    }
    for p in patches.iter_mut() {
        if p.n_sum > 0.0 && p.z > 0.0 {
            let mean = p.s1 / p.z;
            let cov = p.s2 / p.z - mean * mean.transpose();
            let scale = cov.trace() + 1e-12;
            let h = cov + p.n * p.n.transpose() * scale + Matrix3::identity() * (1e-9 * scale);
            let target = p.m_sum / p.n_sum - p.x_bar;
            let r = mean - target;
            let r = r - p.n * p.n.dot(&r);
            if let Some(h_inv) = h.try_inverse() {
                let mut g = p.gamma - h_inv * r;
                g -= p.n * p.n.dot(&g);
                let norm = g.norm();
                if norm > p.gamma_max {
                    g *= p.gamma_max / norm;
                }
                p.gamma = g;
            }
        }
        p.z = 0.0;
    }
    for c in cs.iter_mut() {
        if c.kind == RowKind::PatchFriction {
            let p = &mut patches[c.pair as usize];
            c.share = c.weight * p.tilt(&c.p_a);
            p.z += c.share;
        }
    }
    for c in cs.iter_mut() {
        if c.kind == RowKind::PatchFriction {
            let z = patches[c.pair as usize].z;
            c.share = if z > 0.0 { c.share / z } else { c.weight };
        }
    }
}

/// Statistics of one solve.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    pub status: SolveStatus,
    pub iterations: usize,
    /// Largest velocity correction of the last sweep [m/s].
    pub last_change: f64,
    pub constraints: usize,
}

/// Solves for the impulses of `cs` in place; velocities `arm_v`, `body_v` enter as the free
/// velocities and leave as the post-impulse velocities. `cs[i].lambda` enters as the warm start.
/// `patches` (one per contact pair) carries the patches' geometry in and running sums out.
pub(crate) fn solve(
    cs: &mut [Constraint],
    patches: &mut [PatchState],
    arm_v: &mut ArmVec,
    body_v: &mut [Twist],
    params: &SolverParams,
) -> SolveStats {
    if cs.is_empty() {
        return SolveStats::default();
    }
    // Warm start: project the initial guess onto the admissible set and apply it (patch normals
    // first: they bound the patch friction).
    for c in cs.iter_mut() {
        c.lambda.x = c.lambda.x.max(0.0);
        match c.kind {
            RowKind::Unilateral | RowKind::PatchNormal => {
                c.lambda.y = 0.0;
                c.lambda.z = 0.0;
            }
            RowKind::Contact => project_disc(&mut c.lambda, c.mu),
            RowKind::PatchFriction => c.lambda.x = 0.0,
        }
    }
    reweight(cs, patches);
    for c in cs.iter_mut() {
        if c.kind == RowKind::PatchFriction {
            project_disc_bound(&mut c.lambda, c.mu * c.share * patches[c.pair as usize].n_sum);
        }
        let l = c.lambda;
        c.apply(&l, arm_v, body_v);
    }
    let mut stats = SolveStats {
        status: SolveStatus::MaxIterations,
        iterations: 0,
        last_change: f64::INFINITY,
        constraints: cs.len(),
    };
    for it in 0..params.max_iterations {
        let mut max_change = 0.0f64;
        if it < REWEIGHT_SWEEPS {
            reweight(cs, patches);
        }
        for c in cs.iter_mut() {
            let u = c.velocity(arm_v, body_v);
            // Normal row.
            let om = params.relaxation;
            let ln = if c.kind == RowKind::PatchFriction {
                0.0
            } else {
                (c.lambda.x - om * (u.x - c.bias) / c.w[(0, 0)]).max(0.0)
            };
            let dn = ln - c.lambda.x;
            let mut d = Vector3::new(dn, 0.0, 0.0);
            if c.kind == RowKind::PatchNormal {
                patches[c.pair as usize].n_sum += dn;
            }
            if c.kind == RowKind::Contact || c.kind == RowKind::PatchFriction {
                // Tangential velocity after the normal update.
                let ut = nalgebra::Vector2::new(u.y + c.w[(1, 0)] * dn, u.z + c.w[(2, 0)] * dn);
                let lt_old = nalgebra::Vector2::new(c.lambda.y, c.lambda.z);
                // Isotropic step: its fixed point on the cone boundary has the friction exactly
                // opposite to the slip velocity (maximal dissipation); a full 2x2 inverse would
                // bias the direction by the anisotropy of the block.
                let mut lt = lt_old - ut * (om / c.w_t);
                let bound = if c.kind == RowKind::Contact {
                    c.mu * ln
                } else {
                    c.mu * c.share * patches[c.pair as usize].n_sum.max(0.0)
                };
                let norm = lt.norm();
                if norm > bound {
                    lt *= if norm > 0.0 { bound / norm } else { 0.0 };
                }
                d.y = lt.x - lt_old.x;
                d.z = lt.y - lt_old.y;
            }
            c.lambda += d;
            c.apply(&d, arm_v, body_v);
            let dv = (dn * c.w[(0, 0)]).abs().max(d.y.abs().max(d.z.abs()) * c.w_t);
            max_change = max_change.max(dv);
        }
        stats.iterations = it + 1;
        stats.last_change = max_change;
        if max_change <= params.tolerance {
            stats.status = SolveStatus::Converged;
            break;
        }
    }
    stats
}

fn project_disc(l: &mut Vector3<f64>, mu: f64) {
    project_disc_bound(l, mu * l.x);
}

fn project_disc_bound(l: &mut Vector3<f64>, bound: f64) {
    let nt = (l.y * l.y + l.z * l.z).sqrt();
    if nt > bound {
        let s = if nt > 0.0 { bound / nt } else { 0.0 };
        l.y *= s;
        l.z *= s;
    }
}
