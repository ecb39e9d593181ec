//! The run report of a task graph: what a run did, judged by what really happened.
//!
//! The `report` operator ([`ReportOp`]) watches the task's status and targets, the state
//! estimate, C3's diagnostics, the Franka limiter and, in simulation, the simulator's ground
//! truth. When the run ends it gives the run's summary (`operators.report` of `summary.json`), a
//! one-line account, and `report.html` with the paper's Fig. 8 and the other figures.
//!
//! The verdict of a simulated run is ground truth's ([`verdict`]): every target truly reached
//! (the true tray within 5 cm of it at some moment while it was given; every declaration of the
//! task checked against the truth of its instant), and the place completed (after the last
//! target, the tray at rest below 2 cm/s on the supports, which carry most of its weight, within
//! 5 cm of the final target, and staying there). The task's own verdict, judged on the estimate,
//! is kept beside it. A run without ground truth (hardware) has only the task's verdict and says so.

mod operator;
pub mod plots;
pub mod summary;
pub mod verdict;

pub use operator::ReportOp;
pub use summary::{ReportParams, RunLog, RunSummary};
pub use verdict::{GroundTruthJudge, GroundTruthVerdict, VerdictParams};
