use crate::impl_message;

/// Timing of a loop group, published by the runtime on `<graph>/<loop>/diagnostics`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct LoopDiagnostics {
    /// Time of the last cycle's trigger, ns.
    pub stamp_ns: u64,
    /// Cycles run so far.
    pub cycles: u64,
    /// Cycles whose wall-clock duration exceeded the deadline.
    pub deadline_misses: u64,
    /// Deadline, ns.
    pub deadline_ns: u64,
    /// Wall-clock duration of the last cycle, ns.
    pub last_cycle_ns: u64,
    /// Longest cycle so far, ns.
    pub max_cycle_ns: u64,
}
impl_message!(LoopDiagnostics, "palmflow/LoopDiagnostics/1");
