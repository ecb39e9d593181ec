//! Closed-loop tests at 1 kHz in the simulator (palmflow-sim: full arm dynamics from the model,
//! the EE disk, the tray as a free rigid body with exact Coulomb contact): hold, circle tracking,
//! and the force feed-forward ablation with the tray resting on the palm.

mod common;

use common::at;

use std::path::PathBuf;

use nalgebra::Vector3;
use palmflow_osc::{JointState, NV, Osc, OscParams, OscStatus};
use palmflow_sim::Sim;
use palmflow_trajectory::EeTrajectory;

const TARGET: [f64; 3] = [0.55, 0.0, 0.45];

fn scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/scenes")
}

/// The arm alone (the tray lies on the floor far out of reach), starting at joint positions `q`.
fn free_arm_sim(q: [f64; NV]) -> Sim {
    free_arm_sim_with(q, "")
}

/// As [`free_arm_sim`], with extra robot keys (e.g. an armature the OSC does not know about).
fn free_arm_sim_with(q: [f64; NV], robot_extra: &str) -> Sim {
    let text = format!(
        "robot: {{ urdf: ../panda_with_disk.urdf, initial: {{ q: {q:?} }}{robot_extra} }}
tray: {{ urdf: ../tray.urdf, position: [-1.5, 1.5, 0.011] }}
floor: {{ height: 0.0 }}
friction: {{ tray_ee: 0.5 }}
"
    );
    Sim::from_scene_str(&text, &scenes(), "osc_free_arm.yaml").unwrap()
}

/// The tray resting flat and centred on the palm, the EE at TARGET (IK, disk flat).
fn tray_on_palm_sim() -> Sim {
    // Palm (top face) at EE z + 0.005, tray origin 0.011 above its bottom face.
    let text = format!(
        "robot: {{ urdf: ../panda_with_disk.urdf, initial: {{ ee_position: {TARGET:?} }} }}
tray: {{ urdf: ../tray.urdf, position: [{}, {}, {}] }}
floor: {{ height: 0.0 }}
friction: {{ tray_ee: 0.5 }}
",
        TARGET[0],
        TARGET[1],
        TARGET[2] + 0.016
    );
    Sim::from_scene_str(&text, &scenes(), "osc_tray_on_palm.yaml").unwrap()
}

fn state(sim: &Sim) -> JointState {
    JointState { q: sim.q(), v: sim.v() }
}

fn p_w_ee(sim: &mut Sim) -> Vector3<f64> {
    sim.ee_pose().unwrap().translation.vector
}

fn tilt_deg(sim: &mut Sim) -> f64 {
    sim.ee_pose().unwrap().rotation.angle().to_degrees()
}

fn osc(params: OscParams) -> Osc {
    Osc::new(common::panda_with_disk(), params).unwrap()
}

fn check_limits(osc: &Osc, tau: &[f64; NV], k: usize) {
    for (i, (t, lim)) in tau.iter().zip(osc.params().torque_limit_nm).enumerate() {
        assert!(t.abs() <= lim + 1e-9, "tick {k}: tau[{i}] = {t} beyond {lim}");
    }
}

#[test]
fn sim_hold_under_gravity_for_5_s_within_1_mm() {
    let mut q0 = common::Q_INIT;
    q0[0] += 0.15;
    q0[3] += 0.15;
    q0[5] -= 0.05;
    let mut sim = free_arm_sim(q0);
    let d0 = (Vector3::from(TARGET) - p_w_ee(&mut sim)).norm();
    let mut osc = osc(OscParams::default());
    let tr = EeTrajectory::constant(TARGET, [0.0; 3], 0.0, 100.0).unwrap();
    let mut max_err: f64 = 0.0;
    for k in 0..5000 {
        let out = *osc.tick(&state(&sim), Some(&at(&tr, sim.time())));
        assert_eq!(out.status, OscStatus::Solved, "tick {k}");
        check_limits(&osc, &out.tau, k);
        sim.step(&out.tau);
        if k >= 4500 {
            max_err = max_err.max((Vector3::from(TARGET) - p_w_ee(&mut sim)).norm());
        }
    }
    let tilt = tilt_deg(&mut sim);
    eprintln!(
        "sim hold: start {:.1} mm away, steady-state error {:.4} mm, tilt {tilt:.4} deg",
        d0 * 1e3,
        max_err * 1e3
    );
    assert!(d0 > 0.03);
    assert!(max_err <= 1e-3, "steady-state error {max_err} m");
    assert!(tilt < 1.0);
}

/// Circle of radius 5 cm at 0.5 Hz in the x-z plane around TARGET from `t0` (start point
/// held before).
fn circle(t: f64, t0: f64) -> ([f64; 3], [f64; 3]) {
    let (r, w) = (0.05, std::f64::consts::PI);
    if t < t0 {
        return ([TARGET[0] + r, TARGET[1], TARGET[2]], [0.0; 3]);
    }
    let th = w * (t - t0);
    ([TARGET[0] + r * th.cos(), TARGET[1], TARGET[2] + r * th.sin()], [-r * w * th.sin(), 0.0, r * w * th.cos()])
}

#[test]
fn sim_circle_tracking_rms_below_3_mm_orientation_below_1_deg() {
    let (rms, max_err, max_tilt) = track_circle(free_arm_sim(common::Q_INIT), OscParams::default());
    eprintln!("sim track: rms {:.4} mm, max {:.4} mm, max tilt {max_tilt:.4} deg", rms * 1e3, max_err * 1e3);
    assert!(rms <= 3e-3, "rms {rms} m");
    assert!(max_tilt <= 1.0, "tilt {max_tilt} deg");
}

#[test]
fn sim_circle_tracking_with_rotor_inertia_needs_it_in_the_model() {
    // The simulated arm has the Panda's reflected rotor inertia. An OSC configured with it
    // tracks within the bounds; one without it (as the paper's authors' OSC model) does not.
    let extra = format!(", armature: {:?}", palmflow_model::PANDA_REFLECTED_INERTIA);
    let with =
        OscParams { reflected_inertia_kg_m2: Some(palmflow_model::PANDA_REFLECTED_INERTIA), ..OscParams::default() };
    let sim = free_arm_sim_with(common::Q_INIT, &extra);
    let (rms, max_err, max_tilt) = track_circle(sim, with);
    let sim = free_arm_sim_with(common::Q_INIT, &extra);
    let (rms_no, max_no, tilt_no) = track_circle(sim, OscParams::default());
    eprintln!(
        "sim track, rotor inertia in sim: OSC with it rms {:.4} mm, max {:.4} mm, tilt {max_tilt:.4} deg; \
         OSC without it rms {:.4} mm, max {:.4} mm, tilt {tilt_no:.4} deg",
        rms * 1e3,
        max_err * 1e3,
        rms_no * 1e3,
        max_no * 1e3
    );
    assert!(rms <= 3e-3, "rms {rms} m");
    assert!(max_tilt <= 1.0, "tilt {max_tilt} deg");
    assert!(rms_no > 2.0 * rms, "the unmodelled inertia should show: {rms_no} vs {rms}");
}

/// Tracks the circle; returns RMS and max position error after the first period and the max
/// tilt, degrees.
fn track_circle(mut sim: Sim, params: OscParams) -> (f64, f64, f64) {
    let mut osc = osc(params);
    let (t0, period) = (1.5, 2.0);
    let steps = ((t0 + 3.0 * period) / common::DT_S).round() as usize;
    let (mut sum_sq, mut n, mut max_tilt, mut max_err) = (0.0f64, 0usize, 0.0f64, 0.0f64);
    let mut window = EeTrajectory::default();
    for k in 0..steps {
        let t = sim.time();
        let new = k % 10 == 0;
        if new {
            // As the trajectory operator: a 13-knot, 0.3 s window every 10 ms.
            window = EeTrajectory::default();
            for j in 0..13 {
                let tj = t + 0.025 * j as f64;
                let (p, v) = circle(tj, t0);
                window.push(tj, p, v, [0.0; 3]).unwrap();
            }
        }
        let out = *osc.tick(&state(&sim), Some(&at(&window, t)));
        assert_eq!(out.status, OscStatus::Solved, "tick {k}");
        check_limits(&osc, &out.tau, k);
        sim.step(&out.tau);
        let t = sim.time();
        if t >= t0 + period {
            let err = (Vector3::from(circle(t, t0).0) - p_w_ee(&mut sim)).norm();
            sum_sq += err * err;
            n += 1;
            max_err = max_err.max(err);
            max_tilt = max_tilt.max(tilt_deg(&mut sim));
        }
    }
    ((sum_sq / n as f64).sqrt(), max_err, max_tilt)
}

/// Holds TARGET for 3 s with the tray on the palm; returns the mean EE sag (target z minus
/// measured z) over the last second and how far the tray moved on the palm.
fn palm_hold(force_on: bool) -> (f64, f64) {
    let mut sim = tray_on_palm_sim();
    let m_g = sim.body_mass(0).mass * 9.81;
    let mut params = OscParams::default();
    params.force.enabled = force_on;
    let mut osc = osc(params);
    let tr = EeTrajectory::constant(TARGET, [0.0, 0.0, m_g], 0.0, 100.0).unwrap();
    let rel0 = sim.ee_pose().unwrap().inverse() * sim.tray_pose();
    let (mut sag_sum, mut n, mut max_slip) = (0.0, 0, 0.0f64);
    for k in 0..3000 {
        let out = *osc.tick(&state(&sim), Some(&at(&tr, sim.time())));
        assert_eq!(out.status, OscStatus::Solved, "tick {k}");
        check_limits(&osc, &out.tau, k);
        sim.step(&out.tau);
        let rel = sim.ee_pose().unwrap().inverse() * sim.tray_pose();
        max_slip = max_slip.max((rel.translation.vector - rel0.translation.vector).norm());
        if k >= 2000 {
            sag_sum += TARGET[2] - p_w_ee(&mut sim).z;
            n += 1;
        }
    }
    assert!(sim.pair("tray/ee_disk").unwrap().active_points > 0, "the tray left the palm");
    (sag_sum / n as f64, max_slip)
}

#[test]
fn sim_force_feed_forward_reduces_the_palm_sag_at_least_5_times() {
    let (sag_on, slip_on) = palm_hold(true);
    let (sag_off, slip_off) = palm_hold(false);
    eprintln!(
        "sim tray on palm: EE sag with lambda_des = m g: {:.4} mm, force objective off: {:.4} mm \
         (ratio {:.1}); tray slip on palm {:.2e} / {:.2e} m",
        sag_on * 1e3,
        sag_off * 1e3,
        sag_off / sag_on.abs().max(1e-12),
        slip_on,
        slip_off
    );
    assert!(sag_off > 1e-3, "without the force objective the tray's weight sags the EE: {sag_off}");
    assert!(sag_off >= 5.0 * sag_on.abs(), "sag on {sag_on}, off {sag_off}");
}
