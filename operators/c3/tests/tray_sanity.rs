//! Tray scene sanity: at the paper's initial state the first planned EE motion goes towards the
//! tray's underside; with the tray on the palm at the second target the planned vertical EE force
//! carries tray + EE; bad states are errors and plans never hold NaN.
#![allow(clippy::needless_range_loop)]

use palmflow_c3::params::{C3Params, ProjectionKind};
#[path = "support/target.rs"]
#[allow(dead_code)]
mod target;
use palmflow_c3::{C3Controller, C3Error, Scene};
use target::tray_target;

// The paper's bodies (Table II), written out: EE 0.37 kg, palm 5 mm above the disk centre; tray
// 1 kg, 0.022 m tall with its frame origin at mid-height.
const EE_MASS: f64 = 0.37;
const EE_PALM_OFFSET: f64 = 0.005;
const TRAY_MASS: f64 = 1.0;
const TRAY_HEIGHT: f64 = 0.022;

fn params(projection: ProjectionKind) -> C3Params {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    let mut p = C3Params::from_yaml_file(std::path::Path::new(path)).unwrap();
    p.projection = projection;
    p
}

fn state(ee: [f64; 3], tray: [f64; 3]) -> Vec<f64> {
    let mut x = vec![0.0; 19];
    x[0..3].copy_from_slice(&ee);
    x[3] = 1.0;
    x[7..10].copy_from_slice(&tray);
    x
}

/// Vertical gap between the palm surface and the tray's bottom face.
fn gap(ee_z: f64, tray_z: f64) -> f64 {
    (tray_z - 0.5 * TRAY_HEIGHT) - (ee_z + EE_PALM_OFFSET)
}

#[test]
fn first_planned_ee_motion_goes_towards_the_trays_underside() {
    for proj in [ProjectionKind::C3Plus, ProjectionKind::Miqp] {
        let p = params(proj);
        let mut c = C3Controller::new(p.clone(), Scene::tray_supports()).unwrap();
        // Table I initial state, at rest; first target.
        let x = state([0.55, 0.0, 0.45], [0.7, 0.0, 0.485]);
        let xd = tray_target(&[0.45, 0.0, 0.485], &x, p.q_ee_max[0]);
        assert!((xd[0] - 0.45).abs() < 1e-12 && (xd[2] - 0.469).abs() < 1e-12, "EE target rule");
        let plan = c.step(&x, &xd, 0.0, 0.0).unwrap();
        assert!(plan.status.has_plan(), "{proj:?}: {:?}", plan.status);
        let (z0, z1) = (plan.x[(2, 0)], plan.x[(2, 1)]);
        assert!(z1 > z0 + 0.001, "{proj:?}: EE z {z0} -> {z1} should rise towards the tray");
        assert!(plan.x[(12, 1)] > 0.0, "{proj:?}: planned EE vz {}", plan.x[(12, 1)]);
        // Towards the underside of the tray where it is now (the plan's own tray motion after two
        // ADMM iterations need not be physical).
        let (g0, g1) = (gap(z0, plan.x[(9, 0)]), gap(z1, plan.x[(9, 0)]));
        assert!(g1 < g0, "{proj:?}: palm-tray gap {g0} -> {g1}");
        // The EE stays under the tray's overhang (x below the first support line at 0.6).
        assert!(plan.x[(0, 1)] < 0.6 + 1e-9);
        assert!(plan.x.iter().chain(plan.u.iter()).chain(plan.lambda.iter()).all(|v| v.is_finite()));
    }
}

#[test]
fn tray_on_the_palm_at_the_second_target_needs_the_combined_weight() {
    let weight = (TRAY_MASS + EE_MASS) * 9.81;
    for proj in [ProjectionKind::C3Plus, ProjectionKind::Miqp] {
        let p = params(proj);
        let mut c = C3Controller::new(p.clone(), Scene::tray_supports()).unwrap();
        // Tray resting on the palm (gap 0) at the second target, at rest.
        let x = state([0.45, 0.0, 0.6 - 0.5 * TRAY_HEIGHT - EE_PALM_OFFSET], [0.45, 0.0, 0.6]);
        let xd = tray_target(&[0.45, 0.0, 0.6], &x, p.q_ee_max[0]);
        // A running controller: its input-change reference is the previous solve's input.
        let mut uz = 0.0;
        for _ in 0..3 {
            let plan = c.step(&x, &xd, 0.0, 0.0).unwrap();
            assert!(plan.status.has_plan());
            uz = plan.u[(2, 0)];
        }
        assert!((uz - weight).abs() < 0.1 * weight, "{proj:?}: planned u_z {uz} vs (m_tray + m_ee) g = {weight}");
        let plan = c.plan();
        assert!(plan.u[(0, 0)].abs() < 1.0 && plan.u[(1, 0)].abs() < 1.0, "no large horizontal push");
    }
}

#[test]
fn bad_states_are_errors_and_plans_stay_finite() {
    let p = params(ProjectionKind::C3Plus);
    let mut c = C3Controller::new(p.clone(), Scene::tray_supports()).unwrap();
    let x = state([0.55, 0.0, 0.45], [0.7, 0.0, 0.485]);
    let xd = tray_target(&[0.45, 0.0, 0.485], &x, 0.6);
    let mut bad = x.clone();
    bad[4] = f64::NAN;
    assert!(matches!(c.step(&bad, &xd, 0.0, 0.0), Err(C3Error::NonFiniteState { index: 4, .. })));
    let mut bad = x.clone();
    bad[3] = 0.9;
    assert!(matches!(c.step(&bad, &xd, 0.0, 0.0), Err(C3Error::QuaternionNorm { .. })));
    assert!(matches!(c.step(&x[..18], &xd, 0.0, 0.0), Err(C3Error::Dimension { .. })));
    let mut bad_target = xd;
    bad_target[0] = f64::INFINITY;
    assert!(c.step(&x, &bad_target, 0.0, 0.0).is_err());
    assert!(c.step(&x, &xd, 0.0, -1.0).is_err());
    // A state far outside the workspace, moving fast, tray tilted: a finite plan or a status.
    let mut far = state([0.9, 0.4, 0.2], [0.3, -0.2, 0.7]);
    far[3..7].copy_from_slice(&[0.9238795, 0.3826834, 0.0, 0.0]);
    far[10..13].copy_from_slice(&[2.0, -1.0, 3.0]);
    far[13..16].copy_from_slice(&[5.0, 1.0, -2.0]);
    let plan = c.step(&far, &xd, 0.1, 0.02).unwrap();
    assert!(plan.x.iter().chain(plan.u.iter()).chain(plan.lambda.iter()).all(|v| v.is_finite()));
    // Mismatched scene.
    assert!(C3Controller::new(p, Scene::tray_wall(0.3)).is_err());
}

#[test]
fn wall_scene_runs_with_table_iv_parameters() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_wall.yaml");
    let p = C3Params::from_yaml_file(std::path::Path::new(path)).unwrap();
    let mut c = C3Controller::new(p.clone(), Scene::from_kind(p.scene)).unwrap();
    // Paper X-B initial state: tray on the palm, yawed ~45 deg, offset towards the wall.
    let mut x = state([0.55, 0.0, 0.469], [0.55, 0.02, 0.485]);
    let n = (0.925f64 * 0.925 + 0.38 * 0.38).sqrt();
    x[3] = 0.925 / n;
    x[6] = 0.38 / n;
    let mut xd = [0.0; 19];
    xd[0..3].copy_from_slice(&[0.55, 0.0, 0.469]);
    xd[3] = 1.0;
    xd[7..10].copy_from_slice(&[0.55, 0.0, 0.485]);
    let plan = c.step(&x, &xd, 0.0, 0.0).unwrap();
    assert!(plan.status.has_plan());
    assert_eq!(plan.lambda.nrows(), 16);
    assert!(plan.x.iter().all(|v| v.is_finite()));
}
