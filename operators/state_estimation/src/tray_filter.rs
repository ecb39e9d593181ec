//! Tray pose and velocity at 1 kHz from delayed, low-rate pose measurements.
//!
//! A constant-velocity Kalman filter, run per axis (the axes share one noise model, so they share
//! one 2 x 2 covariance): position `[p, v]`, and orientation as an error state `[theta, w]` about a
//! nominal quaternion (world-frame rotation vector and angular velocity). The filter state lives at
//! the capture time of the newest accepted measurement; a measurement taken at `t_m` (in the past,
//! because cameras and motion capture have latency) is fused by predicting the state to `t_m`,
//! never to "now". The estimate at the present is a prediction from that state, recomputed each
//! tick; for a linear constant-velocity model this handles the delay exactly.
//!
//! Bad measurements are flagged, not fused: non-finite values, captures older than the state, and
//! jumps farther than `max_jump_m` / `max_jump_rad` from the prediction. After `reset_after`
//! consecutive jumps the filter believes the measurements and re-initialises from them.

use nalgebra::{Matrix2, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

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
        }
    }
}

/// A parameter the filter cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tray filter parameter `{field}` = {value}: must be a positive finite number")]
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
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(FilterParamError { field, value });
            }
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
    consecutive_jumps: u32,
    rejected: u64,
}

#[derive(Debug, Clone, Copy)]
struct FilterState {
    t_s: f64,
    p: Vector3<f64>,
    v: Vector3<f64>,
    q: UnitQuaternion<f64>,
    w: Vector3<f64>,
    /// Shared per-axis covariance of `[p, v]`.
    cov_p: Matrix2<f64>,
    /// Shared per-axis covariance of `[theta, w]`.
    cov_r: Matrix2<f64>,
}

fn transition(dt: f64) -> Matrix2<f64> {
    Matrix2::new(1.0, dt, 0.0, 1.0)
}

fn process_noise(dt: f64, psd: f64) -> Matrix2<f64> {
    psd * Matrix2::new(dt * dt * dt / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt)
}

impl FilterState {
    fn predicted(&self, dt: f64, params: &TrayFilterParams) -> FilterState {
        let f = transition(dt);
        FilterState {
            t_s: self.t_s + dt,
            p: self.p + self.v * dt,
            v: self.v,
            q: UnitQuaternion::from_scaled_axis(self.w * dt) * self.q,
            w: self.w,
            cov_p: f * self.cov_p * f.transpose() + process_noise(dt, params.accel_psd),
            cov_r: f * self.cov_r * f.transpose() + process_noise(dt, params.ang_accel_psd),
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
        Ok(Self { params, state: None, consecutive_jumps: 0, rejected: 0 })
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
        let fresh = |t_s| FilterState {
            t_s,
            p,
            v: Vector3::zeros(),
            q: q_meas,
            w: Vector3::zeros(),
            cov_p: Matrix2::new(r_p, 0.0, 0.0, 1.0),
            cov_r: Matrix2::new(r_r, 0.0, 0.0, 4.0),
        };
        let Some(state) = self.state else {
            self.state = Some(fresh(t_meas_s));
            return MeasurementStatus::Initialised;
        };
        if t_meas_s <= state.t_s {
            self.rejected += 1;
            return MeasurementStatus::RejectedStale;
        }
        let pred = state.predicted(t_meas_s - state.t_s, pr);
        let dp = p - pred.p;
        let dtheta = (q_meas * pred.q.inverse()).scaled_axis();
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
        let kp = gain(&pred.cov_p, r_p);
        let kr = gain(&pred.cov_r, r_r);
        self.state = Some(FilterState {
            t_s: t_meas_s,
            p: pred.p + dp * kp[0],
            v: pred.v + dp * kp[1],
            q: UnitQuaternion::from_scaled_axis(dtheta * kr[0]) * pred.q,
            w: pred.w + dtheta * kr[1],
            cov_p: updated_cov(&pred.cov_p, &kp, r_p),
            cov_r: updated_cov(&pred.cov_r, &kr, r_r),
        });
        MeasurementStatus::Fused
    }

    /// The estimate at `t_now_s` (predicted from the newest fused measurement; `None` before the first).
    pub fn estimate(&self, t_now_s: f64) -> Option<TrayEstimate> {
        let s = self.state?;
        let age_s = (t_now_s - s.t_s).max(0.0);
        let dt = age_s.min(self.params.max_extrapolation_s);
        Some(TrayEstimate {
            p: s.p + s.v * dt,
            q: UnitQuaternion::from_scaled_axis(s.w * dt) * s.q,
            v: s.v,
            w: s.w,
            age_s,
        })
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
}
