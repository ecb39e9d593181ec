//! The sim operator's experiment parameters: what they do to the built world, and their checks.
#![cfg(feature = "operator")]

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use palmflow_api::{ParamCheck, Params};
use palmflow_sim::operator::SimOpParams;
use palmflow_sim::scene::load_payloads;
use palmflow_sim::{Payload, Push};

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn issues(p: &SimOpParams) -> Vec<(String, String)> {
    let mut check = ParamCheck::default();
    p.validate(&mut check);
    check.issues().iter().map(|i| (i.field.clone(), format!("{} {}", i.rule, i.value))).collect()
}

#[test]
fn tray_yaw_deg_turns_the_initial_tray_about_world_z() {
    let p = SimOpParams { tray_yaw_deg: 30.0, ..SimOpParams::default() };
    assert!(issues(&p).is_empty());
    let sim = p.build_sim(models().join("scenes/tray_supports.yaml")).unwrap();
    let x = sim.tray_pose();
    let h = 15f64.to_radians();
    let q = x.rotation;
    assert!((q.w - h.cos()).abs() < 1e-15 && (q.k - h.sin()).abs() < 1e-15, "{q:?}");
    assert_eq!((q.i, q.j), (0.0, 0.0));
    assert!((x.translation.vector - Vector3::new(0.7, 0.0, 0.485)).norm() < 1e-15);
}

#[test]
fn the_walls_minus_45_degree_case_from_yaw_or_orientation() {
    let wall = models().join("scenes/tray_wall.yaml");
    let yaw = |p: SimOpParams| p.build_sim(&wall).unwrap().tray_pose().rotation.euler_angles().2.to_degrees();
    // the scene: +44.67 degrees
    let base = yaw(SimOpParams::default());
    assert!((base - 44.6668).abs() < 1e-3, "{base}");
    // composed: -89.33 on top of it gives the mirror
    let composed = yaw(SimOpParams { tray_yaw_deg: -89.3335, ..SimOpParams::default() });
    assert!((composed + base).abs() < 1e-3, "{composed}");
    // replaced: the mirror quaternion exactly
    let mirror = SimOpParams { tray_orientation_wxyz: Some([0.924988, 0.0, 0.0, -0.379995]), ..SimOpParams::default() };
    assert!((yaw(mirror) + base).abs() < 1e-12);
}

#[test]
fn payloads_param_adds_to_the_trays_mass_properties() {
    let lib = load_payloads(models().join("payloads.yaml")).unwrap();
    let sugar = lib.iter().find(|p| p.name == "sugar_box").unwrap().translated([0.1, 0.05, 0.0]);
    let p = SimOpParams { payloads: vec![sugar.clone()], ..SimOpParams::default() };
    assert!(issues(&p).is_empty());
    let bare = p.build_sim(models().join("scenes/tray_supports.yaml")).map(|s| *s.body_mass(0)).unwrap();
    let plain = SimOpParams::default().build_sim(models().join("scenes/tray_supports.yaml")).unwrap();
    let t = *plain.body_mass(0);
    let m = bare;
    // composite of two bodies: mass sum, mass-weighted COM, and (Huygens-Steiner with the
    // reduced mass) I = I_1 + I_2 + mu (|d|^2 1 - d d^T), d the COM separation
    let mb = sugar.mass;
    assert!((m.mass - (t.mass + mb)).abs() < 1e-15);
    let pb = Vector3::from(sugar.position);
    let com = (t.p_b_com * t.mass + pb * mb) / (t.mass + mb);
    assert!((m.p_b_com - com).norm() < 1e-15, "{:?}", m.p_b_com);
    let d = pb - t.p_b_com;
    let mu = t.mass * mb / (t.mass + mb);
    let ib = nalgebra::Matrix3::from_diagonal(&Vector3::new(sugar.inertia[0], sugar.inertia[1], sugar.inertia[2]));
    let expect = t.inertia_com_b + ib + (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mu;
    assert!((m.inertia_com_b - expect).norm() < 1e-15, "{}", m.inertia_com_b - expect);
    // appended to the scene's own payloads (the stacked scene has one)
    let stacked = p.build_sim(models().join("scenes/tray_stacked.yaml")).unwrap();
    assert!((stacked.body_mass(0).mass - (2.0 + mb)).abs() < 1e-15);
}

#[test]
fn experiment_params_parse_from_yaml() {
    let p: SimOpParams = serde_saphyr::from_str(
        "tray_yaw_deg: -45.0\n\
         payloads: [{ name: mug, mass: 0.319, position: [0.05, 0.0, 0.031115] }]\n\
         pushes: [{ after_target: 2, delay_s: 0.3, force_n: [0.0, 3.0, 0.0], duration_s: 0.1 }]\n",
    )
    .unwrap();
    assert_eq!(p.tray_yaw_deg, -45.0);
    assert_eq!(p.payloads[0].inertia, [0.0; 6]);
    assert_eq!(p.pushes[0], Push { after_target: 2, delay_s: 0.3, force_n: [0.0, 3.0, 0.0], duration_s: 0.1 });
    let e = serde_saphyr::from_str::<SimOpParams>("pushes: [{ after_target: 2, delay: 0.3 }]\n").unwrap_err();
    assert!(e.to_string().contains("delay"), "{e}");
    // defaults change nothing
    let d = SimOpParams::default();
    assert_eq!((d.tray_yaw_deg, d.tray_orientation_wxyz, d.payloads.len(), d.pushes.len()), (0.0, None, 0, 0));
}

#[test]
fn bad_experiment_params_name_the_field() {
    let push = Push { after_target: 1, delay_s: 0.0, force_n: [0.0, 1.0, 0.0], duration_s: 0.1 };
    let p = SimOpParams {
        tray_yaw_deg: f64::NAN,
        tray_orientation_wxyz: Some([1.0, 1.0, 0.0, 0.0]),
        payloads: vec![Payload { name: "mug".into(), mass: -0.319, position: [0.0; 3], inertia: [0.0; 6] }],
        pushes: vec![
            Push { after_target: 0, ..push.clone() },
            Push { duration_s: 0.0, ..push.clone() },
            Push { force_n: [f64::NAN, 0.0, 0.0], ..push.clone() },
            Push { delay_s: f64::NAN, ..push.clone() },
            push,
        ],
        ..SimOpParams::default()
    };
    let got = issues(&p);
    let fields: Vec<&str> = got.iter().map(|(f, _)| f.as_str()).collect();
    assert_eq!(
        fields,
        [
            "tray_orientation_wxyz",
            "tray_yaw_deg",
            "payloads[0] (mug).mass",
            "pushes[0].after_target",
            "pushes[1].duration_s",
            "pushes[2].force_n",
            "pushes[3].delay_s",
        ],
        "{got:?}"
    );
    assert!(got[0].1.contains("unit quaternion") && got[0].1.contains("1.414"), "{got:?}");
    assert!(got[1].1.contains("NaN"), "{got:?}");
    assert!(got[2].1.contains("> 0") && got[2].1.contains("-0.319"), "{got:?}");
    assert!(got[3].1.contains("1..=8"), "{got:?}");
}
