//! What a unit reports at the end of a run (loop timing, drops): written by the executor, read by
//! the run summary and by operators' end-of-run reports. Depends on nothing in the runtime.

use std::collections::BTreeMap;

/// Summary of one unit.
#[derive(Debug, Clone, serde::Serialize)]
pub struct UnitSummary {
    /// Name.
    pub name: String,
    /// Samples dropped from full input queues (realtime only).
    pub overflowed: u64,
    /// Loop cycles.
    pub cycles: Option<u64>,
    /// Loop deadline misses.
    pub deadline_misses: Option<u64>,
    /// Longest loop cycle, ns.
    pub max_cycle_ns: Option<u64>,
    /// When the longest cycle began, s since the run's start.
    pub max_cycle_at_s: Option<f64>,
    /// SCHED_FIFO priority the unit's thread ran at: a loop's, and in realtime the clock source's
    /// (None: default scheduler).
    pub rt_priority: Option<u8>,
    /// Per output stream: samples this loop did not hand to a consumer in another thread (or
    /// the recorder) whose queue stayed locked (realtime loops never wait on one). Only streams
    /// with drops.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub busy_dropped: BTreeMap<String, u64>,
    /// Input reads of a realtime loop that found the queue locked by its producer (the loop
    /// went on with the previous sample and took the new one next cycle).
    #[serde(skip_serializing_if = "is_zero")]
    pub busy_reads: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}
