//! The simulator's motion capture: the true tray pose sampled at a rate and delivered a fixed
//! latency later (the tracking system's processing and transport), in either clock. Samples keep
//! coming at the rate while earlier ones are on their way: a pipelined delay, none is lost to it.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::camera::FrameClock;

/// Motion-capture output: the true tray pose at a rate (the paper's hardware: 10 Hz).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MocapParams {
    /// Publish poses on `mocap`. Default false (the camera is used).
    pub enabled: bool,
    /// Rate, Hz. Default 10.
    pub rate_hz: f64,
    /// Delay from the instant a pose describes to its delivery (the system's tracking and
    /// transport), s, in either clock; poses keep coming at the rate meanwhile. Default 0.03.
    pub latency_s: f64,
}

impl Default for MocapParams {
    fn default() -> Self {
        Self { enabled: false, rate_hz: 10.0, latency_s: 0.03 }
    }
}

/// A motion-capture pose: the instant it shows (its stamp) and the pose then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MocapSample {
    /// The instant the pose shows, ns of graph time.
    pub stamp_ns: u64,
    /// Tray position in the world, m.
    pub p: [f64; 3],
    /// Tray orientation in the world (w, x, y, z).
    pub q_wxyz: [f64; 4],
}

/// Samples the pose at the rate and hands each sample back once its latency has passed.
pub struct Mocap {
    clock: FrameClock,
    /// Samples taken and not yet delivered, oldest first, with their delivery times; its
    /// capacity holds the whole latency, so a tick never allocates.
    pending: VecDeque<(u64, MocapSample)>,
}

impl Mocap {
    /// `rate_hz` > 0 and `latency_s` >= 0 (the operator's parameter check enforces both).
    pub fn new(params: &MocapParams) -> Mocap {
        let clock = FrameClock::new(params.rate_hz, params.latency_s);
        let pending = VecDeque::with_capacity(clock.max_in_transit() + 1);
        Mocap { clock, pending }
    }

    /// Call once per simulation tick at `now_ns` with the true pose of that instant: samples it
    /// when a sample is due, and returns the oldest sample whose delivery time has come.
    pub fn tick(&mut self, now_ns: u64, p: [f64; 3], q_wxyz: [f64; 4]) -> Option<MocapSample> {
        if let Some(f) = self.clock.poll(now_ns) {
            self.pending.push_back((f.deliver_ns, MocapSample { stamp_ns: f.capture_ns, p, q_wxyz }));
        }
        let due = self.pending.front().is_some_and(|(deliver_ns, _)| *deliver_ns <= now_ns);
        if due { self.pending.pop_front().map(|(_, s)| s) } else { None }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `ms` 1 ms ticks (pose x = the tick's time in s) and returns (delivery ms, sample).
    fn run(params: &MocapParams, ms: u64) -> Vec<(u64, MocapSample)> {
        let mut mocap = Mocap::new(params);
        let capacity = mocap.pending.capacity();
        let mut out = Vec::new();
        for k in 0..ms {
            let now = k * 1_000_000;
            if let Some(s) = mocap.tick(now, [k as f64 * 1e-3, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]) {
                out.push((k, s));
            }
            assert_eq!(mocap.pending.capacity(), capacity, "the queue grew (allocated) at tick {k}");
        }
        out
    }

    #[test]
    fn every_sample_comes_its_latency_late_with_the_pose_of_its_stamp() {
        // 10 Hz, 250 ms: three samples on their way at once.
        let params = MocapParams { enabled: true, rate_hz: 10.0, latency_s: 0.25 };
        let got = run(&params, 1000);
        let stamps: Vec<u64> = got.iter().map(|(_, s)| s.stamp_ns / 1_000_000).collect();
        assert_eq!(stamps, vec![0, 100, 200, 300, 400, 500, 600, 700], "every sample, in order");
        for (delivered_ms, s) in &got {
            assert_eq!(delivered_ms * 1_000_000, s.stamp_ns + 250_000_000, "delivered its latency late");
            assert_eq!(s.p[0], (s.stamp_ns / 1_000_000) as f64 * 1e-3, "the pose of the instant it is stamped with");
        }
    }

    #[test]
    fn no_latency_delivers_at_the_sampling_tick() {
        let params = MocapParams { enabled: true, rate_hz: 30.0, latency_s: 0.0 };
        let got = run(&params, 101);
        let at: Vec<(u64, u64)> = got.iter().map(|(k, s)| (*k, s.stamp_ns / 1_000_000)).collect();
        // a sample at the first 1 ms tick at or after each k / 30 s: on the rate's grid
        assert_eq!(at, vec![(0, 0), (34, 34), (67, 67), (100, 100)]);
    }
}
