//! Resting contact and free flight.

mod common;
use common::*;
use nalgebra::{Isometry3, Matrix3, Vector3};
use palmflow_sim::{Geom, MassProperties, Owner, Shape, Sim};

#[test]
fn tray_resting_on_supports_drifts_less_than_0_1_mm_in_10_s() {
    let p0 = Vector3::new(0.7, 0.0, 0.485);
    let mut sim = tray_on_supports(p0, Vector3::zeros(), 0.18);
    let mut max_dev = 0.0f64;
    for _ in 0..10_000 {
        sim.step(&NO_TORQUE);
        max_dev = max_dev.max((sim.tray_pose().translation.vector - p0).norm());
    }
    let rot = sim.tray_pose().rotation.angle();
    assert!(max_dev < 1e-4, "drift {max_dev:.3e} m");
    // In fact it is at rest to solver precision.
    assert!(max_dev < 1e-7, "drift {max_dev:.3e} m");
    assert!(rot < 1e-7, "rotation {rot:.3e} rad");
    // Weight carried by the supports.
    let fz: f64 = sim.contact_pairs().iter().map(|p| p.force_w.z).sum();
    assert!((fz - G).abs() < 1e-6 * G, "support force {fz}");
}

#[test]
fn free_tumbling_body_conserves_energy_and_angular_momentum() {
    // Asymmetric body spinning near its unstable intermediate axis: the hardest case.
    let mass = MassProperties {
        mass: 1.0,
        p_b_com: Vector3::new(0.0, 0.0, -0.004),
        inertia_com_b: Matrix3::from_diagonal(&Vector3::new(0.013, 0.02, 0.026)),
    };
    let geoms = vec![Geom::new(
        "body",
        Shape::Cylinder { radius: 0.2, half_height: 0.01 },
        Owner::Body(0),
        Isometry3::identity(),
    )];
    let mut cfg = config(
        vec![body("body", mass, Isometry3::translation(0.0, 0.0, 1.0), Vector3::new(0.1, 0.0, 0.0))],
        geoms,
        vec![],
    );
    cfg.gravity = Vector3::zeros();
    cfg.bodies[0].w_w = Vector3::new(0.05, 4.0, 0.3);
    let mut sim = Sim::new(cfg).unwrap();
    let (e0, l0) = sim.body_energy_momentum(0);
    let mut max_e = 0.0f64;
    let mut max_l = 0.0f64;
    let mut min_wy = f64::INFINITY;
    for _ in 0..10_000 {
        sim.step(&NO_TORQUE);
        let (e, l) = sim.body_energy_momentum(0);
        max_e = max_e.max((e - e0).abs() / e0);
        max_l = max_l.max((l - l0).norm() / l0.norm());
        let w_b = sim.body_pose(0).rotation.inverse() * sim.body_twist(0).1;
        min_wy = min_wy.min(w_b.y);
    }
    assert!(max_e < 1e-10, "energy error {max_e:.3e}");
    assert!(max_l < 1e-10, "angular momentum error {max_l:.3e}");
    // The intermediate-axis flip happened in the body frame (the test exercises the gyroscopic dynamics).
    assert!(min_wy < 0.0, "no flip: min w_y {min_wy}");
}
