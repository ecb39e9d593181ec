//! When a simulated sensor samples and when a sample is delivered: on its rate's grid, each
//! sample a fixed latency after it was taken. The camera's clock, also the motion capture's
//! (`crate::mocap`); it stays in this folder because the pose estimator's tests compile the
//! camera module on its own.

/// A frame (sample) to capture now: its index, its capture time (the image's stamp) and the time at which
/// it is to be delivered (`capture_ns + latency`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CapturedFrame {
    /// 0, 1, 2, ... (seeds the pixel noise).
    pub index: u64,
    /// Simulation time of the capture, ns: the stamp of the image.
    pub capture_ns: u64,
    /// Simulation time at which the image may be published, ns.
    pub deliver_ns: u64,
}

/// Captures at `k * period_ns` (k = 0, 1, ...): [`FrameClock::poll`] returns a frame on the first
/// simulation tick at or after each nominal capture time (with a 1 kHz sim and a 10 Hz camera,
/// exactly every 100th tick).
#[derive(Debug, Clone)]
pub struct FrameClock {
    period_ns: u64,
    latency_ns: u64,
    next_index: u64,
}

impl FrameClock {
    /// A clock at `rate_hz` (> 0) whose samples are delivered `latency_s` (>= 0) after capture.
    pub fn new(rate_hz: f64, latency_s: f64) -> Self {
        let period_ns = ((1e9 / rate_hz).round() as u64).max(1);
        Self { period_ns, latency_ns: (latency_s * 1e9).round() as u64, next_index: 0 }
    }

    /// The most samples captured and not yet delivered at any tick (those within one latency,
    /// plus the one captured at the tick), for buffers sized once.
    pub fn max_in_transit(&self) -> usize {
        self.latency_ns.div_ceil(self.period_ns) as usize + 1
    }

    /// Call once per simulation tick with the tick's time; `Some` when a frame is due.
    /// If ticks were skipped past several capture times, only one frame is returned (the
    /// missed ones are dropped, as a real camera would).
    pub fn poll(&mut self, t_ns: u64) -> Option<CapturedFrame> {
        let due = self.next_index.checked_mul(self.period_ns)?;
        if t_ns < due {
            return None;
        }
        let index = self.next_index;
        // Next capture: the first nominal time after t_ns.
        self.next_index = t_ns / self.period_ns + 1;
        Some(CapturedFrame { index, capture_ns: t_ns, deliver_ns: t_ns.saturating_add(self.latency_ns) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_hz_at_one_khz_every_hundredth_tick() {
        let mut clock = FrameClock::new(10.0, 0.03);
        let frames: Vec<_> = (0..1000u64).filter_map(|k| clock.poll(k * 1_000_000)).collect();
        assert_eq!(frames.len(), 10);
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f.index, i as u64);
            assert_eq!(f.capture_ns, i as u64 * 100_000_000);
            assert_eq!(f.deliver_ns, f.capture_ns + 30_000_000);
        }
    }
}
