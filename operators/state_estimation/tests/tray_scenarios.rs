//! The tray filter against synthetic trajectories with closed-form truth (written out here, not
//! taken from the filter): a tray riding a moving palm, a palm that stops dead, a tray that stops
//! sliding, a tray thrown off the palm, stale and out-of-order frames, and non-finite input.
//! Measurements come as the camera pipeline delivers them: 30 Hz, captured at `k / 30` s and
//! handed over `latency` later, with seeded noise of 0.5 mm (position) and 5 mrad (orientation)
//! standard deviation; the EE comes at 1 kHz.

use nalgebra::{UnitQuaternion, Vector3};
use palmflow_state_estimation::{EeState, MeasurementStatus, Mode, TrayFilter, TrayFilterParams};

const FRAME_S: f64 = 1.0 / 30.0;
const TICK_S: f64 = 1e-3;
const G: f64 = 9.81;
/// Standard deviation of the position noise added to each frame, m (the simulated camera's, about).
const POS_NOISE_M: f64 = 0.0005;

/// Uniform noise of the given standard deviation (a seeded LCG).
struct Noise(u64);
impl Noise {
    fn next(&mut self, std: f64) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * std * 12f64.sqrt()
    }
    fn vec(&mut self, std: f64) -> Vector3<f64> {
        Vector3::new(self.next(std), self.next(std), self.next(std))
    }
}

/// Truth at one instant: the EE and the tray (pose and linear velocity).
#[derive(Clone, Copy)]
struct Truth {
    ee: EeState,
    p: Vector3<f64>,
    q: UnitQuaternion<f64>,
    v: Vector3<f64>,
}

/// The defaults (tuned to the simulated camera, whose noise these tests add).
fn params() -> TrayFilterParams {
    TrayFilterParams::default()
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// Errors of the estimate against the truth over one run (after `settle_s`).
#[derive(Debug, Default)]
struct Errors {
    p_max_m: f64,
    v_max_mps: f64,
    p_sq: f64,
    n: f64,
}
impl Errors {
    fn p_rms_m(&self) -> f64 {
        (self.p_sq / self.n).sqrt()
    }
}

/// Runs the filter along `truth` for `duration_s`: EE every tick, a frame every 1/30 s delivered
/// `latency_s` after its capture. `each` sees (t, truth, estimate) every tick after `settle_s`.
fn run(
    params: TrayFilterParams,
    duration_s: f64,
    latency_s: f64,
    settle_s: f64,
    truth: impl Fn(f64) -> Truth,
    mut each: impl FnMut(f64, &Truth, &palmflow_state_estimation::TrayEstimate),
) -> Errors {
    let mut f = TrayFilter::new(params).unwrap();
    let mut noise = Noise(7);
    let mut next_frame = 0usize;
    let mut errors = Errors::default();
    let ticks = (duration_s / TICK_S).round() as usize;
    for n in 0..=ticks {
        let t = n as f64 * TICK_S;
        let now = truth(t);
        f.push_ee(t, now.ee);
        while next_frame as f64 * FRAME_S + latency_s <= t + 1e-9 {
            let tc = next_frame as f64 * FRAME_S;
            let at = truth(tc);
            let q = UnitQuaternion::from_scaled_axis(noise.vec(0.005)) * at.q;
            let st = f.measure(tc, at.p + noise.vec(POS_NOISE_M), wxyz(&q));
            assert!(
                matches!(st, MeasurementStatus::Fused | MeasurementStatus::Initialised),
                "frame {next_frame}: {st:?}"
            );
            next_frame += 1;
        }
        if t >= settle_s
            && let Some(est) = f.estimate(t)
        {
            let (ep, ev) = ((est.p - now.p).norm(), (est.v - now.v).norm());
            errors.p_max_m = errors.p_max_m.max(ep);
            errors.v_max_mps = errors.v_max_mps.max(ev);
            errors.p_sq += ep * ep;
            errors.n += 1.0;
            each(t, &now, &est);
        }
    }
    errors
}

/// The tray bottom rests on the palm top: tray origin 0.016 m above the disk centre (0.005 half
/// disk + 0.011 half tray), offset 4 cm and -2 cm in the palm's plane.
fn tray_in_ee() -> Vector3<f64> {
    Vector3::new(0.04, -0.02, 0.016)
}

/// A tray stuck on a palm that circles (radius 0.1 m at 0.8 Hz: 0.5 m/s, 2.5 m/s^2), bobs
/// (5 cm at 0.5 Hz) and yaws (0.3 rad at 0.5 Hz): the rigid-body motion in closed form.
fn riding(t: f64) -> Truth {
    let (a, om, b, om2, yaw_a) = (0.1, 2.0 * std::f64::consts::PI * 0.8, 0.05, std::f64::consts::PI, 0.3);
    let p_ee = Vector3::new(0.55 + a * (om * t).cos(), a * (om * t).sin(), 0.45 + b * (om2 * t).sin());
    let v_ee = Vector3::new(-a * om * (om * t).sin(), a * om * (om * t).cos(), b * om2 * (om2 * t).cos());
    let yaw = yaw_a * (om2 * t).sin();
    let w = Vector3::new(0.0, 0.0, yaw_a * om2 * (om2 * t).cos());
    let r = UnitQuaternion::from_scaled_axis(Vector3::z() * yaw);
    let arm = r * tray_in_ee();
    let ee = EeState { p: p_ee, r, v: v_ee, w };
    Truth { ee, p: p_ee + arm, q: r, v: v_ee + w.cross(&arm) }
}

#[test]
fn a_tray_riding_the_palm_is_tracked_from_the_ee_even_with_long_delays() {
    for latency_s in [0.05, 0.2] {
        let mut palm_prob_min: f64 = 1.0;
        let e = run(params(), 4.0, latency_s, 1.0, riding, |_, _, est| {
            palm_prob_min = palm_prob_min.min(est.mode_probs[Mode::Palm as usize]);
        });
        // Without the palm mode (measured: contact tolerance 1e-9 m) the error reaches 18 mm and
        // 0.3 m/s; following the EE, only the measurement noise averaged into the offset remains.
        assert!(e.p_max_m < 0.004, "latency {latency_s}: position error max {} m", e.p_max_m);
        assert!(e.p_rms_m() < 0.002, "latency {latency_s}: position error RMS {} m", e.p_rms_m());
        assert!(e.v_max_mps < 0.03, "latency {latency_s}: velocity error max {} m/s", e.v_max_mps);
        assert!(palm_prob_min > 0.9, "latency {latency_s}: palm mode probability fell to {palm_prob_min}");
    }
}

/// The palm carries the tray at 0.4 m/s along x and stops dead at t = 1 s.
fn palm_stops(t: f64) -> Truth {
    let (v0, t_stop) = (0.4, 1.0);
    let x = 0.5 + v0 * t.min(t_stop);
    let v = if t < t_stop { v0 } else { 0.0 };
    let ee = EeState {
        p: Vector3::new(x, 0.0, 0.45),
        r: UnitQuaternion::identity(),
        v: Vector3::new(v, 0.0, 0.0),
        w: Vector3::zeros(),
    };
    Truth { ee, p: ee.p + tray_in_ee(), q: UnitQuaternion::identity(), v: ee.v }
}

#[test]
fn a_tray_on_a_palm_that_stops_dead_stops_with_it() {
    let stop_x = palm_stops(10.0).p.x;
    let mut overshoot: f64 = 0.0;
    let e = run(params(), 2.0, 0.05, 0.5, palm_stops, |t, _, est| {
        if t >= 1.0 {
            overshoot = overshoot.max(est.p.x - stop_x);
        }
    });
    // Extrapolating the last velocity through 50 ms of latency and a 33 ms frame would put the
    // tray 3 cm past the stop; following the EE it stops where the palm does.
    assert!(overshoot < 0.003, "estimate ran {overshoot} m past the stop");
    assert!(e.v_max_mps < 0.05, "velocity error max {} m/s", e.v_max_mps);
    assert!(e.p_max_m < 0.004, "position error max {} m", e.p_max_m);
}

/// Off the palm (the EE waits 10 cm below): the tray slides along x at 0.4 m/s and is stopped
/// dead (by an obstacle) at t = 1 s.
fn slide_stops(t: f64) -> Truth {
    let (v0, t_stop) = (0.4, 1.0);
    let ee = EeState {
        p: Vector3::new(0.55, 0.0, 0.37),
        r: UnitQuaternion::identity(),
        v: Vector3::zeros(),
        w: Vector3::zeros(),
    };
    let p = Vector3::new(0.4 + v0 * t.min(t_stop), 0.0, 0.485);
    Truth { ee, p, q: UnitQuaternion::identity(), v: Vector3::new(if t < t_stop { v0 } else { 0.0 }, 0.0, 0.0) }
}

#[test]
fn a_sliding_tray_that_stops_is_not_run_on_past_the_stop() {
    let stop_x = slide_stops(10.0).p.x;
    let (mut overshoot, mut v_late): (f64, f64) = (0.0, 0.0);
    run(params(), 2.0, 0.05, 0.5, slide_stops, |t, _, est| {
        if t >= 1.0 {
            overshoot = overshoot.max(est.p.x - stop_x);
        }
        if t >= 1.3 {
            v_late = v_late.max(est.v.norm());
        }
    });
    // The camera sees the stop 50 ms late, so some run-on is unavoidable (0.4 m/s over the
    // latency and a frame is 33 mm). Measured: 35 mm with a non-decaying free mode (tau 1e6 s),
    // 27 mm with the default decay.
    assert!(overshoot < 0.03, "estimate ran {overshoot} m past the stop");
    assert!(v_late < 0.05, "velocity {v_late} m/s 0.3 s after the stop");
}

/// The palm carries the tray at 0.6 m/s up and 0.3 m/s along x, then stops at t = 1 s; the tray
/// flies on ballistically (and the test ends before it would land).
fn thrown(t: f64) -> Truth {
    let (t_rel, v0) = (1.0, Vector3::new(0.3, 0.0, 0.6));
    let ee_p0 = Vector3::new(0.5, 0.0, 0.4);
    let ee = EeState {
        p: ee_p0 + v0 * t.min(t_rel),
        r: UnitQuaternion::identity(),
        v: if t < t_rel { v0 } else { Vector3::zeros() },
        w: Vector3::zeros(),
    };
    let s = (t - t_rel).max(0.0);
    let p = ee_p0 + tray_in_ee() + v0 * t - Vector3::z() * (0.5 * G * s * s);
    let v = v0 - Vector3::z() * (G * s);
    Truth { ee, p, q: UnitQuaternion::identity(), v }
}

#[test]
fn a_thrown_tray_leaves_the_palm_mode() {
    let mut palm_prob_late: f64 = 0.0;
    let mut p_err_flight: f64 = 0.0;
    let mut palm_prob_before: f64 = 1.0;
    run(params(), 1.25, 0.05, 0.5, thrown, |t, truth, est| {
        if t < 1.0 {
            palm_prob_before = palm_prob_before.min(est.mode_probs[Mode::Palm as usize]);
        }
        if t >= 1.15 {
            palm_prob_late = palm_prob_late.max(est.mode_probs[Mode::Palm as usize]);
            p_err_flight = p_err_flight.max((est.p - truth.p).norm());
        }
    });
    assert!(palm_prob_before > 0.9, "carried: palm mode {palm_prob_before}");
    // Once two frames show the tray above the palm, the contact test excludes the palm mode
    // (otherwise the estimate would stop with the palm while the tray flies on).
    assert!(palm_prob_late < 0.01, "in flight: palm mode {palm_prob_late}");
    assert!(p_err_flight < 0.03, "in flight: position error {p_err_flight} m");
}

#[test]
fn stale_and_out_of_order_frames_are_rejected_without_touching_the_estimate() {
    let mut f = TrayFilter::new(params()).unwrap();
    for n in 0..=400 {
        let t = n as f64 * TICK_S;
        f.push_ee(t, riding(t).ee);
    }
    let id = |t: f64| wxyz(&riding(t).q);
    assert_eq!(f.measure(0.30, riding(0.30).p, id(0.30)), MeasurementStatus::Initialised);
    assert_eq!(f.measure(0.34, riding(0.34).p, id(0.34)), MeasurementStatus::Fused);
    let before = f.estimate(0.4).unwrap();
    // Out of order (older than the newest fused frame) and repeated: rejected, estimate unchanged.
    assert_eq!(f.measure(0.32, riding(0.32).p + Vector3::x() * 0.05, id(0.32)), MeasurementStatus::RejectedStale);
    assert_eq!(f.measure(0.34, riding(0.34).p, id(0.34)), MeasurementStatus::RejectedStale);
    assert_eq!(f.estimate(0.4).unwrap(), before);
    assert_eq!(f.rejected(), 2);
    // A late frame (captured 60 ms before "now") is fused against the EE at its capture time:
    // the estimate at the present stays on the tray carried by the palm.
    assert_eq!(f.measure(0.34 + FRAME_S, riding(0.34 + FRAME_S).p, id(0.34 + FRAME_S)), MeasurementStatus::Fused);
    let est = f.estimate(0.4).unwrap();
    assert!((est.age_s - (0.4 - 0.34 - FRAME_S)).abs() < 1e-9);
    // Two frames cannot pin the offset and the mode yet; the point is that the 26 ms of palm
    // motion since the capture (13 mm) is not lost.
    assert!((est.p - riding(0.4).p).norm() < 0.006, "{:?} vs {:?}", est.p, riding(0.4).p);
}

#[test]
fn non_finite_input_never_yields_a_non_finite_estimate() {
    let mut f = TrayFilter::new(params()).unwrap();
    let nan = f64::NAN;
    assert!(f.estimate(0.0).is_none(), "nothing before the first frame");
    let mut bad_ee = riding(0.0).ee;
    bad_ee.p.x = nan;
    for n in 0..200 {
        let t = n as f64 * TICK_S;
        f.push_ee(t, if n % 3 == 0 { bad_ee } else { riding(t).ee });
        f.push_ee(nan, riding(t).ee);
    }
    let p = riding(0.1).p;
    assert_eq!(f.measure(nan, p, [1.0, 0.0, 0.0, 0.0]), MeasurementStatus::RejectedInvalid);
    assert_eq!(f.measure(0.1, Vector3::new(nan, 0.0, 0.0), [1.0, 0.0, 0.0, 0.0]), MeasurementStatus::RejectedInvalid);
    assert_eq!(f.measure(0.1, p, [nan, 0.0, 0.0, 0.0]), MeasurementStatus::RejectedInvalid);
    assert_eq!(f.measure(0.1, p, [0.0; 4]), MeasurementStatus::RejectedInvalid);
    assert_eq!(f.measure(f64::INFINITY, p, [1.0, 0.0, 0.0, 0.0]), MeasurementStatus::RejectedInvalid);
    assert!(!f.is_initialised());
    assert_eq!(f.measure(0.1, p, wxyz(&riding(0.1).q)), MeasurementStatus::Initialised);
    assert_eq!(f.measure(0.1 + FRAME_S, riding(0.1 + FRAME_S).p, wxyz(&riding(0.1).q)), MeasurementStatus::Fused);
    for t in [0.15, 0.199, 5.0] {
        let e = f.estimate(t).unwrap();
        let all = e.p.iter().chain(e.v.iter()).chain(e.w.iter()).chain(e.q.coords.iter()).chain(e.mode_probs.iter());
        assert!(all.clone().all(|x| x.is_finite()), "t {t}: {e:?}");
    }
    assert!(f.estimate(nan).is_none() && f.estimate(f64::INFINITY).is_none());
    assert_eq!(f.rejected(), 5);
}

#[test]
fn parameters_are_checked_and_unknown_fields_refused() {
    let mut p = TrayFilterParams { free_velocity_tau_s: nan(), ..params() };
    p.contact.gap_tolerance_m = -1.0;
    p.mode_prob_floor = 0.5;
    let fields: Vec<_> = p.issues().map(|e| e.field).collect();
    assert_eq!(fields, ["free_velocity_tau_s", "mode_prob_floor", "contact.gap_tolerance_m"]);
    let err = TrayFilter::new(p).unwrap_err();
    assert!(err.to_string().contains("free_velocity_tau_s") && err.to_string().contains("NaN"), "{err}");
    assert!(TrayFilterParams::default().validate().is_ok());
}

fn nan() -> f64 {
    f64::NAN
}
