//! Closed-loop tests of the OSC on a model-only plant: the arm integrated with the model
//! crate's ABA at 1 kHz (semi-implicit Euler), no contact. The tray's weight, where needed, is
//! applied as an external force on the EE disk (interim stand-in for the simulator's tray).
#![allow(clippy::needless_range_loop)]

mod common;

use common::{AbaPlant, DT_S, Q_INIT, at, panda_with_disk, tray_mass_kg};
use nalgebra::Vector3;
use palmflow_osc::{
    ClarabelAccuracy, ClarabelSolver, NV, Osc, OscParams, OscStatus, QpSolution, ReferenceMode, SolverKind,
};
use palmflow_trajectory::EeTrajectory;

const TARGET: [f64; 3] = [0.55, 0.0, 0.45];

fn assert_within_limits(osc: &Osc, tau: &[f64; NV], t: f64) {
    for i in 0..NV {
        let lim = osc.params().torque_limit_nm[i];
        assert!(tau[i].abs() <= lim + 1e-9, "t = {t:.3} s: tau[{i}] = {} beyond {lim}", tau[i]);
    }
}

/// Runs `duration_s` holding `TARGET` with force feed-forward `f_des` while `f_ext` acts on the
/// EE; returns the plant and the max position error over the last 0.5 s.
fn hold_run(
    q0: [f64; NV],
    params: OscParams,
    f_des: [f64; 3],
    f_ext: Vector3<f64>,
    duration_s: f64,
) -> (AbaPlant, Vector3<f64>, f64) {
    let mut osc = Osc::new(panda_with_disk(), params).unwrap();
    let mut plant = AbaPlant::new(q0);
    let traj = EeTrajectory::constant(TARGET, f_des, 0.0, 100.0).unwrap();
    let steps = (duration_s / DT_S).round() as usize;
    let mut max_err: f64 = 0.0;
    let mut last_err = Vector3::zeros();
    for k in 0..steps {
        let t = k as f64 * DT_S;
        let out = *osc.tick(&plant.state, Some(&at(&traj, t)));
        assert_eq!(out.status, OscStatus::Solved, "t = {t}");
        assert_eq!(out.diagnostics.mode, ReferenceMode::Track);
        assert_within_limits(&osc, &out.tau, t);
        plant.step(&out.tau, f_ext, DT_S);
        if t >= duration_s - 0.5 {
            last_err = Vector3::from(TARGET) - plant.p_w_ee();
            max_err = max_err.max(last_err.norm());
        }
    }
    (plant, last_err, max_err)
}

#[test]
fn hold_under_gravity_for_5_s_has_steady_state_error_below_1_mm() {
    // Start a few centimetres away and tilted, so the hold has work to do.
    let mut q0 = Q_INIT;
    q0[0] += 0.15;
    q0[3] += 0.15;
    q0[5] -= 0.05;
    let mut start = AbaPlant::new(q0);
    let d0 = (Vector3::from(TARGET) - start.p_w_ee()).norm();
    assert!(d0 > 0.03, "start {d0} m away");
    let (mut plant, _, max_err) = hold_run(q0, OscParams::default(), [0.0; 3], Vector3::zeros(), 5.0);
    eprintln!(
        "hold: initial distance {:.1} mm, steady-state error {:.4} mm, tilt {:.3} deg",
        d0 * 1e3,
        max_err * 1e3,
        plant.tilt_rad().to_degrees()
    );
    assert!(max_err <= 1e-3, "steady-state error {max_err} m");
    assert!(plant.tilt_rad().to_degrees() < 1.0);
    // Elbow objective: joint 2 near 1.6 rad.
    assert!((plant.state.q[1] - 1.6).abs() < 0.05, "q2 = {}", plant.state.q[1]);
}

/// Circle of radius 5 cm at 0.5 Hz in the x-z plane around TARGET, starting at angle 0 at
/// `t0`; before `t0` its start point is held.
fn circle(t: f64, t0: f64) -> ([f64; 3], [f64; 3]) {
    let (r, w) = (0.05, std::f64::consts::PI); // 0.5 Hz
    if t < t0 {
        return ([TARGET[0] + r, TARGET[1], TARGET[2]], [0.0; 3]);
    }
    let th = w * (t - t0);
    ([TARGET[0] + r * th.cos(), TARGET[1], TARGET[2] + r * th.sin()], [-r * w * th.sin(), 0.0, r * w * th.cos()])
}

/// Like the trajectory operator: every 10 ms a new 13-knot window (25 ms spacing, 0.3 s).
fn circle_window(t: f64, t0: f64) -> EeTrajectory {
    let mut tr = EeTrajectory::default();
    for k in 0..13 {
        let tk = t + 0.025 * k as f64;
        let (p, v) = circle(tk, t0);
        tr.push(tk, p, v, [0.0; 3]).unwrap();
    }
    tr
}

fn track_circle(params: OscParams) -> (f64, f64, f64) {
    let mut osc = Osc::new(panda_with_disk(), params).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let t0 = 2.0; // settle at the start point first
    let (period, periods) = (2.0, 3.0);
    let steps = ((t0 + period * periods) / DT_S).round() as usize;
    let (mut sum_sq, mut n, mut max_tilt, mut max_err): (f64, usize, f64, f64) = (0.0, 0, 0.0, 0.0);
    let mut window = circle_window(0.0, t0);
    let mut oracle = ClarabelSolver::new(ClarabelAccuracy::Oracle);
    for k in 0..steps {
        let t = k as f64 * DT_S;
        let new = k % 10 == 0;
        if new {
            window = circle_window(t, t0);
        }
        let out = *osc.tick(&plant.state, Some(&at(&window, t)));
        assert_eq!(out.status, OscStatus::Solved, "t = {t}");
        assert_within_limits(&osc, &out.tau, t);
        if k % 50 == 0 {
            // The controller's own QPs, solved again by the oracle.
            let mut c = QpSolution::default();
            oracle.solve(osc.qp(), &mut c);
            assert!(c.status.is_usable());
            let u = osc.last_qp_torque();
            assert!((c.u - u).amax() <= 1e-6 * u.amax().max(1.0), "t = {t}: {} vs {}", c.u, u);
        }
        plant.step(&out.tau, Vector3::zeros(), DT_S);
        let t_next = t + DT_S;
        if t_next >= t0 + period {
            let err = (Vector3::from(circle(t_next, t0).0) - plant.p_w_ee()).norm();
            sum_sq += err * err;
            n += 1;
            max_err = max_err.max(err);
            max_tilt = max_tilt.max(plant.tilt_rad());
        }
    }
    ((sum_sq / n as f64).sqrt(), max_err, max_tilt.to_degrees())
}

#[test]
fn circle_tracking_rms_below_3_mm_and_orientation_below_1_deg() {
    let (rms, max_err, tilt) = track_circle(OscParams::default());
    eprintln!("track (dense): rms {:.4} mm, max {:.4} mm, max tilt {:.4} deg", rms * 1e3, max_err * 1e3, tilt);
    assert!(rms <= 3e-3, "rms {rms}");
    assert!(tilt <= 1.0, "tilt {tilt} deg");
}

#[test]
fn force_feed_forward_cancels_the_tray_weight_sag() {
    // Interim, model-only version of the palm test: the tray's weight m g acts on the EE disk
    // as an external force; the EE is commanded to hold TARGET with lambda_des = [0, 0, m g]
    // (force objective on) or with the force objective off.
    let m_g = tray_mass_kg() * 9.81;
    let f_ext = Vector3::new(0.0, 0.0, -m_g);
    let (_, err_on, _) = hold_run(Q_INIT, OscParams::default(), [0.0, 0.0, m_g], f_ext, 4.0);
    let mut off = OscParams::default();
    off.force.enabled = false;
    let (_, err_off, _) = hold_run(Q_INIT, off, [0.0, 0.0, m_g], f_ext, 4.0);
    let (sag_on, sag_off) = (err_on.z, err_off.z);
    eprintln!(
        "tray weight {m_g:.3} N: sag with force objective {:.4} mm, without {:.4} mm",
        sag_on * 1e3,
        sag_off * 1e3
    );
    assert!(sag_off > 1e-3, "without feed-forward the EE sags (PD only): {sag_off}");
    assert!(sag_off >= 5.0 * sag_on.abs(), "sag on {sag_on}, off {sag_off}");
}

/// Without a reference the OSC latches nothing: it damps the EE (the measured position is the
/// target every tick, zero force). The arm, pushed into motion, comes to rest near where it
/// was, and a reference taken up afterwards is tracked from there.
#[test]
fn without_a_reference_the_ee_is_damped_to_rest() {
    let mut osc = Osc::new(panda_with_disk(), OscParams::default()).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let p_start = plant.p_w_ee();
    // A 0.1 m/s push along y first (a reference moving away, 100 ms).
    let mut push = EeTrajectory::default();
    let p0: [f64; 3] = p_start.into();
    push.push(0.0, p0, [0.0, 0.1, 0.0], [0.0; 3]).unwrap();
    push.push(0.1, [p0[0], p0[1] + 0.01, p0[2]], [0.0, 0.1, 0.0], [0.0; 3]).unwrap();
    for k in 0..100 {
        let out = *osc.tick(&plant.state, Some(&at(&push, k as f64 * DT_S)));
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    let speed_at_release = plant.v_w_ee().norm();
    for k in 100..1500 {
        let out = *osc.tick(&plant.state, None);
        let d = out.diagnostics;
        assert_eq!(d.mode, ReferenceMode::Damp, "tick {k}");
        assert_eq!(d.p_des_w_ee, d.p_w_ee, "tick {k}: the target is where the EE is");
        assert_eq!(d.lambda_des, [0.0; 3]);
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    let drift = (plant.p_w_ee() - p_start).norm();
    eprintln!("damp: released at {speed_at_release:.3} m/s, at rest {:.2} mm from the start", drift * 1e3);
    assert!(speed_at_release > 0.05, "the push moved the EE: {speed_at_release}");
    assert!(plant.v_w_ee().norm() < 1e-3, "damped to rest: {}", plant.v_w_ee().norm());
    assert!(drift < 0.02, "stopped near the start: {drift}");
}

#[test]
fn clarabel_backend_holds_too() {
    let params = OscParams { solver: SolverKind::Clarabel, ..OscParams::default() };
    let (_, _, max_err) = hold_run(Q_INIT, params, [0.0; 3], Vector3::zeros(), 2.0);
    assert!(max_err <= 1e-3, "clarabel backend steady-state error {max_err}");
}

/// The Franka's torque rate (1000 N m/s, 1 N m per tick) is a bound of the QP: a 5 cm step of
/// the target, which asks for a torque jump of tens of N m, is met with changes of at most
/// 1 N m per tick, and the EE still settles on the target. Without the bound the first tick
/// jumps (and `franka_io` would clamp each joint on its own).
#[test]
fn the_torque_rate_bound_spreads_a_step_over_ticks_and_still_settles() {
    let run = |step: Option<f64>| {
        let params = OscParams { torque_step_limit_nm: step, ..OscParams::default() };
        let mut osc = Osc::new(panda_with_disk(), params).unwrap();
        let mut plant = AbaPlant::new(Q_INIT);
        let p0 = plant.p_w_ee();
        let target = [p0.x, p0.y + 0.05, p0.z];
        // Held where it is for 0.1 s, then the target steps 5 cm along y.
        let hold = EeTrajectory::constant(p0.into(), [0.0; 3], 0.0, 100.0).unwrap();
        let traj = EeTrajectory::constant(target, [0.0; 3], 0.0, 100.0).unwrap();
        let (mut prev, mut max_change) = (None::<[f64; NV]>, 0.0_f64);
        for k in 0..2000 {
            let r = if k < 100 { &hold } else { &traj };
            let out = *osc.tick(&plant.state, Some(&at(r, k as f64 * DT_S)));
            assert_eq!(out.status, OscStatus::Solved, "tick {k}");
            if let Some(p) = prev {
                for i in 0..NV {
                    max_change = max_change.max((out.tau[i] - p[i]).abs());
                }
            }
            prev = Some(out.tau);
            plant.step(&out.tau, Vector3::zeros(), DT_S);
        }
        (max_change, (Vector3::from(target) - plant.p_w_ee()).norm())
    };
    let (bounded, err_bounded) = run(Some(1.0));
    let (free, err_free) = run(None);
    eprintln!(
        "largest torque change per tick: {bounded:.3} N m bounded, {free:.1} N m free; errors {err_bounded:.2e} / {err_free:.2e} m"
    );
    assert!(bounded <= 1.0 + 1e-9, "bounded change {bounded} N m");
    assert!(free > 5.0, "the step needs a jump: {free} N m (else the test shows nothing)");
    assert!(err_bounded < 1e-3, "settles on the target: {err_bounded} m");
}

/// A controller taking over (a gain schedule's next one) continues from the torque sent last:
/// its first command is within the rate bound of it, not a jump to its own idea of the torque.
#[test]
fn a_controller_taking_over_continues_from_the_last_torque() {
    let mut a = Osc::new(panda_with_disk(), OscParams::default()).unwrap();
    let stiff = OscParams {
        position: palmflow_osc::TaskGains { kp_per_s2: [2000.0; 3], ..OscParams::default().position },
        ..OscParams::default()
    };
    let (mut b, mut b_fresh) =
        (Osc::new(panda_with_disk(), stiff.clone()).unwrap(), Osc::new(panda_with_disk(), stiff).unwrap());
    let mut plant = AbaPlant::new(Q_INIT);
    let p0 = plant.p_w_ee();
    let traj = EeTrajectory::constant([p0.x + 0.03, p0.y, p0.z], [0.0; 3], 0.0, 100.0).unwrap();
    let mut last = [0.0; NV];
    for k in 0..50 {
        last = a.tick(&plant.state, Some(&at(&traj, k as f64 * DT_S))).tau;
        plant.step(&last, Vector3::zeros(), DT_S);
    }
    b.continue_from(last);
    let r = at(&traj, 0.05);
    let (taken_over, fresh) = (b.tick(&plant.state, Some(&r)).tau, b_fresh.tick(&plant.state, Some(&r)).tau);
    let jump = |t: &[f64; NV]| (0..NV).map(|i| (t[i] - last[i]).abs()).fold(0.0, f64::max);
    assert!(jump(&taken_over) <= 1.0 + 1e-9, "continues within the bound: {}", jump(&taken_over));
    assert!(jump(&fresh) > 1.0, "a fresh controller would jump: {} (else the test shows nothing)", jump(&fresh));
}
