use crate::impl_message;

/// Largest number of task phases.
pub const TASK_MAX_PHASES: usize = 4;

/// Progress of the task sequencer.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct TaskStatus {
    /// Time of the state it judged, ns.
    pub stamp_ns: u64,
    /// Sequence number of the producer.
    pub seq: u64,
    /// Current phase index.
    pub phase: u32,
    /// Time each phase's target was reached, ns (None: not yet).
    pub reached_ns: [Option<u64>; TASK_MAX_PHASES],
    /// All phases done.
    pub done: bool,
    /// Done and every target reached within its threshold.
    pub success: bool,
    /// How the run stands.
    pub outcome: TaskOutcome,
    /// Times the palm gate started the drag over (the tray put back on the supports).
    pub retries: u32,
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
    /// idle time (appended last, so the other variants keep their wire tags).
    TrayLost,
    /// The palm did not get under the tray before the lift within the task's palm gate timeout
    /// (appended last).
    PalmNotUnderTray,
}
impl_message!(TaskStatus, "palmflow/TaskStatus/2");
