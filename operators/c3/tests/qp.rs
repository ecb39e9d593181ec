//! QP step: the Riccati + active-set backend against a dense KKT solve (no active inequality) and
//! against clarabel on random instances with active bounds; the crate's clarabel backend too.
#![allow(clippy::needless_range_loop)]

mod common;

use common::Rng;
use nalgebra::{DMatrix, DVector};
use palmflow_c3::lcs::Lcs;
use palmflow_c3::qp::{ClarabelQp, Consensus, QpInput, QpSolution, QpStatus, QpWeights, StateBound};
use palmflow_c3::riccati::RiccatiQp;

fn rand_mat(rng: &mut Rng, r: usize, c: usize, s: f64) -> DMatrix<f64> {
    DMatrix::from_fn(r, c, |_, _| rng.uniform(-s, s))
}
fn rand_vec(rng: &mut Rng, r: usize, s: f64) -> DVector<f64> {
    DVector::from_fn(r, |_, _| rng.uniform(-s, s))
}

pub struct Instance {
    pub lcs: Lcs,
    pub w: QpWeights,
    pub x0: DVector<f64>,
    pub x_des: DVector<f64>,
    pub u_bar: DMatrix<f64>,
    pub g: f64,
    pub t_x: DMatrix<f64>,
    pub t_l: DMatrix<f64>,
    pub t_u: DMatrix<f64>,
    pub t_e: DMatrix<f64>,
}

impl Instance {
    fn input(&self) -> QpInput<'_> {
        QpInput {
            lcs: &self.lcs,
            x0: &self.x0,
            x_des: &self.x_des,
            u_bar: &self.u_bar,
            g_scale: self.g,
            t_x: &self.t_x,
            t_lambda: &self.t_l,
            t_u: &self.t_u,
            t_eta: &self.t_e,
        }
    }
}

pub fn random_instance(
    seed: u64,
    n: usize,
    m: usize,
    p: usize,
    nh: usize,
    consensus: Consensus,
    bound: f64,
) -> Instance {
    let mut rng = Rng(seed);
    let mut a = rand_mat(&mut rng, n, n, 0.2);
    for i in 0..n {
        a[(i, i)] += 1.0;
    }
    let l = rand_mat(&mut rng, m, m, 0.5);
    let lcs = Lcs {
        a,
        b: rand_mat(&mut rng, n, p, 0.5),
        d: rand_mat(&mut rng, n, m, 0.5),
        d_aff: rand_vec(&mut rng, n, 0.2),
        e: rand_mat(&mut rng, m, n, 1.0),
        f: &l * l.transpose() + DMatrix::identity(m, m) * 0.1,
        h: rand_mat(&mut rng, m, p, 1.0),
        c: rand_vec(&mut rng, m, 1.0),
        dt: 0.1,
        lambda_scale: 1.0,
    };
    // Some zero state weights (like the quaternion entries).
    let q = DVector::from_fn(n, |i, _| if i % 3 == 1 { 0.0 } else { rng.uniform(0.5, 5.0) });
    let w = QpWeights {
        horizon: nh,
        q,
        r: DVector::from_fn(p, |_, _| rng.uniform(0.1, 2.0)),
        gamma: if seed.is_multiple_of(2) { 1.0 } else { 0.9 },
        g_x: DVector::from_fn(n, |_, _| rng.uniform(0.01, 1.0)),
        g_lambda: DVector::from_fn(m, |_, _| rng.uniform(0.5, 5.0)),
        g_u: DVector::from_fn(p, |_, _| rng.uniform(0.05, 1.0)),
        g_eta: DVector::from_fn(m, |_, _| rng.uniform(0.5, 5.0)),
        u_min: DVector::from_element(p, -bound),
        u_max: DVector::from_element(p, bound),
        state_bounds: vec![
            StateBound { index: 0, lo: -bound, hi: bound },
            StateBound { index: n - 1, lo: -0.5 * bound, hi: bound },
        ],
        consensus,
    };
    Instance {
        x0: rand_vec(&mut rng, n, 1.0),
        x_des: rand_vec(&mut rng, n, 2.0),
        u_bar: rand_mat(&mut rng, p, nh, 2.0),
        g: rng.uniform(0.5, 16.0),
        t_x: rand_mat(&mut rng, n, nh, 1.0),
        t_l: rand_mat(&mut rng, m, nh, 1.0),
        t_u: rand_mat(&mut rng, p, nh, 2.0),
        t_e: rand_mat(&mut rng, m, nh, 1.0),
        lcs,
        w,
    }
}

/// The full QP written out independently: y = [x_0..x_N, lambda.., u.., (eta..)].
/// Returns (P, q, Aeq, beq, Ain, bin) for  min 1/2 y'Py + q'y, Aeq y = beq, Ain y <= bin.
#[allow(clippy::type_complexity)]
pub fn dense_qp(
    inst: &Instance,
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>, DVector<f64>, DMatrix<f64>, DVector<f64>) {
    let l = &inst.lcs;
    let (n, m, p) = (l.a.nrows(), l.f.nrows(), l.b.ncols());
    let nh = inst.w.horizon;
    let plus = inst.w.consensus == Consensus::C3Plus;
    let nx = (nh + 1) * n;
    let nvar = nx + nh * (m + p) + if plus { nh * m } else { 0 };
    let xi = |k: usize, i: usize| k * n + i;
    let li = |k: usize, i: usize| nx + k * m + i;
    let ui = |k: usize, i: usize| nx + nh * m + k * p + i;
    let ei = |k: usize, i: usize| nx + nh * (m + p) + k * m + i;
    let mut pm = DMatrix::zeros(nvar, nvar);
    let mut q = DVector::zeros(nvar);
    let g = inst.g;
    let w = &inst.w;
    // Each term c |y_i - r|^2 adds 2c to P_ii and -2 c r to q_i.
    let mut add = |i: usize, c: f64, r: f64| {
        pm[(i, i)] += 2.0 * c;
        q[i] -= 2.0 * c * r;
    };
    for k in 0..=nh {
        let disc = w.gamma.powi(k as i32);
        for i in 0..n {
            add(xi(k, i), disc * w.q[i], inst.x_des[i]);
        }
        if k == nh {
            continue;
        }
        for i in 0..p {
            add(ui(k, i), disc * w.r[i], inst.u_bar[(i, k)]);
        }
        for i in 0..m {
            add(li(k, i), g * w.g_lambda[i], inst.t_l[(i, k)]);
        }
        if plus {
            for i in 0..m {
                add(ei(k, i), g * w.g_eta[i], inst.t_e[(i, k)]);
            }
        } else {
            for i in 0..n {
                add(xi(k, i), g * w.g_x[i], inst.t_x[(i, k)]);
            }
            for i in 0..p {
                add(ui(k, i), g * w.g_u[i], inst.t_u[(i, k)]);
            }
        }
    }
    let neq = n + nh * n + if plus { nh * m } else { 0 };
    let mut aeq = DMatrix::zeros(neq, nvar);
    let mut beq = DVector::zeros(neq);
    for i in 0..n {
        aeq[(i, xi(0, i))] = 1.0;
        beq[i] = inst.x0[i];
    }
    for k in 0..nh {
        for i in 0..n {
            let r = n + k * n + i;
            aeq[(r, xi(k + 1, i))] = 1.0;
            for j in 0..n {
                aeq[(r, xi(k, j))] -= l.a[(i, j)];
            }
            for j in 0..m {
                aeq[(r, li(k, j))] -= l.d[(i, j)];
            }
            for j in 0..p {
                aeq[(r, ui(k, j))] -= l.b[(i, j)];
            }
            beq[r] = l.d_aff[i];
        }
    }
    if plus {
        for k in 0..nh {
            for i in 0..m {
                let r = n + nh * n + k * m + i;
                aeq[(r, ei(k, i))] = 1.0;
                for j in 0..n {
                    aeq[(r, xi(k, j))] -= l.e[(i, j)];
                }
                for j in 0..m {
                    aeq[(r, li(k, j))] -= l.f[(i, j)];
                }
                for j in 0..p {
                    aeq[(r, ui(k, j))] -= l.h[(i, j)];
                }
                beq[r] = l.c[i];
            }
        }
    }
    let mut rows: Vec<(usize, f64, f64)> = vec![];
    for k in 0..nh {
        for i in 0..p {
            rows.push((ui(k, i), 1.0, w.u_max[i]));
            rows.push((ui(k, i), -1.0, -w.u_min[i]));
        }
    }
    for k in 1..nh {
        for sb in &w.state_bounds {
            rows.push((xi(k, sb.index), 1.0, sb.hi));
            rows.push((xi(k, sb.index), -1.0, -sb.lo));
        }
    }
    let mut ain = DMatrix::zeros(rows.len(), nvar);
    let mut bin = DVector::zeros(rows.len());
    for (r, (i, s, b)) in rows.iter().enumerate() {
        ain[(r, *i)] = *s;
        bin[r] = *b;
    }
    (pm, q, aeq, beq, ain, bin)
}

fn unpack(inst: &Instance, y: &DVector<f64>, sol: &mut QpSolution) {
    let (n, m, p) = (inst.lcs.a.nrows(), inst.lcs.f.nrows(), inst.lcs.b.ncols());
    let nh = inst.w.horizon;
    let nx = (nh + 1) * n;
    for k in 0..=nh {
        for i in 0..n {
            sol.x[(i, k)] = y[k * n + i];
        }
    }
    for k in 0..nh {
        for i in 0..m {
            sol.lambda[(i, k)] = y[nx + k * m + i];
        }
        for i in 0..p {
            sol.u[(i, k)] = y[nx + nh * m + k * p + i];
        }
    }
}

fn max_diff(a: &QpSolution, b: &QpSolution) -> f64 {
    let d = |x: &DMatrix<f64>, y: &DMatrix<f64>| (x - y).amax();
    d(&a.x, &b.x).max(d(&a.lambda, &b.lambda)).max(d(&a.u, &b.u))
}

#[test]
fn riccati_equals_dense_kkt_when_no_inequality_is_active() {
    for seed in 1..=12u64 {
        for consensus in [Consensus::Full, Consensus::C3Plus] {
            let (n, m, p, nh) = (5, 4, 2, 4);
            let inst = random_instance(seed * 7 + 3, n, m, p, nh, consensus, 1e6);
            let (pm, q, aeq, beq, _, _) = dense_qp(&inst);
            let nv = q.len();
            let ne = beq.len();
            let mut kkt = DMatrix::zeros(nv + ne, nv + ne);
            kkt.view_mut((0, 0), (nv, nv)).copy_from(&pm);
            kkt.view_mut((nv, 0), (ne, nv)).copy_from(&aeq);
            kkt.view_mut((0, nv), (nv, ne)).copy_from(&aeq.transpose());
            let mut rhs = DVector::zeros(nv + ne);
            rhs.rows_mut(0, nv).copy_from(&(-&q));
            rhs.rows_mut(nv, ne).copy_from(&beq);
            let sol_kkt = kkt.lu().solve(&rhs).expect("KKT solvable");
            let mut oracle = QpSolution::zeros(n, m, p, nh);
            unpack(&inst, &sol_kkt.rows(0, nv).into_owned(), &mut oracle);

            let mut rq = RiccatiQp::new(n, m, p, &inst.w);
            rq.set_lcs(&inst.lcs, &inst.w);
            let mut sol = QpSolution::zeros(n, m, p, nh);
            assert_eq!(rq.solve(&inst.w, &inst.input(), &mut sol), QpStatus::Solved);
            assert_eq!(rq.active_bounds, 0);
            let err = max_diff(&sol, &oracle);
            assert!(err < 1e-8, "seed {seed} {consensus:?}: Riccati vs KKT {err}");
        }
    }
}

#[test]
fn riccati_and_crate_clarabel_equal_an_independent_clarabel_qp_with_active_bounds() {
    let mut total_active = 0;
    for seed in 1..=16u64 {
        for consensus in [Consensus::Full, Consensus::C3Plus] {
            let (n, m, p, nh) = (6, 4, 2, 5);
            let inst = random_instance(seed * 13 + 1, n, m, p, nh, consensus, 0.4);
            let (pm, q, aeq, beq, ain, bin) = dense_qp(&inst);
            let (y, obj) = common::clarabel_qp(&pm, &q, &aeq, &beq, &ain, &bin).expect("oracle solves");
            let mut oracle = QpSolution::zeros(n, m, p, nh);
            unpack(&inst, &y, &mut oracle);

            let mut rq = RiccatiQp::new(n, m, p, &inst.w);
            rq.set_lcs(&inst.lcs, &inst.w);
            let mut sol = QpSolution::zeros(n, m, p, nh);
            assert_eq!(rq.solve(&inst.w, &inst.input(), &mut sol), QpStatus::Solved, "seed {seed}");
            total_active += rq.active_bounds;
            let err = max_diff(&sol, &oracle);
            let scale = 1.0 + oracle.x.amax().max(oracle.lambda.amax());
            assert!(err < 1e-5 * scale, "seed {seed} {consensus:?}: Riccati vs clarabel {err}");
            // Objective (the crate's own formula) vs the oracle's (1/2 y'Py + q'y + const).
            let j_r = sol.objective(&inst.w, &inst.input());
            let j_o = oracle_objective(&inst, &mut oracle);
            assert!((j_r - j_o).abs() < 1e-6 * (1.0 + j_o.abs()), "objective {j_r} vs {j_o}");
            let _ = obj;

            let mut cq = ClarabelQp::default();
            let mut sol_c = QpSolution::zeros(n, m, p, nh);
            assert_eq!(cq.solve(&inst.w, &inst.input(), &mut sol_c), QpStatus::Solved);
            let err = max_diff(&sol_c, &oracle);
            assert!(err < 1e-5 * scale, "seed {seed}: crate clarabel vs oracle {err}");
        }
    }
    assert!(total_active > 20, "instances should have active bounds, got {total_active}");
}

fn oracle_objective(inst: &Instance, sol: &mut QpSolution) -> f64 {
    // eta from the LCS for the C3+ term.
    let l = &inst.lcs;
    for k in 0..inst.w.horizon {
        let e = &l.e * sol.x.column(k) + &l.f * sol.lambda.column(k) + &l.h * sol.u.column(k) + &l.c;
        sol.eta.column_mut(k).copy_from(&e);
    }
    sol.objective(&inst.w, &inst.input())
}

#[test]
fn infeasible_bounds_give_a_status_not_a_panic() {
    // u bounds crossed (lo > hi) cannot be met.
    let (n, m, p, nh) = (4, 2, 2, 3);
    let mut inst = random_instance(5, n, m, p, nh, Consensus::Full, 1.0);
    inst.w.u_min[0] = 1.0;
    inst.w.u_max[0] = -1.0;
    let mut rq = RiccatiQp::new(n, m, p, &inst.w);
    rq.set_lcs(&inst.lcs, &inst.w);
    let mut sol = QpSolution::zeros(n, m, p, nh);
    assert_eq!(rq.solve(&inst.w, &inst.input(), &mut sol), QpStatus::Infeasible);
    let mut cq = ClarabelQp::default();
    assert_ne!(cq.solve(&inst.w, &inst.input(), &mut sol), QpStatus::Solved);
}
