//! Tray pose and velocity at 1 kHz from delayed 30 Hz pose measurements and the 1 kHz EE state.
//!
//! # Modes
//!
//! The tray does one of four things, and each has its own motion model over `[t0, t1]` for the
//! state `x = [p; v]` (world position and velocity of the tray origin, 6):
//!
//! - [`Mode::Rest`]: on the supports, not moving. `p1 = p0 + w_p`, `v1 = 0`, with `w_p` a random
//!   walk of spectral density `rest_pos_psd`.
//! - [`Mode::Palm`]: stuck to the palm, a rigid attachment to the EE. With the EE poses
//!   `(p_ee0, R_ee0)` and `(p_ee1, R_ee1)` at the two instants (from [`EeHistory`]) and
//!   `R = R_ee1 R_ee0^T`: `p1 = p_ee1 + R (p0 - p_ee0) + w_p`, `v1 = v_ee1 + w_ee1 x (p1 - p_ee1)
//!   + w_v`. The tray-in-EE offset is what the filter estimates; the motion comes from the joint
//!   encoders, so nothing is extrapolated. `w_p` (density `palm_slip_psd`) and `w_v` (std
//!   `palm_slip_vel_std_mps`) are micro-slip.
//! - [`Mode::Free`]: sliding on the supports or on the palm. The velocity is an
//!   Ornstein-Uhlenbeck process, `dv = -v / tau dt + dW` (`tau = free_velocity_tau_s`, white
//!   acceleration of density `free_accel_psd`): predictions coast to a stop within about `tau`,
//!   as a tray sliding against friction does, instead of running on at the last velocity.
//! - [`Mode::Flight`]: in the air, nothing touching it: `p1 = p0 + v0 dt - g dt^2 / 2`,
//!   `v1 = v0 - g dt` (`g = [0, 0, -gravity_mps2]`), with white acceleration of density
//!   `flight_accel_psd` for what the ballistic model leaves out.
//!
//! The modes are combined by an interacting multiple model (IMM) filter (Blom & Bar-Shalom 1988):
//! mode switches are a Markov chain (leaving a mode at `mode_switch_rate_hz`), each measurement
//! mixes the modes' estimates, predicts each with its model, updates each with the measured
//! position (`H = [I 0]`, noise std `pos_meas_std_m`) and reweighs the modes by the likelihoods of
//! their innovations. The palm mode's likelihood is zero when the palm cannot be touching the
//! measured tray ([`ContactGeometry::can_touch`]: gap to the tray's bottom face and reach under
//! it).
//!
//! # Delay
//!
//! The filter's state lives at the capture time `t_s` of the newest fused measurement. A
//! measurement captured at `t_m > t_s` is fused by predicting from `t_s` to `t_m` with the EE
//! interpolated at both instants from the history (so the palm mode uses where the palm really was
//! when the image was taken). The estimate at the present `t` is predicted from `t_s` each tick,
//! with the EE at `t`: exact for these models however late the measurement arrives. Captures not
//! after `t_s` (out of order, repeated) are rejected.
//!
//! # Orientation
//!
//! The orientation is an error state `[theta, w]` (world rotation vector and angular velocity,
//! one 2 x 2 covariance shared by the axes) about a nominal quaternion. Its prediction follows the
//! position filter's palm-mode probability `mu` (at `t_s`): the rotation increment is
//! `mu log(R_ee1 R_ee0^T) + (1 - mu)` that of an angular velocity decaying with
//! `ang_velocity_tau_s`; the angular velocity `mu w_ee1 + (1 - mu) exp(-dt / tau) w0`.
//!
//! Bad measurements are flagged, not fused: non-finite values, stale captures, and jumps farther
//! than `max_jump_m` / `max_jump_rad` from the prediction. After `reset_after` consecutive jumps
//! the filter believes the measurements and re-initialises from them.

use crate::EeState;
use crate::contact::ContactGeometry;
use crate::ee_history::{EeHistory, EePush, EeSample};
use nalgebra::{Matrix2, Matrix3, Matrix6, SMatrix, UnitQuaternion, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Filter parameters (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrayFilterParams {
    /// Standard deviation of a position measurement, m. Default 0.0005 (the simulated camera and
    /// `pose_estimation` at 30 Hz: error against the true tray p50 0.1 mm, p90 0.3 mm, max 0.6 mm).
    pub pos_meas_std_m: f64,
    /// Standard deviation of an orientation measurement, rad. Default 0.01.
    pub rot_meas_std_rad: f64,
    /// Rest mode: spectral density of the position random walk, m^2/s. Default 1e-5.
    pub rest_pos_psd: f64,
    /// Palm mode: spectral density of the tray-on-palm slip (position random walk), m^2/s.
    /// Default 1e-4.
    pub palm_slip_psd: f64,
    /// Palm mode: standard deviation of the tray's velocity relative to the palm, m/s. Default 0.02.
    pub palm_slip_vel_std_mps: f64,
    /// Free mode: spectral density of the white acceleration, m^2/s^3. Default 1.
    pub free_accel_psd: f64,
    /// Free mode: time constant of the velocity's decay, s. Default 0.2.
    pub free_velocity_tau_s: f64,
    /// Flight mode: spectral density of the white acceleration, m^2/s^3. Default 0.1.
    pub flight_accel_psd: f64,
    /// Gravity (along world -z), m/s^2. Default 9.81.
    pub gravity_mps2: f64,
    /// Spectral density of the white angular acceleration, rad^2/s^3. Default 1.
    pub ang_accel_psd: f64,
    /// Time constant of the angular velocity's decay (off the palm), s. Default 0.2.
    pub ang_velocity_tau_s: f64,
    /// Rate of leaving a mode (Markov chain), 1/s. Default 3.
    pub mode_switch_rate_hz: f64,
    /// Least probability a mode keeps, so the filter can switch back to it. Default 1e-3.
    pub mode_prob_floor: f64,
    /// A measurement farther than this from the prediction is rejected, m. Default 0.1.
    pub max_jump_m: f64,
    /// A measurement rotated more than this from the prediction is rejected, rad. Default 0.5.
    pub max_jump_rad: f64,
    /// Consecutive rejected jumps after which the filter re-initialises from the measurement. Default 3.
    pub reset_after: u32,
    /// EE samples kept to relate delayed measurements to the palm (1000 = 1 s at 1 kHz; must
    /// cover the measurement latency plus one measurement period). Default 1000.
    pub ee_history_len: usize,
    /// Palm and tray geometry for the palm mode's precondition.
    pub contact: ContactGeometry,
}

impl Default for TrayFilterParams {
    fn default() -> Self {
        Self {
            pos_meas_std_m: 0.0005,
            rot_meas_std_rad: 0.01,
            rest_pos_psd: 1e-5,
            palm_slip_psd: 1e-4,
            palm_slip_vel_std_mps: 0.02,
            free_accel_psd: 1.0,
            free_velocity_tau_s: 0.2,
            flight_accel_psd: 0.1,
            gravity_mps2: 9.81,
            ang_accel_psd: 1.0,
            ang_velocity_tau_s: 0.2,
            mode_switch_rate_hz: 3.0,
            mode_prob_floor: 1e-3,
            max_jump_m: 0.1,
            max_jump_rad: 0.5,
            reset_after: 3,
            ee_history_len: 1000,
            contact: ContactGeometry::default(),
        }
    }
}

/// A parameter the filter cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("tray filter parameter `{field}` = {value}: {rule}")]
pub struct FilterParamError {
    pub field: &'static str,
    pub rule: &'static str,
    pub value: f64,
}

impl TrayFilterParams {
    /// Every parameter the filter cannot use (empty when valid).
    pub fn issues(&self) -> impl Iterator<Item = FilterParamError> + '_ {
        const POSITIVE: &str = "must be a positive finite number";
        let positive = [
            ("pos_meas_std_m", self.pos_meas_std_m),
            ("rot_meas_std_rad", self.rot_meas_std_rad),
            ("rest_pos_psd", self.rest_pos_psd),
            ("palm_slip_psd", self.palm_slip_psd),
            ("palm_slip_vel_std_mps", self.palm_slip_vel_std_mps),
            ("free_accel_psd", self.free_accel_psd),
            ("free_velocity_tau_s", self.free_velocity_tau_s),
            ("flight_accel_psd", self.flight_accel_psd),
            ("gravity_mps2", self.gravity_mps2),
            ("ang_accel_psd", self.ang_accel_psd),
            ("ang_velocity_tau_s", self.ang_velocity_tau_s),
            ("mode_switch_rate_hz", self.mode_switch_rate_hz),
            ("max_jump_m", self.max_jump_m),
            ("max_jump_rad", self.max_jump_rad),
        ]
        .into_iter()
        .filter(|(_, v)| !(v.is_finite() && *v > 0.0))
        .map(|(field, value)| FilterParamError { field, rule: POSITIVE, value });
        let floor = self.mode_prob_floor;
        let others = [
            (!(floor.is_finite() && floor > 0.0 && floor < 1.0 / N_MODES as f64)).then_some((
                "mode_prob_floor",
                "must be in (0, 1 / number of modes)",
                floor,
            )),
            (self.reset_after == 0).then_some(("reset_after", "must be at least 1", 0.0)),
            (self.ee_history_len < 2).then_some(("ee_history_len", "must be at least 2", self.ee_history_len as f64)),
        ]
        .into_iter()
        .flatten()
        .map(|(field, rule, value)| FilterParamError { field, rule, value });
        let contact = self.contact.issues().map(|(field, value)| FilterParamError { field, rule: POSITIVE, value });
        positive.chain(others).chain(contact)
    }

    /// The first of [`Self::issues`], if any.
    pub fn validate(&self) -> Result<(), FilterParamError> {
        self.issues().next().map_or(Ok(()), Err)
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
    /// Captured at or before the filter's state time (out of order or repeated): not fused.
    RejectedStale,
    /// NaN, infinite, or a zero quaternion: not fused.
    RejectedInvalid,
}

/// What the tray is doing, as the filter's modes see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Rest = 0,
    Palm = 1,
    Free = 2,
    Flight = 3,
}

/// Number of [`Mode`]s.
pub const N_MODES: usize = 4;

/// Mode probabilities `[rest, palm, free, flight]` at the first measurement: the tray starts on
/// the supports.
const INITIAL_MODE_PROBS: [f64; N_MODES] = [0.85, 0.05, 0.05, 0.05];
/// Velocity variance of a freshly initialised moving mode, (m/s)^2 and (rad/s)^2.
const INITIAL_VEL_VAR: f64 = 1.0;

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
    /// Mode probabilities, indexed by [`Mode`].
    pub mode_probs: [f64; N_MODES],
}

/// One mode's Gaussian over `x = [p; v]`.
#[derive(Debug, Clone, Copy)]
struct Gaussian {
    x: Vector6<f64>,
    cov: Matrix6<f64>,
}

/// The filter's state at the capture time `t_s` of the newest fused measurement.
#[derive(Debug, Clone, Copy)]
struct FilterState {
    t_s: f64,
    /// The EE at `t_s` (`None` when the history did not reach back to it).
    ee: Option<EeState>,
    modes: [Gaussian; N_MODES],
    mu: [f64; N_MODES],
    q: UnitQuaternion<f64>,
    w: Vector3<f64>,
    /// Shared per-axis covariance of `[theta, w]`.
    cov_r: Matrix2<f64>,
}

/// The contact-aware delayed-measurement tray filter; owns the EE history.
#[derive(Debug, Clone)]
pub struct TrayFilter {
    params: TrayFilterParams,
    history: EeHistory,
    state: Option<FilterState>,
    consecutive_jumps: u32,
    rejected: u64,
}

fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

fn blocks(pp: Matrix3<f64>, pv: Matrix3<f64>, vp: Matrix3<f64>, vv: Matrix3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&pp);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&pv);
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&vp);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&vv);
    m
}

/// Exact discretisation over `dt` of a position driven by an Ornstein-Uhlenbeck velocity
/// (`dv = -v / tau dt + dW`, `E[dW^2] = psd dt`), per axis: the transition `[[1, b], [0, a]]`
/// and the process noise covariance.
fn ou(dt: f64, tau: f64, psd: f64) -> (Matrix2<f64>, Matrix2<f64>) {
    let x = dt / tau;
    let a = (-x).exp();
    let b = -tau * (-x).exp_m1(); // tau (1 - a)
    let q_vv = 0.5 * psd * tau * (1.0 - a * a);
    let q_pv = 0.5 * psd * tau * tau * (1.0 - a).powi(2);
    // 2x - 3 + 4a - a^2 = 2x^3/3 - x^4/2 + ...: the series where the closed form cancels.
    let c = if x < 1e-3 { x.powi(3) * (2.0 / 3.0 - 0.5 * x) } else { 2.0 * x - 3.0 + 4.0 * a - a * a };
    let q_pp = 0.5 * psd * tau.powi(3) * c;
    (Matrix2::new(1.0, b, 0.0, a), Matrix2::new(q_pp, q_pv, q_pv, q_vv))
}

/// `x1 = F x0 + u` and the process noise `Q` of `mode` from `t0` to `t0 + dt`; `ee` is the EE at
/// both instants (without it the palm mode holds the tray still).
fn transition(
    mode: Mode,
    dt: f64,
    ee: Option<(&EeState, &EeState)>,
    pr: &TrayFilterParams,
) -> (Matrix6<f64>, Vector6<f64>, Matrix6<f64>) {
    let (i, z) = (Matrix3::identity(), Matrix3::zeros());
    let hold = |psd: f64| (blocks(i, z, z, z), Vector6::zeros(), blocks(i * (psd * dt), z, z, z));
    match (mode, ee) {
        (Mode::Rest, _) => hold(pr.rest_pos_psd),
        (Mode::Palm, None) => hold(pr.palm_slip_psd),
        (Mode::Palm, Some((e0, e1))) => {
            let r = (e1.r * e0.r.inverse()).to_rotation_matrix().into_inner();
            let wr = skew(&e1.w) * r;
            let mut u = Vector6::zeros();
            u.fixed_rows_mut::<3>(0).copy_from(&(e1.p - r * e0.p));
            u.fixed_rows_mut::<3>(3).copy_from(&(e1.v - wr * e0.p));
            let q = blocks(i * (pr.palm_slip_psd * dt), z, z, i * pr.palm_slip_vel_std_mps.powi(2));
            (blocks(r, z, wr, z), u, q)
        }
        (Mode::Free, _) => {
            let (f, q) = ou(dt, pr.free_velocity_tau_s, pr.free_accel_psd);
            (
                blocks(i, i * f[(0, 1)], z, i * f[(1, 1)]),
                Vector6::zeros(),
                blocks(i * q[(0, 0)], i * q[(0, 1)], i * q[(1, 0)], i * q[(1, 1)]),
            )
        }
        (Mode::Flight, _) => {
            let g = pr.gravity_mps2;
            let u = Vector6::new(0.0, 0.0, -0.5 * g * dt * dt, 0.0, 0.0, -g * dt);
            let (q_pp, q_pv, q_vv) = (dt.powi(3) / 3.0, dt * dt / 2.0, dt);
            let q = pr.flight_accel_psd;
            (blocks(i, i * dt, z, i), u, blocks(i * (q * q_pp), i * (q * q_pv), i * (q * q_pv), i * (q * q_vv)))
        }
    }
}

const MODES: [Mode; N_MODES] = [Mode::Rest, Mode::Palm, Mode::Free, Mode::Flight];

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

fn all_finite<'a>(xs: impl IntoIterator<Item = &'a f64>) -> bool {
    xs.into_iter().all(|x| x.is_finite())
}

impl FilterState {
    /// Orientation and angular velocity predicted `dt` ahead; `ee` the EE at both ends.
    fn predicted_rotation(
        &self,
        dt: f64,
        ee: Option<(&EeState, &EeState)>,
        pr: &TrayFilterParams,
    ) -> (UnitQuaternion<f64>, Vector3<f64>, Matrix2<f64>) {
        let (f_ou, q) = ou(dt, pr.ang_velocity_tau_s, pr.ang_accel_psd);
        let (mu, dtheta_ee, w_ee) = match ee {
            Some((e0, e1)) => (self.mu[Mode::Palm as usize], (e1.r * e0.r.inverse()).scaled_axis(), e1.w),
            None => (0.0, Vector3::zeros(), Vector3::zeros()),
        };
        let dtheta = dtheta_ee * mu + self.w * ((1.0 - mu) * f_ou[(0, 1)]);
        let w = w_ee * mu + self.w * ((1.0 - mu) * f_ou[(1, 1)]);
        let f = Matrix2::new(1.0, (1.0 - mu) * f_ou[(0, 1)], 0.0, (1.0 - mu) * f_ou[(1, 1)]);
        (UnitQuaternion::from_scaled_axis(dtheta) * self.q, w, f * self.cov_r * f.transpose() + q)
    }
}

impl TrayFilter {
    pub fn new(params: TrayFilterParams) -> Result<Self, FilterParamError> {
        params.validate()?;
        let history = EeHistory::with_capacity(params.ee_history_len);
        Ok(Self { params, history, state: None, consecutive_jumps: 0, rejected: 0 })
    }

    /// Measurements rejected so far (all reasons).
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// True once a measurement has been fused.
    pub fn is_initialised(&self) -> bool {
        self.state.is_some()
    }

    /// Records the EE state measured at `t_s` (from the joint encoders). Samples must come in
    /// time order; non-finite ones are dropped.
    pub fn push_ee(&mut self, t_s: f64, ee: EeState) -> EePush {
        self.history.push(t_s, ee)
    }

    fn ee_at(&self, t_s: f64) -> Option<EeState> {
        self.history.at(t_s).map(|s: EeSample| s.ee)
    }

    fn fresh(&self, t_s: f64, p: Vector3<f64>, q: UnitQuaternion<f64>) -> FilterState {
        let pr = &self.params;
        let (r_p, r_r) = (pr.pos_meas_std_m.powi(2), pr.rot_meas_std_rad.powi(2));
        let ee = self.ee_at(t_s);
        let mut x = Vector6::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&p);
        let moving = Gaussian {
            x,
            cov: Matrix6::from_diagonal(&Vector6::new(
                r_p,
                r_p,
                r_p,
                INITIAL_VEL_VAR,
                INITIAL_VEL_VAR,
                INITIAL_VEL_VAR,
            )),
        };
        let rest = Gaussian { x, cov: Matrix6::from_diagonal(&Vector6::new(r_p, r_p, r_p, 0.0, 0.0, 0.0)) };
        let mut mu = INITIAL_MODE_PROBS;
        if !ee.is_some_and(|e| pr.contact.can_touch(&e, &p, &q)) {
            mu[Mode::Palm as usize] = 0.0;
        }
        FilterState {
            t_s,
            ee,
            modes: [rest, moving, moving, moving],
            mu: normalised(mu, pr.mode_prob_floor),
            q,
            w: Vector3::zeros(),
            cov_r: Matrix2::new(r_r, 0.0, 0.0, INITIAL_VEL_VAR),
        }
    }

    /// Fuses a pose measured at capture time `t_meas_s`.
    pub fn measure(&mut self, t_meas_s: f64, p: Vector3<f64>, q_wxyz: [f64; 4]) -> MeasurementStatus {
        let qn = nalgebra::Quaternion::new(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]);
        if !t_meas_s.is_finite() || !all_finite(p.iter()) || !all_finite(qn.coords.iter()) || qn.norm() < 1e-6 {
            self.rejected += 1;
            return MeasurementStatus::RejectedInvalid;
        }
        let q_meas = UnitQuaternion::from_quaternion(qn);
        let Some(s) = self.state else {
            self.state = Some(self.fresh(t_meas_s, p, q_meas));
            return MeasurementStatus::Initialised;
        };
        if t_meas_s <= s.t_s {
            self.rejected += 1;
            return MeasurementStatus::RejectedStale;
        }
        let pr = self.params;
        let dt = t_meas_s - s.t_s;
        let ee1 = self.ee_at(t_meas_s);
        let ee_pair = s.ee.as_ref().zip(ee1.as_ref());

        // IMM mixing: c_j = sum_i pi_ij mu_i, mu_i|j = pi_ij mu_i / c_j.
        let p_stay = (-pr.mode_switch_rate_hz * dt).exp();
        let pi = |i: usize, j: usize| if i == j { p_stay } else { (1.0 - p_stay) / (N_MODES - 1) as f64 };
        let mut c = [0.0; N_MODES];
        let mut pred = s.modes;
        for j in 0..N_MODES {
            c[j] = (0..N_MODES).map(|i| pi(i, j) * s.mu[i]).sum();
            let w = |i: usize| pi(i, j) * s.mu[i] / c[j];
            let x0: Vector6<f64> = (0..N_MODES).map(|i| s.modes[i].x * w(i)).sum();
            let mut cov0 = Matrix6::zeros();
            for i in 0..N_MODES {
                let d = s.modes[i].x - x0;
                cov0 += (s.modes[i].cov + d * d.transpose()) * w(i);
            }
            let (f, u, q) = transition(MODES[j], dt, ee_pair, &pr);
            pred[j] = Gaussian { x: f * x0 + u, cov: f * cov0 * f.transpose() + q };
        }
        let (q_pred, w_pred, cov_r_pred) = s.predicted_rotation(dt, ee_pair, &pr);

        // Gate on the mixture's prediction.
        let p_pred: Vector3<f64> = (0..N_MODES).map(|j| pred[j].x.fixed_rows::<3>(0) * c[j]).sum();
        let dtheta = (q_meas * q_pred.inverse()).scaled_axis();
        if (p - p_pred).norm() > pr.max_jump_m || dtheta.norm() > pr.max_jump_rad {
            self.consecutive_jumps += 1;
            if self.consecutive_jumps >= pr.reset_after {
                self.consecutive_jumps = 0;
                self.state = Some(self.fresh(t_meas_s, p, q_meas));
                return MeasurementStatus::Reset;
            }
            self.rejected += 1;
            return MeasurementStatus::RejectedJump;
        }
        self.consecutive_jumps = 0;

        // Per-mode Kalman update with H = [I 0] and the innovations' log-likelihoods.
        let r_p = pr.pos_meas_std_m.powi(2);
        let mut log_l = [f64::NEG_INFINITY; N_MODES];
        let mut modes = pred;
        for j in 0..N_MODES {
            let g = &pred[j];
            let y = p - g.x.fixed_rows::<3>(0);
            let s_mat = g.cov.fixed_view::<3, 3>(0, 0) + Matrix3::identity() * r_p;
            let Some(chol) = s_mat.cholesky() else { continue };
            let s_inv = chol.inverse();
            let k: SMatrix<f64, 6, 3> = g.cov.fixed_view::<6, 3>(0, 0) * s_inv;
            let mut ikh = Matrix6::identity();
            let mut ikh_p = ikh.fixed_view_mut::<6, 3>(0, 0);
            ikh_p -= &k;
            let cov = ikh * g.cov * ikh.transpose() + k * k.transpose() * r_p;
            modes[j] = Gaussian { x: g.x + k * y, cov: 0.5 * (cov + cov.transpose()) };
            let ln_det = 2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
            log_l[j] = -0.5 * ((y.transpose() * s_inv * y)[0] + ln_det);
        }
        // A tray the palm cannot touch does not move with it.
        if !ee1.is_some_and(|e| pr.contact.can_touch(&e, &p, &q_meas)) || ee_pair.is_none() {
            log_l[Mode::Palm as usize] = f64::NEG_INFINITY;
        }
        let best = log_l.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mut mu = c;
        if best.is_finite() {
            for j in 0..N_MODES {
                mu[j] = c[j] * (log_l[j] - best).exp();
            }
        }

        // Orientation: the shared per-axis Kalman update.
        let r_r = pr.rot_meas_std_rad.powi(2);
        let kr = gain(&cov_r_pred, r_r);
        let next = FilterState {
            t_s: t_meas_s,
            ee: ee1,
            modes,
            mu: normalised(mu, pr.mode_prob_floor),
            q: UnitQuaternion::from_scaled_axis(dtheta * kr[0]) * q_pred,
            w: w_pred + dtheta * kr[1],
            cov_r: updated_cov(&cov_r_pred, &kr, r_r),
        };
        let finite = next.modes.iter().all(|g| all_finite(g.x.iter()) && all_finite(g.cov.iter()))
            && all_finite(next.mu.iter())
            && all_finite(next.q.coords.iter().chain(next.w.iter()).chain(next.cov_r.iter()));
        if !finite {
            // A numerical failure: start again from the measurement rather than carry a NaN.
            self.state = Some(self.fresh(t_meas_s, p, q_meas));
            return MeasurementStatus::Reset;
        }
        self.state = Some(next);
        MeasurementStatus::Fused
    }

    /// The estimate at `t_now_s`, predicted from the newest fused measurement with the EE at
    /// `t_now_s` (`None` before the first measurement, or for a non-finite time).
    pub fn estimate(&self, t_now_s: f64) -> Option<TrayEstimate> {
        let s = self.state.as_ref()?;
        if !t_now_s.is_finite() {
            return None;
        }
        let age_s = (t_now_s - s.t_s).max(0.0);
        let ee1 = self.ee_at(s.t_s + age_s);
        let ee_pair = s.ee.as_ref().zip(ee1.as_ref());
        let (mut p, mut v) = (Vector3::zeros(), Vector3::zeros());
        for (j, g) in s.modes.iter().enumerate() {
            let (f, u, _) = transition(MODES[j], age_s, ee_pair, &self.params);
            let x = f * g.x + u;
            p += x.fixed_rows::<3>(0) * s.mu[j];
            v += x.fixed_rows::<3>(3) * s.mu[j];
        }
        let (q, w, _) = s.predicted_rotation(age_s, ee_pair, &self.params);
        let est = TrayEstimate { p, q, v, w, age_s, mode_probs: s.mu };
        all_finite(p.iter().chain(v.iter()).chain(w.iter()).chain(q.coords.iter())).then_some(est)
    }
}

/// `mu` scaled to sum to one with every entry at least `floor` (the prior `INITIAL_MODE_PROBS`
/// if it sums to zero).
fn normalised(mut mu: [f64; N_MODES], floor: f64) -> [f64; N_MODES] {
    let total: f64 = mu.iter().sum();
    if !(total.is_finite() && total > 0.0) {
        mu = INITIAL_MODE_PROBS;
    }
    let total: f64 = mu.iter().sum();
    for m in &mut mu {
        *m = (*m / total).max(floor);
    }
    let total: f64 = mu.iter().sum();
    mu.map(|m| m / total)
}
