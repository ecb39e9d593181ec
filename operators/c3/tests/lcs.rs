//! LCS factory: A, B, d vs finite differences of the simple model's discrete step; phi and
//! Jacobians vs geometry by hand; a resting tray's one-step LCP (Lemke) balances its weight.
#![allow(clippy::needless_range_loop)]

mod common;

use nalgebra::DVector;
use palmflow_c3::PlantModel;
use palmflow_c3::dynamics::{self, NX};
use palmflow_c3::lcs::{LcsFactory, RAYS_PER_CONTACT};
use palmflow_c3::scene::Scene;

const DT: f64 = 0.075;
// The paper's bodies (Table II), written out: EE 0.37 kg; tray a uniform 1 kg cylinder of radius
// 0.228 m and height 0.022 m.
const EE_MASS: f64 = 0.37;
const TRAY_MASS: f64 = 1.0;

fn tray_inertia_diag() -> [f64; 3] {
    let (r, h) = (0.228f64, 0.022f64);
    let ixx = TRAY_MASS * (3.0 * r * r + h * h) / 12.0;
    [ixx, ixx, 0.5 * TRAY_MASS * r * r]
}
const MU: [f64; 7] = [0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1];

fn resting_state() -> Vec<f64> {
    let mut x = vec![0.0; NX];
    x[0..3].copy_from_slice(&[0.55, 0.0, 0.45]);
    x[3..7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    x[7..10].copy_from_slice(&[0.7, 0.0, 0.485]);
    x
}

/// A tilted, spinning, moving state.
fn moving_state() -> Vec<f64> {
    let mut x = resting_state();
    let (ang, ax) = (0.3f64, [0.2f64, -0.5, 0.84]);
    let n = (ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]).sqrt();
    let s = (ang / 2.0).sin();
    x[3..7].copy_from_slice(&[(ang / 2.0).cos(), s * ax[0] / n, s * ax[1] / n, s * ax[2] / n]);
    x[10..13].copy_from_slice(&[0.3, -0.2, 0.5]);
    x[13..16].copy_from_slice(&[1.5, -2.0, 3.0]);
    x[16..19].copy_from_slice(&[0.1, 0.4, -0.3]);
    x
}

#[test]
fn a_b_d_match_finite_differences_of_the_discrete_step() {
    let model = PlantModel::default();
    for x in [resting_state(), moving_state()] {
        let scene = Scene::tray_supports();
        let mut fac = LcsFactory::new(&scene, &MU, DT).unwrap();
        let mut lcs = fac.empty_lcs();
        fac.build(&x, &mut lcs).unwrap();
        let u0 = [0.0; 3];
        let h = 1e-6;
        let mut max_err: f64 = 0.0;
        for j in 0..NX {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[j] += h;
            xm[j] -= h;
            let col = (dynamics::discrete_step(&model, &xp, &u0, DT) - dynamics::discrete_step(&model, &xm, &u0, DT))
                / (2.0 * h);
            for i in 0..NX {
                max_err = max_err.max((col[i] - lcs.a[(i, j)]).abs());
            }
        }
        assert!(max_err < 1e-7, "A vs finite differences: max error {max_err}");
        let mut max_b: f64 = 0.0;
        for j in 0..3 {
            let mut up = u0;
            let mut um = u0;
            up[j] += 1e-3;
            um[j] -= 1e-3;
            let col =
                (dynamics::discrete_step(&model, &x, &up, DT) - dynamics::discrete_step(&model, &x, &um, DT)) / 2e-3;
            for i in 0..NX {
                max_b = max_b.max((col[i] - lcs.b[(i, j)]).abs());
            }
        }
        assert!(max_b < 1e-9, "B vs finite differences: {max_b}");
        // Affine term: the first-order model reproduces the step near x* to second order.
        let xs = DVector::from_column_slice(&x);
        let step0 = dynamics::discrete_step(&model, &x, &u0, DT);
        let lin0 = &lcs.a * &xs + &lcs.d_aff;
        for i in 0..NX {
            assert!((lin0[i] - step0[i]).abs() < 1e-12, "d: row {i}");
        }
        let mut dx = DVector::zeros(NX);
        for i in 0..NX {
            dx[i] = 1e-4 * ((i as f64) * 0.37).sin();
        }
        let x1: Vec<f64> = (&xs + &dx).iter().copied().collect();
        let u1 = [0.4, -0.2, 3.0];
        let step1 = dynamics::discrete_step(&model, &x1, &u1, DT);
        let lin1 = &lcs.a * (&xs + &dx) + &lcs.b * DVector::from_column_slice(&u1) + &lcs.d_aff;
        let err = (0..NX).map(|i| (lin1[i] - step1[i]).abs()).fold(0.0, f64::max);
        assert!(err < 1e-6, "linear model error near x*: {err}");
    }
}

#[test]
fn phi_and_jacobians_match_hand_geometry_for_a_tray_on_the_supports() {
    let x = resting_state();
    let scene = Scene::tray_supports();
    let mut fac = LcsFactory::new(&scene, &MU, DT).unwrap();
    fac.compute_contacts(&x).unwrap();
    let cs = fac.contacts();
    // Support points: world (x, y, 0.473), r = 1 mm; tray bottom at 0.474 => phi = 0, n = -z.
    let supports = [(0.6, 0.15), (0.7, 0.15), (0.6, -0.15), (0.7, -0.15)];
    for (k, (sx, sy)) in supports.iter().enumerate() {
        let c = &cs[3 + k];
        assert!(c.point.phi.abs() < 1e-12, "support {k} phi {}", c.point.phi);
        assert!((c.point.n_w_ba - nalgebra::Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((c.point.p_w_b - nalgebra::Vector3::new(*sx, *sy, 0.474)).norm() < 1e-12);
        // J_n: tray up-velocity opens the gap; w x r with r = p_b - p_tray.
        let (rx, ry) = (sx - 0.7, *sy);
        let jn = c.point.n_w_ba.transpose() * c.j_rel;
        let expect = [0.0, 0.0, 0.0, ry, -rx, 0.0, 0.0, 0.0, 1.0];
        for i in 0..9 {
            assert!((jn[i] - expect[i]).abs() < 1e-12, "support {k} J_n[{i}] = {} vs {}", jn[i], expect[i]);
        }
        // Tangential rows: t1 = x, t2 = n x t1 = -y; J_t1 = v_A - v_B along x.
        let jt1 = c.t1.transpose() * c.j_rel;
        let expect_t1 = [0.0, 0.0, 0.0, 0.0, 0.011, ry, -1.0, 0.0, 0.0];
        for i in 0..9 {
            assert!((jt1[i] - expect_t1[i]).abs() < 1e-12, "support {k} J_t1[{i}] = {}", jt1[i]);
        }
    }
    // EE rim sphere 0 at (0.55 + 0.0725, 0, 0.454): phi = 0.474 - 0.455 = 0.019.
    let c = &cs[0];
    assert!((c.point.phi - 0.019).abs() < 1e-12, "EE phi {}", c.point.phi);
    assert!((c.point.p_w_a - nalgebra::Vector3::new(0.6225, 0.0, 0.455)).norm() < 1e-12);
    let jn = c.point.n_w_ba.transpose() * c.j_rel;
    let rx: f64 = 0.6225 - 0.7;
    let expect = [0.0, 0.0, -1.0, 0.0, -rx, 0.0, 0.0, 0.0, 1.0];
    for i in 0..9 {
        assert!((jn[i] - expect[i]).abs() < 1e-12, "EE J_n[{i}] = {}", jn[i]);
    }
    // Rim spheres 1, 2 at 120 degrees.
    for (k, sgn) in [(1usize, 1.0f64), (2, -1.0)] {
        let p = cs[k].point.p_w_a;
        assert!((p.x - (0.55 - 0.03625)).abs() < 1e-9 && (p.y - sgn * 0.0725 * 0.75f64.sqrt()).abs() < 1e-9);
        assert!((cs[k].point.phi - 0.019).abs() < 1e-12);
    }

    // LCS rows at x* (unscaled): support rows phi/dt + J_c v_free = -g dt; EE rows phi/dt.
    let mut lcs = fac.empty_lcs();
    fac.build(&x, &mut lcs).unwrap();
    let xs = DVector::from_column_slice(&x);
    let row = (&lcs.e * &xs + &lcs.c) * lcs.lambda_scale;
    for j in 0..3 * RAYS_PER_CONTACT {
        assert!((row[j] - 0.019 / DT).abs() < 1e-9, "EE row {j}: {}", row[j]);
    }
    for j in 3 * RAYS_PER_CONTACT..7 * RAYS_PER_CONTACT {
        assert!((row[j] + 9.81 * DT).abs() < 1e-9, "support row {j}: {}", row[j]);
    }
    // F = dt J_c M^-1 J_c^T for support 0's first edge, by hand: J_c = J_n + mu J_t1.
    let ib = tray_inertia_diag();
    let (rx, ry) = (-0.1, 0.15);
    let jc = [ry, -rx + 0.1 * 0.011, 0.1 * ry, -0.1, 0.0, 1.0]; // [w(3), v_tray(3)]
    let f_hand = DT
        * (jc[0] * jc[0] / ib[0]
            + jc[1] * jc[1] / ib[1]
            + jc[2] * jc[2] / ib[2]
            + (jc[3] * jc[3] + jc[4] * jc[4] + jc[5] * jc[5]) / TRAY_MASS);
    let r = 3 * RAYS_PER_CONTACT;
    assert!((lcs.f[(r, r)] - f_hand).abs() < 1e-12, "F hand {} vs {}", f_hand, lcs.f[(r, r)]);
}

#[test]
fn resting_tray_lcp_balances_its_weight_and_stays_at_rest() {
    let x = resting_state();
    let scene = Scene::tray_supports();
    let mut fac = LcsFactory::new(&scene, &MU, DT).unwrap();
    let mut lcs = fac.empty_lcs();
    fac.build(&x, &mut lcs).unwrap();
    let xs = DVector::from_column_slice(&x);
    let u = DVector::from_column_slice(&[0.0, 0.0, EE_MASS * 9.81]);
    let q = &lcs.e * &xs + &lcs.h * &u + &lcs.c;
    let lam = common::lemke(&lcs.f, &q).expect("Lemke found no solution");
    let w = &lcs.f * &lam + &q;
    for j in 0..lam.len() {
        assert!(lam[j] >= -1e-9 && w[j] >= -1e-9, "infeasible at {j}: {} {}", lam[j], w[j]);
        assert!((lam[j] * w[j]).abs() < 1e-8, "complementarity at {j}");
    }
    let lam_phys = &lam * lcs.lambda_scale;
    let ee_force: f64 = lam_phys.rows(0, 12).sum();
    assert!(ee_force.abs() < 1e-9, "EE out of contact carries {ee_force}");
    let normal: f64 = lam_phys.rows(12, 16).sum();
    assert!((normal - TRAY_MASS * 9.81).abs() < 1e-6, "support normal {normal} vs weight");
    let x_next = &lcs.a * &xs + &lcs.b * &u + &lcs.d * &lam + &lcs.d_aff;
    let err = (&x_next - &xs).amax();
    assert!(err < 1e-9, "tray/EE moved: {err}");
}
