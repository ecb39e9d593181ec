use crate::{N_JOINTS, SolveStatus, impl_message};

/// Per-cycle diagnostics of the operational space controller.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct OscDiagnostics {
    /// Time of the state, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// QP outcome.
    pub status: SolveStatus,
    /// QP iterations.
    pub iterations: u32,
    /// EE position error (desired - measured), m, world.
    pub p_error: [f64; 3],
    /// Commanded EE force feed-forward, N, world.
    pub f_ff: [f64; 3],
    /// Commanded joint torques, N m.
    pub tau: [f64; N_JOINTS],
    /// True while the setpoint is a hold (no plan yet, or it expired), or there is none.
    pub hold: bool,
}
impl_message!(OscDiagnostics, "palmflow/OscDiagnostics/1", seq);
