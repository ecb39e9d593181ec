//! Real per-knot projection problems of the tray task (N = 5, 7 contacts, 2 ADMM iterations):
//! seeded states along the task (the bench's), each stepped once through the controller to get
//! its LCS, `x0` and `u_bar`, then the C3 ADMM replayed here with the public Riccati QP so that
//! the projection targets `t = z + w` of every knot and iteration can be collected. The replay's
//! own projection is the crate's MIQP (it only decides the later targets; the tests check every
//! collected knot against oracles that share no code with it).
#![allow(dead_code)]
#![allow(clippy::needless_range_loop)]

pub mod old_miqp;

use nalgebra::{DMatrix, DVector};
use palmflow_c3::admm::AdmmOptions;
use palmflow_c3::lcs::Lcs;
use palmflow_c3::params::{C3Params, ProjectionKind, QpBackend};
use palmflow_c3::projection::MiqpProjection;
use palmflow_c3::qp::{QpInput, QpSolution, QpStatus};
use palmflow_c3::riccati::RiccatiQp;
use palmflow_c3::target::tray_target;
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
            let xd = tray_target(&target, &x, 0.6).unwrap();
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

/// Collects the projection problems of one C3 call per bench state.
pub fn tray_knots() -> TrayKnots {
    let mut p = params();
    p.projection = ProjectionKind::Miqp;
    p.qp_backend = QpBackend::Riccati;
    let mut ctl = C3Controller::new(p, Scene::tray_supports()).unwrap();
    let opts = ctl.solver().options().clone();
    let (n, m, pu) = (ctl.lcs().n(), ctl.lcs().m(), ctl.lcs().p());
    let nh = opts.qp.horizon;
    let weights = projection_weights(&opts);
    let mut mq = MiqpProjection::new(n, m, pu, opts.miqp.big_m, opts.miqp.box_bound, opts.miqp.max_nodes);
    mq.set_weights(&weights);
    let mut riccati = RiccatiQp::new(n, m, pu, &opts.qp);
    let mut out = TrayKnots { n, m, p: pu, opts: opts.clone(), weights, lcs: vec![], knots: vec![] };
    let nz = n + m + pu;
    for (x, xd) in states() {
        let u_bar = ctl.solver().u_bar().clone();
        let plan = ctl.step(&x, &xd, 0.0, 0.01).unwrap();
        let x0 = plan.x0.clone();
        let lcs = ctl.lcs().clone();
        let x_des = DVector::from_column_slice(&xd);
        riccati.set_lcs(&lcs, &opts.qp);
        mq.set_lcs(&lcs);
        let mut dx = DMatrix::zeros(n, nh);
        for k in 0..nh {
            dx.column_mut(k).copy_from(&x0);
        }
        let (mut dl, mut du) = (DMatrix::zeros(m, nh), DMatrix::zeros(pu, nh));
        let (mut wx, mut wl, mut wu) = (DMatrix::zeros(n, nh), DMatrix::zeros(m, nh), DMatrix::zeros(pu, nh));
        let te = DMatrix::zeros(m, nh);
        let mut z = QpSolution::zeros(n, m, pu, nh);
        let mut g = 1.0;
        for it in 0..opts.admm_iterations {
            let (tx, tl, tu) = (&dx - &wx, &dl - &wl, &du - &wu);
            let inp = QpInput {
                lcs: &lcs,
                x0: &x0,
                x_des: &x_des,
                u_bar: &u_bar,
                g_scale: g,
                t_x: &tx,
                t_lambda: &tl,
                t_u: &tu,
                t_eta: &te,
            };
            assert_eq!(riccati.solve(&opts.qp, &inp, &mut z), QpStatus::Solved);
            for k in 0..nh {
                let mut t = vec![0.0; nz];
                for i in 0..n {
                    t[i] = z.x[(i, k)] + wx[(i, k)];
                }
                for j in 0..m {
                    t[n + j] = z.lambda[(j, k)] + wl[(j, k)];
                }
                for i in 0..pu {
                    t[n + m + i] = z.u[(i, k)] + wu[(i, k)];
                }
                let mut d = vec![0.0; nz];
                let mut mode = vec![0u8; m];
                mq.project(&t, &mut d, &mut mode, false);
                for i in 0..n {
                    dx[(i, k)] = d[i];
                }
                for j in 0..m {
                    dl[(j, k)] = d[n + j];
                }
                for i in 0..pu {
                    du[(i, k)] = d[n + m + i];
                }
                out.knots.push(Knot { lcs: out.lcs.len(), iteration: it, knot: k, target: t });
            }
            let rho = opts.rho;
            wx = (&wx + z.x.columns(0, nh) - &dx) / rho;
            wl = (&wl + z.lambda.columns(0, nh) - &dl) / rho;
            wu = (&wu + z.u.columns(0, nh) - &du) / rho;
            g *= rho;
        }
        out.lcs.push(lcs);
    }
    out
}
