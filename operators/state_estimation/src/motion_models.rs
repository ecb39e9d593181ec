//! The tray's position and velocity under three motion models, mixed as an interacting multiple
//! model (IMM) filter: the tray **slides or flies** (constant velocity, driven by white
//! acceleration), **rests** (still in the world), or **sticks to the palm** (moves with the EE,
//! whose motion the encoders give at 1 kHz, at a nearly constant offset).
//!
//! The state of each model is `[p, v]` per axis (world frame) at the capture time of the newest
//! fused pose, with a 2 x 2 covariance per axis. A pose captured at `t_m` is fused by mixing the
//! models (IMM step 1: each model starts from the probability-weighted blend of all, by the
//! Markov switching probabilities), predicting each to `t_m` by its own law (for sticking: the
//! EE's displacement between the two capture times, from the EE history), a Kalman update with
//! `H = [1 0]`, and the model probabilities updated by each model's likelihood of the pose.
//! The estimate at the present is each model's prediction to now (for sticking: with the EE's
//! position and velocity *now*, so the estimate follows the palm without the camera's delay),
//! blended by the probabilities. With one model (`constant_velocity`) this is exactly the
//! constant-velocity Kalman filter.

use nalgebra::{Matrix2, Vector2, Vector3};

/// A motion model of the tray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Motion {
    /// Constant velocity, white acceleration of spectral density `accel_psd`.
    Slides,
    /// At rest in the world (random walk of density `rest_psd`).
    Rests,
    /// At a fixed offset from the EE (random walk of density `stick_psd`).
    Sticks,
}

/// The EE's position and velocity at one instant (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EeSample {
    pub t_s: f64,
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
}

/// The EE's recent motion: a ring of samples preallocated at construction (no allocation while
/// running), long enough to reach back past the pose pipeline's latency.
#[derive(Debug, Clone)]
pub(crate) struct EeHistory {
    buf: Vec<EeSample>,
    /// Index of the newest sample.
    head: usize,
    len: usize,
}

impl EeHistory {
    pub(crate) fn new(capacity: usize) -> EeHistory {
        let zero = EeSample { t_s: 0.0, p: Vector3::zeros(), v: Vector3::zeros() };
        EeHistory { buf: vec![zero; capacity.max(2)], head: 0, len: 0 }
    }

    /// Adds a sample; one not newer than the newest replaces nothing and is ignored.
    pub(crate) fn push(&mut self, s: EeSample) {
        if self.len > 0 && s.t_s <= self.buf[self.head].t_s {
            return;
        }
        self.head = (self.head + 1) % self.buf.len();
        self.buf[self.head] = s;
        self.len = (self.len + 1).min(self.buf.len());
    }

    pub(crate) fn latest(&self) -> Option<EeSample> {
        (self.len > 0).then(|| self.buf[self.head])
    }

    /// The EE at `t_s`, linearly interpolated between the samples around it (the oldest or the
    /// newest sample outside the recorded span).
    pub(crate) fn at(&self, t_s: f64) -> Option<EeSample> {
        let newest = self.latest()?;
        if t_s >= newest.t_s {
            return Some(newest);
        }
        let n = self.buf.len();
        let mut later = newest;
        for k in 1..self.len {
            let s = self.buf[(self.head + n - k) % n];
            if s.t_s <= t_s {
                let a = (t_s - s.t_s) / (later.t_s - s.t_s);
                return Some(EeSample { t_s, p: s.p.lerp(&later.p, a), v: s.v.lerp(&later.v, a) });
            }
            later = s;
        }
        Some(later)
    }
}

/// Noise and switching settings of the models (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ModelNoise {
    pub accel_psd: f64,
    pub rest_psd: f64,
    pub stick_psd: f64,
    /// Standard deviation of the velocity a resting or sticking tray has beyond the model, m/s.
    pub held_velocity_std: f64,
    /// Probability per fused pose of leaving a model (shared among the others).
    pub switch_probability: f64,
}

/// One model's Gaussian.
#[derive(Debug, Clone, Copy)]
struct Belief {
    p: Vector3<f64>,
    v: Vector3<f64>,
    cov: [Matrix2<f64>; 3],
}

/// The models, their beliefs and probabilities, at the capture time `t_s` of the newest pose.
#[derive(Debug, Clone)]
pub(crate) struct MotionFilter {
    models: &'static [Motion],
    beliefs: [Belief; 3],
    prob: [f64; 3],
    t_s: f64,
    /// The EE when the newest pose was captured (the sticking model's reference).
    ee_at_state: Option<EeSample>,
}

/// Position-and-velocity prediction and its per-axis covariance.
#[derive(Debug, Clone, Copy)]
struct Predicted {
    p: Vector3<f64>,
    v: Vector3<f64>,
    cov: [Matrix2<f64>; 3],
}

fn cv_noise(dt: f64, psd: f64) -> Matrix2<f64> {
    psd * Matrix2::new(dt * dt * dt / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt)
}

impl MotionFilter {
    /// Starts every model at position `p`, at rest, with position variance `r_p` per axis.
    pub(crate) fn new(models: &'static [Motion], t_s: f64, p: Vector3<f64>, r_p: f64, ee: Option<EeSample>) -> Self {
        let b = Belief { p, v: Vector3::zeros(), cov: [Matrix2::new(r_p, 0.0, 0.0, 1.0); 3] };
        let mut prob = [0.0; 3];
        prob[..models.len()].fill(1.0 / models.len() as f64);
        MotionFilter { models, beliefs: [b; 3], prob, t_s, ee_at_state: ee }
    }

    pub(crate) fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Probability of each model (in the order of `models`).
    pub(crate) fn probability(&self, m: Motion) -> f64 {
        self.models.iter().position(|x| *x == m).map_or(0.0, |i| self.prob[i])
    }

    /// Model `m`'s prediction from belief `b` (at `self.t_s`) to `t_s`; `ee_now` is the EE at
    /// `t_s`. Without EE samples the sticking model predicts what resting does.
    fn predict(&self, m: Motion, b: &Belief, t_s: f64, ee_now: Option<EeSample>, n: &ModelNoise) -> Predicted {
        let dt = (t_s - self.t_s).max(0.0);
        let held = |psd: f64, dp: Vector3<f64>, v: Vector3<f64>| Predicted {
            p: b.p + dp,
            v,
            cov: b.cov.map(|c| Matrix2::new(c[(0, 0)] + psd * dt, 0.0, 0.0, n.held_velocity_std.powi(2))),
        };
        match m {
            Motion::Slides => {
                let f = Matrix2::new(1.0, dt, 0.0, 1.0);
                Predicted {
                    p: b.p + b.v * dt,
                    v: b.v,
                    cov: b.cov.map(|c| f * c * f.transpose() + cv_noise(dt, n.accel_psd)),
                }
            }
            Motion::Rests => held(n.rest_psd, Vector3::zeros(), Vector3::zeros()),
            Motion::Sticks => match (self.ee_at_state, ee_now) {
                (Some(e0), Some(e1)) => held(n.stick_psd, e1.p - e0.p, e1.v),
                _ => held(n.rest_psd, Vector3::zeros(), Vector3::zeros()),
            },
        }
    }

    /// The blended prediction to `t_s` (the jump gate's reference).
    pub(crate) fn predicted_position(&self, t_s: f64, ee: Option<EeSample>, n: &ModelNoise) -> Vector3<f64> {
        let mut p = Vector3::zeros();
        for (i, &m) in self.models.iter().enumerate() {
            p += self.prob[i] * self.predict(m, &self.beliefs[i], t_s, ee, n).p;
        }
        p
    }

    /// Fuses position `z` captured at `t_s` (> the state's time) with measurement variance `r`;
    /// `ee` is the EE at `t_s`.
    pub(crate) fn fuse(&mut self, t_s: f64, z: Vector3<f64>, r: f64, ee: Option<EeSample>, n: &ModelNoise) {
        let k = self.models.len();
        // 1. mixing: model j starts from the blend of all models, weighted by P(i before | j now)
        let stay = if k > 1 { 1.0 - n.switch_probability } else { 1.0 };
        let leave = if k > 1 { n.switch_probability / (k - 1) as f64 } else { 0.0 };
        let pi = |i: usize, j: usize| if i == j { stay } else { leave };
        let mut c = [0.0; 3];
        let mut mixed = self.beliefs;
        for j in 0..k {
            c[j] = (0..k).map(|i| pi(i, j) * self.prob[i]).sum();
            let w: [f64; 3] =
                std::array::from_fn(|i| if i < k && c[j] > 0.0 { pi(i, j) * self.prob[i] / c[j] } else { 0.0 });
            let p0: Vector3<f64> = (0..k).map(|i| w[i] * self.beliefs[i].p).sum();
            let v0: Vector3<f64> = (0..k).map(|i| w[i] * self.beliefs[i].v).sum();
            let cov = std::array::from_fn(|a| {
                (0..k)
                    .map(|i| {
                        let b = &self.beliefs[i];
                        let d = Vector2::new(b.p[a] - p0[a], b.v[a] - v0[a]);
                        w[i] * (b.cov[a] + d * d.transpose())
                    })
                    .sum()
            });
            mixed[j] = Belief { p: p0, v: v0, cov };
        }
        // 2-4. predict, update, likelihood
        let mut log_l = [f64::NEG_INFINITY; 3];
        for j in 0..k {
            let pr = self.predict(self.models[j], &mixed[j], t_s, ee, n);
            let mut b = Belief { p: pr.p, v: pr.v, cov: pr.cov };
            let mut ll = 0.0;
            for a in 0..3 {
                let cv = pr.cov[a];
                let s = cv[(0, 0)] + r;
                let y = z[a] - pr.p[a];
                let gain = Vector2::new(cv[(0, 0)] / s, cv[(1, 0)] / s);
                b.p[a] += gain[0] * y;
                b.v[a] += gain[1] * y;
                // Joseph form with H = [1 0].
                let ikh = Matrix2::new(1.0 - gain[0], 0.0, -gain[1], 1.0);
                let p = ikh * cv * ikh.transpose() + gain * gain.transpose() * r;
                b.cov[a] = 0.5 * (p + p.transpose());
                ll -= 0.5 * (y * y / s + (2.0 * std::f64::consts::PI * s).ln());
            }
            self.beliefs[j] = b;
            log_l[j] = ll + c[j].max(1e-300).ln();
        }
        let top = log_l[..k].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = log_l[..k].iter().map(|l| (l - top).exp()).sum();
        for (prob, l) in self.prob.iter_mut().zip(&log_l[..k]) {
            *prob = (l - top).exp() / total;
        }
        self.t_s = t_s;
        self.ee_at_state = ee;
    }

    /// Position and velocity at `t_s` (>= the state's time), the EE then being `ee`; the
    /// sliding model extrapolates at most `max_dt_s`.
    pub(crate) fn estimate(
        &self,
        t_s: f64,
        ee: Option<EeSample>,
        max_dt_s: f64,
        n: &ModelNoise,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (mut p, mut v) = (Vector3::zeros(), Vector3::zeros());
        for (i, &m) in self.models.iter().enumerate() {
            let t = if m == Motion::Slides { t_s.min(self.t_s + max_dt_s) } else { t_s };
            let pr = self.predict(m, &self.beliefs[i], t, ee, n);
            p += self.prob[i] * pr.p;
            v += self.prob[i] * pr.v;
        }
        (p, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_history_interpolates_and_holds_its_ends() {
        let mut h = EeHistory::new(4);
        assert!(h.at(0.0).is_none());
        for k in 0..6 {
            let t = k as f64 * 0.001;
            h.push(EeSample { t_s: t, p: Vector3::new(t, 0.0, 0.0), v: Vector3::new(1.0, 0.0, 0.0) });
        }
        // 4 samples kept: t = 2, 3, 4, 5 ms
        assert!((h.at(0.0035).unwrap().p.x - 0.0035).abs() < 1e-15);
        assert_eq!(h.at(0.001).unwrap().p.x, 0.002, "older than the ring: its oldest sample");
        assert_eq!(h.at(1.0).unwrap().p.x, 0.005);
        h.push(EeSample { t_s: 0.004, p: Vector3::zeros(), v: Vector3::zeros() });
        assert_eq!(h.latest().unwrap().t_s, 0.005, "an older sample is ignored");
    }
}
