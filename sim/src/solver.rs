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
}

/// One constraint (contact point or joint-limit row).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Constraint {
    pub kind: RowKind,
    pub mu: f64,
    /// Warm-start key (pair, feature) or limit id.
    pub key: u64,
    /// Index of the contact pair for reporting (u16::MAX for limits).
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
pub(crate) fn solve(
    cs: &mut [Constraint],
    arm_v: &mut ArmVec,
    body_v: &mut [Twist],
    params: &SolverParams,
) -> SolveStats {
    if cs.is_empty() {
        return SolveStats::default();
    }
    // Warm start: project the initial guess onto the admissible set and apply it.
    for c in cs.iter_mut() {
        c.lambda.x = c.lambda.x.max(0.0);
        match c.kind {
            RowKind::Unilateral => {
                c.lambda.y = 0.0;
                c.lambda.z = 0.0;
            }
            RowKind::Contact => project_disc(&mut c.lambda, c.mu),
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
        for c in cs.iter_mut() {
            let u = c.velocity(arm_v, body_v);
            // Normal row.
            let om = params.relaxation;
            let ln = (c.lambda.x - om * (u.x - c.bias) / c.w[(0, 0)]).max(0.0);
            let dn = ln - c.lambda.x;
            let mut d = Vector3::new(dn, 0.0, 0.0);
            if c.kind == RowKind::Contact {
                // Tangential velocity after the normal update.
                let ut = nalgebra::Vector2::new(u.y + c.w[(1, 0)] * dn, u.z + c.w[(2, 0)] * dn);
                let lt_old = nalgebra::Vector2::new(c.lambda.y, c.lambda.z);
                // Isotropic step: its fixed point on the cone boundary has the friction exactly
                // opposite to the slip velocity (maximal dissipation); a full 2x2 inverse would
                // bias the direction by the anisotropy of the block.
                let mut lt = lt_old - ut * (om / c.w_t);
                let bound = c.mu * ln;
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
    let bound = mu * l.x;
    let nt = (l.y * l.y + l.z * l.z).sqrt();
    if nt > bound {
        let s = if nt > 0.0 { bound / nt } else { 0.0 };
        l.y *= s;
        l.z *= s;
    }
}
