use crate::impl_message;

/// Most targets of one task cycle.
pub const TASK_MAX_TARGETS: usize = 8;

/// Progress of the task sequencer.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct TaskStatus {
    /// Time of the state it judged, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Cycle being run, 0-based (the task's `cycles` repeat the target sequence without reset).
    pub cycle: u32,
    /// Index of the target being pursued in this cycle (== the number of targets once all are
    /// reached).
    pub phase: u32,
    /// Time each target of this cycle was reached, ns (None: not yet; a new cycle or a retry of
    /// the palm gate clears them).
    pub reached_ns: [Option<u64>; TASK_MAX_TARGETS],
    /// Cycles whose every target was reached.
    pub cycles_done: u32,
    /// When the task declared success (its last target of its last cycle reached), ns; the final
    /// target is then held for the task's settle time before the run is `done`.
    pub succeeded_ns: Option<u64>,
    /// The run is over: it failed, or it succeeded and the settle time has passed.
    pub done: bool,
    /// The task's own verdict: every target of every cycle reached (judged on the estimate).
    pub success: bool,
    /// How the run stands.
    pub outcome: TaskOutcome,
    /// Times the palm gate started the drag over (the tray put back on the supports), all cycles.
    pub retries: u32,
    /// A retry is putting the tray back on the supports.
    pub retrying: bool,
}

/// How a task run stands or ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub enum TaskOutcome {
    #[default]
    Running,
    Success,
    /// The tray fell (below the task's `fall_z_m`).
    TrayFell,
    /// The tray left the task's workspace box.
    LeftWorkspace,
    /// The task's time limit passed.
    TimeLimit,
    /// The estimated state was not finite.
    BadState,
    /// The tray strayed farther than the task's `hold_radius_m` from a reached target during its
    /// idle time.
    TrayLost,
    /// The palm did not get under the tray before the lift within the task's palm gate timeout,
    /// or the drag stalled short of the gated target, with no retry left.
    PalmNotUnderTray,
    /// The EE left the task's EE workspace box (the planner's box grown by a margin): the run
    /// is stopped, as the paper's authors stopped theirs.
    EeLeftWorkspace,
    /// No tray pose was accepted for longer than the task's `max_tray_age_s` (the tag out of the
    /// camera's view, the camera or the pose operator stopped): the run is stopped instead of
    /// acting on an estimate that no longer follows the tray.
    TrayNotSeen,
}
impl_message!(TaskStatus, "palmflow/TaskStatus/5", seq);
