//! C3's object model from scene files: the default scene is the paper's tray (the old constants);
//! payloads composite as closed forms say (reduced-mass parallel axis); the stacked-tray scene
//! doubles the mass and lifts the COM, and the LCS's mass matrix, free-flight dynamics and
//! resting contact forces follow; bad scene files and URDFs are errors naming the file and field.
#![allow(clippy::needless_range_loop)]

mod common;

use std::path::{Path, PathBuf};

use nalgebra::{DVector, Matrix3, SMatrix, UnitQuaternion, Vector3};
use palmflow_c3::dynamics::{self, NX};
use palmflow_c3::lcs::LcsFactory;
use palmflow_c3::params::{C3Params, ProjectionKind};
#[path = "support/target.rs"]
#[allow(dead_code)]
mod target;
use palmflow_c3::{C3Controller, C3Error, ObjectModel, Payload, PlantModel, Scene, SceneKind, TrayInertia};
use target::tray_target_for;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}
fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}
fn scene_model(path: &Path, t: TrayInertia) -> PlantModel {
    PlantModel::from_scene_file(path, t).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
fn stacked() -> PlantModel {
    scene_model(&fixtures().join("tray_stacked.yaml"), TrayInertia::UniformCylinder)
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b}");
}
fn close_m(a: &Matrix3<f64>, b: &Matrix3<f64>, tol: f64, what: &str) {
    assert!((a - b).amax() <= tol, "{what}:\n{a}\nvs\n{b}");
}

/// The constants the LCS used before the object model (scene.rs: TRAY_MASS 1, TRAY_RADIUS 0.228,
/// TRAY_HEIGHT 0.022, the uniform cylinder's inertia, COM at the origin; EE 0.37 kg, radius
/// 0.0725 m, palm 0.005 m above its centre).
fn old_constants_tray() -> (f64, [f64; 3], f64, f64) {
    let (m, r, h) = (1.0f64, 0.228f64, 0.022f64);
    let ixx = m * (3.0 * r * r + h * h) / 12.0;
    (m, [ixx, ixx, 0.5 * m * r * r], r, h)
}

#[test]
fn default_scene_files_give_the_old_constants() {
    let (m, i, r, h) = old_constants_tray();
    for scene in ["tray_supports.yaml", "tray_wall.yaml"] {
        let model = scene_model(&root().join("models/scenes").join(scene), TrayInertia::UniformCylinder);
        let o = model.object;
        close(o.mass, m, 1e-12, "mass");
        assert!(o.p_tray_com.norm() <= 1e-12, "COM {:?}", o.p_tray_com);
        close_m(&o.inertia_com, &Matrix3::from_diagonal(&Vector3::from(i)), 1e-12, "inertia");
        close(o.radius, r, 1e-12, "radius");
        close(o.height, h, 1e-12, "height");
        close(o.bottom_depth, 0.5 * h, 1e-12, "bottom depth");
        close(model.ee.mass, 0.37, 1e-12, "EE mass");
        close(model.ee.radius, 0.0725, 1e-12, "EE radius");
        close(model.ee.palm_offset, 0.005, 1e-12, "EE palm offset");
        // And it is the built-in model the library falls back to.
        assert_eq!(model, PlantModel::default(), "{scene}");
    }
}

#[test]
fn urdf_inertia_option_takes_the_inertial_as_written() {
    let model = scene_model(&root().join("models/scenes/tray_supports.yaml"), TrayInertia::Urdf);
    let o = model.object;
    // models/tray.urdf's <inertial> (plate + rim, models/README.md).
    close(o.mass, 1.0, 1e-15, "mass");
    close(o.p_tray_com.z, -0.0075113772455089834, 1e-15, "COM z");
    close(o.inertia_com[(0, 0)], 0.014712536896506383, 1e-15, "ixx");
    close(o.inertia_com[(2, 2)], 0.029387142514970058, 1e-15, "izz");
    close(o.bottom_depth, 0.011, 1e-15, "bottom depth");
}

#[test]
fn a_point_payload_composites_as_the_reduced_mass_closed_form() {
    // Paper tray (1 kg) + a 0.319 kg point mass (the mug) at s = (0.1, 0, 0.06) from the tray COM.
    // Two bodies: c = m2 s / (m1 + m2); I = I1 + I2 + mu (|s|^2 1 - s s^T), mu = m1 m2 / (m1 + m2).
    let mut o = ObjectModel::paper_tray();
    o.add_payload(&Payload::new("mug", 0.319, [0.1, 0.0, 0.06], [0.0; 6]));
    let (_, i, _, _) = old_constants_tray();
    let mu = 0.319 / 1.319;
    close(o.mass, 1.319, 1e-15, "mass");
    close(o.p_tray_com.x, 0.0319 / 1.319, 1e-15, "COM x");
    close(o.p_tray_com.y, 0.0, 1e-15, "COM y");
    close(o.p_tray_com.z, 0.01914 / 1.319, 1e-15, "COM z");
    let expect = Matrix3::new(
        i[0] + mu * 0.0036,
        0.0,
        -mu * 0.006,
        0.0,
        i[1] + mu * 0.0136,
        0.0,
        -mu * 0.006,
        0.0,
        i[2] + mu * 0.01,
    );
    close_m(&o.inertia_com, &expect, 1e-15, "inertia");
    // The contact cylinder is the tray's.
    assert_eq!((o.radius, o.height, o.bottom_depth), (0.228, 0.022, 0.011));

    // A payload with its own inertia (a 0.515 kg box, 0.1 x 0.05 x 0.2 m, on the tray's axis):
    // its box inertia adds, and the axis shift adds m d^2 about x and y only.
    let mut o = ObjectModel::paper_tray();
    let m = 0.515;
    let ib = [m * (0.05f64.powi(2) + 0.2f64.powi(2)) / 12.0, m * (0.1f64.powi(2) + 0.2f64.powi(2)) / 12.0];
    let izz_b = m * (0.1f64.powi(2) + 0.05f64.powi(2)) / 12.0;
    o.add_payload(&Payload::new("sugar", m, [0.0, 0.0, 0.111], [ib[0], ib[1], izz_b, 0.0, 0.0, 0.0]));
    let mu = m / (1.0 + m);
    close(o.inertia_com[(0, 0)], i[0] + ib[0] + mu * 0.111 * 0.111, 1e-15, "ixx");
    close(o.inertia_com[(1, 1)], i[1] + ib[1] + mu * 0.111 * 0.111, 1e-15, "iyy");
    close(o.inertia_com[(2, 2)], i[2] + izz_b, 1e-15, "izz");
}

#[test]
fn stacked_trays_double_the_mass_and_lift_the_com() {
    let o = stacked().object;
    let (_, i, _, _) = old_constants_tray();
    close(o.mass, 2.0, 1e-15, "mass");
    close(o.p_tray_com.z, 0.011, 1e-15, "COM z");
    // Each tray's inertia plus m d^2 with d = 0.011 m from the combined COM.
    close(o.inertia_com[(0, 0)], 2.0 * i[0] + 2.0 * 0.011 * 0.011, 1e-15, "ixx");
    close(o.inertia_com[(1, 1)], 2.0 * i[1] + 2.0 * 0.011 * 0.011, 1e-15, "iyy");
    close(o.inertia_com[(2, 2)], 2.0 * i[2], 1e-15, "izz");
    // The same numbers as one uniform 2 kg, 0.044 m cylinder (what editing the URDF gives), by
    // the other route: a one-link URDF of the stack, uniform-cylinder option.
    let yaml = "tray: { urdf: tray_stack.urdf }\n";
    let one = ObjectModel::from_scene_str(yaml, &fixtures(), "inline.yaml", TrayInertia::UniformCylinder).unwrap();
    close(one.mass, o.mass, 1e-15, "mass (one link)");
    close(one.p_tray_com.z, o.p_tray_com.z, 1e-15, "COM (one link)");
    close_m(&one.inertia_com, &o.inertia_com, 1e-15, "inertia (one link)");
    // ... whose contact cylinder covers the stack; the payload route keeps the lower tray's.
    assert_eq!((one.height, one.bottom_depth), (0.044, 0.011));
    assert_eq!((o.height, o.bottom_depth), (0.022, 0.011));
}

#[test]
fn the_simulators_stacked_scene_gives_its_numbers_with_the_urdf_inertia() {
    // models/scenes/tray_stacked.yaml: tray.urdf plus a second tray.urdf 0.022 m higher (its COM
    // at 0.022 - 0.0075114). With the URDF inertial for the lower tray: two identical bodies,
    // COM at their midpoint, each 0.011 m from it.
    let path = root().join("models/scenes/tray_stacked.yaml");
    let (ixx, izz, zc) = (0.014712536896506383, 0.029387142514970058, -0.0075113772455089834);
    let o = scene_model(&path, TrayInertia::Urdf).object;
    close(o.mass, 2.0, 1e-15, "mass");
    close(o.p_tray_com.z, zc + 0.011, 1e-12, "COM z");
    close(o.inertia_com[(0, 0)], 2.0 * ixx + 2.0 * 0.011 * 0.011, 1e-12, "ixx");
    close(o.inertia_com[(2, 2)], 2.0 * izz, 1e-12, "izz");
    // The default option: the lower tray uniform (COM 0), the upper as the scene gives it.
    let o = scene_model(&path, TrayInertia::UniformCylinder).object;
    let (_, i, _, _) = old_constants_tray();
    let s = zc + 0.022;
    close(o.p_tray_com.z, 0.5 * s, 1e-12, "COM z (uniform lower tray)");
    close(o.inertia_com[(0, 0)], i[0] + ixx + 0.5 * s * s, 1e-12, "ixx (uniform lower tray)");
}

fn tilted_spinning_state() -> Vec<f64> {
    let mut x = vec![0.0; NX];
    x[0..3].copy_from_slice(&[0.55, 0.0, 0.45]);
    let (ang, ax) = (0.3f64, [0.2f64, -0.5, 0.84]);
    let n = (ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]).sqrt();
    let s = (ang / 2.0).sin();
    x[3..7].copy_from_slice(&[(ang / 2.0).cos(), s * ax[0] / n, s * ax[1] / n, s * ax[2] / n]);
    x[7..10].copy_from_slice(&[0.7, 0.0, 0.485]);
    x[10..13].copy_from_slice(&[0.3, -0.2, 0.5]);
    x[13..16].copy_from_slice(&[1.5, -2.0, 3.0]);
    x[16..19].copy_from_slice(&[0.1, 0.4, -0.3]);
    x
}

fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The tray block of the mass matrix on `[w, v_origin]` from the kinetic energy
/// `T = 1/2 m |v_o + w x r|^2 + 1/2 w^T I_w w`, built here from the rotation matrix of nalgebra.
fn mass_matrix_by_hand(m: f64, c: Vector3<f64>, i_c: Matrix3<f64>, q: &[f64]) -> SMatrix<f64, 6, 6> {
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
    let r = rot * c;
    let rm = rot.to_rotation_matrix();
    let i_w = rm.matrix() * i_c * rm.matrix().transpose();
    // v_com = v_o - [r]x w.
    let mut jc = SMatrix::<f64, 3, 6>::zeros();
    jc.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&r)));
    jc.fixed_view_mut::<3, 3>(0, 3).copy_from(&Matrix3::identity());
    let mut mm = jc.transpose() * jc * m;
    for i in 0..3 {
        for j in 0..3 {
            mm[(i, j)] += i_w[(i, j)];
        }
    }
    mm
}

#[test]
fn stacked_model_changes_the_lcs_mass_matrix_as_its_kinetic_energy_says() {
    let x = tilted_spinning_state();
    for (model, what) in [(stacked(), "stacked"), (PlantModel::default(), "paper tray")] {
        let minv = dynamics::inverse_mass(&model, &x);
        let o = model.object;
        let mt = mass_matrix_by_hand(o.mass, o.p_tray_com, o.inertia_com, &x[3..7]);
        let mut full = SMatrix::<f64, 9, 9>::zeros();
        for i in 0..3 {
            full[(i, i)] = model.ee.mass;
        }
        full.fixed_view_mut::<6, 6>(3, 3).copy_from(&mt);
        let err = (minv * full - SMatrix::<f64, 9, 9>::identity()).amax();
        assert!(err < 1e-12, "{what}: M^-1 M - I = {err}");
    }
    // Against the paper tray: translation is twice as heavy along an impulse through the COM
    // (tray flat: the vertical line through the frame origin), and the COM offset couples a
    // horizontal force to rotation.
    let mut flat = tilted_spinning_state();
    flat[3..7].copy_from_slice(&[1.0, 0.0, 0.0, 0.0]);
    let (m1, m2) = (dynamics::inverse_mass(&PlantModel::default(), &flat), dynamics::inverse_mass(&stacked(), &flat));
    close(m1[(8, 8)], 1.0, 1e-15, "paper tray 1/m (z)");
    close(m2[(8, 8)], 0.5, 1e-15, "stacked 1/m (z)");
    assert_eq!(m1[(4, 6)], 0.0, "paper tray: no coupling");
    // d w_y / d F_x at the origin = -(I^-1 [r]x)_{y,x} = -r_z / I_yy (r = (0, 0, 0.011)).
    close(m2[(4, 6)], -0.011 / stacked().object.inertia_com[(1, 1)], 1e-12, "stacked coupling");
}

#[test]
fn stacked_model_free_flight_keeps_the_com_falling_and_the_momentum_about_it() {
    // Without contact forces the COM accelerates with g and I_w w_dot + w x I_w w = 0.
    let x = tilted_spinning_state();
    let model = stacked();
    let f = dynamics::accel(&model, &x, &[0.0; 3]);
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(x[3], x[4], x[5], x[6]));
    let r = rot * model.object.p_tray_com;
    let rm = rot.to_rotation_matrix();
    let i_w = rm.matrix() * model.object.inertia_com * rm.matrix().transpose();
    let w = Vector3::new(x[13], x[14], x[15]);
    let w_dot = Vector3::new(f[3], f[4], f[5]);
    let a_o = Vector3::new(f[6], f[7], f[8]);
    let a_com = a_o + w_dot.cross(&r) + w.cross(&w.cross(&r));
    assert!((a_com - Vector3::new(0.0, 0.0, -9.81)).norm() < 1e-12, "COM acceleration {a_com}");
    assert!((i_w * w_dot + w.cross(&(i_w * w))).norm() < 1e-12, "Euler's equation about the COM");
    assert!(a_o.x.abs() > 1e-3, "the frame origin does not fall straight: {a_o}");
}

#[test]
fn lcs_with_a_com_offset_matches_finite_differences_of_its_step() {
    // Stacked trays, and the URDF tray with an off-axis mug (COM off the axis, products of
    // inertia): A and B of the LCS are the exact linearisation of the discrete step.
    let mut mug = scene_model(&root().join("models/scenes/tray_supports.yaml"), TrayInertia::Urdf);
    mug.object.add_payload(&Payload::new("mug", 0.319, [0.1, 0.05, 0.06], [4e-4, 5e-4, 3e-4, 1e-5, 0.0, 0.0]));
    let x = tilted_spinning_state();
    let mu = [0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1];
    for (model, what) in [(stacked(), "stacked"), (mug, "mug")] {
        let scene = Scene::for_model(SceneKind::Supports, &model);
        let mut fac = LcsFactory::with_model(&model, &scene, &mu, 0.075).unwrap();
        let mut lcs = fac.empty_lcs();
        fac.build(&x, &mut lcs).unwrap();
        let h = 1e-6;
        let mut max_err: f64 = 0.0;
        for j in 0..NX {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[j] += h;
            xm[j] -= h;
            let col = (dynamics::discrete_step(&model, &xp, &[0.0; 3], 0.075)
                - dynamics::discrete_step(&model, &xm, &[0.0; 3], 0.075))
                / (2.0 * h);
            for i in 0..NX {
                max_err = max_err.max((col[i] - lcs.a[(i, j)]).abs());
            }
        }
        assert!(max_err < 1e-7, "{what}: A vs finite differences: {max_err}");
        let xs = DVector::from_column_slice(&x);
        let step0 = dynamics::discrete_step(&model, &x, &[0.0; 3], 0.075);
        let lin0 = &lcs.a * &xs + &lcs.d_aff;
        assert!((0..NX).all(|i| (lin0[i] - step0[i]).abs() < 1e-12), "{what}: affine term");
    }
}

#[test]
fn stacked_trays_resting_on_the_supports_weigh_twice_as_much_in_the_lcs() {
    let model = stacked();
    let mut x = vec![0.0; NX];
    x[0..3].copy_from_slice(&[0.55, 0.0, 0.45]);
    x[3] = 1.0;
    x[7..10].copy_from_slice(&[0.7, 0.0, 0.485]);
    let scene = Scene::for_model(SceneKind::Supports, &model);
    let mut fac = LcsFactory::with_model(&model, &scene, &[0.6, 0.6, 0.6, 0.1, 0.1, 0.1, 0.1], 0.075).unwrap();
    let mut lcs = fac.empty_lcs();
    fac.build(&x, &mut lcs).unwrap();
    let xs = DVector::from_column_slice(&x);
    let u = DVector::from_column_slice(&[0.0, 0.0, 0.37 * 9.81]);
    let q = &lcs.e * &xs + &lcs.h * &u + &lcs.c;
    let lam = common::lemke(&lcs.f, &q).expect("Lemke found no solution");
    let normal: f64 = (&lam * lcs.lambda_scale).rows(12, 16).sum();
    assert!((normal - 2.0 * 9.81).abs() < 1e-6, "support normal {normal} vs the stack's weight");
    let x_next = &lcs.a * &xs + &lcs.b * &u + &lcs.d * &lam + &lcs.d_aff;
    assert!((&x_next - &xs).amax() < 1e-9, "the stack moved");
}

#[test]
fn c3_holding_the_modelled_stack_plans_for_its_weight() {
    // Stack on the palm at the second target, at rest. C3 with the stacked model plans
    // u_z ~ (2 + 0.37) g; with the paper's model (the stack unmodelled) ~ (1 + 0.37) g: one more
    // tray's weight. A running controller (its input-change reference is the previous input).
    let path = root().join("params/c3_tray.yaml");
    let mut p = C3Params::from_yaml_file(&path).unwrap();
    p.projection = ProjectionKind::C3Plus;
    let mut uz = vec![];
    for (model, tray_mass) in [(stacked(), 2.0), (PlantModel::default(), 1.0)] {
        let scene = Scene::for_model(SceneKind::Supports, &model);
        let mut c = C3Controller::with_model(p.clone(), scene, &model).unwrap();
        let mut x = vec![0.0; NX];
        x[0..3].copy_from_slice(&[0.45, 0.0, 0.6 - 0.011 - 0.005]);
        x[3] = 1.0;
        x[7..10].copy_from_slice(&[0.45, 0.0, 0.6]);
        let xd = tray_target_for(&model, &[0.45, 0.0, 0.6], &x, p.q_ee_max[0]);
        let mut u = 0.0;
        for _ in 0..12 {
            let plan = c.step(&x, &xd, 0.0, 0.0).unwrap();
            assert!(plan.status.has_plan());
            u = plan.u[(2, 0)];
        }
        let weight = (tray_mass + 0.37) * 9.81;
        assert!((u - weight).abs() < 0.1 * weight, "tray {tray_mass} kg: u_z {u} vs {weight}");
        uz.push(u);
    }
    assert!((uz[0] - uz[1] - 9.81).abs() < 0.05 * 9.81, "modelled - unmodelled u_z = {} vs 9.81", uz[0] - uz[1]);
}

fn err_of(yaml: &str) -> String {
    let base = root().join("models/scenes");
    match PlantModel::from_scene_str(yaml, &base, "my_scene.yaml", TrayInertia::UniformCylinder) {
        Ok(m) => panic!("expected an error, got {m:?}"),
        Err(e) => {
            assert!(matches!(e, C3Error::SceneFile { .. } | C3Error::Model { .. }), "{e:?}");
            e.to_string()
        }
    }
}

#[test]
fn bad_scene_files_and_urdfs_are_errors_naming_the_file_and_field() {
    let robot = "robot: { urdf: ../panda_with_disk.urdf }\n";
    let tray = "tray:\n  urdf: ../tray.urdf\n  position: [0.7, 0.0, 0.485]\n";
    let check = |yaml: String, must: &[&str]| {
        let e = err_of(&yaml);
        assert!(e.contains("my_scene.yaml"), "no file name in: {e}");
        for m in must {
            assert!(e.contains(m), "`{m}` not in: {e}");
        }
    };
    // Missing sections and fields.
    check(robot.to_string(), &["`tray`", "missing"]);
    check(format!("{robot}tray: {{ position: [0.7, 0.0, 0.485] }}\n"), &["`tray.urdf`", "missing"]);
    check(tray.to_string(), &["`robot`", "missing"]);
    check(format!("robot: {{ ee_frame: ee_disk }}\n{tray}"), &["`robot.urdf`", "missing"]);
    // URDF paths and contents.
    check(
        format!("{robot}tray: {{ urdf: ../no_such_tray.urdf }}\n"),
        &["`tray.urdf`", "no_such_tray.urdf", "not found"],
    );
    let fx = fixtures();
    let no_inertial = fx.join("tray_no_inertial.urdf");
    check(
        format!("{robot}tray: {{ urdf: {} }}\n", no_inertial.display()),
        &["`tray.urdf`", "tray_no_inertial.urdf", "<inertial>"],
    );
    let not_urdf = fx.join("tray_stacked.yaml"); // YAML, not XML
    check(format!("{robot}tray: {{ urdf: {} }}\n", not_urdf.display()), &["`tray.urdf`", "tray_stacked.yaml"]);
    check(format!("robot: {{ urdf: ../panda_with_disk.urdf, ee_frame: hand }}\n{tray}"), &["`robot.urdf`", "hand"]);
    // Payloads.
    let payload = |p: &str| format!("{robot}{tray}  payloads: [{p}]\n");
    check(payload("{ name: mug, position: [0.1, 0.0, 0.06] }"), &["tray.payloads[0] (mug).mass", "missing"]);
    check(
        payload("{ name: mug, mass: -0.319, position: [0.1, 0.0, 0.06] }"),
        &["tray.payloads[0] (mug).mass", "-0.319"],
    );
    check(payload("{ name: mug, mass: 0.319 }"), &["tray.payloads[0] (mug).position", "missing"]);
    check(payload("{ mass: 0.319, position: [0.1, 0.0, 0.06] }"), &["tray.payloads[0].name"]);
    check(
        payload("{ name: box, mass: 0.5, position: [0, 0, 0.1], inertia: [-1, 1, 1, 0, 0, 0] }"),
        &["tray.payloads[0] (box).inertia", "positive semidefinite"],
    );
    // A typo in a payload key, a wrong type: parse errors with the file and the key.
    check(
        payload("{ name: mug, mass: 0.319, position: [0.1, 0.0, 0.06], inertial: [0, 0, 0, 0, 0, 0] }"),
        &["inertial"],
    );
    check(payload("{ name: mug, mass: heavy, position: [0.1, 0.0, 0.06] }"), &["heavy"]);
    // Keys of the simulator's sections are not C3's business.
    let ok = format!("{robot}{tray}friction: {{ tray_ee: 0.5 }}\nperturbations: []\nsolver: {{ max_iterations: 3 }}\n");
    assert!(PlantModel::from_scene_str(&ok, &root().join("models/scenes"), "ok.yaml", TrayInertia::Urdf).is_ok());
    // A file that is not there.
    let e = PlantModel::from_scene_file(Path::new("/nonexistent/scene.yaml"), TrayInertia::UniformCylinder)
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/scene.yaml") && e.contains("cannot read"), "{e}");
}
