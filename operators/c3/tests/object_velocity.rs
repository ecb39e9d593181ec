//! `zero_object_velocity` (the authors' code: tray velocity never estimated, published as zeros):
//! it zeroes exactly the tray's angular and linear velocity of the state C3 plans from (x0 and the
//! LCS linearisation point), and nothing else; off, the measured state is used as it is.

use palmflow_c3::lcs::LcsFactory;
use palmflow_c3::params::{C3Params, ProjectionKind};
#[path = "support/target.rs"]
#[allow(dead_code)]
mod target;
use palmflow_c3::{C3Controller, Scene};
use target::tray_target;

fn params() -> C3Params {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    let mut p = C3Params::from_yaml_file(std::path::Path::new(path)).unwrap();
    p.projection = ProjectionKind::C3Plus;
    p
}

#[test]
fn zero_object_velocity_zeroes_exactly_the_tray_velocity_of_x0_and_of_the_lcs_point() {
    // EE at rest (no latency prediction: x0's EE part is the measurement), tray tilted and moving.
    let mut x = vec![0.0; 19];
    x[0..3].copy_from_slice(&[0.5, 0.0, 0.468]);
    let (c, s) = (0.05f64.cos(), 0.05f64.sin());
    x[3..7].copy_from_slice(&[c, s, 0.0, 0.0]);
    x[7..10].copy_from_slice(&[0.6, 0.01, 0.49]);
    x[13..16].copy_from_slice(&[0.5, -0.3, 1.2]); // w_w_tray
    x[16..19].copy_from_slice(&[0.1, 0.2, -0.05]); // v_w_tray
    let mut x_zeroed = x.clone();
    x_zeroed[13..19].fill(0.0);
    let xd = tray_target(&[0.45, 0.0, 0.485], &x, 0.6);
    for zero in [false, true] {
        let mut p = params();
        p.zero_object_velocity = zero;
        let mut ctl = C3Controller::new(p.clone(), Scene::tray_supports()).unwrap();
        let x0: Vec<f64> = ctl.step(&x, &xd, 0.0, 0.01).unwrap().x0.iter().copied().collect();
        let expect = if zero { &x_zeroed } else { &x };
        assert_eq!(&x0, expect, "zero_object_velocity {zero}: x0");
        // The LCS is the one built at that state.
        let mut fac = LcsFactory::new(&Scene::tray_supports(), &p.mu, p.dt).unwrap();
        let (mut at_expect, mut at_other) = (fac.empty_lcs(), fac.empty_lcs());
        fac.build(expect, &mut at_expect).unwrap();
        fac.build(if zero { &x } else { &x_zeroed }, &mut at_other).unwrap();
        assert_eq!(ctl.lcs(), &at_expect, "zero_object_velocity {zero}: LCS point");
        assert_ne!(ctl.lcs(), &at_other, "the tray velocity changes the LCS (so the check above means something)");
    }
    // Off by default: a file without the key keeps the measured velocity.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml")).unwrap();
    let without: String =
        text.lines().filter(|l| !l.starts_with("zero_object_velocity")).map(|l| format!("{l}\n")).collect();
    assert!(!C3Params::from_yaml_str(&without).unwrap().zero_object_velocity);
}
