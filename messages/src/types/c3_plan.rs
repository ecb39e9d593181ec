use crate::{LCS_STATE_DIM, SolveStatus, impl_message};

/// A C3 plan: state, input and contact-force knots from time `t0_ns` every `dt_s`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct C3Plan {
    /// Time of the state the plan was solved from, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Time of knot 0, ns.
    pub t0_ns: u64,
    /// Knot spacing, s.
    pub dt_s: f64,
    /// Number of knots.
    pub n_knots: u32,
    /// State knots (n_knots x 19).
    pub x: Vec<[f64; LCS_STATE_DIM]>,
    /// EE force input knots, N (n_knots x 3).
    pub u: Vec<[f64; 3]>,
    /// Contact impulses/forces, row-major n_knots x n_lambda.
    pub lambda: Vec<f64>,
    /// Contact variables per knot.
    pub n_lambda: u32,
    /// Solve time the plan's knot shift and latency compensation used, s: the modelled delay in
    /// lockstep graphs, the measured one in realtime graphs (`c3/diagnostics` has the wall time).
    pub solve_time_s: f64,
    /// ADMM iterations.
    pub iterations: u32,
    /// Outcome of the solve.
    pub status: SolveStatus,
}
impl_message!(C3Plan, "palmflow/C3Plan/1", seq);
