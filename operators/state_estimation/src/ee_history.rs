//! A short, preallocated history of the EE state, so that a delayed tray measurement captured at
//! `t_m` can be related to where the palm was at `t_m`.

use crate::EeState;

/// One EE state at time `t_s` (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeSample {
    pub t_s: f64,
    pub ee: EeState,
}

/// What happened to a pushed sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EePush {
    Stored,
    /// Not after the newest stored sample: not stored.
    RejectedNotNewer,
    /// NaN or infinite time or state: not stored.
    RejectedInvalid,
}

/// Ring buffer of the newest `capacity` EE samples, in time order. Sized once; `push` and `at`
/// allocate nothing.
#[derive(Debug, Clone)]
pub struct EeHistory {
    buf: Vec<EeSample>,
    /// Index of the oldest sample.
    head: usize,
    len: usize,
}

impl EeHistory {
    /// `capacity` samples (at least 2): at 1 kHz, 1000 hold one second.
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(2);
        Self { buf: Vec::with_capacity(capacity), head: 0, len: 0 }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn get(&self, k: usize) -> &EeSample {
        debug_assert!(k < self.len);
        &self.buf[(self.head + k) % self.buf.capacity()]
    }

    /// The newest sample.
    pub fn latest(&self) -> Option<&EeSample> {
        (self.len > 0).then(|| self.get(self.len - 1))
    }

    /// The oldest sample still held.
    pub fn oldest(&self) -> Option<&EeSample> {
        (self.len > 0).then(|| self.get(0))
    }

    /// Appends a sample newer than the newest one (the oldest drops out when full).
    pub fn push(&mut self, t_s: f64, ee: EeState) -> EePush {
        if !t_s.is_finite() || !ee.is_finite() {
            return EePush::RejectedInvalid;
        }
        if self.latest().is_some_and(|l| t_s <= l.t_s) {
            return EePush::RejectedNotNewer;
        }
        let s = EeSample { t_s, ee };
        let cap = self.buf.capacity();
        if self.buf.len() < cap {
            self.buf.push(s); // within the reserved capacity: no allocation
            self.len += 1;
        } else {
            let tail = (self.head + self.len) % cap;
            self.buf[tail] = s;
            if self.len == cap {
                self.head = (self.head + 1) % cap;
            } else {
                self.len += 1;
            }
        }
        EePush::Stored
    }

    /// The EE at `t_s`: interpolated between the two samples around it (linear in position and
    /// velocities, spherical in orientation); the newest sample for `t_s` past it (the EE held
    /// for the fraction of a tick a measurement can be ahead of the joint state). `None` when
    /// empty, `t_s` is not finite, or `t_s` is older than the oldest sample (the EE there is
    /// unknown).
    pub fn at(&self, t_s: f64) -> Option<EeSample> {
        let (first, last) = (self.oldest()?, self.latest()?);
        if !t_s.is_finite() || t_s < first.t_s {
            return None;
        }
        if t_s >= last.t_s {
            return Some(*last);
        }
        // Binary search for the last sample at or before t_s: get(lo).t_s <= t_s < get(hi).t_s.
        let (mut lo, mut hi) = (0, self.len - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.get(mid).t_s <= t_s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (a, b) = (self.get(lo), self.get(hi));
        let s = (t_s - a.t_s) / (b.t_s - a.t_s);
        let lerp = |x: &nalgebra::Vector3<f64>, y: &nalgebra::Vector3<f64>| x + (y - x) * s;
        Some(EeSample {
            t_s,
            ee: EeState {
                p: lerp(&a.ee.p, &b.ee.p),
                r: a.ee.r.try_slerp(&b.ee.r, s, 1e-12).unwrap_or(a.ee.r),
                v: lerp(&a.ee.v, &b.ee.v),
                w: lerp(&a.ee.w, &b.ee.w),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    fn ee_at(t: f64) -> EeState {
        EeState {
            p: Vector3::new(t, 2.0 * t, 0.0),
            r: UnitQuaternion::from_scaled_axis(Vector3::z() * t),
            v: Vector3::new(1.0, 2.0, 0.0),
            w: Vector3::z(),
        }
    }

    #[test]
    fn interpolates_wraps_and_forgets_the_oldest() {
        let mut h = EeHistory::with_capacity(10);
        assert!(h.at(0.0).is_none());
        for k in 0..25 {
            assert_eq!(h.push(0.001 * k as f64, ee_at(0.001 * k as f64)), EePush::Stored);
        }
        assert_eq!(h.len(), 10);
        assert!((h.oldest().unwrap().t_s - 0.015).abs() < 1e-12, "the oldest 15 dropped out");
        assert!(h.at(0.0149).is_none(), "older than the history: unknown");
        let s = h.at(0.0183).unwrap();
        assert!((s.ee.p - Vector3::new(0.0183, 0.0366, 0.0)).norm() < 1e-12);
        assert!((s.ee.r.angle() - 0.0183).abs() < 1e-12);
        assert_eq!(h.at(1.0).unwrap().ee, ee_at(0.024), "past the newest: held");
        assert_eq!(h.push(0.024, ee_at(0.0)), EePush::RejectedNotNewer);
        assert_eq!(h.push(f64::NAN, ee_at(0.0)), EePush::RejectedInvalid);
        let mut bad = ee_at(0.03);
        bad.v.x = f64::INFINITY;
        assert_eq!(h.push(0.03, bad), EePush::RejectedInvalid);
        assert!(h.at(f64::NAN).is_none());
    }
}
