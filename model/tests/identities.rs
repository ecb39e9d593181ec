//! Identities on seeded random configurations, for the Panda (with armature) and a branched
//! tree with every joint kind: CRBA vs RNEA columns, ABA inverts RNEA, M symmetric positive
//! definite, power balance, Jacobians vs finite differences of forward kinematics (all three
//! reference frames), Jdot v vs finite differences of J(q(t)) v, velocities vs J v.

mod common;

use common::{Rng, branched, panda, panda_with_disk};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3, Vector6};
use palmflow_model::{
    Data, FrameId, Model, PANDA_REFLECTED_INERTIA, ReferenceFrame, aba, crba, forward_kinematics, gravity,
    nonlinear_effects, rnea,
};

const FRAMES: [ReferenceFrame; 3] = [ReferenceFrame::Local, ReferenceFrame::World, ReferenceFrame::LocalWorldAligned];

fn models() -> Vec<(&'static str, Model)> {
    vec![
        ("panda", panda()),
        ("panda+armature", panda().with_armature(&PANDA_REFLECTED_INERTIA).unwrap()),
        ("panda_with_disk", panda_with_disk()),
        ("branched", branched()),
    ]
}

fn mass_matrix(model: &Model, data: &mut Data, q: &[f64]) -> DMatrix<f64> {
    crba(model, data, q).unwrap().clone()
}

fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let err = (x - y).abs() / x.abs().max(1.0);
        assert!(err <= tol, "{what}[{i}]: {x} vs {y} (scaled error {err:e} > {tol:e})");
    }
}

#[test]
fn crba_equals_rnea_columns_minus_nonlinear_effects() {
    let mut rng = Rng::new(1);
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let nv = model.nv();
        for _ in 0..10 {
            let q = rng.configuration(&model);
            let v = rng.vector(nv, -2.0, 2.0);
            let m = mass_matrix(&model, &mut data, &q);
            let nle = nonlinear_effects(&model, &mut data, &q, &v).unwrap().clone();
            for k in 0..nv {
                let mut e = vec![0.0; nv];
                e[k] = 1.0;
                let col = rnea(&model, &mut data, &q, &v, &e).unwrap() - &nle;
                assert_close(&format!("{name} M column {k}"), m.column(k).as_slice(), col.as_slice(), 1e-12);
            }
            // g = rnea(q, 0, 0) and nle(q, 0) = g.
            let g = gravity(&model, &mut data, &q).unwrap().clone();
            let nle0 = nonlinear_effects(&model, &mut data, &q, &vec![0.0; nv]).unwrap();
            assert_close(&format!("{name} g"), g.as_slice(), nle0.as_slice(), 1e-13);
        }
    }
}

#[test]
fn aba_inverts_rnea_and_m_is_symmetric_positive_definite() {
    let mut rng = Rng::new(2);
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let nv = model.nv();
        for _ in 0..20 {
            let q = rng.configuration(&model);
            let v = rng.vector(nv, -2.0, 2.0);
            let a = rng.vector(nv, -10.0, 10.0);
            let tau = rnea(&model, &mut data, &q, &v, &a).unwrap().clone();
            let qdd = aba(&model, &mut data, &q, &v, tau.as_slice()).unwrap();
            assert_close(&format!("{name} aba(rnea(a))"), qdd.as_slice(), &a, 1e-10);

            let m = mass_matrix(&model, &mut data, &q);
            assert!((&m - m.transpose()).amax() == 0.0, "{name}: M not exactly symmetric");
            let eig = m.clone().symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{name}: M not positive definite, eigenvalues {eig}");
            // Forward dynamics agrees with solving M qdd = tau - nle.
            let tau2 = DVector::from_vec(rng.vector(nv, -20.0, 20.0));
            let nle = nonlinear_effects(&model, &mut data, &q, &v).unwrap().clone();
            let qdd_solve = m.clone().cholesky().unwrap().solve(&(&tau2 - &nle));
            let qdd = aba(&model, &mut data, &q, &v, tau2.as_slice()).unwrap();
            assert_close(&format!("{name} aba vs solve"), qdd.as_slice(), qdd_solve.as_slice(), 1e-9);
        }
    }
}

#[test]
fn armature_adds_to_the_diagonal_only() {
    let plain = panda();
    let arm = panda().with_armature(&PANDA_REFLECTED_INERTIA).unwrap();
    let (mut d1, mut d2) = (Data::new(&plain), Data::new(&arm));
    let q = [0.3, -0.4, 0.2, -2.1, 0.5, 1.9, -0.3];
    let diff = mass_matrix(&arm, &mut d2, &q) - mass_matrix(&plain, &mut d1, &q);
    let expected = DMatrix::from_diagonal(&DVector::from_row_slice(&PANDA_REFLECTED_INERTIA));
    assert!((diff - expected).amax() < 1e-15);
}

#[test]
fn power_balance_coriolis_is_half_mdot() {
    // v^T (C v) = 1/2 v^T Mdot v: the Coriolis/centrifugal forces do no net work beyond the
    // change of kinetic energy. Mdot by central differences along q(t) = q + t v.
    let mut rng = Rng::new(3);
    let h = 1e-6;
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let nv = model.nv();
        for _ in 0..10 {
            let q = rng.configuration(&model);
            let v = DVector::from_vec(rng.vector(nv, -2.0, 2.0));
            let qp: Vec<f64> = q.iter().zip(v.iter()).map(|(a, b)| a + h * b).collect();
            let qm: Vec<f64> = q.iter().zip(v.iter()).map(|(a, b)| a - h * b).collect();
            let mdot = (mass_matrix(&model, &mut data, &qp) - mass_matrix(&model, &mut data, &qm)) / (2.0 * h);
            let nle = nonlinear_effects(&model, &mut data, &q, v.as_slice()).unwrap().clone();
            let g = gravity(&model, &mut data, &q).unwrap().clone();
            let lhs = v.dot(&(nle - g));
            let rhs = 0.5 * v.dot(&(mdot * &v));
            assert!((lhs - rhs).abs() < 1e-6 * rhs.abs().max(1.0), "{name}: {lhs} vs {rhs}");
        }
    }
}

/// Position and rotation of the point frame (origin `p_f`, axes of `f`) at `q`.
fn point_pose(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    f: FrameId,
    p_f: &Vector3<f64>,
) -> (Vector3<f64>, Matrix3<f64>) {
    let zero = vec![0.0; model.nv()];
    let kin = forward_kinematics(model, data, q, &zero).unwrap();
    (kin.point_position(f, p_f), kin.frame_rotation(f))
}

fn jacobian(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
    f: FrameId,
    p_f: &Vector3<f64>,
    rf: ReferenceFrame,
) -> Matrix6xX<f64> {
    let mut j = Matrix6xX::zeros(model.nv());
    let mut kin = forward_kinematics(model, data, q, v).unwrap();
    kin.point_jacobian(f, p_f, rf, &mut j);
    j
}

fn test_frames(model: &Model) -> Vec<(FrameId, Vector3<f64>)> {
    // Every frame, with a point offset, plus the origin of the last one.
    let mut out: Vec<(FrameId, Vector3<f64>)> =
        model.frames().iter().map(|fr| (model.frame(&fr.name).unwrap(), Vector3::new(0.03, -0.05, 0.107))).collect();
    out.push((FrameId::clone(&out.last().unwrap().0), Vector3::zeros()));
    out
}

#[test]
fn jacobians_match_finite_differences_of_forward_kinematics() {
    let mut rng = Rng::new(4);
    let h = 1e-6;
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let nv = model.nv();
        for _ in 0..4 {
            let q = rng.configuration(&model);
            for (f, p_f) in test_frames(&model) {
                let (p0, r0) = point_pose(&model, &mut data, &q, f, &p_f);
                let mut fd_lwa = Matrix6xX::zeros(nv);
                for k in 0..nv {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[k] += h;
                    qm[k] -= h;
                    let (pp, rp) = point_pose(&model, &mut data, &qp, f, &p_f);
                    let (pm, rm) = point_pose(&model, &mut data, &qm, f, &p_f);
                    let lin = (pp - pm) / (2.0 * h);
                    let omega_skew = (rp - rm) / (2.0 * h) * r0.transpose();
                    let ang = Vector3::new(
                        0.5 * (omega_skew[(2, 1)] - omega_skew[(1, 2)]),
                        0.5 * (omega_skew[(0, 2)] - omega_skew[(2, 0)]),
                        0.5 * (omega_skew[(1, 0)] - omega_skew[(0, 1)]),
                    );
                    fd_lwa.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
                    fd_lwa.fixed_view_mut::<3, 1>(3, k).copy_from(&ang);
                }
                for rf in FRAMES {
                    let mut fd = fd_lwa.clone();
                    for k in 0..nv {
                        let lin: Vector3<f64> = fd_lwa.fixed_view::<3, 1>(0, k).into();
                        let ang: Vector3<f64> = fd_lwa.fixed_view::<3, 1>(3, k).into();
                        let (l, a) = match rf {
                            ReferenceFrame::LocalWorldAligned => (lin, ang),
                            ReferenceFrame::World => (lin + p0.cross(&ang), ang),
                            ReferenceFrame::Local => (r0.transpose() * lin, r0.transpose() * ang),
                        };
                        fd.fixed_view_mut::<3, 1>(0, k).copy_from(&l);
                        fd.fixed_view_mut::<3, 1>(3, k).copy_from(&a);
                    }
                    let j = jacobian(&model, &mut data, &q, &vec![0.0; nv], f, &p_f, rf);
                    let err = (&j - &fd).amax();
                    assert!(err < 1e-8, "{name} frame {f:?} {rf:?}: |J - FD| = {err:e}\nJ = {j}\nFD = {fd}");
                }
            }
        }
    }
}

#[test]
fn jdot_v_matches_finite_differences_and_velocities_match_j_v() {
    let mut rng = Rng::new(5);
    let h = 1e-6;
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let nv = model.nv();
        for _ in 0..4 {
            let q = rng.configuration(&model);
            let v = rng.vector(nv, -2.0, 2.0);
            let vv = DVector::from_vec(v.clone());
            let qp: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a + h * b).collect();
            let qm: Vec<f64> = q.iter().zip(&v).map(|(a, b)| a - h * b).collect();
            for (f, p_f) in test_frames(&model) {
                for rf in FRAMES {
                    let jp = jacobian(&model, &mut data, &qp, &v, f, &p_f, rf);
                    let jm = jacobian(&model, &mut data, &qm, &v, f, &p_f, rf);
                    let fd: Vector6<f64> = (jp - jm) / (2.0 * h) * &vv;
                    let j = jacobian(&model, &mut data, &q, &v, f, &p_f, rf);
                    let kin = forward_kinematics(&model, &mut data, &q, &v).unwrap();
                    let jdv = kin.point_jdot_v(f, &p_f, rf);
                    let err = (jdv - fd).amax();
                    assert!(err < 1e-6, "{name} {f:?} {rf:?}: Jdot v {jdv} vs FD {fd}");
                    let jv: Vector6<f64> = &j * &vv;
                    let vel = kin.point_velocity(f, &p_f, rf);
                    assert!((vel - jv).amax() < 1e-12, "{name} {f:?} {rf:?}: velocity vs J v");
                    if p_f == Vector3::zeros() {
                        assert_eq!(vel, kin.frame_velocity(f, rf));
                    }
                }
            }
        }
    }
}

#[test]
fn world_jacobian_is_the_same_for_every_point_of_a_body() {
    let model = panda();
    let mut data = Data::new(&model);
    let f = model.frame("panda_link7").unwrap();
    let q = [0.3, -0.4, 0.2, -2.1, 0.5, 1.9, -0.3];
    let a = jacobian(&model, &mut data, &q, &[0.0; 7], f, &Vector3::zeros(), ReferenceFrame::World);
    let b = jacobian(&model, &mut data, &q, &[0.0; 7], f, &Vector3::new(0.1, 0.2, -0.3), ReferenceFrame::World);
    assert!((a - b).amax() < 1e-15);
}
