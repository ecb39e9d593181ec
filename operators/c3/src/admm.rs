//! C3's ADMM (`c3-dairlib-notes.md` 1.2, outputs 1.6) on any LCS:
//!
//! ```text
//! delta_k <- [x0; 0; 0], w_k <- 0, g <- 1
//! repeat admm_iterations:
//!     z       <- QP(x0, g G, targets delta - w)             (qp.rs)
//!     delta   <- Projection_k(z_k + w_k) with weights U       (projection.rs, per knot)
//!     w       <- (w + z - delta) / rho ;  g <- rho g
//! z <- QP(x0, g G, delta - w)                               (final QP)
//! plan: x from the final QP, u and lambda from the last projection; u_bar <- final-QP u
//! ```
//! With C3+ the blocks are `[x; lambda; u; eta]`, the QP's consensus acts on `lambda, eta` only
//! and the projection copies x and u.
//!
//! The final QP aims at `delta - w` with both projections. DAIRLab's `c3_plus.cc` aims C3+'s at
//! `delta` (the last projection's forces, with its `final_augmented_cost` options); tried here
//! on graph.yaml (C3+), that loses the retrieval: 1 of the first 7 sweep seeds reaches T1 (the
//! true tray stays 21-24 cm from it) against 20 of 20 with `delta - w`.

use nalgebra::{DMatrix, DVector};

use crate::lcs::Lcs;
use crate::params::{MiqpParams, ProjectionKind, QpBackend};
use crate::projection::{MiqpProjection, MiqpStatus, c3plus_project};
use crate::qp::{ClarabelQp, Consensus, QpInput, QpSolution, QpStatus, QpWeights};
use crate::riccati::RiccatiQp;

/// Options of the ADMM (built from [`crate::params::C3Params`] or directly, e.g. for tests).
#[derive(Clone, Debug)]
pub struct AdmmOptions {
    pub rho: f64,
    pub admm_iterations: usize,
    pub projection: ProjectionKind,
    pub backend: QpBackend,
    /// QP costs, consensus weights G (unscaled), bounds, horizon.
    pub qp: QpWeights,
    /// Projection weights U per block.
    pub u_x: DVector<f64>,
    pub u_lambda: DVector<f64>,
    pub u_u: DVector<f64>,
    pub u_eta: DVector<f64>,
    pub miqp: MiqpParams,
    pub warm_start: bool,
}

/// Outcome of one C3 solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveStatus {
    /// All QPs and projections solved (MIQP to proven optimality).
    Solved,
    /// An MIQP projection hit its node limit (best found point used).
    ProjectionNodeLimit,
    /// A QP failed (the plan is the hold-position fallback).
    QpFailed(QpStatus),
    /// An MIQP projection found no feasible point in its box (fallback plan).
    ProjectionInfeasible,
}

impl SolveStatus {
    /// Whether the plan is a real C3 plan (not the fallback).
    pub fn has_plan(&self) -> bool {
        matches!(self, SolveStatus::Solved | SolveStatus::ProjectionNodeLimit)
    }
}

/// The C3 ADMM solver: workspace sized once for (n, m, p, N).
#[derive(Clone, Debug)]
pub struct C3Solver {
    opts: AdmmOptions,
    n: usize,
    m: usize,
    p: usize,
    delta_x: DMatrix<f64>,
    delta_l: DMatrix<f64>,
    delta_u: DMatrix<f64>,
    delta_e: DMatrix<f64>,
    w_x: DMatrix<f64>,
    w_l: DMatrix<f64>,
    w_u: DMatrix<f64>,
    w_e: DMatrix<f64>,
    t_x: DMatrix<f64>,
    t_l: DMatrix<f64>,
    t_u: DMatrix<f64>,
    t_e: DMatrix<f64>,
    z: QpSolution,
    u_bar: DMatrix<f64>,
    riccati: RiccatiQp,
    clarabel: ClarabelQp,
    miqp: Option<MiqpProjection>,
    modes: Vec<Vec<u8>>,
    have_modes: bool,
    proj_t: Vec<f64>,
    proj_out: Vec<f64>,
    /// Plan states from the final QP, n x (N+1).
    pub plan_x: DMatrix<f64>,
    /// Plan inputs from the last projection, p x N.
    pub plan_u: DMatrix<f64>,
    /// Plan forces (LCS units) from the last projection, m x N.
    pub plan_lambda: DMatrix<f64>,
    /// MIQP nodes of the last solve (sum over projections).
    pub miqp_nodes: usize,
}

impl C3Solver {
    /// Workspace for LCS dimensions (n, m, p).
    pub fn new(opts: AdmmOptions, n: usize, m: usize, p: usize) -> C3Solver {
        let nh = opts.qp.horizon;
        let riccati = RiccatiQp::new(n, m, p, &opts.qp);
        let miqp = (opts.projection == ProjectionKind::Miqp)
            .then(|| MiqpProjection::new(n, m, p, opts.miqp.big_m, opts.miqp.box_bound, opts.miqp.max_nodes));
        let nz = n + m + p;
        let mut s = C3Solver {
            n,
            m,
            p,
            delta_x: DMatrix::zeros(n, nh),
            delta_l: DMatrix::zeros(m, nh),
            delta_u: DMatrix::zeros(p, nh),
            delta_e: DMatrix::zeros(m, nh),
            w_x: DMatrix::zeros(n, nh),
            w_l: DMatrix::zeros(m, nh),
            w_u: DMatrix::zeros(p, nh),
            w_e: DMatrix::zeros(m, nh),
            t_x: DMatrix::zeros(n, nh),
            t_l: DMatrix::zeros(m, nh),
            t_u: DMatrix::zeros(p, nh),
            t_e: DMatrix::zeros(m, nh),
            z: QpSolution::zeros(n, m, p, nh),
            u_bar: DMatrix::zeros(p, nh),
            riccati,
            clarabel: ClarabelQp::default(),
            miqp,
            modes: vec![vec![0u8; m]; opts.admm_iterations * nh],
            have_modes: false,
            proj_t: vec![0.0; nz],
            proj_out: vec![0.0; nz],
            plan_x: DMatrix::zeros(n, nh + 1),
            plan_u: DMatrix::zeros(p, nh),
            plan_lambda: DMatrix::zeros(m, nh),
            miqp_nodes: 0,
            opts,
        };
        if let Some(mq) = s.miqp.as_mut() {
            let mut w = vec![0.0; nz];
            w[..n].copy_from_slice(s.opts.u_x.as_slice());
            w[n..n + m].copy_from_slice(s.opts.u_lambda.as_slice());
            w[n + m..].copy_from_slice(s.opts.u_u.as_slice());
            mq.set_weights(&w);
        }
        s
    }

    /// Options.
    pub fn options(&self) -> &AdmmOptions {
        &self.opts
    }

    /// The previous solve's final-QP inputs (the input-change penalty's reference), p x N.
    pub fn u_bar(&self) -> &DMatrix<f64> {
        &self.u_bar
    }

    /// Sets the input-change reference (e.g. gravity compensation before the first solve).
    pub fn set_u_bar(&mut self, u: &DVector<f64>) {
        for k in 0..self.u_bar.ncols() {
            self.u_bar.column_mut(k).copy_from(u);
        }
    }

    /// Forgets warm starts.
    pub fn reset_warm_start(&mut self) {
        self.have_modes = false;
        self.u_bar.fill(0.0);
    }

    /// The final QP's full solution (x, lambda, u, eta).
    pub fn final_qp(&self) -> &QpSolution {
        &self.z
    }

    fn qp(&mut self, lcs: &Lcs, x0: &DVector<f64>, x_des: &DVector<f64>, g: f64) -> QpStatus {
        let inp = QpInput {
            lcs,
            x0,
            x_des,
            u_bar: &self.u_bar,
            g_scale: g,
            t_x: &self.t_x,
            t_lambda: &self.t_l,
            t_u: &self.t_u,
            t_eta: &self.t_e,
        };
        match self.opts.backend {
            QpBackend::Riccati => self.riccati.solve(&self.opts.qp, &inp, &mut self.z),
            QpBackend::Clarabel => self.clarabel.solve(&self.opts.qp, &inp, &mut self.z),
        }
    }

    fn targets(&mut self) {
        self.t_x.copy_from(&self.delta_x);
        self.t_x -= &self.w_x;
        self.t_l.copy_from(&self.delta_l);
        self.t_l -= &self.w_l;
        self.t_u.copy_from(&self.delta_u);
        self.t_u -= &self.w_u;
        self.t_e.copy_from(&self.delta_e);
        self.t_e -= &self.w_e;
    }

    fn fallback(&mut self, x0: &DVector<f64>) {
        for k in 0..self.plan_x.ncols() {
            self.plan_x.column_mut(k).copy_from(x0);
        }
        self.plan_u.fill(0.0);
        self.plan_lambda.fill(0.0);
    }

    /// One C3 solve from `x0` (n) towards `x_des` (n) on `lcs`; fills `plan_*`.
    pub fn solve(&mut self, lcs: &Lcs, x0: &DVector<f64>, x_des: &DVector<f64>) -> SolveStatus {
        let (n, m, p) = (self.n, self.m, self.p);
        let nh = self.opts.qp.horizon;
        debug_assert!(lcs.n() == n && lcs.m() == m && lcs.p() == p);
        let plus = self.opts.projection == ProjectionKind::C3Plus;
        if self.opts.backend == QpBackend::Riccati {
            self.riccati.set_lcs(lcs, &self.opts.qp);
        }
        if let Some(mq) = self.miqp.as_mut() {
            mq.set_lcs(lcs);
        }
        for k in 0..nh {
            self.delta_x.column_mut(k).copy_from(x0);
        }
        self.delta_l.fill(0.0);
        self.delta_u.fill(0.0);
        self.delta_e.fill(0.0);
        self.w_x.fill(0.0);
        self.w_l.fill(0.0);
        self.w_u.fill(0.0);
        self.w_e.fill(0.0);
        let mut g = 1.0;
        let mut status = SolveStatus::Solved;
        self.miqp_nodes = 0;
        for it in 0..self.opts.admm_iterations {
            self.targets();
            let st = self.qp(lcs, x0, x_des, g);
            if st != QpStatus::Solved {
                self.fallback(x0);
                return SolveStatus::QpFailed(st);
            }
            // Projection of t = z + w, per knot.
            for k in 0..nh {
                if plus {
                    for i in 0..n {
                        self.delta_x[(i, k)] = self.z.x[(i, k)] + self.w_x[(i, k)];
                    }
                    for i in 0..p {
                        self.delta_u[(i, k)] = self.z.u[(i, k)] + self.w_u[(i, k)];
                    }
                    for j in 0..m {
                        let tl = self.z.lambda[(j, k)] + self.w_l[(j, k)];
                        let te = self.z.eta[(j, k)] + self.w_e[(j, k)];
                        let (l, e) = c3plus_project(tl, te, self.opts.u_lambda[j], self.opts.u_eta[j]);
                        self.delta_l[(j, k)] = l;
                        self.delta_e[(j, k)] = e;
                    }
                } else {
                    for i in 0..n {
                        self.proj_t[i] = self.z.x[(i, k)] + self.w_x[(i, k)];
                    }
                    for j in 0..m {
                        self.proj_t[n + j] = self.z.lambda[(j, k)] + self.w_l[(j, k)];
                    }
                    for i in 0..p {
                        self.proj_t[n + m + i] = self.z.u[(i, k)] + self.w_u[(i, k)];
                    }
                    let mq = self.miqp.as_mut().expect("MIQP workspace exists for the MIQP projection");
                    let slot = it * nh + k;
                    let seed = self.opts.warm_start && self.have_modes;
                    let (st, _) = mq.project(&self.proj_t, &mut self.proj_out, &mut self.modes[slot], seed);
                    self.miqp_nodes += mq.nodes;
                    match st {
                        MiqpStatus::Optimal => {}
                        MiqpStatus::NodeLimit => status = SolveStatus::ProjectionNodeLimit,
                        MiqpStatus::Infeasible => {
                            self.fallback(x0);
                            return SolveStatus::ProjectionInfeasible;
                        }
                    }
                    for i in 0..n {
                        self.delta_x[(i, k)] = self.proj_out[i];
                    }
                    for j in 0..m {
                        self.delta_l[(j, k)] = self.proj_out[n + j];
                    }
                    for i in 0..p {
                        self.delta_u[(i, k)] = self.proj_out[n + m + i];
                    }
                }
            }
            // Scaled dual update and rho rescale.
            let rho = self.opts.rho;
            for k in 0..nh {
                for i in 0..n {
                    self.w_x[(i, k)] = (self.w_x[(i, k)] + self.z.x[(i, k)] - self.delta_x[(i, k)]) / rho;
                }
                for j in 0..m {
                    self.w_l[(j, k)] = (self.w_l[(j, k)] + self.z.lambda[(j, k)] - self.delta_l[(j, k)]) / rho;
                    if plus {
                        self.w_e[(j, k)] = (self.w_e[(j, k)] + self.z.eta[(j, k)] - self.delta_e[(j, k)]) / rho;
                    }
                }
                for i in 0..p {
                    self.w_u[(i, k)] = (self.w_u[(i, k)] + self.z.u[(i, k)] - self.delta_u[(i, k)]) / rho;
                }
            }
            g *= rho;
        }
        if self.miqp.is_some() {
            self.have_modes = true;
        }
        self.targets();
        let st = self.qp(lcs, x0, x_des, g);
        if st != QpStatus::Solved {
            self.fallback(x0);
            return SolveStatus::QpFailed(st);
        }
        self.plan_x.copy_from(&self.z.x);
        self.plan_u.copy_from(&self.delta_u);
        self.plan_lambda.copy_from(&self.delta_l);
        self.u_bar.copy_from(&self.z.u);
        status
    }
}

/// Builds the consensus weights for a QP from per-block diagonals.
pub fn consensus_kind(projection: ProjectionKind) -> Consensus {
    match projection {
        ProjectionKind::Miqp => Consensus::Full,
        ProjectionKind::C3Plus => Consensus::C3Plus,
    }
}
