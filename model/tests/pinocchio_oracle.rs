//! All 20 public Pinocchio cases, every quantity, to 1e-9 scaled by max(1, |reference|).

use std::path::PathBuf;

use nalgebra::{Matrix6xX, Vector3};
use palmflow_model::{Data, Model, ReferenceFrame, aba, crba, forward_kinematics, gravity, nonlinear_effects, rnea};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn oracle() -> Value {
    let text = std::fs::read_to_string(root().join("tests/data/panda_dynamics_public.json")).expect("oracle file");
    serde_json::from_str(&text).expect("oracle json")
}

fn vec_of(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn mat_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("rows").iter().map(vec_of).collect()
}

/// Worst scaled error, asserting below TOL.
fn check(what: &str, id: i64, reference: &[f64], ours: &[f64]) -> f64 {
    assert_eq!(reference.len(), ours.len(), "{what} case {id}: length");
    let mut worst: f64 = 0.0;
    for (i, (r, o)) in reference.iter().zip(ours).enumerate() {
        let err = (r - o).abs() / r.abs().max(1.0);
        assert!(err <= TOL, "{what} case {id} entry {i}: reference {r}, ours {o}, scaled error {err:e}");
        worst = worst.max(err);
    }
    worst
}

fn flat(m: &[Vec<f64>]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

#[test]
fn twenty_public_cases_match_pinocchio() {
    let oracle = oracle();
    let model = Model::from_urdf_file(&root().join("../models/panda_arm.urdf")).unwrap();
    assert_eq!(model.nv(), 7);
    let names: Vec<String> = vec_of_str(&oracle["meta"]["joint_order"]);
    assert_eq!(model.joint_names(), names.as_slice());
    let total = oracle["meta"]["total_mass_link1_to_7"].as_f64().unwrap();
    assert!((model.total_mass() - total).abs() < 1e-12);
    let lim = &oracle["meta"]["joint_limits"];
    assert_eq!(model.limits().lower, vec_of(&lim["lower"]));
    assert_eq!(model.limits().upper, vec_of(&lim["upper"]));
    assert_eq!(model.limits().velocity, vec_of(&lim["velocity"]));
    assert_eq!(model.limits().effort, vec_of(&lim["effort"]));

    let mut data = Data::new(&model);
    let flange = model.frame("panda_link8").unwrap();
    let offset = Vector3::new(0.0, 0.0, 0.107);
    let mut jac = Matrix6xX::zeros(7);
    let cases = oracle["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 20);
    let mut worst: f64 = 0.0;
    for c in cases {
        let id = c["id"].as_i64().unwrap();
        let q = vec_of(&c["q"]);
        let v = vec_of(&c["v"]);
        let a = vec_of(&c["a"]);
        let m = crba(&model, &mut data, &q).unwrap();
        let ours_m: Vec<f64> = (0..7).flat_map(|i| (0..7).map(move |j| (i, j))).map(|(i, j)| m[(i, j)]).collect();
        worst = worst.max(check("M", id, &flat(&mat_of(&c["M"])), &ours_m));
        let nle = nonlinear_effects(&model, &mut data, &q, &v).unwrap();
        worst = worst.max(check("nle", id, &vec_of(&c["nle"]), nle.as_slice()));
        let g = gravity(&model, &mut data, &q).unwrap();
        worst = worst.max(check("g", id, &vec_of(&c["g"]), g.as_slice()));
        let tau = rnea(&model, &mut data, &q, &v, &a).unwrap();
        worst = worst.max(check("tau", id, &vec_of(&c["tau"]), tau.as_slice()));
        let fd_tau = vec_of(&c["fd"]["tau"]);
        let qdd = aba(&model, &mut data, &q, &v, &fd_tau).unwrap();
        worst = worst.max(check("fd.qdd", id, &vec_of(&c["fd"]["qdd"]), qdd.as_slice()));

        let mut kin = forward_kinematics(&model, &mut data, &q, &v).unwrap();
        for (key, point) in [("flange", Vector3::zeros()), ("ee_offset", offset)] {
            let x = kin.frame_placement(flange);
            let p = x.transform_point(&point);
            let r: Vec<f64> = (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| x.rot[(i, j)]).collect();
            worst = worst.max(check(&format!("{key}.p"), id, &vec_of(&c[key]["p"]), p.as_slice()));
            worst = worst.max(check(&format!("{key}.R"), id, &flat(&mat_of(&c[key]["R"])), &r));
            // The Isometry3 view agrees with the matrix view.
            let iso = kin.frame_pose(flange);
            assert!((iso.rotation.to_rotation_matrix().matrix() - x.rot).norm() < 1e-14);
            kin.point_jacobian(flange, &point, ReferenceFrame::LocalWorldAligned, &mut jac);
            let ours_j: Vec<f64> = (0..6).flat_map(|i| (0..7).map(move |j| (i, j))).map(|(i, j)| jac[(i, j)]).collect();
            worst = worst.max(check(&format!("{key}.J"), id, &flat(&mat_of(&c[key]["J"])), &ours_j));
        }
        for (name, pose) in c["link_poses"].as_object().unwrap() {
            let f = model.frame(name).unwrap();
            let x = kin.frame_placement(f);
            let r: Vec<f64> = (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| x.rot[(i, j)]).collect();
            worst = worst.max(check(name, id, &vec_of(&pose["p"]), x.trans.as_slice()));
            worst = worst.max(check(name, id, &flat(&mat_of(&pose["R"])), &r));
        }
    }
    println!("worst scaled error over 20 cases: {worst:e}");
}

fn vec_of_str(v: &Value) -> Vec<String> {
    v.as_array().unwrap().iter().map(|x| x.as_str().unwrap().to_string()).collect()
}
