//! The `report` operator: watches a task run and, when it ends, returns its summary (the
//! `operators.report` part of the run's `summary.json`), prints one line about it and writes the
//! figures and an HTML page into the run folder.
//!
//! Inputs (all but `status` optional): `status` (TaskStatus), `target` (Target), `c3`
//! (C3Diagnostics, every sample), `franka` (FrankaStatus), `truth` (SimGroundTruth, every
//! sample) and `state` (LcsState, every sample). When the status says the run is done, the
//! verdict decides: by ground truth when `truth` is wired (simulation), else the task's own
//! (hardware); a failed verdict makes the tick fail, so the launch exits non-zero; the report is
//! written all the same. The report is not in the 1 kHz loop.

use std::path::Path;

use palmflow_api::{Input, Io, Operator, OperatorError, RunEnd, Setup};
use palmflow_messages::{C3Diagnostics, FrankaStatus, LcsState, SimGroundTruth, Target, TaskStatus};

use crate::plots::{self, RunSeries};
use crate::summary::{ReportParams, RunLog, RunSummary, secs};

/// Draws one figure of the run as SVG.
type DrawFn = fn(&RunSeries) -> Result<String, plots::PlotError>;

/// Writes the figures and the HTML page into `dir`; returns the names written (warnings on
/// stderr for the others).
fn write_files(dir: &Path, log: &RunLog, summary: &RunSummary, run: &RunEnd) -> Vec<String> {
    let series = log.series(&summary.reached_s);
    let figures: [(&str, &str, DrawFn); 4] = [
        ("fig8.svg", "EE and tray x / z against time (paper Fig. 8)", plots::fig8_svg),
        (
            "c3_solve_times.svg",
            "C3 per plan: wall-clock solve time, initial EE against the measured EE",
            plots::c3_solve_times_svg,
        ),
        ("contact_forces.svg", "Contact forces on the tray", plots::contact_forces_svg),
        ("estimation_error.svg", "Tray state estimation error", plots::estimation_error_svg),
    ];
    let mut written = Vec::new();
    let mut shown = Vec::new();
    let write = |name: &str, text: &str, written: &mut Vec<String>| match std::fs::write(dir.join(name), text) {
        Ok(()) => written.push(name.to_string()),
        Err(e) => eprintln!("palmflow: report: cannot write {}: {e}", dir.join(name).display()),
    };
    if let Err(e) = std::fs::create_dir_all(dir) {
        eprintln!("palmflow: report: cannot create the run folder {}: {e}", dir.display());
        return written;
    }
    for (name, caption, draw) in figures {
        match draw(&series) {
            Ok(svg) => {
                write(name, &svg, &mut written);
                shown.push((caption.to_string(), svg));
            }
            Err(e) => eprintln!("palmflow: report: {e}"),
        }
    }
    let title = format!("palmflow run of {}: {}", run.graph, summary.outcome);
    write("report.html", &plots::report_html(&title, &summary.sections(run), &shown), &mut written);
    written
}

/// The `report` operator (see the module doc).
pub struct ReportOp {
    status_in: Input<TaskStatus>,
    target_in: Input<Target>,
    c3_in: Input<C3Diagnostics>,
    franka_in: Input<FrankaStatus>,
    truth_in: Input<SimGroundTruth>,
    state_in: Input<LcsState>,
    log: RunLog,
    failed: bool,
}

impl ReportOp {
    /// The summary of what has been seen so far (no loops, no files).
    pub fn summary(&self) -> RunSummary {
        self.log.summary(0.0, &[])
    }
}

palmflow_api::ports! {
    /// The `ReportOp` kind's ports.
    pub struct ReportPorts {
        inputs {
            status: TaskStatus,
            target: Target => optional,
            c3: C3Diagnostics => optional queued,
            franka: FrankaStatus => optional,
            truth: SimGroundTruth => optional queued,
            state: LcsState => optional queued,
        }
        outputs {}
    }
}

impl Operator for ReportOp {
    type Params = ReportParams;
    type Ports = ReportPorts;

    fn new(params: ReportParams, ports: Self::Ports, _setup: &mut Setup) -> Result<Self, OperatorError> {
        Ok(Self {
            status_in: ports.status,
            target_in: ports.target,
            c3_in: ports.c3,
            franka_in: ports.franka,
            truth_in: ports.truth,
            state_in: ports.state,
            log: RunLog::new(&params),
            failed: false,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        // Every stamp from the run's start: a realtime run (whose graph time is the wall clock)
        // reports run time, not the epoch (lockstep: the start is 0).
        let t0 = io.origin_ns();
        let since = |ns: u64| ns.saturating_sub(t0);
        if let Some(d) = io.read_fresh(&self.c3_in) {
            self.log.on_c3(&C3Diagnostics { stamp_ns: since(d.stamp_ns), ..d.clone() });
        }
        if let Some(f) = io.read_fresh(&self.franka_in) {
            self.log.on_franka(&FrankaStatus { stamp_ns: since(f.stamp_ns), ..f.clone() });
        }
        if let Some(t) = io.read_fresh(&self.target_in) {
            self.log.on_target(&Target { stamp_ns: since(t.stamp_ns), ..t.clone() });
        }
        if let Some(g) = io.read_fresh(&self.truth_in) {
            self.log.on_truth(&SimGroundTruth { stamp_ns: since(g.stamp_ns), ..g.clone() });
        }
        if let Some(s) = io.read_fresh(&self.state_in) {
            self.log.on_state(&LcsState { stamp_ns: since(s.stamp_ns), ..s.clone() });
        }
        if let Some(s) = io.read_fresh(&self.status_in) {
            let mut s = s.clone();
            s.stamp_ns = since(s.stamp_ns);
            s.succeeded_ns = s.succeeded_ns.map(since);
            s.reached_ns.iter_mut().for_each(|r| *r = r.map(since));
            let s = &s;
            self.log.on_status(s);
            if s.done && !self.failed {
                // The run is over: the verdict decides the exit code (by ground truth in
                // simulation, else the task's own).
                let (t_s, outcome) = (secs(s.stamp_ns), s.outcome);
                let failure = match self.log.ground_truth() {
                    Some(g) if !g.success => Some(format!("by ground truth: {}", g.reasons.join("; "))),
                    Some(_) => None,
                    None if !s.success => Some(format!("{outcome:?} (the task's own verdict: no ground truth)")),
                    None => None,
                };
                if let Some(why) = failure {
                    self.failed = true;
                    return Err(io.error(format!("the task failed at t = {t_s:.3} s {why}")));
                }
            }
        }
        Ok(())
    }

    fn report(&mut self, run: &RunEnd) -> Option<serde_json::Value> {
        let mut summary = self.log.summary(run.wall_s, run.units);
        if let Some(dir) = run.run_dir {
            summary.files = write_files(dir, &self.log, &summary, run);
        }
        eprintln!("{}", summary.line());
        serde_json::to_value(&summary).ok()
    }
}
