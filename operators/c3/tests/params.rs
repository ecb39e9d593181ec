//! Parameter files: the shipped Table III / IV files load (c3_tray.yaml: Table III with the MIQP
//! projection and zero tray velocity); bad files are rejected with the field.
#![allow(clippy::needless_range_loop)]

use palmflow_c3::params::{C3Params, ProjectionKind, QpBackend};
use palmflow_c3::{C3Error, SceneKind};

fn shipped(name: &str) -> String {
    std::fs::read_to_string(format!("{}/../../params/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

#[test]
fn shipped_files_hold_the_papers_tables() {
    let p = C3Params::from_yaml_str(&shipped("c3_tray.yaml")).unwrap();
    assert_eq!(p.scene, SceneKind::Supports);
    assert_eq!((p.N, p.admm_iterations), (5, 2));
    assert_eq!((p.dt, p.rho), (0.075, 4.0));
    assert_eq!(p.mu, vec![0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1]);
    assert_eq!(p.Q_q[7..], [15000.0, 15000.0, 15000.0]);
    assert_eq!((p.w_G.q, p.w_G.lambda, p.w_G.u, p.w_U.u), (0.1, 10.0, 0.1, 3.0));
    assert_eq!(p.u_max, vec![10.0, 10.0, 30.0]);
    assert_eq!(p.q_ee_min, vec![0.4, -0.1, 0.35]);
    assert_eq!(p.qp_backend, QpBackend::Riccati);
    // The paper's projection, and the authors' zero tray velocity in C3's state.
    assert_eq!(p.projection, ProjectionKind::Miqp);
    assert!(p.zero_object_velocity);
    // The tuned file keeps the fast projection and the measured tray velocity.
    let t = C3Params::from_yaml_str(&shipped("c3_tray_tuned.yaml")).unwrap();
    assert_eq!(t.projection, ProjectionKind::C3Plus);
    assert!(!t.zero_object_velocity);
    let w = C3Params::from_yaml_str(&shipped("c3_wall.yaml")).unwrap();
    assert_eq!(w.scene, SceneKind::Wall);
    assert_eq!((w.N, w.dt, w.rho), (4, 0.05, 5.0));
    assert_eq!(w.mu.len(), 4);
    assert_eq!(w.R, vec![1.9, 0.5, 0.05]);
    assert_eq!(w.w_R, 75.0);
    assert!(matches!(w.projection, ProjectionKind::C3Plus | ProjectionKind::Miqp));
}

fn expect_field(yaml: &str, field: &str) {
    match C3Params::from_yaml_str(yaml) {
        Err(C3Error::Param { field: f, rule, value }) => {
            assert!(f.starts_with(field), "expected field {field}, got {f} ({rule}, {value})");
            let msg = C3Error::Param { field: f, rule, value }.to_string();
            assert!(msg.contains(field));
        }
        other => panic!("expected a Param error on {field}, got {other:?}"),
    }
}

#[test]
fn wrong_lengths_nan_and_bad_values_are_rejected_naming_the_field() {
    let base = shipped("c3_tray.yaml");
    expect_field(&base.replace("Q_v: [5, 5, 15, 10, 10, 1, 5, 5, 5]", "Q_v: [5, 5, 15]"), "Q_v");
    expect_field(&base.replace("mu: [0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1]", "mu: [0.6, 0.1]"), "mu");
    expect_field(&base.replace("R: [0.15, 0.15, 0.1]", "R: [0.15, .nan, 0.1]"), "R[1]");
    expect_field(&base.replace("dt: 0.075", "dt: -0.075"), "dt");
    expect_field(&base.replace("rho: 4", "rho: .nan"), "rho");
    expect_field(&base.replace("u_min: [-10, -10, 0]", "u_min: [-10, -10, 40]"), "u_min[2]");
    expect_field(&base.replace("N: 5", "N: 0"), "N");
    expect_field(
        &base.replace("solve_time_filter_alpha: 0.95", "solve_time_filter_alpha: 1.5"),
        "latency.solve_time_filter_alpha",
    );
    // Unknown keys and wrong types are parse errors.
    assert!(matches!(C3Params::from_yaml_str(&format!("{base}\nextra_key: 1\n")), Err(C3Error::Parse(_))));
    assert!(matches!(C3Params::from_yaml_str(&base.replace("N: 5", "N: five")), Err(C3Error::Parse(_))));
    assert!(matches!(
        C3Params::from_yaml_str(&base.replace("w_G: { q: 0.1,", "w_G: { qq: 0.1,")),
        Err(C3Error::Parse(_))
    ));
}
