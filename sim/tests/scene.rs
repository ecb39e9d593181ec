//! Scene files: the shipped scenes, the initial IK, equilibrium at start, bad input.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use palmflow_model::{Data, gravity};
use palmflow_sim::{GeomKind, Sim, SimError};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenes")
}

fn gravity_torque(sim: &Sim) -> [f64; 7] {
    let model = sim.model().unwrap();
    let mut data = Data::new(model);
    let g = gravity(model, &mut data, &sim.q()).unwrap();
    std::array::from_fn(|i| g[i])
}

/// `g(q) - J_p^T f`: holds the arm still against gravity and a force `f` pushing on the palm point
/// `p_w`.
fn hold_torque(sim: &mut Sim, p_w: &Vector3<f64>, f: &Vector3<f64>) -> [f64; 7] {
    let g = gravity_torque(sim);
    let q = sim.q();
    let model = sim.model().unwrap();
    let mut data = Data::new(model);
    let ee = model.frame("ee_disk").unwrap();
    let mut kin = palmflow_model::forward_kinematics(model, &mut data, &q, &[0.0; 7]).unwrap();
    let p_f = kin.frame_pose(ee).inverse_transform_point(&(*p_w).into()).coords;
    let mut j = nalgebra::Matrix6xX::zeros(7);
    kin.point_jacobian(ee, &p_f, palmflow_model::ReferenceFrame::LocalWorldAligned, &mut j);
    let jt_f = j.fixed_rows::<3>(0).transpose() * f;
    std::array::from_fn(|i| g[i] - jt_f[i])
}

#[test]
fn tray_supports_scene_places_ee_flat_at_table_i_position() {
    let mut sim = Sim::from_scene_file(scenes().join("tray_supports.yaml")).unwrap();
    let x = sim.ee_pose().unwrap();
    assert!((x.translation.vector - Vector3::new(0.55, 0.0, 0.45)).norm() < 1e-9, "{x:?}");
    assert!(x.rotation.angle() < 1e-9, "disk not flat: {}", x.rotation.angle());
    let q = sim.q();
    assert!((q[1] - 1.6).abs() < 0.3, "joint 2 {q:?}");
    // Tray from tray.urdf: 1 kg, at Table I's position.
    let k = sim.body_id("tray").unwrap();
    assert_eq!(sim.body_mass(k).mass, 1.0);
    assert!((sim.tray_pose().translation.vector - Vector3::new(0.7, 0.0, 0.485)).norm() < 1e-15);
}

#[test]
fn tray_supports_scene_starts_in_equilibrium() {
    let mut sim = Sim::from_scene_file(scenes().join("tray_supports.yaml")).unwrap();
    let tau = gravity_torque(&sim);
    let q0 = sim.q();
    let p0 = sim.tray_pose();
    for _ in 0..500 {
        sim.step(&tau);
    }
    let dq = sim.q().iter().zip(&q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let dp = (sim.tray_pose().translation.vector - p0.translation.vector).norm();
    let dr = sim.tray_pose().rotation.angle_to(&p0.rotation);
    assert!(dq < 1e-9, "arm moved {dq:.3e} rad");
    assert!(dp < 1e-9 && dr < 1e-9, "tray jumped {dp:.3e} m / {dr:.3e} rad");
    let f: f64 = sim.contact_pairs().iter().map(|p| p.force_w.z).sum();
    assert!((f - 9.81).abs() < 1e-6, "supports carry {f} N");
    assert_eq!(sim.pair("tray/ee_disk").unwrap().active_points, 0);
    // the pairs in contact are named by their bodies: the tray on the two support boxes
    let touching: Vec<[GeomKind; 2]> =
        sim.contact_pairs().iter().filter(|p| p.active_points > 0).map(|p| p.kinds).collect();
    assert_eq!(touching, [[GeomKind::Tray, GeomKind::Support]; 2]);
}

#[test]
fn tray_wall_scene_loads_tray_balanced_on_palm() {
    let mut sim = Sim::from_scene_file(scenes().join("tray_wall.yaml")).unwrap();
    let x = sim.ee_pose().unwrap();
    assert!((x.translation.vector - Vector3::new(0.55, 0.0, 0.469)).norm() < 1e-9);
    let yaw = sim.tray_pose().rotation.euler_angles().2;
    assert!((yaw.to_degrees() - 44.67).abs() < 0.1, "yaw {}", yaw.to_degrees());
    // Gravity compensation plus the tray's weight carried at the palm point under its COM.
    let com = sim.body_com(0);
    let tau = hold_torque(&mut sim, &Vector3::new(com.x, com.y, 0.474), &Vector3::new(0.0, 0.0, -9.81));
    sim.step(&tau);
    let palm = sim.pair("tray/ee_disk").unwrap();
    assert!(palm.active_points >= 3, "{palm:?}");
    assert!((palm.force_w - Vector3::new(0.0, 0.0, 9.81)).norm() < 1e-4, "{palm:?}");
    assert_eq!(sim.pair("tray/wall").unwrap().active_points, 0);
    // same kinds whatever the pair order of the scene (the wall adds pairs before the palm's)
    assert_eq!(palm.kinds, [GeomKind::Tray, GeomKind::EeDisk]);
    assert_eq!(sim.pair("tray/wall").unwrap().kinds, [GeomKind::Tray, GeomKind::Wall]);
    assert_eq!(sim.pair("ee_disk/wall").unwrap().kinds, [GeomKind::EeDisk, GeomKind::Wall]);
}

fn scene_err(text: &str) -> SimError {
    match Sim::from_scene_str(text, &scenes(), "test.yaml") {
        Ok(_) => panic!("accepted a bad scene"),
        Err(e) => e,
    }
}

const GOOD: &str = "
tray: { urdf: ../tray.urdf, position: [0.7, 0.0, 0.485] }
supports: { urdf: ../supports.urdf }
friction: { tray_ee: 0.5, tray_supports: 0.18 }
";

#[test]
fn bad_scenes_are_rejected_with_file_field_and_fix() {
    assert!(Sim::from_scene_str(GOOD, &scenes(), "test.yaml").is_ok());
    let e = scene_err(&GOOD.replace("../tray.urdf", "../no_such_tray.urdf")).to_string();
    assert!(e.contains("test.yaml") && e.contains("tray.urdf") && e.contains("no such file"), "{e}");
    let e = scene_err(&format!("{GOOD}\nfrobnicate: 3\n")).to_string();
    assert!(e.contains("frobnicate"), "{e}");
    let e = scene_err(&GOOD.replace("tray_supports: 0.18", "tray_suports: 0.18")).to_string();
    assert!(e.contains("tray_suports"), "{e}");
    let e = scene_err(&GOOD.replace(
        "position: [0.7, 0.0, 0.485] }",
        "position: [0.7, 0.0, 0.485], payloads: [{ name: mug, mass: -0.319, position: [0, 0, 0.05] }] }",
    ))
    .to_string();
    assert!(e.contains("payloads[0] (mug).mass") && e.contains("-0.319") && e.contains("> 0"), "{e}");
    // 5 mm into the supports.
    let e = scene_err(&GOOD.replace("0.485]", "0.480]"));
    assert!(matches!(e, SimError::Interpenetration { .. }), "{e}");
    let e = e.to_string();
    assert!(e.contains("tray/support_left") || e.contains("tray/support_right"), "{e}");
    let e = scene_err(&GOOD.replace("0.485]", "0.485], orientation_wxyz: [1, 1, 0, 0]")).to_string();
    assert!(e.contains("orientation_wxyz") && e.contains("unit quaternion"), "{e}");
    let e = scene_err(&GOOD.replace("tray_supports: 0.18", "tray_wall: 1.0")).to_string();
    assert!(e.contains("friction.tray_supports"), "{e}");
    let e = scene_err(&format!(
        "{GOOD}robot:\n  urdf: ../panda_with_disk.urdf\n  initial: {{ ee_position: [3.0, 0.0, 0.45] }}\n"
    ))
    .to_string();
    assert!(e.contains("inverse kinematics") && e.contains("ee_position"), "{e}");
}

#[test]
fn payloads_add_mass_and_move_the_com() {
    let text = GOOD.replace(
        "position: [0.7, 0.0, 0.485] }",
        "position: [0.7, 0.0, 0.485], payloads: [{ name: mug, mass: 0.319, position: [0.1, 0.0, 0.05] }, { name: tray2, mass: 1.0, position: [0.0, 0.0, 0.0145] }] }",
    );
    let sim = Sim::from_scene_str(&text, &scenes(), "test.yaml").unwrap();
    let m = sim.body_mass(0);
    assert!((m.mass - 2.319).abs() < 1e-12);
    let com_x = 0.319 * 0.1 / 2.319;
    assert!((m.p_b_com.x - com_x).abs() < 1e-12);
}

#[test]
fn scheduled_perturbation_pushes_the_tray_by_its_impulse() {
    // 5 N along x for 0.1 s on the tray resting on the supports (mu 0.18): while pushed it
    // slides with a = F/m - mu g, so v(0.1 s) = 0.1 (5 - 0.18 * 9.81).
    let text = format!("{GOOD}perturbations: [{{ t_start_s: 0.05, duration_s: 0.1, force: [5.0, 0.0, 0.0] }}]\n");
    let mut sim = Sim::from_scene_str(&text, &scenes(), "test.yaml").unwrap();
    let mut v_max = 0.0f64;
    for _ in 0..150 {
        sim.step(&[0.0; 7]);
        v_max = v_max.max(sim.tray_twist().0.x);
    }
    let expect = 0.1 * (5.0 - 0.18 * 9.81);
    assert!((v_max - expect).abs() < 0.01 * expect, "v {v_max}, expected {expect}");
    assert!(sim.tray_twist().0.y.abs() < 1e-9);
}
