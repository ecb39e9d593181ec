//! Pushes on the tray timed by task progress (the paper's perturbation recovery, section VII-E).
//!
//! A [`Push`] is a constant force `force_n` [N, world] on the tray frame origin for `duration_s`,
//! starting `delay_s` after the task first reports its target `after_target` (1-based) of the
//! first cycle reached: the first [`TaskStatus`] with `cycle == 0` and
//! `reached_ns[after_target - 1] == Some(t)` starts it at `t + delay_s`. [`PushTrigger`] decides
//! that from the stream of statuses; [`Push::wrench`] turns the start into a
//! [`ScheduledWrench`] on the simulator's substep grid, so that the impulse is exactly
//! `force_n * duration_s` (the duration rounded to whole substeps).

use nalgebra::Vector3;
use palmflow_messages::{TASK_MAX_TARGETS, TaskStatus};
use serde::{Deserialize, Serialize};

use crate::error::FieldIssue;
use crate::world::ScheduledWrench;

/// A push on the tray after a target of the first task cycle is reached.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Target of the first cycle (1-based, 1..=8) whose reach starts the delay.
    pub after_target: u32,
    /// From the reach to the start of the push [s], >= 0.
    pub delay_s: f64,
    /// Force on the tray frame origin [N, world], constant during the push.
    pub force_n: [f64; 3],
    /// Length of the push [s], > 0 (rounded to whole substeps, at least one).
    pub duration_s: f64,
}

impl Push {
    /// Checks the values: `after_target` in 1..=8, `delay_s` finite and >= 0, `duration_s`
    /// finite and > 0, `force_n` finite.
    pub fn check(&self) -> Result<(), FieldIssue> {
        if !(1..=TASK_MAX_TARGETS as u32).contains(&self.after_target) {
            return Err(FieldIssue::new(
                "after_target",
                format!("a target number in 1..={TASK_MAX_TARGETS} (1-based, first cycle)"),
                self.after_target,
                "use 1 for the first target",
            ));
        }
        if !(self.delay_s.is_finite() && self.delay_s >= 0.0) {
            return Err(FieldIssue::new("delay_s", "a finite number >= 0 [s]", self.delay_s, "e.g. 0.5"));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            return Err(FieldIssue::new("duration_s", "a finite number > 0 [s]", self.duration_s, "e.g. 0.1"));
        }
        if !self.force_n.iter().all(|f| f.is_finite()) {
            return Err(FieldIssue::new(
                "force_n",
                "finite numbers [N, world]",
                format!("{:?}", self.force_n),
                "replace NaN/inf",
            ));
        }
        Ok(())
    }

    /// The push as a wrench on body `body` that starts at sim time `start_s` [s] (moved to `now_s`
    /// if earlier: a push is never shortened), both rounded up to the substep grid of step `h_s`
    /// [s], and lasts `n = max(1, round(duration_s / h_s))` substeps: impulse `force_n * n h_s`.
    pub fn wrench(&self, body: usize, start_s: f64, now_s: f64, h_s: f64) -> ScheduledWrench {
        let k = (start_s.max(now_s) / h_s - 1e-6).ceil();
        let n = (self.duration_s / h_s).round().max(1.0);
        ScheduledWrench {
            body,
            t_start_s: k * h_s,
            duration_s: n * h_s,
            force_w: Vector3::from(self.force_n),
            torque_w: Vector3::zeros(),
            p_b_point: Vector3::zeros(),
        }
    }
}

/// Decides when a [`Push`] starts from the task's statuses. Feed it every status read; it fires
/// once.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PushTrigger {
    /// 0-based index into `reached_ns`.
    target: usize,
    delay_ns: u64,
    fired: bool,
}

impl PushTrigger {
    /// The trigger of a checked push ([`Push::check`]).
    pub fn new(push: &Push) -> PushTrigger {
        debug_assert!(push.check().is_ok(), "unchecked push {push:?}");
        PushTrigger {
            target: push.after_target as usize - 1,
            delay_ns: (push.delay_s * 1e9).round() as u64,
            fired: false,
        }
    }

    /// The push's start [ns, the task's clock], the first time `status` shows the target
    /// reached in cycle 0 (`reached_ns` time plus the delay); `None` before and ever after.
    pub fn poll(&mut self, status: &TaskStatus) -> Option<u64> {
        if self.fired || status.cycle != 0 {
            return None;
        }
        let t = status.reached_ns.get(self.target).copied().flatten()?;
        self.fired = true;
        Some(t + self.delay_ns)
    }

    /// Whether it has fired.
    pub fn fired(&self) -> bool {
        self.fired
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn push(after_target: u32) -> Push {
        Push { after_target, delay_s: 0.25, force_n: [0.0, 4.0, 0.0], duration_s: 0.1 }
    }

    fn status(cycle: u32, reached: &[Option<u64>]) -> TaskStatus {
        let mut s = TaskStatus { cycle, ..TaskStatus::default() };
        s.reached_ns[..reached.len()].copy_from_slice(reached);
        s
    }

    #[test]
    fn trigger_fires_once_at_the_first_reach_of_its_target_plus_the_delay() {
        let mut tr = PushTrigger::new(&push(2));
        assert_eq!(tr.poll(&status(0, &[])), None);
        assert_eq!(tr.poll(&status(0, &[Some(1_000)])), None, "target 1 reached, not 2");
        assert_eq!(tr.poll(&status(0, &[Some(1_000), Some(3_000_000_000)])), Some(3_250_000_000));
        assert!(tr.fired());
        // the same status again, a later one, a later cycle: never again
        assert_eq!(tr.poll(&status(0, &[Some(1_000), Some(3_000_000_000)])), None);
        assert_eq!(tr.poll(&status(0, &[Some(1_000), Some(3_000_000_000), Some(5_000_000_000)])), None);
        assert_eq!(tr.poll(&status(1, &[Some(9_000_000_000), Some(10_000_000_000)])), None);
    }

    #[test]
    fn trigger_ignores_later_cycles_and_waits_through_a_retry() {
        // Statuses of a later cycle never start it (the push belongs to the first cycle).
        let mut tr = PushTrigger::new(&push(1));
        assert_eq!(tr.poll(&status(1, &[Some(7)])), None);
        assert!(!tr.fired());
        // A palm-gate retry clears the reach times of cycle 0: still waiting, fires on the reach.
        let mut tr = PushTrigger::new(&push(1));
        assert_eq!(tr.poll(&status(0, &[None])), None);
        assert_eq!(tr.poll(&status(0, &[Some(2_000_000_000)])), Some(2_250_000_000));
    }

    #[test]
    fn wrench_starts_on_the_grid_never_before_now_and_lasts_whole_substeps() {
        let h = 0.001;
        let p = Push { duration_s: 0.0504, ..push(1) };
        // start between grid points: rounded up
        let w = p.wrench(0, 1.2345, 1.0, h);
        assert!((w.t_start_s - 1.235).abs() < 1e-12, "{w:?}");
        assert!((w.duration_s - 0.050).abs() < 1e-12, "{w:?}");
        assert_eq!(w.force_w, Vector3::new(0.0, 4.0, 0.0));
        // a start already on the grid stays there despite round-off
        assert!((p.wrench(0, 0.3, 0.0, h).t_start_s - 0.3).abs() < 1e-12);
        // a start in the past moves to now, full length
        let w = p.wrench(0, 0.5, 0.75, h);
        assert!((w.t_start_s - 0.75).abs() < 1e-12 && (w.duration_s - 0.05).abs() < 1e-12, "{w:?}");
        // shorter than a substep: one substep
        let w = Push { duration_s: 1e-5, ..push(1) }.wrench(0, 0.0, 0.0, h);
        assert!((w.duration_s - h).abs() < 1e-15);
    }

    #[test]
    fn bad_pushes_name_the_field() {
        assert_eq!(push(0).check().unwrap_err().field, "after_target");
        assert_eq!(push(9).check().unwrap_err().field, "after_target");
        assert!(push(8).check().is_ok());
        assert_eq!(Push { delay_s: -0.1, ..push(1) }.check().unwrap_err().field, "delay_s");
        assert_eq!(Push { delay_s: f64::NAN, ..push(1) }.check().unwrap_err().field, "delay_s");
        assert_eq!(Push { duration_s: 0.0, ..push(1) }.check().unwrap_err().field, "duration_s");
        assert_eq!(Push { duration_s: f64::NAN, ..push(1) }.check().unwrap_err().field, "duration_s");
        let e = Push { force_n: [0.0, f64::NAN, 0.0], ..push(1) }.check().unwrap_err();
        assert_eq!(e.field, "force_n");
        assert!(e.found.contains("NaN"), "{e:?}");
    }
}
