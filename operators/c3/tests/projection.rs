//! Projections: MIQP branch-and-bound vs brute-force enumeration of all modes (clarabel per mode);
//! C3+ closed form vs brute force per pair; both complementarity-feasible.
#![allow(clippy::needless_range_loop)]

mod common;

use common::Rng;
use nalgebra::{DMatrix, DVector};
use palmflow_c3::lcs::Lcs;
use palmflow_c3::projection::{MiqpProjection, MiqpStatus, c3plus_project};

struct Prob {
    lcs: Lcs,
    w: Vec<f64>,
    t: Vec<f64>,
}

fn random_prob(seed: u64, n: usize, m: usize, p: usize) -> Prob {
    let mut rng = Rng(seed);
    let l = DMatrix::from_fn(m, m, |_, _| rng.uniform(-0.6, 0.6));
    let mut lcs = Lcs::zeros(n, m, p, 0.1);
    lcs.e = DMatrix::from_fn(m, n, |_, _| rng.uniform(-1.0, 1.0));
    lcs.f = &l * l.transpose() + DMatrix::identity(m, m) * 0.05;
    lcs.h = DMatrix::from_fn(m, p, |_, _| rng.uniform(-1.0, 1.0));
    lcs.c = DVector::from_fn(m, |_, _| rng.uniform(-1.0, 1.0));
    let nz = n + m + p;
    let w = (0..nz).map(|_| rng.uniform(0.1, 3.0)).collect();
    let t = (0..nz).map(|_| rng.uniform(-1.5, 1.5)).collect();
    Prob { lcs, w, t }
}

const BIG_M: f64 = 1.0e3;
const BOX: f64 = 20.0;

/// Enumerates all 2^m modes, each a QP solved by clarabel; returns (best objective, argmin).
fn brute_force(pr: &Prob) -> (f64, DVector<f64>) {
    let l = &pr.lcs;
    let (n, m, p) = (l.e.ncols(), l.f.nrows(), l.h.ncols());
    let nz = n + m + p;
    let mut k = DMatrix::zeros(m, nz);
    k.columns_mut(0, n).copy_from(&l.e);
    k.columns_mut(n, m).copy_from(&l.f);
    k.columns_mut(n + m, p).copy_from(&l.h);
    let pm = DMatrix::from_diagonal(&DVector::from_iterator(nz, pr.w.iter().map(|w| 2.0 * w)));
    let q = DVector::from_iterator(nz, pr.w.iter().zip(&pr.t).map(|(w, t)| -2.0 * w * t));
    let cst: f64 = pr.w.iter().zip(&pr.t).map(|(w, t)| w * t * t).sum();
    let mut best = (f64::INFINITY, DVector::zeros(nz));
    for mode in 0..(1u32 << m) {
        let mut aeq = DMatrix::zeros(m, nz);
        let mut beq = DVector::zeros(m);
        let mut ain = DMatrix::zeros(2 * m + 2 * nz, nz);
        let mut bin = DVector::zeros(2 * m + 2 * nz);
        for j in 0..m {
            if mode & (1 << j) != 0 {
                // b_j = 1: lambda_j = 0, 0 <= eta_j <= M
                aeq[(j, n + j)] = 1.0;
                ain.row_mut(2 * j).copy_from(&(-k.row(j)));
                bin[2 * j] = l.c[j];
                ain.row_mut(2 * j + 1).copy_from(&k.row(j));
                bin[2 * j + 1] = BIG_M - l.c[j];
            } else {
                // b_j = 0: eta_j = 0, 0 <= lambda_j <= M
                aeq.row_mut(j).copy_from(&k.row(j));
                beq[j] = -l.c[j];
                ain[(2 * j, n + j)] = -1.0;
                ain[(2 * j + 1, n + j)] = 1.0;
                bin[2 * j + 1] = BIG_M;
            }
        }
        for i in 0..nz {
            ain[(2 * m + 2 * i, i)] = 1.0;
            bin[2 * m + 2 * i] = BOX;
            ain[(2 * m + 2 * i + 1, i)] = -1.0;
            bin[2 * m + 2 * i + 1] = BOX;
        }
        if let Some((y, obj)) = common::clarabel_qp(&pm, &q, &aeq, &beq, &ain, &bin)
            && obj + cst < best.0
        {
            best = (obj + cst, y);
        }
    }
    best
}

fn check_complementarity(pr: &Prob, d: &[f64]) {
    let l = &pr.lcs;
    let (n, m) = (l.e.ncols(), l.f.nrows());
    let dv = DVector::from_column_slice(d);
    let eta = &l.e * dv.rows(0, n) + &l.f * dv.rows(n, m) + &l.h * dv.rows(n + m, l.h.ncols()) + &l.c;
    for j in 0..m {
        let lam = d[n + j];
        assert!(lam >= -1e-8 && eta[j] >= -1e-8, "pair {j}: lambda {lam}, eta {}", eta[j]);
        assert!((lam * eta[j]).abs() < 1e-7, "pair {j}: lambda eta = {}", lam * eta[j]);
    }
}

#[test]
fn miqp_branch_and_bound_equals_brute_force_enumeration() {
    let mut nodes_total = 0;
    for (seed, m) in [(1u64, 3usize), (2, 4), (3, 5), (4, 6), (5, 6), (6, 7), (7, 8), (8, 8), (9, 10)] {
        let (n, p) = (3, 2);
        let pr = random_prob(seed * 101, n, m, p);
        let (j_bf, y_bf) = brute_force(&pr);
        assert!(j_bf.is_finite());
        let mut mq = MiqpProjection::new(n, m, p, BIG_M, BOX, 100_000);
        mq.set_lcs(&pr.lcs);
        mq.set_weights(&pr.w);
        let mut out = vec![0.0; n + m + p];
        let mut mode = vec![0u8; m];
        let (st, j) = mq.project(&pr.t, &mut out, &mut mode, false);
        nodes_total += mq.nodes;
        assert_eq!(st, MiqpStatus::Optimal);
        assert!((j - j_bf).abs() < 1e-6 * (1.0 + j_bf.abs()), "seed {seed} m {m}: B&B {j} vs brute force {j_bf}");
        let d: f64 = out.iter().zip(y_bf.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(d < 1e-4, "seed {seed}: argmin differs by {d}");
        check_complementarity(&pr, &out);
        // Warm start from the optimal mode gives the same answer.
        let mut out2 = vec![0.0; n + m + p];
        let (st2, j2) = mq.project(&pr.t, &mut out2, &mut mode, true);
        assert_eq!(st2, MiqpStatus::Optimal);
        assert!((j2 - j).abs() < 1e-9 * (1.0 + j.abs()));
    }
    assert!(nodes_total > 9, "the problems should need branching");
}

#[test]
fn c3plus_projection_equals_brute_force_per_pair() {
    let mut rng = Rng(77);
    let id = DMatrix::<f64>::identity(2, 2);
    for _ in 0..200 {
        let (a, e) = (rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0));
        let (wl, we) = (rng.uniform(0.01, 10.0), rng.uniform(0.01, 10.0));
        let (l, h) = c3plus_project(a, e, wl, we);
        assert!(l >= 0.0 && h >= 0.0 && l * h == 0.0, "not complementary: {l} {h}");
        let obj = |l: f64, h: f64| wl * (l - a).powi(2) + we * (h - e).powi(2);
        // Brute force: the two modes as QPs (clarabel).
        let pm = DMatrix::from_diagonal(&DVector::from_vec(vec![2.0 * wl, 2.0 * we]));
        let q = DVector::from_vec(vec![-2.0 * wl * a, -2.0 * we * e]);
        let mut best = f64::INFINITY;
        for zero in 0..2 {
            let mut aeq = DMatrix::zeros(1, 2);
            aeq[(0, zero)] = 1.0;
            let (y, _) = common::clarabel_qp(&pm, &q, &aeq, &DVector::zeros(1), &(-&id), &DVector::zeros(2)).unwrap();
            best = best.min(obj(y[0], y[1]));
        }
        assert!((obj(l, h) - best).abs() < 1e-7 * (1.0 + best), "closed form {} vs {best}", obj(l, h));
    }
}

#[test]
fn miqp_reports_infeasible_when_no_mode_fits_the_box() {
    // eta = lambda + 50 with the box |lambda| <= 20 => eta >= 30 > 0 forces lambda = 0, and
    // eta = -50 - x with x >= -20 ... make one pair impossible: eta = -50 + 0 lambda.
    let (n, m, p) = (1, 1, 1);
    let mut lcs = Lcs::zeros(n, m, p, 0.1);
    lcs.c[0] = -50.0;
    let mut mq = MiqpProjection::new(n, m, p, BIG_M, BOX, 1000);
    mq.set_lcs(&lcs);
    mq.set_weights(&[1.0, 1.0, 1.0]);
    let mut out = vec![0.0; 3];
    let mut mode = vec![0u8; 1];
    let (st, _) = mq.project(&[0.0, 0.0, 0.0], &mut out, &mut mode, false);
    assert_eq!(st, MiqpStatus::Infeasible);
}
