//! Real per-knot projection problems of the tray task (N = 5, 7 contacts, 2 ADMM iterations):
//! seeded states along the task (the bench's), each stepped once through the controller to get
//! its LCS, `x0` and `u_bar`, then the C3 ADMM replayed here with the public Riccati QP so that
//! the projection targets `t = z + w` of every knot and iteration can be collected. The replay's
//! own projection is the crate's MIQP (it only decides the later targets; the tests check every
//! collected knot against oracles that share no code with it). Test crates using it also declare
//! `mod common;` (the clarabel oracle).
#![allow(dead_code)]
#![allow(clippy::needless_range_loop)]

pub mod clarabel_bb;
pub mod old_miqp;
pub mod target;

use target::tray_target;

use nalgebra::{DMatrix, DVector};
use palmflow_c3::admm::AdmmOptions;
use palmflow_c3::lcs::Lcs;
use palmflow_c3::params::{C3Params, ProjectionKind, QpBackend};
use palmflow_c3::projection::MiqpProjection;
use palmflow_c3::qp::{QpInput, QpSolution, QpStatus};
use palmflow_c3::riccati::RiccatiQp;
use palmflow_c3::{C3Controller, Scene};

/// The paper's tray parameters (params/c3_tray.yaml).
pub fn params() -> C3Params {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    C3Params::from_yaml_file(std::path::Path::new(path)).unwrap()
}

/// Seeded states along the task: retrieval (EE under the overhang), sliding, on the palm, lifted;
/// with their targets.
pub fn states() -> Vec<(Vec<f64>, [f64; 19])> {
    let mut seed = 0x1234_5678_9abc_def0u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut out = vec![];
    let phases: [([f64; 3], [f64; 3], [f64; 3]); 4] = [
        ([0.55, 0.0, 0.45], [0.7, 0.0, 0.485], [0.45, 0.0, 0.485]),
        ([0.56, 0.0, 0.468], [0.62, 0.0, 0.485], [0.45, 0.0, 0.485]),
        ([0.47, 0.0, 0.469], [0.47, 0.0, 0.485], [0.45, 0.0, 0.6]),
        ([0.45, 0.0, 0.55], [0.45, 0.0, 0.566], [0.7, 0.0, 0.485]),
    ];
    for (ee, tray, target) in phases {
        for _ in 0..4 {
            let mut x = vec![0.0; 19];
            for i in 0..3 {
                x[i] = ee[i] + 0.005 * rnd();
                x[7 + i] = tray[i] + 0.003 * rnd();
                x[10 + i] = 0.2 * rnd();
                x[16 + i] = 0.05 * rnd();
            }
            let (a, b) = (0.02 * rnd(), 0.02 * rnd());
            let n = (1.0 + a * a + b * b).sqrt();
            x[3] = 1.0 / n;
            x[4] = a / n;
            x[5] = b / n;
            let xd = tray_target(&target, &x, 0.6);
            out.push((x, xd));
        }
    }
    out
}

/// The MIQP's weights `W = diag(U_x, U_lambda, U_u)` (nz) from the ADMM options.
pub fn projection_weights(o: &AdmmOptions) -> Vec<f64> {
    let mut w = vec![];
    w.extend_from_slice(o.u_x.as_slice());
    w.extend_from_slice(o.u_lambda.as_slice());
    w.extend_from_slice(o.u_u.as_slice());
    w
}

/// One projection problem: LCS index, ADMM iteration, knot and target (nz).
pub struct Knot {
    pub lcs: usize,
    pub iteration: usize,
    pub knot: usize,
    pub target: Vec<f64>,
}

/// The collected problems.
pub struct TrayKnots {
    pub n: usize,
    pub m: usize,
    pub p: usize,
    pub opts: AdmmOptions,
    pub weights: Vec<f64>,
    pub lcs: Vec<Lcs>,
    pub knots: Vec<Knot>,
}

/// One C3 call's inputs at a bench state, as the controller saw them.
pub struct CallInput {
    pub lcs: Lcs,
    pub x0: DVector<f64>,
    pub x_des: DVector<f64>,
    pub u_bar: DMatrix<f64>,
}

/// The C3 ADMM of `admm.rs` (MIQP variant: consensus on `[x; lambda; u]`) with the Riccati QP
/// and any per-knot projection `project(target, out)`.
pub struct Replay {
    pub opts: AdmmOptions,
    riccati: RiccatiQp,
    z: QpSolution,
    n: usize,
    m: usize,
    p: usize,
}

impl Replay {
    pub fn new(opts: &AdmmOptions, n: usize, m: usize, p: usize) -> Replay {
        let nh = opts.qp.horizon;
        Replay {
            opts: opts.clone(),
            riccati: RiccatiQp::new(n, m, p, &opts.qp),
            z: QpSolution::zeros(n, m, p, nh),
            n,
            m,
            p,
        }
    }

    /// One C3 call; `project(iteration, knot, target, out)`. Returns the last projection's
    /// `(lambda, u)` per knot (the plan's forces and inputs), m x N and p x N.
    pub fn call(
        &mut self,
        inp: &CallInput,
        mut project: impl FnMut(usize, usize, &[f64], &mut [f64]),
    ) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, m, pu, opts) = (self.n, self.m, self.p, &self.opts);
        let nh = opts.qp.horizon;
        let nz = n + m + pu;
        self.riccati.set_lcs(&inp.lcs, &opts.qp);
        let mut dx = DMatrix::zeros(n, nh);
        for k in 0..nh {
            dx.column_mut(k).copy_from(&inp.x0);
        }
        let (mut dl, mut du) = (DMatrix::zeros(m, nh), DMatrix::zeros(pu, nh));
        let (mut wx, mut wl, mut wu) = (DMatrix::zeros(n, nh), DMatrix::zeros(m, nh), DMatrix::zeros(pu, nh));
        let te = DMatrix::zeros(m, nh);
        let mut g = 1.0;
        let (mut t, mut d) = (vec![0.0; nz], vec![0.0; nz]);
        for it in 0..opts.admm_iterations {
            let (tx, tl, tu) = (&dx - &wx, &dl - &wl, &du - &wu);
            let qi = QpInput {
                lcs: &inp.lcs,
                x0: &inp.x0,
                x_des: &inp.x_des,
                u_bar: &inp.u_bar,
                g_scale: g,
                t_x: &tx,
                t_lambda: &tl,
                t_u: &tu,
                t_eta: &te,
            };
            assert_eq!(self.riccati.solve(&opts.qp, &qi, &mut self.z), QpStatus::Solved);
            let z = &self.z;
            for k in 0..nh {
                for i in 0..n {
                    t[i] = z.x[(i, k)] + wx[(i, k)];
                }
                for j in 0..m {
                    t[n + j] = z.lambda[(j, k)] + wl[(j, k)];
                }
                for i in 0..pu {
                    t[n + m + i] = z.u[(i, k)] + wu[(i, k)];
                }
                project(it, k, &t, &mut d);
                for i in 0..n {
                    dx[(i, k)] = d[i];
                }
                for j in 0..m {
                    dl[(j, k)] = d[n + j];
                }
                for i in 0..pu {
                    du[(i, k)] = d[n + m + i];
                }
            }
            let rho = opts.rho;
            wx = (&wx + z.x.columns(0, nh) - &dx) / rho;
            wl = (&wl + z.lambda.columns(0, nh) - &dl) / rho;
            wu = (&wu + z.u.columns(0, nh) - &du) / rho;
            g *= rho;
        }
        (dl, du)
    }
}

/// The MIQP controller of the paper's tray parameters.
pub fn miqp_controller() -> C3Controller {
    let mut p = params();
    p.projection = ProjectionKind::Miqp;
    p.qp_backend = QpBackend::Riccati;
    C3Controller::new(p, Scene::tray_supports()).unwrap()
}

/// One C3 call's inputs per bench state (each state stepped once through a MIQP controller, in
/// order, so `u_bar` is the previous state's).
pub fn call_inputs() -> (C3Controller, Vec<CallInput>) {
    let mut ctl = miqp_controller();
    let mut out = vec![];
    for (x, xd) in states() {
        let u_bar = ctl.solver().u_bar().clone();
        let plan = ctl.step(&x, &xd, 0.0, 0.01).unwrap();
        let x0 = plan.x0.clone();
        out.push(CallInput { lcs: ctl.lcs().clone(), x0, x_des: DVector::from_column_slice(&xd), u_bar });
    }
    (ctl, out)
}

/// Collects the projection problems of one C3 call per bench state.
pub fn tray_knots() -> TrayKnots {
    let (ctl, calls) = call_inputs();
    let opts = ctl.solver().options().clone();
    let (n, m, pu) = (ctl.lcs().n(), ctl.lcs().m(), ctl.lcs().p());
    let weights = projection_weights(&opts);
    let mut mq = MiqpProjection::new(n, m, pu, opts.miqp.big_m, opts.miqp.box_bound, opts.miqp.max_nodes);
    mq.set_weights(&weights);
    let mut replay = Replay::new(&opts, n, m, pu);
    let mut out = TrayKnots { n, m, p: pu, opts: opts.clone(), weights, lcs: vec![], knots: vec![] };
    for (c, inp) in calls.into_iter().enumerate() {
        mq.set_lcs(&inp.lcs);
        let mut mode = vec![0u8; m];
        let knots = &mut out.knots;
        replay.call(&inp, |it, k, t, d| {
            mq.project(t, d, &mut mode, false);
            knots.push(Knot { lcs: c, iteration: it, knot: k, target: t.to_vec() });
        });
        out.lcs.push(inp.lcs);
    }
    out
}
