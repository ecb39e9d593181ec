//! The arm in the simulator: forward dynamics against ABA, the tray held on the palm.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use palmflow_model::{Data, ReferenceFrame, aba, forward_kinematics, gravity};
use palmflow_sim::Sim;

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenes")
}

/// Deterministic pseudo-random numbers in [0, 1) (LCG), no dependency.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn zero_torque_joint_accelerations_match_aba() {
    // Tray far away on the floor: the arm moves freely.
    let text = "
robot: { urdf: ../panda_with_disk.urdf, initial: { q: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785] } }
tray: { urdf: ../tray.urdf, position: [2.0, 2.0, 0.011] }
floor: { height: 0.0 }
friction: { tray_ee: 0.5 }
";
    let mut sim = Sim::from_scene_str(text, &scenes(), "aba.yaml").unwrap();
    let model = sim.model().unwrap().clone();
    let mut data = Data::new(&model);
    let lim = model.limits().clone();
    let mut rng = Lcg(7);
    for case in 0..20 {
        let q: [f64; 7] = std::array::from_fn(|i| {
            let m = 0.05 * (lim.upper[i] - lim.lower[i]);
            lim.lower[i] + m + rng.next() * (lim.upper[i] - lim.lower[i] - 2.0 * m)
        });
        let v: [f64; 7] = std::array::from_fn(|i| (2.0 * rng.next() - 1.0) * lim.velocity[i]);
        sim.set_arm_state(&q, &v);
        sim.step(&[0.0; 7]);
        let floor = sim.contact_pairs().iter().position(|p| p.name == "tray/floor").unwrap();
        assert!(sim.contact_points().iter().all(|p| p.pair == floor), "case {case}: arm in contact");
        let qdd_ref = aba(&model, &mut data, &q, &v, &[0.0; 7]).unwrap();
        for i in 0..7 {
            let err = (sim.qdd()[i] - qdd_ref[i]).abs();
            assert!(
                err <= 1e-9 * qdd_ref[i].abs().max(1.0),
                "case {case} joint {i}: {} vs {}",
                sim.qdd()[i],
                qdd_ref[i]
            );
        }
        // Semi-implicit Euler: q advanced with the new velocity.
        for i in 0..7 {
            let expect = q[i] + 1e-3 * (v[i] + 1e-3 * qdd_ref[i]);
            assert!((sim.q()[i] - expect).abs() < 1e-12);
        }
    }
}

#[test]
fn tray_resting_on_the_held_palm_drifts_less_than_0_1_mm_in_10_s() {
    // The paper's wall-task start without the wall: the tray balanced on the palm. The arm is
    // held by PD + gravity compensation (RNEA g(q)) + the tray's weight fed forward at the palm.
    let text = "
robot: { urdf: ../panda_with_disk.urdf, initial: { ee_position: [0.55, 0.0, 0.469] } }
tray: { urdf: ../tray.urdf, position: [0.55, 0.02, 0.485], orientation_wxyz: [0.924988, 0.0, 0.0, 0.379995] }
floor: { height: 0.0 }
friction: { tray_ee: 0.5 }
";
    let mut sim = Sim::from_scene_str(text, &scenes(), "palm.yaml").unwrap();
    let model = sim.model().unwrap().clone();
    let mut data = Data::new(&model);
    let ee = model.frame("ee_disk").unwrap();
    let q0 = sim.q();
    let p0 = sim.tray_pose();
    let com = sim.body_com(0);
    let m_tray = sim.body_mass(0).mass;
    // Joint PD gains (wrist joints lighter: explicit damping needs kd h / I < 2).
    let kp = [400.0, 400.0, 400.0, 400.0, 50.0, 50.0, 10.0];
    let kd = [40.0, 40.0, 40.0, 40.0, 4.0, 4.0, 1.0];
    let mut j = nalgebra::Matrix6xX::zeros(7);
    let mut max_dev = 0.0f64;
    let mut max_slip = 0.0f64;
    let x_ee0 = sim.ee_pose().unwrap();
    let p_e_tray0 = x_ee0.inverse() * p0;
    for _ in 0..10_000 {
        let (q, v) = (sim.q(), sim.v());
        let g = gravity(&model, &mut data, &q).unwrap().clone();
        let mut kin = forward_kinematics(&model, &mut data, &q, &v).unwrap();
        let p_w = Vector3::new(com.x, com.y, 0.474);
        let p_f = kin.frame_pose(ee).inverse_transform_point(&p_w.into()).coords;
        kin.point_jacobian(ee, &p_f, ReferenceFrame::LocalWorldAligned, &mut j);
        let jt_f = j.fixed_rows::<3>(0).transpose() * Vector3::new(0.0, 0.0, -9.81 * m_tray);
        let tau: [f64; 7] = std::array::from_fn(|i| g[i] - jt_f[i] + kp[i] * (q0[i] - q[i]) - kd[i] * v[i]);
        sim.step(&tau);
        max_dev = max_dev.max((sim.tray_pose().translation.vector - p0.translation.vector).norm());
        let rel = sim.ee_pose().unwrap().inverse() * sim.tray_pose();
        max_slip = max_slip.max((rel.translation.vector - p_e_tray0.translation.vector).norm());
    }
    assert!(max_dev < 1e-4, "tray drifted {max_dev:.3e} m");
    assert!(max_slip < 1e-6, "tray slipped on the palm {max_slip:.3e} m");
    let palm = sim.pair("tray/ee_disk").unwrap();
    assert!((palm.force_w - Vector3::new(0.0, 0.0, 9.81 * m_tray)).norm() < 1e-3, "{palm:?}");
    eprintln!("palm resting: max drift {max_dev:.3e} m, max slip {max_slip:.3e} m");
    assert_eq!(palm.sliding_points, 0);
}

#[test]
fn joint_limits_are_stops_and_runs_are_deterministic() {
    let text = "
robot: { urdf: ../panda_with_disk.urdf, initial: { q: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785] } }
tray: { urdf: ../tray.urdf, position: [2.0, 2.0, 0.011] }
floor: { height: 0.0 }
friction: { tray_ee: 0.5 }
";
    let run = || {
        let mut sim = Sim::from_scene_str(text, &scenes(), "limits.yaml").unwrap();
        let lower = sim.model().unwrap().limits().lower.clone();
        let upper = sim.model().unwrap().limits().upper.clone();
        // Joint 4 driven toward its upper stop (-0.0698), joint 1 toward its lower stop.
        let mut worst = 0.0f64;
        for _ in 0..1500 {
            sim.step(&[-20.0, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0]);
            let q = sim.q();
            for i in 0..7 {
                worst = worst.max(lower[i] - q[i]).max(q[i] - upper[i]);
            }
        }
        (sim.q(), sim.v(), worst, upper[3])
    };
    let (q, v, worst, up3) = run();
    assert!(worst < 1e-3, "limit overshoot {worst:.3e} rad");
    assert!((q[3] - up3).abs() < 1e-3, "joint 4 not at its stop: {}", q[3]);
    assert!(v[3].abs() < 1e-6, "joint 4 still moving {}", v[3]);
    let (q2, v2, _, _) = run();
    assert_eq!(q, q2, "not deterministic");
    assert_eq!(v, v2);
}

#[test]
fn ee_disk_pushed_against_a_support_side_stops_there() {
    let text = "
robot: { urdf: ../panda_with_disk.urdf, initial: { ee_position: [0.7, 0.06, 0.45] } }
tray: { urdf: ../tray.urdf, position: [2.0, 2.0, 0.011] }
supports: { urdf: ../supports.urdf }
floor: { height: 0.0 }
friction: { tray_ee: 0.5, tray_supports: 0.18 }
";
    let mut sim = Sim::from_scene_str(text, &scenes(), "press.yaml").unwrap();
    let model = sim.model().unwrap().clone();
    let mut data = Data::new(&model);
    let ee = model.frame("ee_disk").unwrap();
    let mut j = nalgebra::Matrix6xX::zeros(7);
    let q0 = sim.q();
    for _ in 0..1500 {
        let (q, v) = (sim.q(), sim.v());
        let g = gravity(&model, &mut data, &q).unwrap().clone_owned();
        let mut kin = forward_kinematics(&model, &mut data, &q, &v).unwrap();
        kin.frame_jacobian(ee, ReferenceFrame::LocalWorldAligned, &mut j);
        // Hold the posture loosely, push the disk sideways (+y) with 20 N.
        let tau: [f64; 7] = std::array::from_fn(|i| g[i] + 20.0 * (q0[i] - q[i]) - 4.0 * v[i] + j[(1, i)] * 20.0);
        sim.step(&tau);
    }
    let y = sim.ee_pose().unwrap().translation.y;
    // The disk's rim (radius 0.0725) rests on the support's side face at y = 0.14.
    assert!((y - (0.14 - 0.0725)).abs() < 1e-3, "EE at y = {y}");
    let p = sim.pair("ee_disk/support_left").unwrap();
    assert!(p.active_points > 0 && p.force_w.y < -5.0, "{p:?}");
}
