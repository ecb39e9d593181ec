//! Closed-form friction tests: stick/slide on an incline, stopping distance on the supports.

mod common;
use common::*;
use nalgebra::{UnitQuaternion, Vector3};
use palmflow_sim::{MassProperties, Shape};

fn box_shape() -> (Shape, MassProperties, f64) {
    let size = Vector3::new(0.1, 0.08, 0.05);
    (Shape::Cuboid { half_extents: size * 0.5 }, MassProperties::solid_box(1.0, size), 0.025)
}

fn tray() -> (Shape, MassProperties, f64) {
    let mut m = tray_mass();
    m.p_b_com = Vector3::zeros();
    (tray_shape(), m, 0.5 * TRAY_H)
}

/// Downslope direction of a plane tilted by `angle` about y: the x axis rotated.
fn downslope(angle: f64) -> Vector3<f64> {
    let d = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle) * Vector3::x();
    if d.z < 0.0 { d } else { -d }
}

fn check_incline(body: (Shape, MassProperties, f64), mu: f64, tan_ratio: f64) {
    let angle = (tan_ratio * mu).atan();
    let (shape, mass, hh) = body;
    let mut sim = on_incline(shape, mass, hh, angle, mu);
    let p0 = sim.body_com(0);
    let t_end = 1.0;
    let n = (t_end / sim.dt()).round() as usize;
    for _ in 0..n {
        sim.step(&NO_TORQUE);
    }
    let d = downslope(angle);
    let disp = sim.body_com(0) - p0;
    let v = sim.body_twist(0).0;
    if tan_ratio < 1.0 {
        // Sticks: no creep at all.
        assert!(disp.norm() < 1e-7, "tan/mu {tan_ratio}: crept {:.3e} m", disp.norm());
        assert!(v.norm() < 1e-7, "velocity {:.3e}", v.norm());
    } else {
        let a_expect = G * (angle.sin() - mu * angle.cos());
        let a = v.dot(&d) / t_end;
        assert!((a - a_expect).abs() <= 0.02 * a_expect, "tan/mu {tan_ratio}: a = {a}, expected {a_expect}");
        // Slides along the slope, not off it.
        assert!((v - d * v.dot(&d)).norm() < 1e-6 * v.norm());
        let pair = &sim.contact_pairs()[0];
        assert_eq!(pair.sliding_points, pair.active_points);
    }
}

#[test]
fn box_on_incline_sticks_below_friction_angle() {
    check_incline(box_shape(), 0.5, 0.9);
    check_incline(box_shape(), 0.18, 0.95);
}

#[test]
fn box_on_incline_slides_with_closed_form_acceleration() {
    check_incline(box_shape(), 0.5, 1.3);
    check_incline(box_shape(), 0.18, 2.0);
}

#[test]
fn tray_on_incline_sticks_and_slides() {
    check_incline(tray(), 0.18, 0.9);
    check_incline(tray(), 0.18, 1.5);
}

#[test]
fn tray_pushed_on_supports_stops_after_v2_over_2mug() {
    let mu = 0.18;
    for v0 in [0.2, 0.4] {
        for dir in [Vector3::x(), Vector3::new(0.0, 1.0, 0.0)] {
            let p0 = Vector3::new(0.7, 0.0, 0.485);
            let mut sim = tray_on_supports(p0, dir * v0, mu);
            let mut steps = 0;
            while sim.tray_twist().0.norm() > 1e-6 || steps < 10 {
                sim.step(&NO_TORQUE);
                steps += 1;
                assert!(steps < 5000, "did not stop");
            }
            let d = (sim.tray_pose().translation.vector - p0).dot(&dir);
            let expect = v0 * v0 / (2.0 * mu * G);
            assert!((d - expect).abs() <= 0.03 * expect, "v0 {v0} dir {dir:?}: stopped after {d} m, expected {expect}");
            let t_expect = v0 / (mu * G);
            assert!((sim.time() - t_expect).abs() < 0.03 * t_expect + 0.002);
            // Stays on the supports' top.
            assert!((sim.tray_pose().translation.z - 0.485).abs() < 1e-5);
        }
    }
}
