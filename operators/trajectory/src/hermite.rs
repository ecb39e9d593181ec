//! Piecewise cubic Hermite EE trajectory with a first-order-hold force.

use nalgebra::Vector3;

/// Most knots an [`EeTrajectory`] holds (one more than the longest C3 horizon we run, N = 20,
/// plus the switch knot).
pub const MAX_KNOTS: usize = 32;

/// Bad trajectory data: rejected before it can reach the controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("trajectory has {found} knots; expected 1..={max}")]
    KnotCount { found: usize, max: usize },
    #[error(
        "trajectory knot {index}: {field} is not finite; every time, position, velocity and force must be a finite number"
    )]
    NotFinite { index: usize, field: &'static str },
    #[error("trajectory knot times must increase strictly: t[{index}] = {t_next} s follows {t_prev} s")]
    NotMonotonic { index: usize, t_prev: f64, t_next: f64 },
}

/// Position, velocity, acceleration and force command at one instant (world frame, SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeSample {
    /// EE position, m.
    pub p: Vector3<f64>,
    /// EE velocity, m/s.
    pub v: Vector3<f64>,
    /// EE acceleration feed-forward, m/s^2.
    pub a: Vector3<f64>,
    /// Force the arm should apply through the EE (the OSC's `lambda_des`), N.
    pub f: Vector3<f64>,
}

/// Knots `(t_s, p, v, f)`; `n` of the `MAX_KNOTS` slots are used.
///
/// Between knots the position is the cubic Hermite curve matching `p` and `v` at both ends and
/// the force is linear. Before the first knot the first position is held (zero velocity); after
/// the last knot the last position and force are held, with zero velocity and acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeTrajectory {
    pub n: usize,
    /// Knot times, s, strictly increasing.
    pub t_s: [f64; MAX_KNOTS],
    /// Knot positions, m.
    pub p: [[f64; 3]; MAX_KNOTS],
    /// Knot velocities, m/s.
    pub v: [[f64; 3]; MAX_KNOTS],
    /// Knot forces, N.
    pub f: [[f64; 3]; MAX_KNOTS],
}

impl Default for EeTrajectory {
    fn default() -> Self {
        Self::hold(0.0, [0.0; 3])
    }
}

impl EeTrajectory {
    /// A single knot: hold `p` from `t_s` on, zero velocity and zero force.
    pub fn hold(t_s: f64, p: [f64; 3]) -> Self {
        let mut tr = Self {
            n: 1,
            t_s: [0.0; MAX_KNOTS],
            p: [[0.0; 3]; MAX_KNOTS],
            v: [[0.0; 3]; MAX_KNOTS],
            f: [[0.0; 3]; MAX_KNOTS],
        };
        tr.t_s[0] = t_s;
        tr.p[0] = p;
        tr
    }

    /// Removes all knots (the next [`push`](Self::push) starts a new curve).
    pub fn clear(&mut self) {
        self.n = 0;
    }

    /// Appends a knot; returns `false` (and changes nothing) when the trajectory is full.
    pub fn push(&mut self, t_s: f64, p: [f64; 3], v: [f64; 3], f: [f64; 3]) -> bool {
        if self.n == MAX_KNOTS {
            return false;
        }
        let i = self.n;
        self.t_s[i] = t_s;
        self.p[i] = p;
        self.v[i] = v;
        self.f[i] = f;
        self.n += 1;
        true
    }

    /// Time of the last knot, s.
    pub fn end_time(&self) -> f64 {
        self.t_s[self.n.max(1) - 1]
    }

    /// Checks the knot count, finiteness and strictly increasing times.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if self.n == 0 || self.n > MAX_KNOTS {
            return Err(TrajectoryError::KnotCount { found: self.n, max: MAX_KNOTS });
        }
        for i in 0..self.n {
            let finite = |a: &[f64; 3]| a.iter().all(|x| x.is_finite());
            if !self.t_s[i].is_finite() {
                return Err(TrajectoryError::NotFinite { index: i, field: "t_s" });
            }
            if !finite(&self.p[i]) {
                return Err(TrajectoryError::NotFinite { index: i, field: "p" });
            }
            if !finite(&self.v[i]) {
                return Err(TrajectoryError::NotFinite { index: i, field: "v" });
            }
            if !finite(&self.f[i]) {
                return Err(TrajectoryError::NotFinite { index: i, field: "f" });
            }
            if i > 0 && self.t_s[i] <= self.t_s[i - 1] {
                return Err(TrajectoryError::NotMonotonic { index: i, t_prev: self.t_s[i - 1], t_next: self.t_s[i] });
            }
        }
        Ok(())
    }

    /// Evaluates the trajectory at `t_s`. The trajectory must be valid (see [`validate`](Self::validate)).
    pub fn sample(&self, t_s: f64) -> EeSample {
        debug_assert!(self.n >= 1 && self.n <= MAX_KNOTS);
        let n = self.n;
        let v3 = |a: &[f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let zero = Vector3::zeros();
        if n == 1 || t_s < self.t_s[0] {
            return EeSample { p: v3(&self.p[0]), v: zero, a: zero, f: v3(&self.f[0]) };
        }
        if t_s >= self.t_s[n - 1] {
            return EeSample { p: v3(&self.p[n - 1]), v: zero, a: zero, f: v3(&self.f[n - 1]) };
        }
        // Segment k with t[k] <= t < t[k+1] (n is small: a linear scan is fastest).
        let mut k = 0;
        while self.t_s[k + 1] <= t_s {
            k += 1;
        }
        let h = self.t_s[k + 1] - self.t_s[k];
        let s = (t_s - self.t_s[k]) / h;
        let (p0, p1) = (v3(&self.p[k]), v3(&self.p[k + 1]));
        let (m0, m1) = (v3(&self.v[k]) * h, v3(&self.v[k + 1]) * h);
        let (s2, s3) = (s * s, s * s * s);
        let p =
            p0 * (2.0 * s3 - 3.0 * s2 + 1.0) + m0 * (s3 - 2.0 * s2 + s) + p1 * (-2.0 * s3 + 3.0 * s2) + m1 * (s3 - s2);
        let v = (p0 * (6.0 * s2 - 6.0 * s)
            + m0 * (3.0 * s2 - 4.0 * s + 1.0)
            + p1 * (-6.0 * s2 + 6.0 * s)
            + m1 * (3.0 * s2 - 2.0 * s))
            / h;
        let a = (p0 * (12.0 * s - 6.0) + m0 * (6.0 * s - 4.0) + p1 * (6.0 - 12.0 * s) + m1 * (6.0 * s - 2.0)) / (h * h);
        let f = v3(&self.f[k]) * (1.0 - s) + v3(&self.f[k + 1]) * s;
        EeSample { p, v, a, f }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Knot = (f64, [f64; 3], [f64; 3], [f64; 3]);

    fn traj(knots: &[Knot]) -> EeTrajectory {
        let mut t = EeTrajectory::hold(0.0, [0.0; 3]);
        t.clear();
        for &(ts, p, v, f) in knots {
            assert!(t.push(ts, p, v, f));
        }
        t
    }

    #[test]
    fn hermite_reproduces_a_cubic_exactly() {
        // p(t) = 1 + 2t - t^2 + 0.5 t^3 on x; a cubic is represented exactly by Hermite knots.
        let p = |t: f64| 1.0 + 2.0 * t - t * t + 0.5 * t * t * t;
        let v = |t: f64| 2.0 - 2.0 * t + 1.5 * t * t;
        let a = |t: f64| -2.0 + 3.0 * t;
        let knots: Vec<_> =
            [0.0, 0.1, 0.25, 0.4].iter().map(|&t| (t, [p(t), 0.0, 0.0], [v(t), 0.0, 0.0], [t, 0.0, 0.0])).collect();
        let tr = traj(&knots);
        tr.validate().unwrap();
        for i in 0..=40 {
            let t = 0.01 * i as f64;
            let s = tr.sample(t);
            assert!((s.p.x - p(t)).abs() < 1e-12, "p at {t}");
            if t > 0.0 && t < 0.4 {
                assert!((s.v.x - v(t)).abs() < 1e-10, "v at {t}");
                assert!((s.a.x - a(t)).abs() < 1e-8, "a at {t}");
                assert!((s.f.x - t).abs() < 1e-12, "force is the linear interpolation");
            }
        }
    }

    #[test]
    fn velocity_and_acceleration_are_derivatives_of_position() {
        let tr = traj(&[
            (0.0, [0.5, 0.0, 0.45], [0.0, 0.0, 0.0], [0.0; 3]),
            (0.075, [0.48, 0.01, 0.46], [-0.4, 0.1, 0.2], [0.0; 3]),
            (0.15, [0.46, 0.0, 0.47], [-0.2, -0.1, 0.0], [0.0; 3]),
        ]);
        let h = 1e-6;
        for i in 1..30 {
            let t = 0.005 * i as f64 + 0.0013; // off the knots, where the acceleration jumps
            let (sm, s0, sp) = (tr.sample(t - h), tr.sample(t), tr.sample(t + h));
            assert!(((sp.p - sm.p) / (2.0 * h) - s0.v).norm() < 1e-6);
            assert!(((sp.v - sm.v) / (2.0 * h) - s0.a).norm() < 1e-4);
        }
        // Position and velocity are continuous across the interior knot.
        let (a, b) = (tr.sample(0.075 - 1e-9), tr.sample(0.075 + 1e-9));
        assert!((a.p - b.p).norm() < 1e-8 && (a.v - b.v).norm() < 1e-6);
    }

    #[test]
    fn outside_the_knots_the_ends_are_held_still() {
        let tr = traj(&[
            (1.0, [1.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, 0.0, 5.0]),
            (2.0, [2.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, 0.0, 7.0]),
        ]);
        let before = tr.sample(0.5);
        assert_eq!(before.p, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(before.v, Vector3::zeros());
        let after = tr.sample(3.0);
        assert_eq!(after.p, Vector3::new(2.0, 2.0, 3.0));
        assert_eq!(after.v, Vector3::zeros());
        assert_eq!(after.f, Vector3::new(0.0, 0.0, 7.0));
    }

    #[test]
    fn validation_rejects_nan_disorder_and_empty() {
        let mut tr = traj(&[(0.0, [0.0; 3], [0.0; 3], [0.0; 3]), (0.1, [0.0; 3], [0.0; 3], [0.0; 3])]);
        tr.validate().unwrap();
        tr.p[1][2] = f64::NAN;
        assert_eq!(tr.validate(), Err(TrajectoryError::NotFinite { index: 1, field: "p" }));
        tr.p[1][2] = 0.0;
        tr.t_s[1] = 0.0;
        assert!(matches!(tr.validate(), Err(TrajectoryError::NotMonotonic { index: 1, .. })));
        tr.n = 0;
        assert!(matches!(tr.validate(), Err(TrajectoryError::KnotCount { found: 0, .. })));
        tr.n = MAX_KNOTS + 1;
        assert!(matches!(tr.validate(), Err(TrajectoryError::KnotCount { .. })));
    }
}
