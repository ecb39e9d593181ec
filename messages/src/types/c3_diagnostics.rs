use crate::{SolveStatus, impl_message};

/// One C3 solve, as measured: the wall-clock part of the planner's output, kept off the plan so
/// that lockstep plans are bit-identical from run to run.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct C3Diagnostics {
    /// Time of the state the solve started from, ns.
    pub stamp_ns: u64,
    /// Solves so far.
    pub seq: u64,
    /// Wall-clock duration of this solve (LCS linearisation + ADMM), s.
    pub wall_solve_s: f64,
    /// Solves that produced no plan so far.
    pub failures: u64,
    /// Outcome of this solve.
    pub status: SolveStatus,
    /// How far the EE position of C3's initial state (after the latency compensation's
    /// prediction from the previous plan) was from the measured one, m.
    pub x0_ee_offset_m: f64,
    /// The prediction hit its clamp: C3 planned from the clamp's edge.
    pub x0_clamped: bool,
}
impl_message!(C3Diagnostics, "palmflow/C3Diagnostics/2", seq);
