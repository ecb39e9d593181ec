//! The EE trajectory the setpoints are sampled from: a short, fixed-capacity sequence of knots
//! `(t, p, v, f)` of EE position, velocity and force.
//!
//! Between two knots ([`Interpolation::Hermite`], ours) the position is the cubic Hermite curve
//! matching position and velocity at both ends; velocity and acceleration are its exact
//! derivatives. [`Interpolation::FirstOrderHold`] is the paper's authors' (`c3-dairlib-notes.md`
//! 3.5, the submission's code): the position linear between knots, the velocity its slope, the
//! acceleration the planned velocities' finite difference `(v_{k+1} - v_k) / h`. The force is
//! linear in both. Before
//! the first knot and after the last, the end position and force are held with zero velocity and
//! acceleration (the generator decides when a plan has expired, not the curve).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// How an [`EeTrajectory`] runs between its knots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Cubic Hermite through positions and velocities, its exact derivatives (ours, default).
    #[default]
    Hermite,
    /// Linear position, its slope as velocity, the planned velocities' finite difference as
    /// acceleration (the paper's authors' `FirstOrderHold`).
    FirstOrderHold,
}

/// Capacity of an [`EeTrajectory`] (knots): a C3 horizon of up to 15 knots plus the switch knot.
pub const EE_TRAJECTORY_MAX_KNOTS: usize = 16;

/// Why a trajectory was rejected. `Copy` so that recording it never allocates.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error, Serialize)]
pub enum TrajectoryError {
    /// Wrong number of knots.
    #[error(
        "EE trajectory has {found} knots, expected 1..={max}; send at least one knot and split \
         longer plans"
    )]
    KnotCount {
        /// Knots found.
        found: usize,
        /// Capacity.
        max: usize,
    },
    /// A value is NaN or infinite.
    #[error("EE trajectory knot {knot}: `{field}` is not finite; expected finite SI values")]
    NonFinite {
        /// Knot index.
        knot: usize,
        /// The field.
        field: &'static str,
    },
    /// Knot times do not strictly increase.
    #[error(
        "EE trajectory knot {knot}: time {t_s} s does not follow {t_prev_s} s; times must \
         strictly increase"
    )]
    NonMonotonicTime {
        /// Knot index.
        knot: usize,
        /// Its time.
        t_s: f64,
        /// The previous knot's time.
        t_prev_s: f64,
    },
}

/// An EE reference trajectory of up to [`EE_TRAJECTORY_MAX_KNOTS`] knots, stored inline (fixed
/// size: copying it never allocates). Fields are public so that a test or a tool can fill it;
/// [`EeTrajectory::validate`] checks it. All vectors in world coordinates, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EeTrajectory {
    /// Number of valid knots (1..=[`EE_TRAJECTORY_MAX_KNOTS`]); the slots after it are ignored.
    pub n: usize,
    /// Knot times, s, strictly increasing (the clock of the tick's `t_s`).
    pub t_s: [f64; EE_TRAJECTORY_MAX_KNOTS],
    /// EE positions `p_w_ee` (origin of the EE frame), m.
    pub p: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
    /// EE velocities, m/s.
    pub v: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
    /// Force the EE exerts on the environment (C3's `u_lcs`, the OSC's `lambda_des`; e.g.
    /// `[0, 0, m g]` to carry a mass m), N.
    pub f: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
    /// Between the knots.
    pub interpolation: Interpolation,
}

impl Default for EeTrajectory {
    /// The empty (invalid) trajectory; fill it with [`EeTrajectory::push`].
    fn default() -> Self {
        Self {
            n: 0,
            t_s: [0.0; EE_TRAJECTORY_MAX_KNOTS],
            p: [[0.0; 3]; EE_TRAJECTORY_MAX_KNOTS],
            v: [[0.0; 3]; EE_TRAJECTORY_MAX_KNOTS],
            f: [[0.0; 3]; EE_TRAJECTORY_MAX_KNOTS],
            interpolation: Interpolation::Hermite,
        }
    }
}

/// The EE reference evaluated at one time: `p(t)`, its derivatives and the force.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct EeSample {
    /// Desired position, m.
    pub p: Vector3<f64>,
    /// Desired velocity, m/s.
    pub v: Vector3<f64>,
    /// Desired acceleration (feed-forward), m/s^2.
    pub a: Vector3<f64>,
    /// Desired EE force on the environment, N.
    pub f: Vector3<f64>,
}

impl EeTrajectory {
    /// A single knot: hold `p` from `t_s` on, zero velocity and zero force.
    pub fn hold(t_s: f64, p: [f64; 3]) -> Self {
        let mut tr = Self::default();
        tr.t_s[0] = t_s;
        tr.p[0] = p;
        tr.n = 1;
        tr
    }

    /// Removes all knots (the next [`EeTrajectory::push`] starts a new curve).
    pub fn clear(&mut self) {
        self.n = 0;
    }

    /// Appends a knot (no check; see [`EeTrajectory::validate`]). Returns
    /// [`TrajectoryError::KnotCount`] when full.
    pub fn push(&mut self, t_s: f64, p: [f64; 3], v: [f64; 3], f: [f64; 3]) -> Result<(), TrajectoryError> {
        let i = self.n;
        if i >= EE_TRAJECTORY_MAX_KNOTS {
            return Err(TrajectoryError::KnotCount { found: i + 1, max: EE_TRAJECTORY_MAX_KNOTS });
        }
        self.t_s[i] = t_s;
        self.p[i] = p;
        self.v[i] = v;
        self.f[i] = f;
        self.n += 1;
        Ok(())
    }

    /// A trajectory holding position `p` with force `f` over `[t0_s, t1_s]`.
    pub fn constant(p: [f64; 3], f: [f64; 3], t0_s: f64, t1_s: f64) -> Result<Self, TrajectoryError> {
        let mut tr = Self::default();
        tr.push(t0_s, p, [0.0; 3], f)?;
        tr.push(t1_s, p, [0.0; 3], f)?;
        tr.validate()?;
        Ok(tr)
    }

    /// Checks the knot count, finiteness and strictly increasing times.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if self.n == 0 || self.n > EE_TRAJECTORY_MAX_KNOTS {
            return Err(TrajectoryError::KnotCount { found: self.n, max: EE_TRAJECTORY_MAX_KNOTS });
        }
        let finite = |a: &[f64; 3]| a.iter().all(|x| x.is_finite());
        for i in 0..self.n {
            let bad = if !self.t_s[i].is_finite() {
                Some("t_s")
            } else if !finite(&self.p[i]) {
                Some("p")
            } else if !finite(&self.v[i]) {
                Some("v")
            } else if !finite(&self.f[i]) {
                Some("f")
            } else {
                None
            };
            if let Some(field) = bad {
                return Err(TrajectoryError::NonFinite { knot: i, field });
            }
            if i > 0 && self.t_s[i] <= self.t_s[i - 1] {
                return Err(TrajectoryError::NonMonotonicTime { knot: i, t_s: self.t_s[i], t_prev_s: self.t_s[i - 1] });
            }
        }
        Ok(())
    }

    /// Time of the last knot, s: the trajectory has expired after it.
    pub fn end_s(&self) -> f64 {
        if self.n == 0 { f64::NEG_INFINITY } else { self.t_s[self.n.min(EE_TRAJECTORY_MAX_KNOTS) - 1] }
    }

    /// The reference at `t_s`. Requires a valid trajectory. Outside the knots the end positions
    /// and forces are held with zero velocity and acceleration.
    pub fn evaluate(&self, t_s: f64) -> EeSample {
        debug_assert!(self.validate().is_ok(), "evaluate on an invalid trajectory");
        let n = self.n;
        let v3 = |a: &[f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let still = |i: usize| EeSample { p: v3(&self.p[i]), f: v3(&self.f[i]), ..EeSample::default() };
        if n == 1 || t_s < self.t_s[0] {
            return still(0);
        }
        if t_s >= self.t_s[n - 1] {
            return still(n - 1);
        }
        // Segment k with t[k] <= t < t[k+1].
        let k = self.t_s[..n].partition_point(|&t| t <= t_s) - 1;
        let h = self.t_s[k + 1] - self.t_s[k];
        let s = (t_s - self.t_s[k]) / h;
        let (p0, p1) = (v3(&self.p[k]), v3(&self.p[k + 1]));
        let (f0, f1) = (v3(&self.f[k]), v3(&self.f[k + 1]));
        if self.interpolation == Interpolation::FirstOrderHold {
            let a = (v3(&self.v[k + 1]) - v3(&self.v[k])) / h;
            return EeSample { p: p0 + (p1 - p0) * s, v: (p1 - p0) / h, a, f: f0 + (f1 - f0) * s };
        }
        let (m0, m1) = (v3(&self.v[k]) * h, v3(&self.v[k + 1]) * h);
        let (s2, s3) = (s * s, s * s * s);
        // Cubic Hermite in the form p0 + (p1 - p0) b_p + m0 b_m0 + m1 b_m1 (exact for constant
        // data), and its first two derivatives in s.
        let d = p1 - p0;
        let b = [-2.0 * s3 + 3.0 * s2, s3 - 2.0 * s2 + s, s3 - s2];
        let db = [-6.0 * s2 + 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0, 3.0 * s2 - 2.0 * s];
        let ddb = [6.0 - 12.0 * s, 6.0 * s - 4.0, 6.0 * s - 2.0];
        let comb = |w: &[f64; 3]| d * w[0] + m0 * w[1] + m1 * w[2];
        EeSample { p: p0 + comb(&b), v: comb(&db) / h, a: comb(&ddb) / (h * h), f: f0 + (f1 - f0) * s }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cubic is reproduced exactly by the Hermite interpolant of its own knot values and
    /// velocities (closed-form oracle), acceleration included.
    #[test]
    fn hermite_reproduces_a_cubic() {
        let c = [0.3, -1.2, 0.7, 2.0];
        let p = |t: f64| c[0] + c[1] * t + c[2] * t * t + c[3] * t * t * t;
        let v = |t: f64| c[1] + 2.0 * c[2] * t + 3.0 * c[3] * t * t;
        let a = |t: f64| 2.0 * c[2] + 6.0 * c[3] * t;
        let mut tr = EeTrajectory::default();
        for t in [0.1, 0.35, 0.4, 0.9] {
            tr.push(t, [p(t), -p(t), 2.0 * p(t)], [v(t), -v(t), 2.0 * v(t)], [t, 0.0, 10.0]).unwrap();
        }
        tr.validate().unwrap();
        for i in 0..100 {
            let t = 0.1 + 0.8 * (i as f64 + 0.5) / 100.0;
            let r = tr.evaluate(t);
            assert!((r.p.x - p(t)).abs() < 1e-12 && (r.p.z - 2.0 * p(t)).abs() < 1e-12, "t {t}");
            assert!((r.v.x - v(t)).abs() < 1e-10 && (r.v.y + v(t)).abs() < 1e-10, "t {t}");
            assert!((r.a.x - a(t)).abs() < 1e-8, "t {t}: {} vs {}", r.a.x, a(t));
            assert!((r.f.x - t).abs() < 1e-12 && r.f.z == 10.0);
        }
        // At a knot time the curve's own derivatives are used (a window starting now).
        let at_knot = tr.evaluate(0.35);
        assert!((at_knot.v.x - v(0.35)).abs() < 1e-10 && (at_knot.a.x - a(0.35)).abs() < 1e-8);
        let at_start = tr.evaluate(0.1);
        assert!((at_start.v.x - v(0.1)).abs() < 1e-10 && (at_start.a.x - a(0.1)).abs() < 1e-8);
        // Held still outside.
        let before = tr.evaluate(0.0);
        assert_eq!((before.p.x, before.v, before.a), (p(0.1), Vector3::zeros(), Vector3::zeros()));
        assert_eq!(tr.evaluate(2.0).p.x, p(0.9));
        assert_eq!(tr.end_s(), 0.9);
    }

    /// The authors' first-order hold: linear positions, their slope, the velocities' finite
    /// difference (closed forms on two segments).
    #[test]
    fn first_order_hold_is_linear_with_the_planned_acceleration() {
        let mut tr = EeTrajectory { interpolation: Interpolation::FirstOrderHold, ..Default::default() };
        tr.push(0.0, [0.0, 0.0, 0.5], [0.0, 0.0, 0.0], [0.0, 0.0, 4.0]).unwrap();
        tr.push(0.1, [0.01, 0.0, 0.5], [0.2, 0.0, 0.0], [0.0, 0.0, 6.0]).unwrap();
        tr.push(0.3, [0.05, 0.0, 0.5], [0.2, 0.0, 0.0], [0.0, 0.0, 6.0]).unwrap();
        let r = tr.evaluate(0.025);
        assert!((r.p.x - 0.0025).abs() < 1e-15 && (r.v.x - 0.1).abs() < 1e-12, "{r:?}");
        assert!((r.a.x - 2.0).abs() < 1e-12 && (r.f.z - 4.5).abs() < 1e-12, "{r:?}");
        let r = tr.evaluate(0.2);
        assert!((r.p.x - 0.03).abs() < 1e-15 && (r.v.x - 0.2).abs() < 1e-12 && r.a.x.abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn bad_trajectories_are_rejected_with_the_reason() {
        let mut tr = EeTrajectory::default();
        assert_eq!(tr.validate(), Err(TrajectoryError::KnotCount { found: 0, max: EE_TRAJECTORY_MAX_KNOTS }));
        tr.push(0.0, [0.0; 3], [0.0; 3], [0.0; 3]).unwrap();
        tr.push(1.0, [0.0; 3], [0.0; 3], [0.0; 3]).unwrap();
        tr.push(1.0, [0.0; 3], [0.0; 3], [0.0; 3]).unwrap();
        assert_eq!(tr.validate(), Err(TrajectoryError::NonMonotonicTime { knot: 2, t_s: 1.0, t_prev_s: 1.0 }));
        tr.t_s[2] = 2.0;
        tr.validate().unwrap();
        tr.f[1][1] = f64::NAN;
        assert_eq!(tr.validate(), Err(TrajectoryError::NonFinite { knot: 1, field: "f" }));
        tr.f[1][1] = 0.0;
        tr.n = EE_TRAJECTORY_MAX_KNOTS + 3;
        assert!(matches!(tr.validate(), Err(TrajectoryError::KnotCount { .. })));
        let mut full = EeTrajectory::default();
        for i in 0..EE_TRAJECTORY_MAX_KNOTS {
            full.push(i as f64, [0.0; 3], [0.0; 3], [0.0; 3]).unwrap();
        }
        assert!(full.push(99.0, [0.0; 3], [0.0; 3], [0.0; 3]).is_err());
    }
}
