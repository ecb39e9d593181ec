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
}
impl_message!(TaskStatus, "palmflow/TaskStatus/1");
