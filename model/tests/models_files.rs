//! The shipped URDFs in `models/` load and carry the geometry and masses the contract states
//! (`notes/model_api.md`, `models/README.md`). The tray inertia is checked against an
//! independent numerical integration over the plate + rim volume.

use std::path::PathBuf;

use nalgebra::{Matrix3, Vector3};
use palmflow_model::{Data, Model, Shape, forward_kinematics};

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn load(name: &str) -> Model {
    Model::from_urdf_file(&models_dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn panda_arm_is_the_reference_copy() {
    let ours = std::fs::read(models_dir().join("panda_arm.urdf")).unwrap();
    let oracle_meta = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/panda_dynamics_public.json"),
    )
    .unwrap();
    // The oracle names the sha256 of the URDF it was computed from; check our copy is that file
    // byte for byte by comparing against the shared reference when it is present.
    assert!(oracle_meta.contains("90c57e0140ece0179b466c17369ac00f62987ee174612506aa738fa11c402aeb"));
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/reference/panda_arm.urdf");
    if let Ok(reference) = std::fs::read(&shared) {
        assert_eq!(ours, reference, "models/panda_arm.urdf differs from {}", shared.display());
    } else {
        println!("skipping byte comparison: {} not found", shared.display());
    }
    assert!(models_dir().join("panda_arm.LICENSE").exists());
}

#[test]
fn panda_with_disk_has_the_disk_welded_at_the_flange() {
    let arm = load("panda_arm.urdf");
    let model = load("panda_with_disk.urdf");
    assert_eq!(model.nv(), 7);
    assert_eq!(model.joint_names(), arm.joint_names());
    let disk = model.frame("ee_disk").unwrap();
    let info = model.frame_info(disk);
    assert_eq!(info.body, 7);
    assert!((info.placement.trans - Vector3::new(0.0, 0.0, 0.107)).norm() < 1e-15);
    assert!((info.placement.rot - Matrix3::identity()).norm() < 1e-15);
    assert!((model.total_mass() - arm.total_mass() - 0.37).abs() < 1e-12);
    // Uniform solid cylinder inertia.
    let i = model.link_inertial("ee_disk").unwrap().unwrap();
    let (m, r, h) = (0.37, 0.0725, 0.01);
    assert!((i.mass - m).abs() < 1e-15);
    assert!(i.com.norm() < 1e-15);
    let expected = Matrix3::from_diagonal(&Vector3::new(
        m * (3.0 * r * r + h * h) / 12.0,
        m * (3.0 * r * r + h * h) / 12.0,
        m * r * r / 2.0,
    ));
    assert!((i.inertia_com - expected).norm() < 1e-15);
    let col: Vec<_> = model.collisions().iter().filter(|c| c.link == "ee_disk").collect();
    assert_eq!(col.len(), 1);
    assert_eq!(col[0].shape, Shape::Cylinder { radius: 0.0725, length: 0.01 });
    assert!(col[0].origin.trans.norm() == 0.0);
    // The disk frame coincides with the flange frame panda_link8.
    let mut data = Data::new(&model);
    let q = [0.1, -0.5, 0.3, -2.0, 0.2, 1.8, 0.4];
    let kin = forward_kinematics(&model, &mut data, &q, &[0.0; 7]).unwrap();
    let flange = kin.frame_placement(model.frame("panda_link8").unwrap());
    let d = kin.frame_placement(disk);
    assert!((flange.trans - d.trans).norm() < 1e-15 && (flange.rot - d.rot).norm() < 1e-15);
}

/// Numerical integration of the tray solid (plate + rim ring) at uniform density, normalised to
/// 1 kg: returns (COM z, Ixx about COM, Izz about COM), all in the tray frame.
fn integrate_tray() -> (f64, f64, f64) {
    let (radius, t_plate, height, t_wall) = (0.228, 0.004, 0.022, 0.004);
    let nr = 57 * 40; // r grid lines land on the rim's inner radius
    let nz = 22 * 20; // z grid lines land on the plate's top
    let (dr, dz) = (radius / nr as f64, height / nz as f64);
    let (mut vol, mut mz, mut mr2, mut mz2) = (0.0, 0.0, 0.0, 0.0);
    for iz in 0..nz {
        let z = -height / 2.0 + (iz as f64 + 0.5) * dz;
        for ir in 0..nr {
            let r = (ir as f64 + 0.5) * dr;
            let inside = z < -height / 2.0 + t_plate || r > radius - t_wall;
            if !inside {
                continue;
            }
            let dv = 2.0 * std::f64::consts::PI * r * dr * dz;
            vol += dv;
            mz += z * dv;
            mr2 += r * r * dv;
            mz2 += z * z * dv;
        }
    }
    let zc = mz / vol;
    // Per unit mass: Izz = <r^2>, Ixx = <r^2>/2 + <(z - zc)^2>.
    let izz = mr2 / vol;
    let ixx = 0.5 * mr2 / vol + mz2 / vol - zc * zc;
    (zc, ixx, izz)
}

#[test]
fn tray_inertia_matches_numerical_integration_of_plate_and_rim() {
    let model = load("tray.urdf");
    assert_eq!(model.nv(), 0);
    assert_eq!(model.root_link(), "tray");
    let i = model.link_inertial("tray").unwrap().unwrap();
    assert_eq!(i.mass, 1.0);
    let (zc, ixx, izz) = integrate_tray();
    assert!(i.com.x == 0.0 && i.com.y == 0.0);
    assert!((i.com.z - zc).abs() < 1e-7, "com z {} vs {zc}", i.com.z);
    assert!((i.inertia_com[(0, 0)] - ixx).abs() < 1e-7 * ixx.max(1.0), "ixx {} vs {ixx}", i.inertia_com[(0, 0)]);
    assert!((i.inertia_com[(1, 1)] - ixx).abs() < 1e-7, "iyy");
    assert!((i.inertia_com[(2, 2)] - izz).abs() < 1e-7, "izz {} vs {izz}", i.inertia_com[(2, 2)]);
    let offdiag = i.inertia_com - Matrix3::from_diagonal(&i.inertia_com.diagonal());
    assert_eq!(offdiag.norm(), 0.0);
    // Contact shape: the bounding cylinder centred on the origin (bottom face 0.011 below it).
    assert_eq!(model.collisions().len(), 1);
    let c = &model.collisions()[0];
    assert_eq!(c.shape, Shape::Cylinder { radius: 0.228, length: 0.022 });
    assert!(c.origin.trans.norm() == 0.0 && (c.origin.rot - Matrix3::identity()).norm() == 0.0);
}

/// World-frame axis-aligned bounds [min, max] of every box collision of a static model.
fn box_bounds(model: &Model) -> Vec<(String, Vector3<f64>, Vector3<f64>)> {
    let mut data = Data::new(model);
    let kin = forward_kinematics(model, &mut data, &[], &[]).unwrap();
    model
        .collisions()
        .iter()
        .map(|c| {
            let Shape::Box { size } = c.shape else { panic!("{}: expected a box", c.link) };
            let x = kin.frame_placement(c.frame).compose(&c.origin);
            assert!((x.rot - Matrix3::identity()).norm() < 1e-15, "axis-aligned");
            (c.link.clone(), x.trans - size / 2.0, x.trans + size / 2.0)
        })
        .collect()
}

#[test]
fn supports_are_two_boxes_with_tops_at_0_474() {
    let model = load("supports.urdf");
    assert_eq!(model.nv(), 0);
    let boxes = box_bounds(&model);
    assert_eq!(boxes.len(), 2);
    let mut centres_y: Vec<f64> = Vec::new();
    for (name, lo, hi) in &boxes {
        let ext = hi - lo;
        assert!((ext - Vector3::new(0.4, 0.02, 0.048)).norm() < 1e-12, "{name} extents {ext}");
        assert!((hi.z - 0.474).abs() < 1e-12, "{name} top {}", hi.z);
        assert!((lo.x - 0.6).abs() < 1e-12 && (hi.x - 1.0).abs() < 1e-12, "{name} x span");
        centres_y.push(0.5 * (lo.y + hi.y));
    }
    centres_y.sort_by(f64::total_cmp);
    assert!((centres_y[0] + 0.15).abs() < 1e-12 && (centres_y[1] - 0.15).abs() < 1e-12);
    // The tray of Table I (z = 0.485) rests on them: its bottom face is 0.011 below its frame.
    assert!((0.485 - 0.011 - 0.474_f64).abs() < 1e-12);
}

#[test]
fn wall_is_one_box_with_its_face_at_y_0_3() {
    let model = load("wall.urdf");
    let boxes = box_bounds(&model);
    assert_eq!(boxes.len(), 1);
    let (_, lo, hi) = &boxes[0];
    assert!((lo.y - 0.3).abs() < 1e-12, "face at y = {}", lo.y);
    assert!(lo.z.abs() < 1e-12 && hi.z > 0.485, "stands on the floor and reaches the tray");
    assert!(lo.x < 0.55 - 0.228 && hi.x > 0.55 + 0.228, "spans the tray");
}
