//! ADMM on the cart-pole with soft walls of the C3 paper (Aydinoglu et al.): after enough
//! iterations the plan (x from the final QP, u and lambda from the last projection) satisfies the
//! LCS dynamics and complementarity; both projections and both QP backends agree.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};
use palmflow_c3::admm::{AdmmOptions, C3Solver, SolveStatus, consensus_kind};
use palmflow_c3::lcs::Lcs;
use palmflow_c3::params::{MiqpParams, ProjectionKind, QpBackend};
use palmflow_c3::qp::{QpWeights, StateBound};

/// Cart-pole between two soft walls (C3 paper / DAIRLab cartpole_softwalls), dt = 0.01.
fn cartpole() -> Lcs {
    let (mp, mc, len_p, len_com, d1, d2, ks, g, dt) = (0.411, 0.978, 0.6, 0.4267, 0.35, -0.35, 100.0, 9.81, 0.01);
    let ac = DMatrix::from_row_slice(
        4,
        4,
        &[
            0.0,
            0.0,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            1.0,
            0.0,
            g * mp / mc,
            0.0,
            0.0,
            0.0,
            g * (mc + mp) / (len_com * mc),
            0.0,
            0.0,
        ],
    );
    let bc = DMatrix::from_column_slice(4, 1, &[0.0, 0.0, 1.0 / mc, 1.0 / (len_com * mc)]);
    let a1 = -1.0 / mc + len_p / (mc * len_com);
    let a2 = -1.0 / (mc * len_com) + len_p * (mc + mp) / (mc * mp * len_com * len_com);
    let dc = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, a1, -a1, a2, -a2]);
    let mut lcs = Lcs::zeros(4, 2, 1, dt);
    lcs.a = DMatrix::identity(4, 4) + ac * dt;
    lcs.b = bc * dt;
    lcs.d = dc * dt;
    lcs.e = DMatrix::from_row_slice(2, 4, &[-1.0, len_p, 0.0, 0.0, 1.0, -len_p, 0.0, 0.0]);
    lcs.f = DMatrix::identity(2, 2) / ks;
    lcs.c = DVector::from_column_slice(&[d1, -d2]);
    lcs
}

fn options(projection: ProjectionKind, backend: QpBackend, iters: usize) -> AdmmOptions {
    let (n, m, p, nh) = (4, 2, 1, 10);
    AdmmOptions {
        rho: 1.3,
        admm_iterations: iters,
        projection,
        backend,
        qp: QpWeights {
            horizon: nh,
            q: DVector::from_column_slice(&[10.0, 2.0, 1.0, 1.0]),
            r: DVector::from_element(p, 1.0),
            gamma: 1.0,
            g_x: DVector::from_element(n, 0.1),
            g_lambda: DVector::from_element(m, 0.1),
            g_u: DVector::from_element(p, 0.1),
            g_eta: DVector::from_element(m, 0.1),
            u_min: DVector::from_element(p, -20.0),
            u_max: DVector::from_element(p, 20.0),
            state_bounds: vec![StateBound { index: 0, lo: -0.6, hi: 0.6 }],
            consensus: consensus_kind(projection),
        },
        u_x: DVector::from_element(n, 1.0),
        u_lambda: DVector::from_element(m, 1.0),
        u_u: DVector::from_element(p, 1.0),
        u_eta: DVector::from_element(m, 1.0),
        miqp: MiqpParams::default(),
        warm_start: true,
    }
}

fn residuals(lcs: &Lcs, s: &C3Solver) -> (f64, f64) {
    let nh = s.plan_u.ncols();
    let mut dyn_res: f64 = 0.0;
    let mut comp: f64 = 0.0;
    for k in 0..nh {
        let x = s.plan_x.column(k).into_owned();
        let u = s.plan_u.column(k).into_owned();
        let l = s.plan_lambda.column(k).into_owned();
        let mut xn = DVector::zeros(4);
        lcs.next_state(&x, &u, &l, &mut xn);
        dyn_res = dyn_res.max((xn - s.plan_x.column(k + 1)).amax());
        let mut eta = DVector::zeros(2);
        lcs.gap(&x, &u, &l, &mut eta);
        for j in 0..2 {
            assert!(l[j] >= -1e-9, "lambda >= 0");
            comp = comp.max((-eta[j]).max(0.0)).max((l[j] * eta[j]).abs());
        }
    }
    (dyn_res, comp)
}

#[test]
fn cartpole_plan_satisfies_the_lcs_after_enough_iterations() {
    let lcs = cartpole();
    // Pole leaning into the right wall: the wall force is needed.
    let x0 = DVector::from_column_slice(&[0.1, -0.5, 0.5, -0.4]);
    let x_des = DVector::zeros(4);
    let mut plans = vec![];
    for projection in [ProjectionKind::C3Plus, ProjectionKind::Miqp] {
        for backend in [QpBackend::Riccati, QpBackend::Clarabel] {
            let opts = |iters: usize| {
                let mut o = options(projection, backend, iters);
                o.rho = 2.0;
                // eta = E x + F lambda + c with F = I/100: weigh eta ~ lambda / F^2 so that the
                // consensus on eta is as strong as on lambda (C3+ example configs use u_eta 1e4).
                o.qp.g_eta.fill(1000.0);
                o.u_eta.fill(1000.0);
                o
            };
            let mut few = C3Solver::new(opts(2), 4, 2, 1);
            assert_eq!(few.solve(&lcs, &x0, &x_des), SolveStatus::Solved);
            let (dyn_few, _) = residuals(&lcs, &few);
            let mut s = C3Solver::new(opts(40), 4, 2, 1);
            assert_eq!(s.solve(&lcs, &x0, &x_des), SolveStatus::Solved);
            let (dyn_res, comp) = residuals(&lcs, &s);
            assert!(dyn_res < 1e-3, "{projection:?}/{backend:?}: dynamics residual {dyn_res}");
            assert!(dyn_res < 0.1 * dyn_few, "iterations reduce the residual: {dyn_few} -> {dyn_res}");
            if projection == ProjectionKind::C3Plus {
                // The projection keeps x, so consensus makes the QP's states complementary too.
                assert!(dyn_res < 1e-5 && comp < 1e-5, "{backend:?}: dyn {dyn_res}, complementarity {comp}");
            }
            assert!(s.plan_lambda.iter().any(|&l| l > 1e-3), "the wall is used");
            plans.push((projection, backend, few.plan_x.clone(), few.plan_u.clone()));
        }
    }
    // Backends agree for the same projection (2-iteration solves; the 40-iteration nonconvex
    // iteration amplifies QP tolerance differences).
    for pair in plans.chunks(2) {
        let d = (&pair[0].2 - &pair[1].2).amax().max((&pair[0].3 - &pair[1].3).amax());
        assert!(d < 1e-4, "{:?}: Riccati vs clarabel plans differ by {d}", pair[0].0);
    }
}
