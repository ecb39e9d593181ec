/// Outcome of an optimisation (MPC, OSC).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub enum SolveStatus {
    /// No solve has run yet.
    #[default]
    NotRun,
    /// Converged to tolerance.
    Solved,
    /// Stopped at the iteration limit; the result is the last iterate.
    MaxIterations,
    /// The problem has no solution.
    Infeasible,
    /// The solver failed numerically.
    NumericalError,
    /// No solve ran: the input (state, target) was not finite or not of the documented layout
    /// (appended last, so the other variants keep their wire tags).
    BadInput,
    /// A branch and bound stopped at its node limit; the result is the best point found
    /// (appended last).
    NodeLimit,
}
