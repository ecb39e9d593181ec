//! Shared builders for the integration tests (no arm: closed-form rigid-body cases).
#![allow(dead_code)]

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use palmflow_sim::{BodyConfig, ContactPair, Geom, MassProperties, Owner, Shape, Sim, SimConfig, SolverParams};

pub const G: f64 = 9.81;
pub const TRAY_R: f64 = 0.228;
pub const TRAY_H: f64 = 0.022;

pub fn tray_shape() -> Shape {
    Shape::Cylinder { radius: TRAY_R, half_height: 0.5 * TRAY_H }
}

/// A 1 kg tray-like body: solid cylinder inertia, COM 5 mm below the frame origin.
pub fn tray_mass() -> MassProperties {
    let mut m = MassProperties::solid_cylinder(1.0, TRAY_R, TRAY_H);
    m.p_b_com = Vector3::new(0.0, 0.0, -0.005);
    m
}

pub fn config(bodies: Vec<BodyConfig>, geoms: Vec<Geom>, pairs: Vec<ContactPair>) -> SimConfig {
    SimConfig {
        dt_s: 0.001,
        substeps: 1,
        gravity: Vector3::new(0.0, 0.0, -G),
        arm: None,
        bodies,
        geoms,
        pairs,
        wrenches: vec![],
        solver: SolverParams::default(),
    }
}

pub fn body(name: &str, mass: MassProperties, x: Isometry3<f64>, v: Vector3<f64>) -> BodyConfig {
    BodyConfig { name: name.to_string(), mass, x_w_b: x, v_w: v, w_w: Vector3::zeros() }
}

/// The two supports of the paper's scene: boxes 0.4 x 0.02 x 0.048, tops at z = 0.474,
/// x in [0.6, 1.0], y = +-0.15.
pub fn supports() -> Vec<Geom> {
    let s = Shape::Cuboid { half_extents: Vector3::new(0.2, 0.01, 0.024) };
    vec![
        Geom::new("support_left", s, Owner::Static, Isometry3::translation(0.8, 0.15, 0.45)),
        Geom::new("support_right", s, Owner::Static, Isometry3::translation(0.8, -0.15, 0.45)),
    ]
}

/// Tray resting on the supports at `p` with velocity `v` and friction `mu`.
pub fn tray_on_supports(p: Vector3<f64>, v: Vector3<f64>, mu: f64) -> Sim {
    let mut geoms = vec![Geom::new("tray", tray_shape(), Owner::Body(0), Isometry3::identity())];
    geoms.extend(supports());
    let pairs = vec![
        ContactPair { name: "tray/support_left".into(), a: 0, b: 1, mu },
        ContactPair { name: "tray/support_right".into(), a: 0, b: 2, mu },
    ];
    let x = Isometry3::from_parts(Translation3::from(p), UnitQuaternion::identity());
    Sim::new(config(vec![body("tray", tray_mass(), x, v)], geoms, pairs)).expect("valid")
}

/// A body of `shape` (half height `hh` along its z) resting on a large plane tilted by `angle`
/// about world y, with friction `mu`.
pub fn on_incline(shape: Shape, mass: MassProperties, hh: f64, angle: f64, mu: f64) -> Sim {
    let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle);
    let plane = Shape::Cuboid { half_extents: Vector3::new(2.0, 2.0, 0.05) };
    let n = rot * Vector3::z();
    let x_plane = Isometry3::from_parts(Translation3::from(-n * 0.05), rot);
    let x_body = Isometry3::from_parts(Translation3::from(n * hh), rot);
    let geoms = vec![
        Geom::new("body", shape, Owner::Body(0), Isometry3::identity()),
        Geom::new("plane", plane, Owner::Static, x_plane),
    ];
    let pairs = vec![ContactPair { name: "body/plane".into(), a: 0, b: 1, mu }];
    Sim::new(config(vec![body("body", mass, x_body, Vector3::zeros())], geoms, pairs)).expect("valid")
}

pub const NO_TORQUE: [f64; 7] = [0.0; 7];
