//! The `task` operator: LCS state in; the C3 target and the task status out.

use crate::{Outcome, TaskParams, TaskSequencer};
use palmflow_messages::{LcsState, TASK_MAX_PHASES, Target, TaskOutcome, TaskStatus};
use palmflow_runtime::{
    Input, Io, Operator, OperatorError, Output, ParamCheck, Params, PortDecl, Setup, input, output,
};

impl Params for TaskParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = TaskParams::validate(self) {
            check.require(false, &e.field, e.rule, e.value);
        }
        check.require(
            self.targets.len() <= TASK_MAX_PHASES,
            "targets",
            "at most 4 targets fit the status message",
            self.targets.len(),
        );
    }
}

/// Ports: `state` (LcsState) in; `target` (Target) and `status` (TaskStatus) out.
pub struct TaskOp {
    seq_fsm: TaskSequencer,
    state: Input<LcsState>,
    target: Output<Target>,
    status: Output<TaskStatus>,
    seq: u64,
}

impl Operator for TaskOp {
    type Params = TaskParams;
    const INPUTS: &'static [PortDecl] = &[input::<LcsState>("state")];
    const OUTPUTS: &'static [PortDecl] = &[output::<Target>("target"), output::<TaskStatus>("status")];

    fn new(params: TaskParams, setup: &mut Setup) -> Result<Self, OperatorError> {
        let seq_fsm = TaskSequencer::new(params)
            .map_err(|e| OperatorError::Setup { operator: setup.operator_name().into(), message: e.to_string() })?;
        Ok(Self {
            seq_fsm,
            state: setup.input("state")?,
            target: setup.output("target")?,
            status: setup.output("status")?,
            seq: 0,
        })
    }

    fn start(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        // Publish the first target right away so C3 can start before the first state.
        let (x_des, now_ns) = (self.seq_fsm.output().x_des, io.now_ns());
        let t = io.write(&self.target);
        t.stamp_ns = now_ns;
        t.x_des = x_des;
        Ok(())
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let now_ns = io.now_ns();
        let Some(x) = io.read_fresh(&self.state).map(|s| s.x) else { return Ok(()) };
        let out = *self.seq_fsm.update(now_ns as f64 * 1e-9, &x);
        self.seq += 1;
        let t = io.write(&self.target);
        t.stamp_ns = now_ns;
        t.seq = self.seq;
        t.x_des = out.x_des;
        t.phase = out.phase as u32;
        let s = io.write(&self.status);
        s.stamp_ns = now_ns;
        s.seq = self.seq;
        s.phase = out.phase as u32;
        for (dst, r) in s.reached_ns.iter_mut().zip(out.reached_at_s) {
            *dst = (!r.is_nan()).then(|| (r * 1e9).round() as u64);
        }
        s.done = out.outcome != Outcome::Running;
        s.success = out.outcome == Outcome::Success;
        s.outcome = match out.outcome {
            Outcome::Running => TaskOutcome::Running,
            Outcome::Success => TaskOutcome::Success,
            Outcome::TrayFell => TaskOutcome::TrayFell,
            Outcome::LeftWorkspace => TaskOutcome::LeftWorkspace,
            Outcome::TimeLimit => TaskOutcome::TimeLimit,
            Outcome::BadState => TaskOutcome::BadState,
        };
        Ok(())
    }
}

/// Parameters of the `report` operator.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportParams {
    /// Write the run summary as JSON here (empty: don't). Relative to the working directory.
    pub summary_json: String,
}

impl Params for ReportParams {}

/// The summary of a task run (printed at the end, and written as JSON if asked).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RunSummary {
    pub success: bool,
    pub outcome: String,
    /// Sim (graph) time at which each target was first reached, s.
    pub reached_s: Vec<Option<f64>>,
    /// Graph time of the last status, s.
    pub sim_time_s: f64,
    /// Wall time from the first to the last tick of the report, s (informative).
    pub wall_time_s: f64,
    pub c3_solves: u64,
    pub c3_failures: u64,
    /// Plans per second of graph time.
    pub c3_rate_hz: f64,
    /// Wall-clock C3 solve time, ms.
    pub c3_solve_p50_ms: f64,
    pub c3_solve_p99_ms: f64,
    /// Franka I/O events over the run.
    pub franka_missed: u64,
    pub franka_torque_clamped: u64,
    pub franka_rate_clamped: u64,
}

/// The `report` operator: collects task status, C3 solve times and Franka I/O counters and
/// prints one summary when the run ends. A run that ends in failure makes the launch fail.
///
/// Ports: `status` (TaskStatus) and, optional, `c3` (C3Diagnostics, every sample) and `franka`
/// (FrankaStatus) in; no outputs.
pub struct ReportOp {
    params: ReportParams,
    status_in: Input<TaskStatus>,
    c3_in: Input<palmflow_messages::C3Diagnostics>,
    franka_in: Input<palmflow_messages::FrankaStatus>,
    status: TaskStatus,
    franka: palmflow_messages::FrankaStatus,
    solve_s: Vec<f64>,
    c3_failures: u64,
    wall_start: Option<std::time::Instant>,
    wall_s: f64,
    failed: bool,
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

impl ReportOp {
    /// The summary of what has been seen so far.
    pub fn summary(&self) -> RunSummary {
        let mut sorted = self.solve_s.clone();
        sorted.sort_by(f64::total_cmp);
        let s = &self.status;
        let sim_time_s = s.stamp_ns as f64 * 1e-9;
        RunSummary {
            success: s.success,
            outcome: format!("{:?}", s.outcome),
            reached_s: s.reached_ns.iter().map(|r| r.map(|ns| ns as f64 * 1e-9)).collect(),
            sim_time_s,
            wall_time_s: self.wall_s,
            c3_solves: self.solve_s.len() as u64,
            c3_failures: self.c3_failures,
            c3_rate_hz: if sim_time_s > 0.0 { self.solve_s.len() as f64 / sim_time_s } else { 0.0 },
            c3_solve_p50_ms: 1e3 * percentile(&sorted, 0.5),
            c3_solve_p99_ms: 1e3 * percentile(&sorted, 0.99),
            franka_missed: self.franka.missed,
            franka_torque_clamped: self.franka.torque_clamped,
            franka_rate_clamped: self.franka.rate_clamped,
        }
    }
}

impl Operator for ReportOp {
    type Params = ReportParams;
    const INPUTS: &'static [PortDecl] = &[
        input::<TaskStatus>("status"),
        input::<palmflow_messages::C3Diagnostics>("c3").optional().queued(),
        input::<palmflow_messages::FrankaStatus>("franka").optional(),
    ];
    const OUTPUTS: &'static [PortDecl] = &[];

    fn new(params: ReportParams, setup: &mut Setup) -> Result<Self, OperatorError> {
        Ok(Self {
            params,
            status_in: setup.input("status")?,
            c3_in: setup.input("c3")?,
            franka_in: setup.input("franka")?,
            status: TaskStatus::default(),
            franka: Default::default(),
            solve_s: Vec::with_capacity(1 << 16),
            c3_failures: 0,
            wall_start: None,
            wall_s: 0.0,
            failed: false,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let start = *self.wall_start.get_or_insert_with(std::time::Instant::now);
        self.wall_s = start.elapsed().as_secs_f64();
        if let Some(d) = io.read_fresh(&self.c3_in) {
            self.solve_s.push(d.wall_solve_s);
            self.c3_failures = d.failures;
        }
        if let Some(f) = io.read(&self.franka_in) {
            self.franka = f.value.clone();
        }
        if let Some(s) = io.read_fresh(&self.status_in) {
            self.status = s.clone();
            if s.done && !s.success && !self.failed {
                self.failed = true;
                return Err(io.error(format!(
                    "the task failed: {:?} at t = {:.3} s",
                    s.outcome,
                    s.stamp_ns as f64 * 1e-9
                )));
            }
        }
        Ok(())
    }

    fn stop(&mut self) {
        let s = self.summary();
        let reached: Vec<String> =
            s.reached_s.iter().map(|r| r.map_or("-".to_string(), |t| format!("{t:.2} s"))).collect();
        eprintln!(
            "palmflow: task {} ({}); targets reached at [{}]; sim {:.2} s in {:.2} s wall; C3 {} plans ({:.0} Hz), solve p50 {:.2} ms p99 {:.2} ms, {} failed; franka: {} missed, {} torque-clamped, {} rate-clamped cycles",
            if s.success { "SUCCEEDED" } else { "did not succeed" },
            s.outcome,
            reached.join(", "),
            s.sim_time_s,
            s.wall_time_s,
            s.c3_solves,
            s.c3_rate_hz,
            s.c3_solve_p50_ms,
            s.c3_solve_p99_ms,
            s.c3_failures,
            s.franka_missed,
            s.franka_torque_clamped,
            s.franka_rate_clamped,
        );
        if !self.params.summary_json.is_empty() {
            let text = serde_json::to_string_pretty(&s).unwrap_or_default();
            if let Err(e) = std::fs::write(&self.params.summary_json, text) {
                eprintln!("palmflow: report: cannot write summary_json `{}`: {e}", self.params.summary_json);
            }
        }
    }
}
