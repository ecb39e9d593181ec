//! Tray pose and velocity at 1 kHz from delayed, low-rate pose measurements and the EE's motion.
//!
//! Position `[p, v]`: with `model: contact_aware`, an interacting multiple model filter over
//! three motions — sliding or flying (constant velocity), resting, and sticking to the palm
//! (moving with the EE, known at 1 kHz from the encoders: [`TrayFilter::ee`]) — see
//! `motion_models.rs`; with `model: constant_velocity` (the default) the constant-velocity
//! Kalman filter alone. Orientation: a constant-velocity filter as an error state `[theta, w]` about a nominal
//! quaternion (world-frame rotation vector and angular velocity); its angular velocity is
//! weighted by the probability that the tray slides (a resting or sticking tray does not spin:
//! the palm is held flat). The filter state lives at the capture time of the newest accepted
//! measurement; a measurement taken at `t_m` (in the past, because cameras and motion capture
//! have latency) is fused by predicting the state to `t_m` (the sticking model with the EE's
//! motion up to `t_m`, from its history), never to "now". The estimate at the present is a
//! prediction from that state, recomputed each tick: a sticking tray follows the palm at 1 kHz,
//! a resting one stays put instead of coasting on a phantom velocity.
//!
//! Bad measurements are flagged, not fused: non-finite values, captures older than the state, and
//! jumps farther than `max_jump_m` / `max_jump_rad` from the prediction. After `reset_after`
//! consecutive jumps the filter believes the measurements and re-initialises from them.

use nalgebra::{Matrix2, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::motion_models::{EeHistory, EeSample, ModelNoise, Motion, MotionFilter};

/// Which motions the position filter considers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrayModel {
    /// Sliding (constant velocity), resting, or sticking to the palm, mixed.
    ContactAware,
    /// Constant velocity only (the default: the tuned stack's first drag depends on it, see
    /// the README's experiments).
    ConstantVelocity,
}

/// Filter parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrayFilterParams {
    /// Standard deviation of a position measurement, m. Default 0.002.
    pub pos_meas_std_m: f64,
    /// Standard deviation of an orientation measurement, rad. Default 0.01.
    pub rot_meas_std_rad: f64,
    /// Spectral density of the white acceleration driving the position model, m^2/s^3. Default 1.
    pub accel_psd: f64,
    /// Spectral density of the white angular acceleration, rad^2/s^3. Default 20.
    pub ang_accel_psd: f64,
    /// A measurement farther than this from the prediction is rejected, m. Default 0.1.
    pub max_jump_m: f64,
    /// A measurement rotated more than this from the prediction is rejected, rad. Default 0.5.
    pub max_jump_rad: f64,
    /// Consecutive rejected jumps after which the filter re-initialises from the measurement. Default 3.
    pub reset_after: u32,
    /// Predictions reach at most this far past the newest measurement, s. Default 0.5.
    pub max_extrapolation_s: f64,
    /// Motion models of the position. Default `constant_velocity`.
    pub model: TrayModel,
    /// Random-walk density of a resting tray's position, m^2/s. Default 1e-6.
    pub rest_psd: f64,
    /// Random-walk density of a sticking tray's offset from the EE, m^2/s. Default 1e-4.
    pub stick_psd: f64,
    /// Velocity spread of a resting or sticking tray beyond its model, m/s. Default 0.02.
    pub held_velocity_std_mps: f64,
    /// Probability per pose of switching motion model. Default 0.05.
    pub switch_probability: f64,
}

impl Default for TrayFilterParams {
    fn default() -> Self {
        Self {
            pos_meas_std_m: 0.002,
            rot_meas_std_rad: 0.01,
            accel_psd: 1.0,
            ang_accel_psd: 1.0,
            max_jump_m: 0.1,
            max_jump_rad: 0.5,
            reset_after: 3,
            max_extrapolation_s: 0.5,
            model: TrayModel::ConstantVelocity,
            rest_psd: 1e-6,
            stick_psd: 1e-4,
            held_velocity_std_mps: 0.02,
            switch_probability: 0.05,
        }
    }
}

/// A parameter the filter cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tray filter parameter `{field}` = {value}: must be a positive finite number (switch_probability: in (0, 1))")]
pub struct FilterParamError {
    pub field: &'static str,
    pub value: f64,
}

impl TrayFilterParams {
    pub fn validate(&self) -> Result<(), FilterParamError> {
        for (field, value) in [
            ("pos_meas_std_m", self.pos_meas_std_m),
            ("rot_meas_std_rad", self.rot_meas_std_rad),
            ("accel_psd", self.accel_psd),
            ("ang_accel_psd", self.ang_accel_psd),
            ("max_jump_m", self.max_jump_m),
            ("max_jump_rad", self.max_jump_rad),
            ("max_extrapolation_s", self.max_extrapolation_s),
            ("rest_psd", self.rest_psd),
            ("stick_psd", self.stick_psd),
            ("held_velocity_std_mps", self.held_velocity_std_mps),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(FilterParamError { field, value });
            }
        }
        if !(self.switch_probability > 0.0 && self.switch_probability < 1.0) {
            return Err(FilterParamError { field: "switch_probability", value: self.switch_probability });
        }
        if self.reset_after == 0 {
            return Err(FilterParamError { field: "reset_after", value: 0.0 });
        }
        Ok(())
    }
}

/// What happened to a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeasurementStatus {
    /// The first measurement: the filter starts from it.
    Initialised,
    Fused,
    /// Farther than the jump limits from the prediction: not fused.
    RejectedJump,
    /// Several jumps in a row: the filter restarted from this measurement.
    Reset,
    /// Captured before the filter's state time: not fused.
    RejectedStale,
    /// NaN, infinite, or a zero quaternion: not fused.
    RejectedInvalid,
}

/// Tray estimate at one instant (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrayEstimate {
    pub p: Vector3<f64>,
    pub q: UnitQuaternion<f64>,
    /// Linear velocity, m/s.
    pub v: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub w: Vector3<f64>,
    /// Age of the newest fused measurement, s.
    pub age_s: f64,
}

/// The delayed-measurement tray filter.
#[derive(Debug, Clone)]
pub struct TrayFilter {
    params: TrayFilterParams,
    state: Option<FilterState>,
    /// The EE's last second of motion (1 kHz), for the sticking model.
    ee: EeHistory,
    consecutive_jumps: u32,
    rejected: u64,
}

#[derive(Debug, Clone)]
struct FilterState {
    /// Position and velocity.
    pos: MotionFilter,
    q: UnitQuaternion<f64>,
    w: Vector3<f64>,
    /// Shared per-axis covariance of `[theta, w]`.
    cov_r: Matrix2<f64>,
}

const CONTACT_AWARE: &[Motion] = &[Motion::Slides, Motion::Rests, Motion::Sticks];
const CONSTANT_VELOCITY: &[Motion] = &[Motion::Slides];

fn transition(dt: f64) -> Matrix2<f64> {
    Matrix2::new(1.0, dt, 0.0, 1.0)
}

fn process_noise(dt: f64, psd: f64) -> Matrix2<f64> {
    psd * Matrix2::new(dt * dt * dt / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt)
}

impl TrayFilterParams {
    fn noise(&self) -> ModelNoise {
        ModelNoise {
            accel_psd: self.accel_psd,
            rest_psd: self.rest_psd,
            stick_psd: self.stick_psd,
            held_velocity_std: self.held_velocity_std_mps,
            switch_probability: self.switch_probability,
        }
    }
    fn models(&self) -> &'static [Motion] {
        match self.model {
            TrayModel::ContactAware => CONTACT_AWARE,
            TrayModel::ConstantVelocity => CONSTANT_VELOCITY,
        }
    }
}

/// Kalman gain for a position-only measurement of a `[x, xdot]` state.
fn gain(cov: &Matrix2<f64>, r: f64) -> Vector2<f64> {
    let s = cov[(0, 0)] + r;
    Vector2::new(cov[(0, 0)] / s, cov[(1, 0)] / s)
}

fn updated_cov(cov: &Matrix2<f64>, k: &Vector2<f64>, r: f64) -> Matrix2<f64> {
    // Joseph form with H = [1 0]: (I - K H) P (I - K H)^T + K r K^T.
    let ikh = Matrix2::new(1.0 - k[0], 0.0, -k[1], 1.0);
    let p = ikh * cov * ikh.transpose() + k * k.transpose() * r;
    0.5 * (p + p.transpose())
}

impl TrayFilter {
    pub fn new(params: TrayFilterParams) -> Result<Self, FilterParamError> {
        params.validate()?;
        Ok(Self { params, state: None, ee: EeHistory::new(1024), consecutive_jumps: 0, rejected: 0 })
    }

    /// The EE's position and velocity at `t_s` (world frame; each control tick, before the
    /// poses of that tick are fused).
    pub fn ee(&mut self, t_s: f64, p: [f64; 3], v: [f64; 3]) {
        if t_s.is_finite() && p.iter().chain(&v).all(|x| x.is_finite()) {
            self.ee.push(EeSample { t_s, p: p.into(), v: v.into() });
        }
    }

    /// Probability that the tray sticks to the palm, rests, or slides, after the newest pose.
    pub fn motion_probabilities(&self) -> Option<[f64; 3]> {
        let s = self.state.as_ref()?;
        Some([Motion::Sticks, Motion::Rests, Motion::Slides].map(|m| s.pos.probability(m)))
    }

    /// Measurements rejected so far (all reasons).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// True once a measurement has been fused.
    pub fn is_initialised(&self) -> bool {
        self.state.is_some()
    }

    /// Fuses a pose measured at capture time `t_meas_s`.
    pub fn measure(&mut self, t_meas_s: f64, p: Vector3<f64>, q_wxyz: [f64; 4]) -> MeasurementStatus {
        let qn = nalgebra::Quaternion::new(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]);
        if !t_meas_s.is_finite()
            || !p.iter().all(|x| x.is_finite())
            || !qn.coords.iter().all(|x| x.is_finite())
            || qn.norm() < 1e-6
        {
            self.rejected += 1;
            return MeasurementStatus::RejectedInvalid;
        }
        let q_meas = UnitQuaternion::from_quaternion(qn);
        let pr = &self.params;
        let (r_p, r_r) = (pr.pos_meas_std_m.powi(2), pr.rot_meas_std_rad.powi(2));
        let noise = pr.noise();
        let ee = self.ee.at(t_meas_s);
        let fresh = |t_s| FilterState {
            pos: MotionFilter::new(pr.models(), t_s, p, r_p, ee),
            q: q_meas,
            w: Vector3::zeros(),
            cov_r: Matrix2::new(r_r, 0.0, 0.0, 4.0),
        };
        let Some(state) = self.state.as_mut() else {
            self.state = Some(fresh(t_meas_s));
            return MeasurementStatus::Initialised;
        };
        if t_meas_s <= state.pos.t_s() {
            self.rejected += 1;
            return MeasurementStatus::RejectedStale;
        }
        let dt = t_meas_s - state.pos.t_s();
        let dp = p - state.pos.predicted_position(t_meas_s, ee, &noise);
        let f = transition(dt);
        let q_pred = UnitQuaternion::from_scaled_axis(state.w * dt) * state.q;
        let cov_r = f * state.cov_r * f.transpose() + process_noise(dt, pr.ang_accel_psd);
        let dtheta = (q_meas * q_pred.inverse()).scaled_axis();
        if dp.norm() > pr.max_jump_m || dtheta.norm() > pr.max_jump_rad {
            self.consecutive_jumps += 1;
            if self.consecutive_jumps >= pr.reset_after {
                self.consecutive_jumps = 0;
                self.state = Some(fresh(t_meas_s));
                return MeasurementStatus::Reset;
            }
            self.rejected += 1;
            return MeasurementStatus::RejectedJump;
        }
        self.consecutive_jumps = 0;
        state.pos.fuse(t_meas_s, p, r_p, ee, &noise);
        let kr = gain(&cov_r, r_r);
        state.q = UnitQuaternion::from_scaled_axis(dtheta * kr[0]) * q_pred;
        state.w += dtheta * kr[1];
        state.cov_r = updated_cov(&cov_r, &kr, r_r);
        MeasurementStatus::Fused
    }

    /// The estimate at `t_now_s` (predicted from the newest fused measurement; `None` before the first).
    pub fn estimate(&self, t_now_s: f64) -> Option<TrayEstimate> {
        let s = self.state.as_ref()?;
        let age_s = (t_now_s - s.pos.t_s()).max(0.0);
        let dt = age_s.min(self.params.max_extrapolation_s);
        let ee = self.ee.at(t_now_s);
        let (p, v) = s.pos.estimate(s.pos.t_s() + age_s, ee, self.params.max_extrapolation_s, &self.params.noise());
        // A resting or sticking tray does not spin (the palm is held flat).
        let w = s.w * s.pos.probability(Motion::Slides);
        Some(TrayEstimate { p, q: UnitQuaternion::from_scaled_axis(w * dt) * s.q, v, w, age_s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
        [q.w, q.i, q.j, q.k]
    }

    /// Exact trajectory: constant velocity and spin, sampled at 10 Hz with 50 ms latency.
    #[test]
    fn recovers_constant_velocity_and_spin_from_delayed_10hz_poses() {
        let mut f = TrayFilter::new(TrayFilterParams::default()).unwrap();
        let v = Vector3::new(0.3, -0.1, 0.05);
        let w = Vector3::new(0.0, 0.2, 0.5);
        let truth = |t: f64| (Vector3::new(0.7, 0.0, 0.485) + v * t, UnitQuaternion::from_scaled_axis(w * t));
        for k in 0..30 {
            let t_capture = 0.1 * k as f64;
            let (p, q) = truth(t_capture);
            let st = f.measure(t_capture, p, wxyz(&q));
            assert!(matches!(st, MeasurementStatus::Fused | MeasurementStatus::Initialised), "{st:?}");
        }
        // Present time is 50 ms after the last capture.
        let now = 2.9 + 0.05;
        let est = f.estimate(now).unwrap();
        let (p, q) = truth(now);
        assert!((est.v - v).norm() < 1e-3, "velocity {:?}", est.v);
        assert!((est.w - w).norm() < 1e-2, "angular velocity {:?}", est.w);
        assert!((est.p - p).norm() < 1e-4, "predicted to the present");
        assert!((est.q.inverse() * q).angle() < 1e-3);
        assert!((est.age_s - 0.05).abs() < 1e-12);
    }

    #[test]
    fn jumps_are_rejected_then_believed_after_repeats() {
        let mut f = TrayFilter::new(TrayFilterParams::default()).unwrap();
        let id = [1.0, 0.0, 0.0, 0.0];
        f.measure(0.0, Vector3::new(0.7, 0.0, 0.485), id);
        f.measure(0.1, Vector3::new(0.7, 0.0, 0.485), id);
        let far = Vector3::new(0.4, 0.0, 0.485);
        assert_eq!(f.measure(0.2, far, id), MeasurementStatus::RejectedJump);
        assert!((f.estimate(0.2).unwrap().p.x - 0.7).abs() < 1e-6, "estimate unaffected by a rejected jump");
        assert_eq!(f.measure(0.3, far, id), MeasurementStatus::RejectedJump);
        assert_eq!(f.measure(0.4, far, id), MeasurementStatus::Reset);
        assert!((f.estimate(0.4).unwrap().p - far).norm() < 1e-12);
        assert_eq!(f.measure(0.35, far, id), MeasurementStatus::RejectedStale);
        assert_eq!(f.measure(0.5, Vector3::new(f64::NAN, 0.0, 0.0), id), MeasurementStatus::RejectedInvalid);
        assert_eq!(f.measure(0.5, far, [0.0; 4]), MeasurementStatus::RejectedInvalid);
        assert_eq!(f.rejected(), 5);
    }

    #[test]
    fn missing_frames_keep_predicting_but_not_forever() {
        let mut f = TrayFilter::new(TrayFilterParams::default()).unwrap();
        let id = [1.0, 0.0, 0.0, 0.0];
        for k in 0..10 {
            f.measure(0.1 * k as f64, Vector3::new(0.1 * 0.1 * k as f64, 0.0, 0.5), id);
        }
        let at = |t| f.estimate(t).unwrap().p.x;
        assert!((at(1.2) - 0.12).abs() < 1e-3, "predicts through dropped frames");
        assert!((at(10.0) - at(0.9 + 0.5)).abs() < 1e-12, "extrapolation is capped");
        assert!(f.estimate(10.0).unwrap().age_s > 9.0, "age reports the staleness");
    }

    #[test]
    fn noisy_measurements_are_smoothed_and_velocity_error_is_bounded() {
        // Deterministic pseudo-noise (LCG): uniform +-3.5 mm per axis (2 mm standard deviation).
        let mut seed = 12345u64;
        let mut noise = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.007
        };
        let mut f = TrayFilter::new(TrayFilterParams::default()).unwrap();
        let v = Vector3::new(-0.25, 0.0, 0.0);
        let (mut sum_v2, mut sum_p2, mut sum_meas2, mut count) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..200 {
            let t = 0.1 * k as f64;
            let truth = Vector3::new(0.7, 0.0, 0.485) + v * t;
            let meas = truth + Vector3::new(noise(), noise(), noise());
            f.measure(t, meas, [1.0, 0.0, 0.0, 0.0]);
            if k >= 20 {
                let est = f.estimate(t).unwrap();
                sum_v2 += (est.v - v).norm_squared();
                sum_p2 += (est.p - truth).norm_squared();
                sum_meas2 += (meas - truth).norm_squared();
                count += 1.0;
            }
        }
        let (rms_v, rms_p, rms_meas) = ((sum_v2 / count).sqrt(), (sum_p2 / count).sqrt(), (sum_meas2 / count).sqrt());
        assert!(rms_v < 0.08, "velocity RMS error {rms_v} m/s");
        assert!(rms_p <= rms_meas, "filtered position RMS {rms_p} vs raw {rms_meas}");
    }

    /// Poses of `truth` captured every 1/30 s, each `latency` old when fused; the EE sampled at
    /// 1 kHz from `ee`. Returns the largest position and velocity errors at the present over
    /// `[from_s, to_s]`, and the filter.
    fn run(
        model: TrayModel,
        truth: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
        ee: impl Fn(f64) -> (Vector3<f64>, Vector3<f64>),
        from_s: f64,
        to_s: f64,
    ) -> (f64, f64, TrayFilter) {
        let mut f = TrayFilter::new(TrayFilterParams { model, ..Default::default() }).unwrap();
        let (latency, frame) = (0.05, 1.0 / 30.0);
        let mut next_capture = 0.0;
        let (mut e_p, mut e_v) = (0.0f64, 0.0f64);
        for k in 0..=(to_s * 1000.0) as usize {
            let t = k as f64 * 1e-3;
            let (pe, ve) = ee(t);
            f.ee(t, pe.into(), ve.into());
            if t + 1e-9 >= next_capture + latency {
                f.measure(next_capture, truth(next_capture).0, [1.0, 0.0, 0.0, 0.0]);
                next_capture += frame;
            }
            if t >= from_s
                && let Some(est) = f.estimate(t)
            {
                let (p, v) = truth(t);
                e_p = e_p.max((est.p - p).norm());
                e_v = e_v.max((est.v - v).norm());
            }
        }
        (e_p, e_v, f)
    }

    #[test]
    fn a_tray_on_the_palm_is_tracked_with_the_ee_not_with_the_camera_delay() {
        assert_eq!(TrayFilterParams::default().model, TrayModel::ConstantVelocity);
        // The palm swings the tray along x (0.5 m/s peak) and lifts it: the tray sits 15 mm
        // above the EE. The camera sees it 50 ms late at 30 Hz.
        let ee = |t: f64| {
            let w = 5.0;
            (
                Vector3::new(0.5 + 0.1 * (w * t).sin(), 0.0, 0.47 + 0.02 * t),
                Vector3::new(0.1 * w * (w * t).cos(), 0.0, 0.02),
            )
        };
        let truth = |t: f64| {
            let (p, v) = ee(t);
            (p + Vector3::new(0.0, 0.0, 0.015), v)
        };
        let (cp, cv, f) = run(TrayModel::ContactAware, truth, ee, 1.0, 3.0);
        let (kp, kv, _) = run(TrayModel::ConstantVelocity, truth, ee, 1.0, 3.0);
        println!("contact-aware {cp} m, {cv} m/s; constant velocity {kp} m, {kv} m/s");
        assert!(cp < 3e-3 && cv < 0.05, "contact-aware: {cp} m, {cv} m/s");
        assert!(kp > 5.0 * cp && kv > 5.0 * cv, "constant velocity lags: {kp} m, {kv} m/s");
        let [stick, _, _] = f.motion_probabilities().unwrap();
        assert!(stick > 0.9, "P(sticks) = {stick}");
    }

    #[test]
    fn a_tray_that_stops_does_not_coast_on_a_phantom_velocity() {
        // Slides at 0.3 m/s, stops dead at t = 1 s and rests; the EE stays away.
        let truth = |t: f64| {
            let x = 0.7 - 0.3 * t.min(1.0);
            (Vector3::new(x, 0.0, 0.485), Vector3::new(if t < 1.0 { -0.3 } else { 0.0 }, 0.0, 0.0))
        };
        let ee = |_t: f64| (Vector3::new(0.3, 0.0, 0.4), Vector3::zeros());
        // From 0.1 s after the stop (the camera has seen it: one frame and the latency).
        let (cp, cv, f) = run(TrayModel::ContactAware, truth, ee, 1.1, 2.0);
        let (kp, kv, _) = run(TrayModel::ConstantVelocity, truth, ee, 1.1, 2.0);
        println!("contact-aware {cp} m, {cv} m/s; constant velocity {kp} m, {kv} m/s");
        assert!(cp < 3e-3 && cv < 0.05, "contact-aware: {cp} m, {cv} m/s");
        assert!(kp > 2.0 * cp && kv > 2.0 * cv, "constant velocity overshoots: {kp} m, {kv} m/s");
        let [_, rest, _] = f.motion_probabilities().unwrap();
        assert!(rest > 0.9, "P(rests) = {rest}");
        // While it slides, the sliding model carries it.
        let (sp, _, f) = run(TrayModel::ContactAware, truth, ee, 0.5, 0.95);
        assert!(sp < 5e-3, "sliding: {sp} m");
        let [_, _, slide] = f.motion_probabilities().unwrap();
        assert!(slide > 0.9, "P(slides) = {slide}");
    }

    #[test]
    fn switching_probability_outside_0_1_is_refused() {
        for bad in [0.0, 1.0, f64::NAN] {
            let p = TrayFilterParams { switch_probability: bad, ..Default::default() };
            assert_eq!(TrayFilter::new(p).unwrap_err().field, "switch_probability");
        }
    }
}
