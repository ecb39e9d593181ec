//! The experiment knobs of the scene layer: run-time pushes (momentum change = impulse on a free
//! tray), the tray edit (yaw composed on the scene's orientation), the payload file (numbers
//! recomputed from the stated geometry), the stacked-trays scene.

use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use palmflow_sim::scene::{Payload, TrayEdit, load_payloads};
use palmflow_sim::{Push, Sim, SimError};

const G: f64 = 9.81;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

fn tmpdir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sim-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A tray alone in the air: no supports, robot or floor (nothing to touch).
const FREE_TRAY: &str = "
tray: { urdf: ../tray.urdf, position: [0.0, 0.0, 1.0] }
friction: { tray_ee: 0.5 }
";

fn momentum(sim: &Sim) -> Vector3<f64> {
    sim.body_com_velocity(0) * sim.body_mass(0).mass
}

#[test]
fn a_push_changes_a_free_trays_momentum_by_its_impulse() {
    let mut sim = Sim::from_scene_str(FREE_TRAY, &models().join("scenes"), "free.yaml").unwrap();
    let m = sim.body_mass(0).mass;
    let p0 = momentum(&sim);
    let (_, l0) = sim.body_energy_momentum(0);
    // Asked to start off the grid (12.34 ms) for 50.4 ms: 50 substeps from 13 ms.
    let push = Push { after_target: 1, delay_s: 0.0, force_n: [3.0, -2.0, 1.0], duration_s: 0.0504 };
    let w = push.wrench(0, 0.01234, sim.time(), sim.substep_dt());
    sim.reserve_wrenches(1);
    sim.schedule_wrench(w);
    let f = Vector3::new(3.0, -2.0, 1.0);
    let gravity = Vector3::new(0.0, 0.0, -m * G);
    let mut prev = p0;
    for k in 0..100 {
        sim.step(&[0.0; 7]);
        // each 1 ms step: the weight's impulse, plus the push's during steps 13..63
        let pushed = (13..63).contains(&k);
        let dp = momentum(&sim) - prev;
        let expect = (gravity + if pushed { f } else { Vector3::zeros() }) * 1e-3;
        assert!((dp - expect).norm() < 1e-12, "step {k}: dp {dp:?}, expected {expect:?}");
        prev = momentum(&sim);
    }
    let dp = momentum(&sim) - p0;
    let expect = f * 0.05 + gravity * 0.1;
    assert!((dp - expect).norm() < 1e-12, "dp {dp:?}, expected {expect:?}");
    // Applied at the tray frame origin, 7.5 mm above the COM: angular impulse r x F d (r turns
    // by ~5 mrad meanwhile).
    let (_, l1) = sim.body_energy_momentum(0);
    let expect_l = Vector3::new(0.0, 0.0, 0.0075113772455089834).cross(&f) * 0.05;
    assert!((l1 - l0 - expect_l).norm() < 0.02 * expect_l.norm(), "dL {:?}, expected {expect_l:?}", l1 - l0);
}

#[test]
fn a_scene_perturbation_on_the_grid_gives_exactly_its_impulse() {
    // 50 ms to 150 ms: whatever the round-off of k * dt, 100 substeps have their midpoint inside.
    let text = format!("{FREE_TRAY}perturbations: [{{ t_start_s: 0.05, duration_s: 0.1, force: [0.0, 2.5, 0.0] }}]\n");
    let mut sim = Sim::from_scene_str(&text, &models().join("scenes"), "free.yaml").unwrap();
    let p0 = momentum(&sim);
    for _ in 0..200 {
        sim.step(&[0.0; 7]);
    }
    let dp = momentum(&sim) - p0;
    assert!((dp.y - 0.25).abs() < 1e-12 && dp.x.abs() < 1e-15, "{dp:?}");
}

#[test]
fn the_yaw_edit_turns_the_scene_orientation_about_world_z() {
    // A tray tilted 10 degrees about x, alone in the air; yaw 90 degrees on top of it.
    let dir = tmpdir("yaw");
    let tray = models().join("tray.urdf");
    let scene = dir.join("tilted.yaml");
    let (s, c) = (5f64.to_radians().sin(), 5f64.to_radians().cos());
    std::fs::write(
        &scene,
        format!(
            "tray: {{ urdf: {}, position: [0.1, 0.2, 1.0], orientation_wxyz: [{c}, {s}, 0.0, 0.0] }}\nfriction: {{ tray_ee: 0.5 }}\n",
            tray.display()
        ),
    )
    .unwrap();
    let edit = TrayEdit { yaw_deg: 90.0, ..TrayEdit::default() };
    let sim = Sim::from_scene_file_edited(&scene, |sc| edit.apply(sc)).unwrap();
    let x = sim.tray_pose();
    let expect = UnitQuaternion::from_euler_angles(0.0, 0.0, 90f64.to_radians())
        * UnitQuaternion::from_euler_angles(10f64.to_radians(), 0.0, 0.0);
    assert!(x.rotation.angle_to(&expect) < 1e-12, "{:?}", x.rotation);
    // the tilt turned with it: tray z was (0, -sin 10, cos 10), is now (sin 10, 0, cos 10)
    let z = x.rotation * Vector3::z();
    let t = 10f64.to_radians();
    assert!((z - Vector3::new(t.sin(), 0.0, t.cos())).norm() < 1e-12, "{z:?}");
    assert!((x.translation.vector - Vector3::new(0.1, 0.2, 1.0)).norm() < 1e-15, "the position is kept");
    // an orientation override replaces the scene's before the yaw
    let edit = TrayEdit { orientation_wxyz: Some([1.0, 0.0, 0.0, 0.0]), yaw_deg: -30.0, ..TrayEdit::default() };
    let sim = Sim::from_scene_file_edited(&scene, |sc| edit.apply(sc)).unwrap();
    let q = sim.tray_pose().rotation;
    let h = (-15f64).to_radians();
    assert!((q.w - h.cos()).abs() < 1e-15 && (q.k - h.sin()).abs() < 1e-15 && q.i == 0.0 && q.j == 0.0, "{q:?}");
}

/// Mass, COM height and inertia of a uniform solid of revolution about z made of `parts`
/// (r_in, r_out, z_lo, z_hi), by midpoint integration over (r, z) (theta analytically).
fn revolved(parts: &[(f64, f64, f64, f64)]) -> (f64, f64, f64, f64) {
    let n = 400;
    let (mut v, mut vz, mut vz2, mut vr2) = (0.0, 0.0, 0.0, 0.0);
    for &(r0, r1, z0, z1) in parts {
        let (dr, dz) = ((r1 - r0) / n as f64, (z1 - z0) / n as f64);
        for i in 0..n {
            let r = r0 + (i as f64 + 0.5) * dr;
            for j in 0..n {
                let z = z0 + (j as f64 + 0.5) * dz;
                let dv = 2.0 * std::f64::consts::PI * r * dr * dz;
                v += dv;
                vz += z * dv;
                vz2 += z * z * dv;
                vr2 += r * r * dv;
            }
        }
    }
    // per unit mass: z_com, ixx = E[r^2 / 2 + (z - z_com)^2], izz = E[r^2]
    let zc = vz / v;
    (v, zc, vr2 / v / 2.0 + vz2 / v - zc * zc, vr2 / v)
}

#[test]
fn payload_file_holds_the_papers_mug_and_sugar_box_standing_on_the_plate() {
    let p = load_payloads(models().join("payloads.yaml")).unwrap();
    let names: Vec<&str> = p.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["mug", "sugar_box"]);
    let plate_top = -0.011 + 0.004; // tray.urdf: bottom face, plate thickness
    // Mug: 0.319 kg, base disk r 0.04 x 0.008, wall ring 0.035..0.04 up to 0.095 (the file's model).
    let mug = &p[0];
    assert_eq!(mug.mass, 0.319);
    let (_, zc, ixx, izz) = revolved(&[(0.0, 0.04, 0.0, 0.008), (0.035, 0.04, 0.008, 0.095)]);
    assert_eq!(mug.position[..2], [0.0, 0.0]);
    assert!((mug.position[2] - (plate_top + zc)).abs() < 1e-6, "{:?} vs COM {zc}", mug.position);
    let [mxx, myy, mzz, mxy, mxz, myz] = mug.inertia;
    assert!((mxx - 0.319 * ixx).abs() < 1e-4 * mxx && mxx == myy, "{mxx} vs {}", 0.319 * ixx);
    assert!((mzz - 0.319 * izz).abs() < 1e-4 * mzz, "{mzz} vs {}", 0.319 * izz);
    assert_eq!([mxy, mxz, myz], [0.0; 3]);
    // A 0.08 x 0.095 mug is heavier at the bottom: COM below mid-height, above a third.
    assert!(zc < 0.095 / 2.0 && zc > 0.095 / 3.0, "{zc}");
    // Sugar box: 0.515 kg uniform box 0.175 x 0.089 x 0.038 lying flat (long side along x).
    let b = &p[1];
    assert_eq!(b.mass, 0.515);
    assert!((b.position[2] - (plate_top + 0.038 / 2.0)).abs() < 1e-12, "{:?}", b.position);
    let (x, y, z) = (0.175f64, 0.089f64, 0.038f64);
    let expect = [(y * y + z * z), (x * x + z * z), (x * x + y * y)].map(|s| 0.515 * s / 12.0);
    for (got, want) in b.inertia[..3].iter().zip(expect) {
        assert!((got - want).abs() < 1e-6 * want, "{got} vs {want}");
    }
    // and they are accepted as tray payloads
    let mp = b.mass_properties().unwrap();
    assert!((mp.inertia_com_b[(1, 1)] - expect[1]).abs() < 1e-6 * expect[1]);
    // translated keeps mass and inertia, moves the COM
    let moved = mug.translated([0.1, -0.05, 0.0]);
    assert_eq!(moved.position, [0.1, -0.05, mug.position[2]]);
    assert_eq!((moved.mass, moved.inertia), (mug.mass, mug.inertia));
}

#[test]
fn bad_payload_files_name_the_payload_and_field() {
    let dir = tmpdir("payloads");
    let load = |name: &str, text: &str| {
        let f = dir.join(name);
        std::fs::write(&f, text).unwrap();
        load_payloads(&f).unwrap_err().to_string()
    };
    let e = load("neg.yaml", "payloads: [{ name: mug, mass: -0.3, position: [0, 0, 0.03] }]\n");
    assert!(e.contains("neg.yaml") && e.contains("payloads[0] (mug).mass") && e.contains("> 0"), "{e}");
    let e = load(
        "twice.yaml",
        "payloads: [{ name: mug, mass: 0.3, position: [0, 0, 0.03] }, { name: mug, mass: 0.3, position: [0, 0, 0.03] }]\n",
    );
    assert!(e.contains("payloads[1].name") && e.contains("unique"), "{e}");
    let e = load(
        "psd.yaml",
        "payloads: [{ name: box, mass: 0.3, position: [0, 0, 0.03], inertia: [-1, 1, 1, 0, 0, 0] }]\n",
    );
    assert!(e.contains("payloads[0] (box).inertia") && e.contains("semidefinite"), "{e}");
    let e = load("key.yaml", "payloads: [{ name: mug, mass: 0.3, positon: [0, 0, 0.03] }]\n");
    assert!(e.contains("positon"), "{e}");
    assert!(matches!(load_payloads(dir.join("none.yaml")), Err(SimError::Io { .. })));
    let nan = Payload { name: "x".into(), mass: 0.3, position: [0.0, f64::NAN, 0.0], inertia: [0.0; 6] };
    assert_eq!(nan.mass_properties().unwrap_err().field, "position");
}

#[test]
fn stacked_trays_scene_doubles_the_mass_and_rests_on_the_supports() {
    let mut sim = Sim::from_scene_file(models().join("scenes/tray_stacked.yaml")).unwrap();
    let k = sim.body_id("tray").unwrap();
    let m = *sim.body_mass(k);
    // Two tray.urdf inertials 0.022 m apart: COM midway, each 0.011 m from it.
    let (ixx, izz, zc) = (0.014712536896506383, 0.029387142514970058, -0.0075113772455089834);
    assert!((m.mass - 2.0).abs() < 1e-15);
    assert!((m.p_b_com - Vector3::new(0.0, 0.0, zc + 0.011)).norm() < 1e-15, "{:?}", m.p_b_com);
    assert!((m.inertia_com_b[(0, 0)] - (2.0 * ixx + 2.0 * 0.011 * 0.011)).abs() < 1e-15);
    assert!((m.inertia_com_b[(2, 2)] - 2.0 * izz).abs() < 1e-15);
    // held by gravity compensation, the pair rests still on the supports, which carry 2 g
    let model = sim.model().unwrap().clone();
    let mut data = palmflow_model::Data::new(&model);
    let g = palmflow_model::gravity(&model, &mut data, &sim.q()).unwrap();
    let tau: [f64; 7] = std::array::from_fn(|i| g[i]);
    let p0 = sim.tray_pose();
    for _ in 0..300 {
        sim.step(&tau);
    }
    assert!((sim.tray_pose().translation.vector - p0.translation.vector).norm() < 1e-9);
    let f: f64 = sim.contact_pairs().iter().filter(|p| p.name.starts_with("tray/support")).map(|p| p.force_w.z).sum();
    assert!((f - 2.0 * G).abs() < 1e-6, "supports carry {f} N");
}
