//! The release after the place: a free EE motion (one straight line at a set speed from where
//! the release began, no force on the tray, no contact force), the tray's state held, knots shifted by the solve time like a plan.
#![allow(clippy::needless_range_loop)]

use palmflow_c3::params::C3Params;
use palmflow_c3::{C3Controller, Scene};

fn controller() -> C3Controller {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    let p = C3Params::from_yaml_file(std::path::Path::new(path)).unwrap();
    C3Controller::new(p, Scene::tray_supports()).unwrap()
}

fn placed() -> Vec<f64> {
    let mut x = vec![0.0; 19];
    x[0..3].copy_from_slice(&[0.6, 0.0, 0.47]); // EE under the placed tray
    x[3] = 1.0;
    x[7..10].copy_from_slice(&[0.67, 0.0, 0.485]);
    x
}

#[test]
fn release_moves_the_ee_in_a_straight_line_at_the_set_speed_and_pushes_nothing() {
    let mut c = controller();
    let m_ee = c.model().ee.mass;
    let x = placed();
    let target = [0.55, 0.0, 0.43];
    let p = c.release(&x, target, 2.0, 0.02, 0.1).unwrap();
    assert!(p.status.has_plan());
    assert!((p.t0_s - 2.02).abs() < 1e-12);
    let dist = ((0.05f64).powi(2) + (0.04f64).powi(2)).sqrt();
    let dir = [-0.05 / dist, 0.0, -0.04 / dist];
    for k in 0..p.x.ncols() {
        let t = 0.02 + k as f64 * p.dt_s;
        let s = (0.1 * t).min(dist);
        for i in 0..3 {
            let expect = x[i] + dir[i] * s;
            assert!((p.x[(i, k)] - expect).abs() < 1e-12, "knot {k} axis {i}: {} vs {expect}", p.x[(i, k)]);
            let v = if 0.1 * t < dist { dir[i] * 0.1 } else { 0.0 };
            assert!((p.x[(10 + i, k)] - v).abs() < 1e-12);
        }
        // The tray is left as it lies.
        for i in 3..10 {
            assert_eq!(p.x[(i, k)], x[i]);
        }
    }
    // The EE ends at the target (N dt = 0.375 s at 0.1 m/s covers 3.8 cm of the 6.4 cm: not yet).
    let last = p.x.ncols() - 1;
    assert!(p.x[(2, last)] > 0.43);
    // Input: the EE's own weight only (the trajectory adds m_ee g: zero force on the tray).
    for k in 0..p.u.ncols() {
        assert_eq!([p.u[(0, k)], p.u[(1, k)]], [0.0, 0.0]);
        assert!((p.u[(2, k)] - m_ee * 9.81).abs() < 0.01 * m_ee, "{}", p.u[(2, k)]);
    }
    assert!(p.lambda.iter().all(|l| *l == 0.0));
    // The line stays where the release began: an EE measured 3 cm aside 0.1 s later does not
    // move the knots (anchored to each measurement, they would carry the EE's drift along).
    let mut drifted = x.clone();
    drifted[1] = -0.03;
    let p = c.release(&drifted, target, 2.1, 0.02, 0.1).unwrap();
    for k in 0..p.x.ncols() {
        let s = (0.1 * (0.12 + k as f64 * p.dt_s)).min(dist);
        for i in 0..3 {
            let expect = x[i] + dir[i] * s;
            assert!((p.x[(i, k)] - expect).abs() < 1e-12, "knot {k} axis {i}: {} vs {expect}", p.x[(i, k)]);
        }
    }
    // Far enough on: the EE stops at the target, at rest.
    let mut x2 = x.clone();
    x2[0..3].copy_from_slice(&[0.551, 0.0, 0.431]);
    let p = c.release(&x2, target, 3.0, 0.02, 0.1).unwrap();
    let last = p.x.ncols() - 1;
    for i in 0..3 {
        assert!((p.x[(i, last)] - target[i]).abs() < 1e-12);
        assert_eq!(p.x[(10 + i, last)], 0.0);
    }
    // Bad input is an error, not a plan.
    assert!(c.release(&x, [f64::NAN, 0.0, 0.4], 3.0, 0.02, 0.1).is_err());
    assert!(c.release(&x, target, 3.0, 0.02, 0.0).is_err());
}
