//! When the camera captures and when a frame is delivered.

use super::scene::CameraParams;

/// A frame to capture now: its index, its capture time (the image's stamp) and the time at which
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
    /// Period and latency from the camera parameters.
    pub fn new(params: &CameraParams) -> Self {
        Self { period_ns: params.period_ns().max(1), latency_ns: params.latency_ns(), next_index: 0 }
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
        let params = CameraParams { rate_hz: 10.0, latency_s: 0.03, ..Default::default() };
        let mut clock = FrameClock::new(&params);
        let frames: Vec<_> = (0..1000u64).filter_map(|k| clock.poll(k * 1_000_000)).collect();
        assert_eq!(frames.len(), 10);
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f.index, i as u64);
            assert_eq!(f.capture_ns, i as u64 * 100_000_000);
            assert_eq!(f.deliver_ns, f.capture_ns + 30_000_000);
        }
    }
}
