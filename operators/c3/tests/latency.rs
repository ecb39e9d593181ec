//! Latency compensation (paper V-C): filtered solve time, knot times shifted by it, EE part of x0
//! predicted from the previous plan with clamps, tray part always measured.
#![allow(clippy::needless_range_loop)]

use palmflow_c3::params::C3Params;
#[path = "support/target.rs"]
#[allow(dead_code)]
mod target;
use palmflow_c3::{C3Controller, Scene};
use target::tray_target;

fn setup() -> (C3Controller, Vec<f64>, [f64; 19]) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    let p = C3Params::from_yaml_file(std::path::Path::new(path)).unwrap();
    let c = C3Controller::new(p, Scene::tray_supports()).unwrap();
    let mut x = vec![0.0; 19];
    x[0..3].copy_from_slice(&[0.55, 0.0, 0.45]);
    x[3] = 1.0;
    x[7..10].copy_from_slice(&[0.7, 0.0, 0.485]);
    let xd = tray_target(&[0.45, 0.0, 0.485], &x, 0.6);
    (c, x, xd)
}

/// Linear interpolation of the plan's state `i` at time `t` (clamped), written independently.
fn interp(t0: f64, dt: f64, xs: &[f64], t: f64) -> f64 {
    let s = ((t - t0) / dt).max(0.0);
    let j = s.floor() as usize;
    if j + 1 >= xs.len() {
        return *xs.last().unwrap();
    }
    let w = s - j as f64;
    (1.0 - w) * xs[j] + w * xs[j + 1]
}

#[test]
fn solve_time_is_filtered_and_shifts_the_knots() {
    let (mut c, x, xd) = setup();
    let p = c.step(&x, &xd, 1.0, 0.02).unwrap();
    assert!((p.tau_bar_s - 0.02).abs() < 1e-15);
    assert!((p.t0_s - 1.02).abs() < 1e-12);
    assert_eq!(p.dt_s, 0.075);
    let p = c.step(&x, &xd, 1.05, 0.04).unwrap();
    let expect = 0.05 * 0.04 + 0.95 * 0.02;
    assert!((p.tau_bar_s - expect).abs() < 1e-15, "{}", p.tau_bar_s);
    assert!((p.t0_s - (1.05 + expect)).abs() < 1e-12);
    // EE at rest: no prediction, x0 is the measurement.
    for i in 0..19 {
        assert_eq!(p.x0[i], x[i]);
    }
}

#[test]
fn ee_part_of_x0_is_predicted_from_the_previous_plan_with_clamps() {
    let (mut c, mut x, xd) = setup();
    x[10] = 0.2; // EE moving
    let prev = c.step(&x, &xd, 0.0, 0.03).unwrap().clone();
    assert!(prev.status.has_plan());
    // Next state 30 ms later, measured EE where the plan expected it (+ 1 mm), tray perturbed.
    let t1 = 0.03;
    let mut x1 = x.clone();
    x1[0] += 0.001;
    x1[8] += 0.002;
    let p = c.step(&x1, &xd, t1, 0.03).unwrap();
    let tau = p.tau_bar_s;
    let dt = 0.075;
    let mut clamped = false;
    for i in 0..3 {
        for (idx, lim) in [(i, 10.0 * dt * dt), (10 + i, 10.0 * dt)] {
            let row: Vec<f64> = prev.x.row(idx).iter().copied().collect();
            let pred = interp(prev.t0_s, prev.dt_s, &row, t1 + tau);
            let expect = pred.clamp(x1[idx] - lim, x1[idx] + lim);
            assert!((p.x0[idx] - expect).abs() < 1e-12, "x0[{idx}] = {} vs {expect}", p.x0[idx]);
            clamped |= (pred - x1[idx]).abs() > lim;
        }
    }
    assert_eq!(p.x0_clamped, clamped, "x0_clamped says whether some axis hit its clamp");
    for i in (3..10).chain(13..19) {
        assert_eq!(p.x0[i], x1[i], "tray state {i} must be the measurement");
    }
    // A measurement far from the previous plan: the clamp binds.
    let mut x2 = x1.clone();
    x2[0] -= 0.2;
    let p2 = c.step(&x2, &xd, 0.06, 0.03).unwrap();
    assert!((p2.x0[0] - x2[0]).abs() <= 10.0 * dt * dt + 1e-12);
    assert!((p2.x0[0] - x2[0]).abs() > 0.5 * 10.0 * dt * dt, "clamped at the bound");
    assert!(p2.x0_clamped, "the clamp bound is reported");
}
