//! The tray-retrieval task of the paper (Table I): a target sequencer for C3.
//!
//! Targets are visited in order. Target `k` is *reached* when the tray position is within
//! `threshold_m` (5 cm) of its tray target and, for a target with a `yaw_deg`, the tray's yaw
//! within `yaw_threshold_deg` of it and the tray flat within `tilt_threshold_deg`, on a tray
//! seen within `reach_max_tray_age_s`; the sequencer then waits `idle_s` (0.5 s at the first
//! target, 3.0 s at the second, as the paper's authors' code does) and gives the next target.
//! The sequence runs `cycles` times without reset (the paper's reliability test: T1, T2, T3, T1,
//! ...): a cycle ends when its last target is reached, and the next starts at once.
//! The idle times are minimums: with a [`PalmGate`] (graph.yaml uses one at target 1) the lift
//! also waits until the estimated tray centre is over the palm. A palm that does not get there
//! in time, or a drag that stalls short of the gated target, makes the sequencer put the tray
//! back on the supports and drag it again (up to [`PalmGate::retries`] times per cycle), then
//! ends the run with [`TaskOutcome::PalmNotUnderTray`] before the tray is lifted.
//! Like the authors' code, the idle timer starts at the first entry and does not restart if the
//! tray leaves the ball again (but it is measured exactly, without their whole-second
//! truncation). Unlike that code, a tray that strays farther than `hold_radius_m` from a reached
//! target during its idle time ends the run ([`TaskOutcome::TrayLost`]): a tray that slid off the
//! palm during the hold at the second target would otherwise "reach" the third target (back on
//! the supports) at once and count as a success.
//!
//! Once the last target of the last cycle is reached the task declares [`TaskOutcome::Success`]
//! (its own verdict, judged on the estimate) and goes on for `settle_s`, so the place can be
//! judged physically (the report's ground-truth verdict: the tray at rest on the supports):
//! it keeps giving the final target, or, with a [`Release`], lets go (C3 plans a free EE motion
//! out from under the tray). Then [`TaskOutput::finished`] is set and the run ends. A failure
//! finishes the run at once. A target with `max_speed_mps` is reached only once the tray is
//! that slow (a place declared while the tray still slides would be judged too early).
//!
//! Each update produces the C3 target `x_des` (19-dim LCS layout
//! `[p_ee(3), q_tray(wxyz), p_tray(3), v_ee(3), w_tray(3), v_tray(3)]`): the EE and tray targets,
//! the tray's target orientation `q_des` (a rotation by `yaw_deg` about z, else flat and
//! identity), zero velocities except the tray's desired angular velocity, which is the
//! axis-angle orientation error `log(q_des q_tray^-1)` (world frame; paper appendix X-B, notes
//! section 3.8), and the task outcome: success once the last target is reached, failure if the
//! tray falls, leaves the workspace, is lost from a reached target, is not seen for
//! `max_tray_age_s` ([`TaskOutcome::TrayNotSeen`]), or a cycle runs out of time.

#[cfg(feature = "operator")]
pub mod operator;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use palmflow_messages::LcsParts;
/// How a run ends: the status message's enum, one type from the sequencer to the wire.
pub use palmflow_messages::TaskOutcome;
use serde::{Deserialize, Serialize};

/// Most targets of one cycle.
pub const MAX_TARGETS: usize = 8;

/// One target of the sequence.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// Tray position target, world frame, m.
    pub tray: [f64; 3],
    /// EE position target, world frame, m.
    pub ee: [f64; 3],
    /// Time to stay after reaching this target before the next is given, s.
    pub idle_s: f64,
    /// Tray yaw target (rotation about world z from the flat identity orientation), degrees.
    /// Default none: the tray's target orientation is flat with yaw free of any check (Table I).
    /// With a yaw, the target is reached only with the yaw within the task's `yaw_threshold_deg`
    /// and the tray flat within its `tilt_threshold_deg`.
    #[serde(default)]
    pub yaw_deg: Option<f64>,
    /// Largest tray speed at which the target counts as reached, m/s. Default none (Table I:
    /// position only). A place target with one is declared only once the tray has stopped, not
    /// while it is still sliding (or while the estimate runs ahead of a thrown tray).
    #[serde(default)]
    pub max_speed_mps: Option<f64>,
    /// With `max_speed_mps`: how long the tray must have stayed that slow (and within the
    /// threshold), s. Default 0.2: one slow estimate between camera frames is not a stop.
    #[serde(default = "default_still_s")]
    pub still_s: f64,
}

fn default_still_s() -> f64 {
    0.2
}

impl TargetSpec {
    /// A target by position only (no yaw, no speed limit).
    pub const fn at(tray: [f64; 3], ee: [f64; 3], idle_s: f64) -> Self {
        Self { tray, ee, idle_s, yaw_deg: None, max_speed_mps: None, still_s: 0.2 }
    }

    /// The tray's target orientation: `yaw_deg` about z, or the identity.
    pub fn orientation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw_deg.unwrap_or(0.0).to_radians())
    }
}

/// The tray orientation of an LCS state.
fn quaternion(x: &[f64; 19]) -> UnitQuaternion<f64> {
    let [w, i, j, k] = x.q_tray_wxyz();
    UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k))
}

/// Yaw of `q` (rotation about world z of its x axis projected on the ground plane), rad.
pub fn yaw_of(q: &UnitQuaternion<f64>) -> f64 {
    let x = q * Vector3::x();
    x.y.atan2(x.x)
}

/// `a - b` wrapped into (-pi, pi], rad.
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI { d - std::f64::consts::TAU } else { d }
}

/// Task parameters; defaults are the paper's Table I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskParams {
    /// The targets of one cycle, in order (1 to [`MAX_TARGETS`]).
    pub targets: Vec<TargetSpec>,
    /// Times the target sequence is run, without reset (the paper's reliability test runs
    /// T1, T2, T3, T1, ...). Default 1.
    pub cycles: u32,
    /// Distance of the tray to its target that counts as reached, m. Default 0.05.
    pub threshold_m: f64,
    /// Yaw error that counts as reached for a target with a `yaw_deg`, degrees. Default 10.
    pub yaw_threshold_deg: f64,
    /// For a target with a `yaw_deg`, the tray must also be flat: its normal within this of
    /// vertical, degrees. Default 10. (The yaw of a tilted tray is no rotation about z: a tray
    /// tipping off the palm in the wall task swept its yaw through the target as it fell, and
    /// was declared there.)
    pub tilt_threshold_deg: f64,
    /// Once a target is reached, the tray must stay within this distance of it until the next
    /// target is given (its idle time), m; farther is [`TaskOutcome::TrayLost`]. Default 0.2
    /// (measured: at most 0.14 in runs that hold the tray, with the filtered 10 Hz pose, and
    /// 0.25-0.40 when the tray slides off the palm).
    pub hold_radius_m: f64,
    /// A cycle that has not succeeded this long after it started fails, s. Default 20.
    pub time_limit_s: f64,
    /// After the success the final target is held this long before the run finishes, so the
    /// place can be judged (the tray at rest on the supports), s. Default 2.
    pub settle_s: f64,
    /// The tray counts as fallen below this height, m. Default 0.35 (the supports' top is 0.474).
    pub fall_z_m: f64,
    /// The tray must stay inside this box (world, m): `[x_min, y_min, z_min]`.
    pub workspace_min: [f64; 3],
    /// Upper corner of the tray workspace box, m.
    pub workspace_max: [f64; 3],
    /// Holds the sequence at one target until the palm is under the tray (see [`PalmGate`]), in
    /// every cycle. Default none (Table I: the next target follows the idle time).
    pub palm_gate: Option<PalmGate>,
    /// The EE must stay inside this box (world, m), else the run stops with
    /// [`TaskOutcome::EeLeftWorkspace`]: the planner's EE box grown by a margin (the paper's
    /// authors stopped a run whose EE left its box by 5 cm). Default none.
    pub ee_workspace: Option<EeWorkspace>,
    /// How the palm lets go of the placed tray during `settle_s` (see [`Release`]). Default none:
    /// the final target is held (the paper ends its runs at the last target).
    pub release: Option<Release>,
    /// Longest time without an accepted tray pose (the state's `tray_age_s`) before the run is
    /// stopped with [`TaskOutcome::TrayNotSeen`], s; `null` for no limit. Default 0.5 (the tray
    /// filter's longest extrapolation): in normal runs the age stays below 0.15 s (the camera's
    /// frame period plus its delivery delay; 0.034 s between poses at 30 Hz, 0.1 s at 10 Hz).
    pub max_tray_age_s: Option<f64>,
    /// A target counts as reached only on a state whose tray was seen within this, s: a tray
    /// extrapolated past its last pose is no evidence (a tray spinning out of view swept its
    /// extrapolated yaw through the wall task's target and was declared there while it fell).
    /// Default 0.2 (normal ages stay below 0.09 s at 30 Hz, 0.15 s at 10 Hz).
    pub reach_max_tray_age_s: f64,
}

/// The EE's allowed box, world frame, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EeWorkspace {
    /// Lower corner `[x, y, z]`, m.
    pub min: [f64; 3],
    /// Upper corner `[x, y, z]`, m.
    pub max: [f64; 3],
}

/// After the success, while settling: the palm withdraws and leaves the tray where it was
/// placed, as a pick-and-place ends by letting go. C3 is given the tray's target as the
/// estimated tray position at the success (so it stops pushing a tray that is within the
/// threshold but short of the target) and the EE target `ee` (below and behind the tray, so
/// the palm comes out from under it and the supports carry the tray).
///
/// Why (measured over sweep seeds 1-20 of graph.yaml, ground truth): with the final target held,
/// C3 keeps the palm pressing under a tray that stopped 2-5 cm short of the third target (the
/// EE at its x limit cannot push it farther), and the palm carries 50-80 % of the tray's
/// weight at the end: the place is completed in 1 of 20 runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Release {
    /// EE position target while releasing, world frame, m.
    pub ee: [f64; 3],
}

impl Default for TaskParams {
    fn default() -> Self {
        Self {
            targets: vec![
                TargetSpec::at([0.45, 0.0, 0.485], [0.45, 0.0, 0.47], 0.5),
                TargetSpec::at([0.45, 0.0, 0.60], [0.45, 0.0, 0.585], 3.0),
                TargetSpec::at([0.7, 0.0, 0.485], [0.6, 0.0, 0.47], 0.0),
            ],
            cycles: 1,
            threshold_m: 0.05,
            yaw_threshold_deg: 10.0,
            tilt_threshold_deg: 10.0,
            hold_radius_m: 0.2,
            time_limit_s: 20.0,
            settle_s: 2.0,
            fall_z_m: 0.35,
            workspace_min: [0.1, -0.5, 0.35],
            workspace_max: [1.2, 0.5, 1.2],
            palm_gate: None,
            ee_workspace: None,
            release: None,
            max_tray_age_s: Some(0.5),
            reach_max_tray_age_s: 0.2,
        }
    }
}

/// A supervisor check before the lift: the target after `target` is given only once its idle
/// time has passed *and* the estimated tray centre has stayed within `max_offset_m`
/// (horizontally) of the palm's centre for `dwell_s`; if that has not happened `timeout_s` after
/// the idle time, the run ends with [`TaskOutcome::PalmNotUnderTray`], the tray still resting on
/// the supports and the palm.
///
/// Why (measured in closed loop over sweep seeds 1-30): a lift that starts with
/// the tray's centre 7 cm or more from the palm's (radius 7.25 cm) tips the tray over the rim
/// and drops it back onto the supports; up to 6 cm it is lifted flat. Waiting does not move the
/// palm under the tray: once the tray rests on the palm and the supports' ends, it rides along
/// with the palm (palm friction 0.5 on ~6 N against the supports' 0.18 on ~3.5 N), so the offset
/// stays within 1 mm over a 2 s hold, and so it does when the EE target is moved under the tray.
/// Waiting therefore cannot rescue such a run, but starting over can: the drag's end is
/// chaotic (where the tray stops on the supports sets the offset), so a second drag from the
/// supports usually ends with the palm under the tray. `palmflow experiment sweep` on graph.yaml
/// (2 retries): the task declared success in 20 of 20 seeds, 7 of them after one retry (3.3 s
/// later), against 13 of 20 without (by ground truth the place is not yet completed: see the
/// README). Out of retries, the run ends before the lift instead of letting the tray fall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PalmGate {
    /// Index of the gated target (the lift follows it). Default 0.
    pub target: usize,
    /// Largest horizontal distance of the estimated tray centre from the EE (palm) centre for
    /// the next target to be given, m. Default 0.06: lockstep lifts held from true offsets up
    /// to 6.5 cm and tipped from 6.9 cm on; in real time beside monitors (the test build, C3 at
    /// 200-450 Hz) 4 of 16 runs lost the tray in the hold after lifts from 6.4-6.7 cm, so the
    /// gate keeps a margin for the estimate's error (p50 2-5 mm there). With 0.068 the task
    /// succeeded in 10 of 16 such runs, with 0.06 in 23 of 24 (README, What it took).
    pub max_offset_m: f64,
    /// The offset must stay within `max_offset_m` this long (the estimate is noisy), s. Default 0.1.
    pub dwell_s: f64,
    /// Longest wait for the palm past the idle time, s. Default 0.3: the palm does not get
    /// under a resting tray by waiting (below), so a longer wait only delays the retry (1 s gave
    /// the sweep's seeds 1-20 the same outcomes, 0.84 s later at the median).
    pub timeout_s: f64,
    /// Times a timed-out gate or a stalled drag starts over instead of ending the run, per
    /// cycle. Default 0.
    pub retries: u32,
    /// A drag that stalls short of the gated target starts over too: once the tray has moved
    /// [`STALL_MOVED_M`] from where the pursuit began and then stays slower than
    /// `stall_speed_mps` for `stall_s`, without the target reached, s. Default 0.5. Why: with an
    /// accurate tray state the first drag often stops the tray 5.1-5.2 cm from T1, just outside
    /// the 5 cm ball (the contact-aware estimator: 5 of 20 sweep seeds; the constant-velocity
    /// filter runs ahead of the decelerating tray and declares it), and the gate, which starts
    /// at the target's declaration, would wait for the time limit.
    pub stall_s: f64,
    /// The tray speed under which a drag counts as stalled, m/s. Default 0.02.
    pub stall_speed_mps: f64,
    /// Where a retry first puts the tray back, with its idle time (then the gated target and
    /// everything before it are pursued again). Default: back on the supports where it started,
    /// the palm under its overhang (10 cm behind the tray's centre), 0.3 s idle.
    pub retry: TargetSpec,
}

impl Default for PalmGate {
    fn default() -> Self {
        Self {
            target: 0,
            max_offset_m: 0.06,
            dwell_s: 0.1,
            timeout_s: 0.3,
            retries: 0,
            stall_s: 0.5,
            stall_speed_mps: 0.02,
            retry: TargetSpec::at([0.7, 0.0, 0.485], [0.6, 0.0, 0.47], 0.3),
        }
    }
}

/// How far the tray must have moved from where the pursuit of the gated target began before a
/// slow tray counts as a stalled drag (not as the tray still resting before the drag starts), m.
pub const STALL_MOVED_M: f64 = 0.02;

/// A parameter the task cannot use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("task parameter `{field}` = {value}: {rule}")]
pub struct TaskParamError {
    pub field: String,
    pub value: String,
    pub rule: &'static str,
}

impl TaskParams {
    /// Checks every field; names the one that is wrong.
    pub fn validate(&self) -> Result<(), TaskParamError> {
        let err = |field: String, value: String, rule| Err(TaskParamError { field, value, rule });
        if self.targets.is_empty() || self.targets.len() > MAX_TARGETS {
            return err("targets".into(), format!("{} targets", self.targets.len()), "needs 1 to 8 targets");
        }
        for (i, t) in self.targets.iter().enumerate() {
            for (name, v) in [("tray", t.tray), ("ee", t.ee)] {
                if v.iter().any(|x| !x.is_finite()) {
                    return err(format!("targets[{i}].{name}"), format!("{v:?}"), "must be finite");
                }
            }
            if !(t.idle_s.is_finite() && t.idle_s >= 0.0) {
                return err(format!("targets[{i}].idle_s"), t.idle_s.to_string(), "must be >= 0 s");
            }
            if let Some(y) = t.yaw_deg
                && !(y.is_finite() && y.abs() <= 180.0)
            {
                return err(format!("targets[{i}].yaw_deg"), y.to_string(), "must be in [-180, 180] degrees");
            }
            if let Some(v) = t.max_speed_mps
                && !(v.is_finite() && v > 0.0)
            {
                return err(format!("targets[{i}].max_speed_mps"), v.to_string(), "must be a positive number");
            }
            if !(t.still_s.is_finite() && t.still_s >= 0.0) {
                return err(format!("targets[{i}].still_s"), t.still_s.to_string(), "must be >= 0 s");
            }
        }
        if self.cycles == 0 {
            return err("cycles".into(), "0".into(), "must be >= 1");
        }
        for (field, v) in [
            ("threshold_m", self.threshold_m),
            ("yaw_threshold_deg", self.yaw_threshold_deg),
            ("tilt_threshold_deg", self.tilt_threshold_deg),
            ("hold_radius_m", self.hold_radius_m),
            ("time_limit_s", self.time_limit_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return err(field.into(), v.to_string(), "must be a positive number");
            }
        }
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return err("settle_s".into(), self.settle_s.to_string(), "must be >= 0 s");
        }
        if !self.fall_z_m.is_finite() {
            return err("fall_z_m".into(), self.fall_z_m.to_string(), "must be finite");
        }
        for a in 0..3 {
            let (lo, hi) = (self.workspace_min[a], self.workspace_max[a]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return err(format!("workspace_min[{a}]/workspace_max[{a}]"), format!("{lo} / {hi}"), "need min < max");
            }
        }
        if let Some(g) = &self.palm_gate {
            if g.target >= self.targets.len() {
                return err("palm_gate.target".into(), g.target.to_string(), "must index one of the targets");
            }
            for (field, v, positive) in [
                ("palm_gate.max_offset_m", g.max_offset_m, true),
                ("palm_gate.dwell_s", g.dwell_s, false),
                ("palm_gate.timeout_s", g.timeout_s, true),
                ("palm_gate.stall_s", g.stall_s, true),
                ("palm_gate.stall_speed_mps", g.stall_speed_mps, true),
            ] {
                if !(v.is_finite() && (v > 0.0 || (!positive && v == 0.0))) {
                    let rule = if positive { "must be a positive number" } else { "must be >= 0" };
                    return err(field.into(), v.to_string(), rule);
                }
            }
            for (name, v) in [("tray", g.retry.tray), ("ee", g.retry.ee)] {
                if v.iter().any(|x| !x.is_finite()) {
                    return err(format!("palm_gate.retry.{name}"), format!("{v:?}"), "must be finite");
                }
            }
            if !(g.retry.idle_s.is_finite() && g.retry.idle_s >= 0.0) {
                return err("palm_gate.retry.idle_s".into(), g.retry.idle_s.to_string(), "must be >= 0 s");
            }
        }
        if let Some(w) = &self.ee_workspace {
            for a in 0..3 {
                let (lo, hi) = (w.min[a], w.max[a]);
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return err(format!("ee_workspace.min[{a}]/max[{a}]"), format!("{lo} / {hi}"), "need min < max");
                }
            }
        }
        if let Some(r) = &self.release
            && r.ee.iter().any(|x| !x.is_finite())
        {
            return err("release.ee".into(), format!("{:?}", r.ee), "must be finite");
        }
        if let Some(a) = self.max_tray_age_s
            && !(a > 0.0 && a.is_finite())
        {
            return err("max_tray_age_s".into(), a.to_string(), "must be > 0 (s), or null for no limit");
        }
        if self.reach_max_tray_age_s.is_nan() || self.reach_max_tray_age_s <= 0.0 {
            return err("reach_max_tray_age_s".into(), self.reach_max_tray_age_s.to_string(), "must be > 0 (s)");
        }
        Ok(())
    }
}

/// What the sequencer says after an update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskOutput {
    /// C3 target, 19-dim LCS layout.
    pub x_des: [f64; 19],
    /// Cycle being run, 0-based.
    pub cycle: u32,
    /// Index of the target being pursued in this cycle (== number of targets once all are done).
    pub phase: usize,
    /// When each target of this cycle was first reached, s (NaN = not yet; a new cycle, or a
    /// retry for the targets it pursues again, clears them).
    pub reached_at_s: [f64; MAX_TARGETS],
    /// Cycles whose every target was reached.
    pub cycles_done: u32,
    /// When the last target of the last cycle was reached, s (NaN = not yet).
    pub succeeded_at_s: f64,
    pub outcome: TaskOutcome,
    /// The run is over: it failed, or it succeeded and `settle_s` has passed.
    pub finished: bool,
    /// Retries of the [`PalmGate`] started so far, all cycles.
    pub retries: u32,
    /// A retry is putting the tray back ([`PalmGate::retry`]).
    pub retrying: bool,
    /// The palm is letting go of the placed tray ([`Release`], after the success).
    pub releasing: bool,
}

/// The Table I target sequencer.
#[derive(Debug, Clone)]
pub struct TaskSequencer {
    params: TaskParams,
    out: TaskOutput,
    /// When the current cycle started, s.
    cycle_start_s: Option<f64>,
    /// Retries started in this cycle.
    cycle_retries: u32,
    /// Since when the palm has been under the tray (the [`PalmGate`]'s dwell), s.
    under_since_s: Option<f64>,
    /// Since when the tray has been at the current target and slow enough (its `max_speed_mps`), s.
    still_since_s: Option<f64>,
    /// When a retry's tray target was reached, s.
    retry_reached_s: Option<f64>,
    /// Where the tray was when the pursuit of the gated target began (the stall watch).
    pursuit_from: Option<Vector3<f64>>,
    /// Since when the dragged tray has been slower than the gate's `stall_speed_mps`, s.
    slow_since_s: Option<f64>,
    /// Age of the state's tray ([`Self::watch_tray_age`]), s.
    tray_age_s: f64,
}

impl TaskSequencer {
    pub fn new(params: TaskParams) -> Result<Self, TaskParamError> {
        params.validate()?;
        let mut s = Self {
            out: TaskOutput {
                x_des: [0.0; 19],
                cycle: 0,
                phase: 0,
                reached_at_s: [f64::NAN; MAX_TARGETS],
                cycles_done: 0,
                succeeded_at_s: f64::NAN,
                outcome: TaskOutcome::Running,
                finished: false,
                retries: 0,
                retrying: false,
                releasing: false,
            },
            params,
            cycle_start_s: None,
            cycle_retries: 0,
            under_since_s: None,
            still_since_s: None,
            retry_reached_s: None,
            pursuit_from: None,
            slow_since_s: None,
            tray_age_s: 0.0,
        };
        let first = s.params.targets[0];
        s.write_target(&first, &UnitQuaternion::identity());
        Ok(s)
    }

    pub fn params(&self) -> &TaskParams {
        &self.params
    }

    pub fn output(&self) -> &TaskOutput {
        &self.out
    }

    /// Whether the EE of `x` is outside the [`EeWorkspace`] (never without one).
    fn ee_outside(&self, x: &[f64; 19]) -> bool {
        let p = x.p_ee();
        self.params.ee_workspace.is_some_and(|w| (0..3).any(|a| p[a] < w.min[a] || p[a] > w.max[a]))
    }

    /// The age of the next state's tray (the state's `tray_age_s`), before [`Self::update`]
    /// acts on it: a running task whose tray has not been seen for longer than
    /// `max_tray_age_s` stops, and no target is reached on a tray older than
    /// `reach_max_tray_age_s`. States without one count as fresh (age 0).
    pub fn watch_tray_age(&mut self, age_s: f64) {
        self.tray_age_s = age_s;
        let stale = self.params.max_tray_age_s.is_some_and(|m| age_s.is_nan() || age_s > m);
        if stale && self.out.outcome == TaskOutcome::Running {
            self.out.outcome = TaskOutcome::TrayNotSeen;
            self.out.finished = true;
        }
    }

    /// Whether the state's tray was seen recently enough to reach a target on it.
    fn tray_seen(&self) -> bool {
        self.tray_age_s <= self.params.reach_max_tray_age_s
    }

    /// Whether the tray at `p_tray`, `q_tray`, moving at `v_tray`, is within the thresholds of `spec`.
    pub fn at_target(
        &self,
        spec: &TargetSpec,
        p_tray: &Vector3<f64>,
        q_tray: &UnitQuaternion<f64>,
        v_tray: &Vector3<f64>,
    ) -> bool {
        let near = (p_tray - Vector3::from(spec.tray)).norm() < self.params.threshold_m
            && spec.max_speed_mps.is_none_or(|v| v_tray.norm() < v);
        let turned = spec.yaw_deg.is_none_or(|y| {
            let tilt = (q_tray * Vector3::z()).z.clamp(-1.0, 1.0).acos();
            angle_diff(yaw_of(q_tray), y.to_radians()).abs() <= self.params.yaw_threshold_deg.to_radians()
                && tilt <= self.params.tilt_threshold_deg.to_radians()
        });
        near && turned
    }

    /// Advances the sequence with the LCS state `x` at time `t_s`. Once the outcome is decided
    /// it no longer changes; after a success the final target is held for `settle_s`.
    pub fn update(&mut self, t_s: f64, x: &[f64; 19]) -> &TaskOutput {
        if self.out.finished {
            return &self.out;
        }
        if self.out.outcome == TaskOutcome::Success {
            // Settling: the final target stays (its angular velocity target follows the tray),
            // or the release's (its tray target fixed at the success).
            self.out.finished = t_s - self.out.succeeded_at_s >= self.params.settle_s;
            if self.ee_outside(x) {
                self.out.outcome = TaskOutcome::EeLeftWorkspace;
                self.out.finished = true;
                return &self.out;
            }
            if x.q_tray_wxyz().iter().all(|v| v.is_finite()) && !self.out.releasing {
                let q_tray = quaternion(x);
                let last = self.params.targets[self.params.targets.len() - 1];
                self.write_target(&last, &q_tray);
            }
            return &self.out;
        }
        if self.out.outcome != TaskOutcome::Running {
            self.out.finished = true;
            return &self.out;
        }
        let t0 = *self.cycle_start_s.get_or_insert(t_s);
        if !x.iter().all(|v| v.is_finite()) || !t_s.is_finite() {
            self.out.outcome = TaskOutcome::BadState;
            self.out.finished = true;
            return &self.out;
        }
        let p_tray = Vector3::from(x.p_tray());
        let q_tray = quaternion(x);
        let n = self.params.targets.len();
        if self.out.retrying {
            self.advance_retry(t_s, &p_tray);
        } else if self.out.phase < n {
            self.advance_target(t_s, x, &p_tray, &q_tray);
        }
        if self.out.outcome != TaskOutcome::Running {
            // Lost from a reached target, or the palm gate timed out (decided above).
        } else if self.out.phase == n {
            self.out.cycles_done += 1;
            if self.out.cycles_done == self.params.cycles {
                self.out.outcome = TaskOutcome::Success;
                self.out.succeeded_at_s = t_s;
                self.out.finished = self.params.settle_s == 0.0;
                if let Some(r) = self.params.release {
                    // Let go: hold the tray where it is, take the palm out from under it.
                    let last = self.params.targets[n - 1];
                    let placed = TargetSpec { tray: p_tray.into(), ee: r.ee, ..last };
                    self.out.releasing = true;
                    self.write_target(&placed, &q_tray);
                    return &self.out;
                }
            } else {
                // The next cycle starts at once, from where the tray is.
                self.start_cycle(t_s);
            }
        } else {
            self.check_bounds(t_s, t0, x, &p_tray);
        }
        if !matches!(self.out.outcome, TaskOutcome::Running | TaskOutcome::Success) {
            self.out.finished = true;
        }
        let spec = match self.params.palm_gate {
            Some(g) if self.out.retrying => g.retry,
            _ => self.params.targets[self.out.phase.min(n - 1)],
        };
        self.write_target(&spec, &q_tray);
        &self.out
    }

    /// The next cycle, from its first target, at `t_s`.
    fn start_cycle(&mut self, t_s: f64) {
        self.out.cycle += 1;
        self.out.phase = 0;
        self.out.reached_at_s = [f64::NAN; MAX_TARGETS];
        self.cycle_start_s = Some(t_s);
        self.cycle_retries = 0;
        self.under_since_s = None;
        self.pursuit_from = None;
        self.slow_since_s = None;
    }

    /// The run's limits at `t_s` (the cycle started at `t0`): the tray fallen or out of its
    /// workspace, the EE out of its box, the cycle's time limit.
    fn check_bounds(&mut self, t_s: f64, t0: f64, x: &[f64; 19], p_tray: &Vector3<f64>) {
        if p_tray.z < self.params.fall_z_m {
            self.out.outcome = TaskOutcome::TrayFell;
        } else if (0..3).any(|a| p_tray[a] < self.params.workspace_min[a] || p_tray[a] > self.params.workspace_max[a]) {
            self.out.outcome = TaskOutcome::LeftWorkspace;
        } else if self.ee_outside(x) {
            self.out.outcome = TaskOutcome::EeLeftWorkspace;
        } else if t_s - t0 > self.params.time_limit_s {
            self.out.outcome = TaskOutcome::TimeLimit;
        }
    }

    /// Target `phase` of this cycle: reached, held, released after its idle time (and the palm
    /// gate), or lost.
    fn advance_target(&mut self, t_s: f64, x: &[f64; 19], p_tray: &Vector3<f64>, q_tray: &UnitQuaternion<f64>) {
        let k = self.out.phase;
        let spec = self.params.targets[k];
        let at = self.at_target(&spec, p_tray, q_tray, &Vector3::from(x.v_tray()));
        let still = match spec.max_speed_mps {
            None => true,
            Some(_) if at => t_s - *self.still_since_s.get_or_insert(t_s) >= spec.still_s - 1e-9,
            Some(_) => {
                self.still_since_s = None;
                false
            }
        };
        if self.out.reached_at_s[k].is_nan() && at && still && self.tray_seen() {
            self.out.reached_at_s[k] = t_s;
        }
        let reached = self.out.reached_at_s[k];
        if reached.is_nan() {
            self.watch_stall(t_s, k, p_tray, &Vector3::from(x.v_tray()));
            return;
        }
        if (p_tray - Vector3::from(spec.tray)).norm() > self.params.hold_radius_m {
            self.out.outcome = TaskOutcome::TrayLost;
            return;
        }
        let idle_done = t_s - reached >= spec.idle_s;
        let Some(g) = self.params.palm_gate.filter(|g| g.target == k) else {
            if idle_done {
                self.out.phase += 1;
            }
            return;
        };
        // The dwell may run during the idle time: a palm already under the tray adds no wait.
        let offset_m = (p_tray - Vector3::from(x.p_ee())).xy().norm();
        let since_s = if offset_m <= g.max_offset_m {
            *self.under_since_s.get_or_insert(t_s)
        } else {
            self.under_since_s = None;
            f64::INFINITY
        };
        if idle_done && t_s - since_s >= g.dwell_s {
            self.out.phase += 1;
        } else if t_s - reached - spec.idle_s > g.timeout_s {
            self.start_over(k, &g);
        }
    }

    /// The stall watch of a drag to gated target `k` not yet reached: a tray that moved and then
    /// stopped short starts the drag over ([`PalmGate::stall_s`]).
    fn watch_stall(&mut self, t_s: f64, k: usize, p_tray: &Vector3<f64>, v_tray: &Vector3<f64>) {
        let Some(g) = self.params.palm_gate.filter(|g| g.target == k) else { return };
        let from = *self.pursuit_from.get_or_insert(*p_tray);
        if (p_tray - from).norm() < STALL_MOVED_M || v_tray.norm() >= g.stall_speed_mps {
            self.slow_since_s = None;
            return;
        }
        if t_s - *self.slow_since_s.get_or_insert(t_s) >= g.stall_s {
            self.start_over(k, &g);
        }
    }

    /// Starts the drag over (the tray goes back, then the targets up to the gated one `k` are
    /// pursued again), or ends the run with [`TaskOutcome::PalmNotUnderTray`] out of retries.
    fn start_over(&mut self, k: usize, g: &PalmGate) {
        if self.cycle_retries < g.retries {
            self.cycle_retries += 1;
            self.out.retries += 1;
            self.out.retrying = true;
            self.retry_reached_s = None;
            self.under_since_s = None;
            self.pursuit_from = None;
            self.slow_since_s = None;
            self.out.phase = 0;
            self.out.reached_at_s[..=k].fill(f64::NAN);
        } else {
            self.out.outcome = TaskOutcome::PalmNotUnderTray;
        }
    }

    /// A retry: once the tray is back at [`PalmGate::retry`] and its idle time has passed, the
    /// sequence resumes at the first target.
    fn advance_retry(&mut self, t_s: f64, p_tray: &Vector3<f64>) {
        let Some(g) = self.params.palm_gate else { return };
        if self.retry_reached_s.is_none()
            && self.tray_seen()
            && (p_tray - Vector3::from(g.retry.tray)).norm() < self.params.threshold_m
        {
            self.retry_reached_s = Some(t_s);
        }
        if self.retry_reached_s.is_some_and(|r| t_s - r >= g.retry.idle_s) {
            self.out.retrying = false;
        }
    }

    fn write_target(&mut self, spec: &TargetSpec, q_tray: &UnitQuaternion<f64>) {
        let q_des = spec.orientation();
        let x = &mut self.out.x_des;
        *x = [0.0; 19];
        x.set_p_ee(spec.ee);
        x.set_q_tray_wxyz([q_des.w, q_des.i, q_des.j, q_des.k]);
        x.set_p_tray(spec.tray);
        // Desired tray angular velocity: the orientation error log(q_des * q_tray^-1), world frame.
        x.set_w_tray((q_des * q_tray.inverse()).scaled_axis().into());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(p_tray: [f64; 3]) -> [f64; 19] {
        let mut x = [0.0; 19];
        x[0..3].copy_from_slice(&[0.55, 0.0, 0.45]);
        x[3] = 1.0;
        x[7..10].copy_from_slice(&p_tray);
        x
    }

    #[test]
    fn walks_table_one_with_idle_times() {
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        assert_eq!(s.output().x_des[0..3], [0.45, 0.0, 0.47]);
        assert_eq!(s.output().x_des[7..10], [0.45, 0.0, 0.485]);
        s.update(0.0, &state([0.7, 0.0, 0.485]));
        assert_eq!(s.output().phase, 0);
        // 4.9 cm away counts as reached; the 0.5 s idle then runs.
        s.update(1.0, &state([0.499, 0.0, 0.485]));
        assert_eq!(s.output().reached_at_s[0], 1.0);
        s.update(1.4, &state([0.6, 0.0, 0.485])); // leaving the ball does not restart the timer
        assert_eq!(s.output().phase, 0);
        s.update(1.5, &state([0.6, 0.0, 0.485]));
        assert_eq!(s.output().phase, 1);
        assert_eq!(s.output().x_des[7..10], [0.45, 0.0, 0.60]);
        s.update(2.0, &state([0.45, 0.0, 0.59]));
        s.update(4.99, &state([0.45, 0.0, 0.59]));
        assert_eq!(s.output().phase, 1, "3 s idle at the second target");
        s.update(5.0, &state([0.45, 0.0, 0.59]));
        assert_eq!(s.output().phase, 2);
        assert_eq!(s.output().x_des[0..3], [0.6, 0.0, 0.47]);
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        s.update(6.0, &state([0.69, 0.0, 0.49]));
        assert_eq!(s.output().outcome, TaskOutcome::Success);
        assert_eq!(s.output().reached_at_s[2], 6.0);
    }

    #[test]
    fn failures_end_the_run() {
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        s.update(0.0, &state([0.7, 0.0, 0.485]));
        s.update(0.1, &state([0.7, 0.0, 0.2]));
        assert_eq!(s.output().outcome, TaskOutcome::TrayFell);
        // The outcome is final.
        s.update(0.2, &state([0.45, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::TrayFell);

        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        s.update(0.0, &state([1.5, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::LeftWorkspace);

        let mut s = TaskSequencer::new(TaskParams { time_limit_s: 1.0, ..Default::default() }).unwrap();
        s.update(10.0, &state([0.7, 0.0, 0.485]));
        s.update(11.001, &state([0.7, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::TimeLimit);

        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        let mut x = state([0.7, 0.0, 0.485]);
        x[12] = f64::NAN;
        s.update(0.0, &x);
        assert_eq!(s.output().outcome, TaskOutcome::BadState);
    }

    #[test]
    fn a_tray_lost_during_the_hold_fails_instead_of_reaching_the_next_target() {
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        s.update(0.0, &state([0.46, 0.0, 0.485]));
        s.update(0.5, &state([0.46, 0.0, 0.485]));
        assert_eq!(s.output().phase, 1);
        s.update(0.8, &state([0.45, 0.0, 0.59])); // lifted: target 2 reached, the 3 s hold runs
        assert!(!s.output().reached_at_s[1].is_nan());
        // 19 cm away during the hold (a wobble): still held.
        s.update(1.0, &state([0.45 + 0.19 * 0.6, 0.0, 0.59 - 0.19 * 0.8]));
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        // The tray slid off the palm back onto the supports, within 5 cm of the third target:
        // without the hold check the sequencer would give target 3 at 3.8 s and succeed at once.
        s.update(1.5, &state([0.68, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::TrayLost);
        s.update(3.8, &state([0.68, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::TrayLost, "the outcome is final");
        assert_eq!(s.output().phase, 1);
        // Straying before a target is reached is not a loss (the drag starts 25 cm away).
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        s.update(0.0, &state([0.7, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::Running);
    }

    /// EE at `p_ee`, tray at `p_tray`.
    fn state_with_ee(p_ee: [f64; 3], p_tray: [f64; 3]) -> [f64; 19] {
        let mut x = state(p_tray);
        x[0..3].copy_from_slice(&p_ee);
        x
    }

    fn gated() -> TaskSequencer {
        TaskSequencer::new(TaskParams { palm_gate: Some(PalmGate::default()), ..Default::default() }).unwrap()
    }

    #[test]
    fn palm_gate_holds_the_lift_until_the_palm_is_under_the_tray() {
        let gate = PalmGate { timeout_s: 1.0, ..Default::default() };
        let mut s = TaskSequencer::new(TaskParams { palm_gate: Some(gate), ..Default::default() }).unwrap();
        let (ee, tray) = ([0.41, 0.0, 0.47], [0.48, 0.0, 0.485]); // 7 cm off: would tip
        s.update(0.0, &state_with_ee(ee, tray));
        assert_eq!(s.output().reached_at_s[0], 0.0);
        s.update(0.6, &state_with_ee(ee, tray));
        assert_eq!(s.output().phase, 0, "idle time over, but the palm is not under the tray");
        assert_eq!(s.output().x_des[7..10], [0.45, 0.0, 0.485], "target 1 is held");
        // The palm gets under the tray (5 cm off): released after the 0.1 s dwell.
        let under = state_with_ee([0.43, 0.0, 0.47], tray);
        s.update(0.7, &under);
        s.update(0.79, &under);
        assert_eq!(s.output().phase, 0, "dwell not over");
        // A noisy estimate that strays out restarts the dwell.
        s.update(0.8, &state_with_ee(ee, tray));
        s.update(0.85, &under);
        s.update(0.94, &under);
        assert_eq!(s.output().phase, 0, "dwell restarted at 0.85 s");
        s.update(0.951, &under);
        assert_eq!(s.output().phase, 1);
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        assert_eq!(s.output().x_des[7..10], [0.45, 0.0, 0.60], "the lift");
    }

    #[test]
    fn palm_gate_adds_no_wait_when_the_palm_is_under_the_tray_during_the_idle_time() {
        let mut s = gated();
        let x = state_with_ee([0.44, 0.01, 0.47], [0.47, -0.01, 0.485]);
        s.update(0.0, &x);
        s.update(0.49, &x);
        assert_eq!(s.output().phase, 0);
        s.update(0.5, &x);
        assert_eq!(s.output().phase, 1);
    }

    #[test]
    fn palm_gate_times_out_with_a_clear_outcome() {
        let mut s = gated();
        let x = state_with_ee([0.41, 0.0, 0.47], [0.48, 0.0, 0.485]);
        s.update(0.0, &x);
        s.update(0.79, &x); // idle 0.5 s + timeout 0.3 s: not yet past
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        s.update(0.801, &x);
        assert_eq!(s.output().outcome, TaskOutcome::PalmNotUnderTray);
        assert_eq!(s.output().phase, 0, "never lifted");
        s.update(2.0, &state_with_ee([0.45, 0.0, 0.47], [0.45, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::PalmNotUnderTray, "the outcome is final");
        // Without the gate the same states lift at the idle time's end.
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        s.update(0.0, &x);
        s.update(0.5, &x);
        assert_eq!(s.output().phase, 1);
    }

    /// A drag that moves the tray and leaves it at rest 5.2 cm short of T1 (never declared)
    /// starts over after the gate's `stall_s`; the tray resting where the drag starts, or still
    /// moving, is no stall; a second stall with no retry left ends the run before any lift.
    #[test]
    fn a_drag_that_stalls_short_of_the_gated_target_starts_over() {
        let gate = PalmGate { retries: 1, ..Default::default() };
        let mut s = TaskSequencer::new(TaskParams { palm_gate: Some(gate), ..Default::default() }).unwrap();
        let resting = state([0.7, 0.0, 0.485]);
        s.update(0.0, &resting);
        s.update(1.0, &resting);
        assert!(!s.output().retrying, "at rest where the drag starts: not a stall");
        let mut moving = state([0.55, 0.0, 0.485]);
        moving[16] = -0.3;
        s.update(1.1, &moving);
        s.update(2.0, &moving);
        assert!(!s.output().retrying, "still moving");
        let short = state([0.502, 0.0, 0.485]);
        s.update(2.1, &short);
        s.update(2.59, &short);
        assert!(!s.output().retrying, "stalled for less than 0.5 s");
        assert!(s.output().reached_at_s[0].is_nan(), "5.2 cm away: T1 not reached");
        s.update(2.61, &short);
        let o = *s.output();
        assert_eq!((o.outcome, o.retries, o.retrying), (TaskOutcome::Running, 1, true));
        assert_eq!(o.x_des[7..10], [0.7, 0.0, 0.485], "the tray goes back onto the supports");
        let back = state([0.69, 0.0, 0.485]);
        s.update(3.0, &back);
        s.update(3.301, &back);
        assert!(!s.output().retrying, "the drag again");
        s.update(3.35, &back);
        s.update(3.4, &short);
        s.update(3.91, &short);
        assert_eq!(s.output().outcome, TaskOutcome::PalmNotUnderTray, "stalled again, no retry left");
        assert_eq!(s.output().phase, 0, "never lifted");
    }

    #[test]
    fn a_timed_out_gate_retries_the_drag_from_the_supports() {
        let mut s = TaskSequencer::new(TaskParams {
            palm_gate: Some(PalmGate { retries: 1, ..Default::default() }),
            ..Default::default()
        })
        .unwrap();
        let off = state_with_ee([0.41, 0.0, 0.47], [0.48, 0.0, 0.485]); // palm 7 cm off
        s.update(0.0, &off);
        s.update(0.801, &off); // the gate times out: retry 1 of 1
        let o = *s.output();
        assert_eq!((o.outcome, o.retries, o.retrying, o.phase), (TaskOutcome::Running, 1, true, 0));
        assert!(o.reached_at_s[0].is_nan(), "target 1 is pursued again");
        assert_eq!(o.x_des[7..10], [0.7, 0.0, 0.485], "the tray goes back onto the supports");
        assert_eq!(o.x_des[0..3], [0.6, 0.0, 0.47]);
        // Far from target 1 during the retry: not a lost tray.
        let back = state_with_ee([0.6, 0.0, 0.47], [0.69, 0.0, 0.485]);
        s.update(2.0, &back);
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        s.update(2.29, &back);
        assert!(s.output().retrying, "0.3 s idle on the supports");
        s.update(2.301, &back);
        assert!(!s.output().retrying);
        assert_eq!(s.output().x_des[7..10], [0.45, 0.0, 0.485], "the drag again");
        // This time the palm ends under the tray: the lift follows.
        let under = state_with_ee([0.44, 0.0, 0.47], [0.47, 0.0, 0.485]);
        s.update(3.0, &under);
        assert_eq!(s.output().reached_at_s[0], 3.0);
        s.update(3.5, &under);
        assert_eq!(s.output().phase, 1);
        // A second timeout with no retry left ends the run as before.
        let mut s = TaskSequencer::new(TaskParams {
            palm_gate: Some(PalmGate { retries: 1, ..Default::default() }),
            ..Default::default()
        })
        .unwrap();
        s.update(0.0, &off);
        s.update(0.801, &off);
        s.update(2.0, &back);
        s.update(2.5, &back);
        s.update(3.0, &off);
        s.update(4.501, &off);
        assert_eq!(s.output().outcome, TaskOutcome::PalmNotUnderTray);
        assert_eq!(s.output().retries, 1);
    }

    #[test]
    fn tray_angular_velocity_target_undoes_the_tilt() {
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.1);
        let mut x = state([0.7, 0.0, 0.485]);
        x[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        let w = Vector3::from_column_slice(&s.update(0.0, &x).x_des[13..16]);
        assert!((w - Vector3::new(-0.1, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        let mut p = TaskParams::default();
        p.targets[1].idle_s = -1.0;
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "targets[1].idle_s");
        let p = TaskParams { threshold_m: f64::NAN, ..Default::default() };
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "threshold_m");
        let p = TaskParams { hold_radius_m: 0.0, ..Default::default() };
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "hold_radius_m");
        let p = TaskParams { targets: vec![], ..Default::default() };
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "targets");
        let p = TaskParams { cycles: 0, ..Default::default() };
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "cycles");
        let p = TaskParams { settle_s: -1.0, ..Default::default() };
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "settle_s");
        let mut p = TaskParams::default();
        p.targets[2].yaw_deg = Some(f64::NAN);
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "targets[2].yaw_deg");
        let gate = |g: PalmGate| TaskParams { palm_gate: Some(g), ..Default::default() };
        let p = gate(PalmGate { target: 3, ..Default::default() });
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "palm_gate.target");
        let p = gate(PalmGate { max_offset_m: f64::NAN, ..Default::default() });
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "palm_gate.max_offset_m");
        let p = gate(PalmGate { dwell_s: -0.1, ..Default::default() });
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "palm_gate.dwell_s");
        let p = gate(PalmGate { timeout_s: 0.0, ..Default::default() });
        assert_eq!(TaskSequencer::new(p).unwrap_err().field, "palm_gate.timeout_s");
        let mut g = PalmGate::default();
        g.retry.tray[2] = f64::INFINITY;
        assert_eq!(TaskSequencer::new(gate(g)).unwrap_err().field, "palm_gate.retry.tray");
        let mut g = PalmGate::default();
        g.retry.idle_s = -1.0;
        assert_eq!(TaskSequencer::new(gate(g)).unwrap_err().field, "palm_gate.retry.idle_s");
        assert!(TaskSequencer::new(gate(PalmGate { dwell_s: 0.0, ..Default::default() })).is_ok());
    }

    fn cycles(n: u32) -> TaskSequencer {
        TaskSequencer::new(TaskParams { cycles: n, settle_s: 1.0, ..Default::default() }).unwrap()
    }

    /// Walks one cycle of Table I from `t0`, the tray teleported to each target in turn.
    fn walk_cycle(s: &mut TaskSequencer, t0: f64) -> f64 {
        s.update(t0, &state([0.46, 0.0, 0.485]));
        s.update(t0 + 0.5, &state([0.46, 0.0, 0.485]));
        s.update(t0 + 0.6, &state([0.45, 0.0, 0.59]));
        s.update(t0 + 3.6, &state([0.45, 0.0, 0.59]));
        s.update(t0 + 4.0, &state([0.69, 0.0, 0.485]));
        t0 + 4.0
    }

    #[test]
    fn cycles_repeat_the_targets_without_reset_and_count() {
        let mut s = cycles(2);
        let t = walk_cycle(&mut s, 0.0);
        let o = *s.output();
        assert_eq!((o.cycle, o.phase, o.cycles_done, o.outcome), (1, 0, 1, TaskOutcome::Running));
        assert!(o.reached_at_s.iter().all(|r| r.is_nan()), "a new cycle clears its reached times");
        assert_eq!(o.x_des[7..10], [0.45, 0.0, 0.485], "T1 again");
        let t = walk_cycle(&mut s, t + 0.001);
        let o = *s.output();
        assert_eq!((o.cycles_done, o.outcome, o.finished), (2, TaskOutcome::Success, false));
        assert_eq!(o.succeeded_at_s, t);
        // The final target is held for settle_s, then the run finishes.
        s.update(t + 0.999, &state([0.69, 0.0, 0.485]));
        assert!(!s.output().finished);
        assert_eq!(s.output().x_des[7..10], [0.7, 0.0, 0.485]);
        s.update(t + 1.0, &state([0.69, 0.0, 0.485]));
        assert!(s.output().finished);
        assert_eq!(s.output().outcome, TaskOutcome::Success, "settling does not change the task's verdict");
    }

    #[test]
    fn the_time_limit_and_the_palm_gate_apply_per_cycle() {
        let mut s = TaskSequencer::new(TaskParams {
            cycles: 3,
            time_limit_s: 6.0,
            palm_gate: Some(PalmGate { retries: 1, ..Default::default() }),
            ..Default::default()
        })
        .unwrap();
        // Cycle 1 uses its retry; its time limit (6 s) is not the run's.
        let off = state_with_ee([0.41, 0.0, 0.47], [0.48, 0.0, 0.485]);
        let under = state_with_ee([0.45, 0.0, 0.47], [0.46, 0.0, 0.485]);
        s.update(0.0, &off);
        s.update(1.501, &off);
        assert!(s.output().retrying);
        s.update(1.6, &state([0.69, 0.0, 0.485]));
        s.update(2.1, &state([0.69, 0.0, 0.485]));
        assert!(!s.output().retrying);
        s.update(2.2, &under);
        s.update(2.7, &under);
        assert_eq!(s.output().phase, 1);
        s.update(2.8, &state([0.45, 0.0, 0.59]));
        s.update(5.8, &state([0.45, 0.0, 0.59]));
        s.update(5.9, &state([0.69, 0.0, 0.485]));
        assert_eq!((s.output().cycle, s.output().cycles_done), (1, 1), "cycle 1 done at 5.9 s");
        // Cycle 2: the gate has its retry again.
        s.update(6.0, &off);
        s.update(7.501, &off);
        assert_eq!((s.output().retrying, s.output().retries), (true, 2), "a fresh retry budget");
        assert_eq!(s.output().outcome, TaskOutcome::Running, "7.5 s into the run, 1.6 s into cycle 2");
        // Cycle 2 runs out of its own time.
        s.update(11.8, &state([0.69, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        s.update(11.95, &state([0.69, 0.0, 0.485]));
        assert_eq!(s.output().outcome, TaskOutcome::TimeLimit);
        assert!(s.output().finished, "a failure finishes at once");
    }

    #[test]
    fn a_tray_not_seen_for_too_long_stops_the_run() {
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        let resting = state([0.7, 0.0, 0.485]);
        s.watch_tray_age(0.08);
        s.update(0.1, &resting);
        s.watch_tray_age(0.5);
        s.update(0.5, &resting);
        assert_eq!(s.output().outcome, TaskOutcome::Running, "0.5 s old: at the limit");
        s.watch_tray_age(0.501);
        s.update(0.51, &resting);
        assert_eq!((s.output().outcome, s.output().finished), (TaskOutcome::TrayNotSeen, true));
        s.watch_tray_age(0.0);
        s.update(0.52, &resting);
        assert_eq!(s.output().outcome, TaskOutcome::TrayNotSeen, "the outcome is final");
        // A NaN age is no age: stopped too.
        let mut s = TaskSequencer::new(TaskParams::default()).unwrap();
        s.watch_tray_age(f64::NAN);
        assert_eq!(s.output().outcome, TaskOutcome::TrayNotSeen);
        // No limit: never stopped for it.
        let mut s = TaskSequencer::new(TaskParams { max_tray_age_s: None, ..Default::default() }).unwrap();
        s.watch_tray_age(100.0);
        s.update(0.1, &resting);
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        let bad = TaskParams { max_tray_age_s: Some(0.0), ..Default::default() };
        assert_eq!(TaskSequencer::new(bad).unwrap_err().field, "max_tray_age_s");
    }

    #[test]
    fn a_target_is_not_reached_on_an_extrapolated_tray() {
        let p = TaskParams {
            targets: vec![TargetSpec::at([0.45, 0.0, 0.485], [0.45, 0.0, 0.47], 0.5)],
            ..Default::default()
        };
        let mut s = TaskSequencer::new(p).unwrap();
        let there = state([0.46, 0.0, 0.485]);
        s.watch_tray_age(0.3);
        s.update(1.0, &there);
        assert!(s.output().reached_at_s[0].is_nan(), "0.3 s since the last pose: not reached");
        assert_eq!(s.output().outcome, TaskOutcome::Running, "but not stale yet");
        s.watch_tray_age(0.05);
        s.update(1.1, &there);
        assert_eq!(s.output().reached_at_s[0], 1.1, "reached on a fresh pose");
        let bad = TaskParams { reach_max_tray_age_s: f64::NAN, ..Default::default() };
        assert_eq!(TaskSequencer::new(bad).unwrap_err().field, "reach_max_tray_age_s");
    }

    #[test]
    fn a_target_with_a_yaw_needs_the_orientation_too() {
        let target = TargetSpec { yaw_deg: Some(0.0), ..TargetSpec::at([0.55, 0.0, 0.485], [0.55, 0.0, 0.469], 0.0) };
        let p = TaskParams { targets: vec![target], settle_s: 0.0, ..Default::default() };
        let mut s = TaskSequencer::new(p).unwrap();
        let turned = |deg: f64| {
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians());
            let mut x = state([0.55, 0.01, 0.485]);
            x[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
            x
        };
        s.update(0.0, &turned(45.0));
        assert_eq!(s.output().outcome, TaskOutcome::Running, "in position, 45 deg off");
        // The angular velocity target turns the tray back: -45 deg about z.
        let w = Vector3::from_column_slice(&s.output().x_des[13..16]);
        assert!((w - Vector3::new(0.0, 0.0, -45f64.to_radians())).norm() < 1e-12, "{w}");
        s.update(0.1, &turned(10.5));
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        // At the yaw but tipped 20 deg about x (a tray falling off the palm): not reached.
        let tipped = {
            let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 20f64.to_radians());
            let mut x = state([0.55, 0.01, 0.485]);
            x[3..7].copy_from_slice(&[q.w, q.i, q.j, q.k]);
            x
        };
        assert!(yaw_of(&quaternion(&tipped)).abs() < 1e-12, "its yaw is on target");
        s.update(0.15, &tipped);
        assert_eq!(s.output().outcome, TaskOutcome::Running, "tilted 20 deg");
        s.update(0.2, &turned(-9.5));
        assert_eq!((s.output().outcome, s.output().finished), (TaskOutcome::Success, true));
        // A turned target: q_des in x_des, the error measured from it, wrapped across +-180.
        let t = TargetSpec { yaw_deg: Some(175.0), ..target };
        let s = TaskSequencer::new(TaskParams { targets: vec![t], ..Default::default() }).unwrap();
        let q = t.orientation();
        assert_eq!(s.output().x_des[3..7], [q.w, q.i, q.j, q.k]);
        let near = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), (-177f64).to_radians());
        assert!(
            s.at_target(&t, &Vector3::new(0.55, 0.0, 0.485), &near, &Vector3::zeros()),
            "8 deg apart across the wrap"
        );
        assert!((angle_diff(3.0, -3.0) - (6.0 - std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn a_place_with_a_speed_limit_waits_for_the_tray_to_stop_then_the_palm_lets_go() {
        let place =
            TargetSpec { max_speed_mps: Some(0.05), ..TargetSpec::at([0.7, 0.0, 0.485], [0.6, 0.0, 0.47], 0.0) };
        let release = Release { ee: [0.55, 0.0, 0.43] };
        let p = TaskParams { targets: vec![place], settle_s: 1.0, release: Some(release), ..Default::default() };
        let mut s = TaskSequencer::new(p).unwrap();
        let moving = |x_tray: f64, v: f64| {
            let mut x = state([x_tray, 0.0, 0.485]);
            x.set_v_tray([v, 0.0, 0.0]);
            x
        };
        // Within 5 cm but still sliding at 0.2 m/s: not placed.
        s.update(0.0, &moving(0.68, 0.2));
        assert_eq!(s.output().outcome, TaskOutcome::Running);
        assert_eq!(s.output().x_des.p_ee(), [0.6, 0.0, 0.47], "the place target is pursued");
        // Slow 3 cm short, but only for one update, then moving again: not placed.
        s.update(0.05, &moving(0.67, 0.01));
        assert_eq!(s.output().outcome, TaskOutcome::Running, "one slow estimate is not a stop");
        s.update(0.06, &moving(0.67, 0.1));
        s.update(0.08, &moving(0.67, 0.01));
        s.update(0.27, &moving(0.67, 0.01));
        assert_eq!(s.output().outcome, TaskOutcome::Running, "slow for 0.19 s of the 0.2 s");
        // Stopped for 0.2 s: placed; C3 is told to keep the tray there and take the palm away.
        s.update(0.28, &moving(0.67, 0.01));
        let out = *s.output();
        assert_eq!((out.outcome, out.releasing, out.finished), (TaskOutcome::Success, true, false));
        assert_eq!(out.x_des.p_tray(), [0.67, 0.0, 0.485], "the tray's target is where it was placed");
        assert_eq!(out.x_des.p_ee(), [0.55, 0.0, 0.43]);
        // It stays so while settling, wherever the estimate goes, and the run then finishes.
        s.update(0.5, &moving(0.69, 0.0));
        assert_eq!(s.output().x_des.p_tray(), [0.67, 0.0, 0.485]);
        s.update(1.3, &moving(0.69, 0.0));
        assert!(s.output().finished);
        // Without a release the final target is held.
        let p = TaskParams { targets: vec![place], settle_s: 1.0, ..Default::default() };
        let mut s = TaskSequencer::new(p).unwrap();
        s.update(0.0, &moving(0.67, 0.0));
        s.update(0.2, &moving(0.67, 0.0));
        assert_eq!((s.output().outcome, s.output().releasing), (TaskOutcome::Success, false));
        assert_eq!(s.output().x_des.p_ee(), [0.6, 0.0, 0.47]);
        let bad = TaskParams { targets: vec![TargetSpec { max_speed_mps: Some(-1.0), ..place }], ..Default::default() };
        assert_eq!(TaskSequencer::new(bad).unwrap_err().field, "targets[0].max_speed_mps");
        let bad = TaskParams { release: Some(Release { ee: [f64::NAN, 0.0, 0.4] }), ..Default::default() };
        assert_eq!(TaskSequencer::new(bad).unwrap_err().field, "release.ee");
    }

    #[test]
    fn an_ee_outside_its_box_stops_the_run_also_while_settling() {
        let ws = EeWorkspace { min: [0.35, -0.15, 0.30], max: [0.65, 0.15, 0.75] };
        let p = TaskParams { ee_workspace: Some(ws), ..Default::default() };
        let mut s = TaskSequencer::new(p.clone()).unwrap();
        let mut x = state([0.7, 0.0, 0.485]);
        s.update(0.0, &x);
        assert_eq!(s.output().outcome, TaskOutcome::Running, "EE at the start is inside");
        x.set_p_ee([0.66, 0.0, 0.47]);
        s.update(0.001, &x);
        assert_eq!((s.output().outcome, s.output().finished), (TaskOutcome::EeLeftWorkspace, true));
        // While settling after a success.
        let one = TaskParams { targets: vec![TargetSpec { idle_s: 0.0, ..p.targets[0] }], settle_s: 1.0, ..p };
        let mut s = TaskSequencer::new(one).unwrap();
        let mut x = state([0.45, 0.0, 0.485]);
        s.update(0.0, &x);
        assert_eq!((s.output().outcome, s.output().finished), (TaskOutcome::Success, false));
        x.set_p_ee([0.45, 0.0, 0.2]);
        s.update(0.5, &x);
        assert_eq!((s.output().outcome, s.output().finished), (TaskOutcome::EeLeftWorkspace, true));
        let bad = TaskParams { ee_workspace: Some(EeWorkspace { max: [0.3, 0.15, 0.75], ..ws }), ..Default::default() };
        assert_eq!(TaskSequencer::new(bad).unwrap_err().field, "ee_workspace.min[0]/max[0]");
    }
}
