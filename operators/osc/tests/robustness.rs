//! Bad input and failures: refused references, QP failure and bad-state fallbacks, torque
//! limits binding in closed loop, parameter validation.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{AbaPlant, DT_S, Q_INIT, at, model_path, panda_with_disk};
use nalgebra::Vector3;
use palmflow_model::{Data, Model, gravity};
use palmflow_osc::{BoundState, EeReference, NV, Osc, OscError, OscParams, OscStatus, ReferenceMode};
use palmflow_trajectory::EeTrajectory;

const TARGET: [f64; 3] = [0.55, 0.0, 0.45];

/// A reference with a NaN or an infinity is refused and counted; the tick damps the EE (its
/// measured position as the target, zero force), and the next good reference is tracked.
#[test]
fn a_non_finite_reference_is_refused_counted_and_the_ee_damped() {
    let mut osc = Osc::new(panda_with_disk(), OscParams::default()).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let good = EeReference::at(TARGET, [0.0, 0.0, 3.0]);
    let out = *osc.tick(&plant.state, Some(&good));
    assert_eq!((out.diagnostics.mode, out.diagnostics.bad_references), (ReferenceMode::Track, 0));
    plant.step(&out.tau, Vector3::zeros(), DT_S);
    let bad = |field: usize| {
        let mut r = EeReference::at([0.4, 0.1, 0.5], [0.0, 0.0, 3.0]);
        [&mut r.p, &mut r.v, &mut r.a, &mut r.f][field][1] = if field == 2 { f64::INFINITY } else { f64::NAN };
        r
    };
    for field in 0..4 {
        let out = *osc.tick(&plant.state, Some(&bad(field)));
        let d = out.diagnostics;
        assert_eq!(out.status, OscStatus::Solved);
        assert_eq!(d.bad_references, field as u64 + 1);
        assert_eq!(d.mode, ReferenceMode::Damp);
        assert_eq!(d.p_des_w_ee, d.p_w_ee, "no position target");
        assert_eq!(d.lambda_des, [0.0; 3]);
        assert!(out.tau.iter().all(|t| t.is_finite()));
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    let out = *osc.tick(&plant.state, Some(&good));
    assert_eq!((out.diagnostics.mode, out.diagnostics.p_des_w_ee), (ReferenceMode::Track, TARGET));
}

#[test]
fn a_failed_qp_or_bad_state_resends_the_previous_command() {
    let mut osc = Osc::new(panda_with_disk(), OscParams::default()).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let tr = EeTrajectory::constant(TARGET, [0.0; 3], 0.0, 10.0).unwrap();
    let mut prev = [0.0; NV];
    for k in 0..100 {
        let out = *osc.tick(&plant.state, Some(&at(&tr, k as f64 * DT_S)));
        assert_eq!(out.status, OscStatus::Solved);
        prev = out.tau;
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    // A finite but absurd velocity overflows the Coriolis terms: the QP data is not finite.
    let mut wild = plant.state;
    wild.v[3] = 1e200;
    let out = *osc.tick(&wild, None);
    assert_eq!(out.status, OscStatus::QpFailed);
    assert!(!out.diagnostics.qp_status.is_usable(), "{:?}", out.diagnostics.qp_status);
    assert_eq!(out.diagnostics.qp_failures, 1);
    assert_eq!(out.tau, prev, "the previous command is sent");
    // A NaN joint state.
    let mut nan = plant.state;
    nan.q[2] = f64::NAN;
    let out = *osc.tick(&nan, None);
    assert_eq!(out.status, OscStatus::BadState);
    assert_eq!(out.diagnostics.bad_states, 1);
    assert_eq!(out.tau, prev);
    // Recovery.
    let out = *osc.tick(&plant.state, None);
    assert_eq!(out.status, OscStatus::Solved);
    assert_eq!(out.diagnostics.qp_failures, 1);
}

#[test]
fn before_any_command_the_fallback_is_gravity_compensation() {
    let mut osc = Osc::new(panda_with_disk(), OscParams::default()).unwrap();
    let mut s = AbaPlant::new(Q_INIT).state;
    s.v[3] = 1e200;
    let out = *osc.tick(&s, None);
    assert_eq!(out.status, OscStatus::QpFailed);
    let model = panda_with_disk();
    let mut data = Data::new(&model);
    let g = gravity(&model, &mut data, &Q_INIT).unwrap();
    for i in 0..NV {
        let lim = osc.params().torque_limit_nm[i];
        assert!((out.tau[i] - g[i].clamp(-lim, lim)).abs() < 1e-12);
    }
}

#[test]
fn torque_limits_bind_and_are_respected_every_cycle() {
    // Tight limits and a 20 cm step: the QP runs into its bounds, yet never exceeds them, and
    // the arm still gets there.
    let params = OscParams { torque_limit_nm: [60.0, 60.0, 40.0, 40.0, 6.0, 6.0, 4.0], ..OscParams::default() };
    let limits = params.torque_limit_nm;
    let mut osc = Osc::new(panda_with_disk(), params).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let goal = [0.45, 0.15, 0.55];
    let tr = EeTrajectory::constant(goal, [0.0; 3], 0.0, 100.0).unwrap();
    let (mut ticks_active, mut max_active) = (0, 0);
    for k in 0..4000 {
        let out = *osc.tick(&plant.state, Some(&at(&tr, k as f64 * DT_S)));
        assert_eq!(out.status, OscStatus::Solved, "tick {k}");
        let n_active = out.diagnostics.active_limits.iter().filter(|b| **b != BoundState::Free).count();
        ticks_active += (n_active > 0) as usize;
        max_active = max_active.max(n_active);
        for i in 0..NV {
            assert!(out.tau[i].abs() <= limits[i] + 1e-9, "tick {k}: tau[{i}] = {}", out.tau[i]);
            match out.diagnostics.active_limits[i] {
                BoundState::Upper => assert!((out.tau[i] - limits[i]).abs() < 1e-9),
                BoundState::Lower => assert!((out.tau[i] + limits[i]).abs() < 1e-9),
                BoundState::Free => {}
            }
        }
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    let err = (Vector3::from(goal) - plant.p_w_ee()).norm();
    eprintln!(
        "limits: {ticks_active} ticks with active limits (max {max_active} joints), final error {:.3} mm",
        err * 1e3
    );
    assert!(ticks_active >= 20, "the limits should bind: {ticks_active} ticks");
    assert!(err < 1e-3, "final error {err}");
}

#[test]
fn parameters_are_validated_and_unknown_fields_rejected() {
    let ok = OscParams::default();
    ok.validate().unwrap();
    let bad_cases: Vec<(OscParams, &str)> = vec![
        (
            {
                let mut p = ok.clone();
                p.position.kp_per_s2[1] = f64::NAN;
                p
            },
            "position.kp_per_s2",
        ),
        (
            {
                let mut p = ok.clone();
                p.orientation.kd_per_s[0] = -1.0;
                p
            },
            "orientation.kd_per_s",
        ),
        (
            {
                let mut p = ok.clone();
                p.joint.joint_index = 7;
                p
            },
            "joint.joint_index",
        ),
        (
            {
                let mut p = ok.clone();
                p.force.weight[2] = 0.0;
                p
            },
            "force.weight",
        ),
        (
            {
                let mut p = ok.clone();
                p.torque_limit_nm[4] = 0.0;
                p
            },
            "torque_limit_nm",
        ),
        (
            {
                let mut p = ok.clone();
                p.acceleration_regularization = 0.0;
                p
            },
            "acceleration_regularization",
        ),
        (
            {
                let mut p = ok.clone();
                p.ee_acceleration_limit_m_per_s2 = f64::INFINITY;
                p
            },
            "ee_acceleration_limit_m_per_s2",
        ),
        (
            {
                let mut p = ok.clone();
                p.reflected_inertia_kg_m2 = Some([-0.1; NV]);
                p
            },
            "reflected_inertia_kg_m2",
        ),
        (
            {
                let mut p = ok.clone();
                p.dense_max_iterations = 0;
                p
            },
            "dense_max_iterations",
        ),
    ];
    for (p, field) in bad_cases {
        match p.validate() {
            Err(OscError::Param { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected a parameter error, got {other:?}"),
        }
        assert!(Osc::new(panda_with_disk(), p).is_err());
    }
    // Serde: defaults fill missing fields, unknown fields are errors.
    let p: OscParams = serde_json::from_str(r#"{"dense_max_iterations": 20, "force": {"enabled": false}}"#).unwrap();
    assert!(p.dense_max_iterations == 20 && !p.force.enabled && p.force.weight == [1.0; 3]);
    assert_eq!(p.position.kp_per_s2, [200.0; 3]);
    let err = serde_json::from_str::<OscParams>(r#"{"hardware": true}"#).unwrap_err();
    assert!(err.to_string().contains("unknown field"), "{err}");
    let err = serde_json::from_str::<OscParams>(r#"{"solver": "osqp"}"#).unwrap_err();
    assert!(err.to_string().contains("unknown variant"), "{err}");
}

#[test]
fn wrong_model_or_frame_is_an_error() {
    let tray = Model::from_urdf_file(&model_path("tray.urdf")).unwrap();
    assert!(matches!(Osc::new(tray, OscParams::default()), Err(OscError::Dof { expected: 7, .. })));
    let p = OscParams { ee_frame: "palm".into(), ..OscParams::default() };
    let err = Osc::new(panda_with_disk(), p).err().expect("unknown frame");
    assert!(matches!(err, OscError::Model(_)), "{err}");
    // Reflected inertia is applied to the model.
    let p =
        OscParams { reflected_inertia_kg_m2: Some(palmflow_model::PANDA_REFLECTED_INERTIA), ..OscParams::default() };
    let osc = Osc::new(panda_with_disk(), p).unwrap();
    assert_eq!(osc.model().armature(), &palmflow_model::PANDA_REFLECTED_INERTIA);
}
