//! Runs a batch of lockstep launches as child processes of this binary, in parallel up to the
//! core count, each into its own run folder, with a progress line on the terminal.
//!
//! A run is `palmflow launch GRAPH --no-zenoh --run-dir DIR --set ...` (lockstep runs are
//! deterministic and need no network; each child is isolated, so one crashing run cannot take
//! the batch down). Its outcome is read back from `DIR/summary.json`.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;

/// One run to launch.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The arm of the experiment it belongs to.
    pub arm: String,
    pub graph: PathBuf,
    pub seed: u64,
    /// `op.param=value` overrides.
    pub set: Vec<String>,
    pub dir: PathBuf,
    /// Whether the run writes `recording.mcap` into its folder.
    pub record: bool,
}

/// What a run gave, read from its summary (ground truth first).
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub arm: String,
    pub seed: u64,
    pub set: Vec<String>,
    pub run_dir: PathBuf,
    /// The verdict (ground truth in simulation).
    pub success: bool,
    /// The task sequencer's own verdict.
    pub task_success: bool,
    /// The task's outcome.
    pub outcome: String,
    /// Why the verdict failed (empty on success); an error of the launch itself too.
    pub reasons: Vec<String>,
    /// Declarations the truth contradicts.
    pub disagreements: Vec<String>,
    /// True tray distance to each target when the task declared it, m (None: not declared).
    pub true_distance_at_declaration_m: Vec<Option<f64>>,
    /// Closest the true tray came to each target, m.
    pub min_true_distance_m: Vec<f64>,
    /// Targets (all cycles) the true tray reached.
    pub targets_truly_reached: usize,
    /// The place was completed (ground truth).
    pub place_completed: bool,
    /// True distance to the final target at the end of the run, m.
    pub end_distance_m: Option<f64>,
    /// Start to the place completed, s; and the same without the dwells.
    pub completion_s: Option<f64>,
    pub completion_without_dwells_s: Option<f64>,
    pub retries: u64,
    pub cycles_truly_completed: u64,
    /// How far the EE in C3's initial state was from the measured EE, p99 over the plans, mm
    /// (the latency compensation's prediction), and the share of plans at its clamp.
    pub c3_x0_ee_offset_p99_mm: Option<f64>,
    pub c3_x0_clamped_share: Option<f64>,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

impl RunResult {
    /// How far the run got by ground truth: targets truly reached, then the place.
    pub fn truth_score(&self) -> (usize, bool) {
        (self.targets_truly_reached, self.place_completed)
    }

    fn failed(spec: &RunSpec, why: String) -> RunResult {
        RunResult {
            arm: spec.arm.clone(),
            seed: spec.seed,
            set: spec.set.clone(),
            run_dir: spec.dir.clone(),
            success: false,
            task_success: false,
            outcome: "LaunchFailed".into(),
            reasons: vec![why],
            disagreements: vec![],
            true_distance_at_declaration_m: vec![],
            min_true_distance_m: vec![],
            targets_truly_reached: 0,
            place_completed: false,
            end_distance_m: None,
            completion_s: None,
            completion_without_dwells_s: None,
            retries: 0,
            cycles_truly_completed: 0,
            c3_x0_ee_offset_p99_mm: None,
            c3_x0_clamped_share: None,
            sim_time_s: 0.0,
            wall_time_s: 0.0,
        }
    }

    /// Reads the run's `summary.json` (the `report` operator's part).
    fn from_summary(spec: &RunSpec, summary: &serde_json::Value) -> RunResult {
        let r = &summary["operators"]["report"];
        if r.is_null() {
            let why = summary["error"].as_str().map_or_else(
                || format!("{}: the graph has no `report` operator", spec.graph.display()),
                |e| format!("the launch failed before the report: {e}"),
            );
            return RunResult::failed(spec, why);
        }
        let g = &r["ground_truth"];
        let strings = |v: &serde_json::Value| -> Vec<String> {
            v.as_array().map(|a| a.iter().filter_map(|s| s.as_str().map(String::from)).collect()).unwrap_or_default()
        };
        let targets = g["targets"].as_array().cloned().unwrap_or_default();
        let mut reasons = strings(&g["reasons"]);
        if g.is_null() && r["success"] != true {
            reasons.push(format!("the task's own verdict: {}", r["outcome"].as_str().unwrap_or("?")));
        }
        RunResult {
            arm: spec.arm.clone(),
            seed: spec.seed,
            set: spec.set.clone(),
            run_dir: spec.dir.clone(),
            success: r["success"] == true,
            task_success: r["task_success"] == true,
            outcome: r["outcome"].as_str().unwrap_or("?").into(),
            reasons,
            disagreements: strings(&g["disagreements"]),
            true_distance_at_declaration_m: targets
                .iter()
                .map(|t| t["true_distance_at_declaration_m"].as_f64())
                .collect(),
            min_true_distance_m: targets.iter().filter_map(|t| t["min_true_distance_m"].as_f64()).collect(),
            targets_truly_reached: targets.iter().filter(|t| t["truly_reached_s"].is_f64()).count(),
            place_completed: g["place"]["completed"] == true,
            end_distance_m: g["place"]["end_distance_m"].as_f64(),
            completion_s: g["completion_s"].as_f64(),
            completion_without_dwells_s: g["completion_without_dwells_s"].as_f64(),
            retries: r["retries"].as_u64().unwrap_or(0),
            cycles_truly_completed: g["cycles_truly_completed"].as_u64().unwrap_or(0),
            c3_x0_ee_offset_p99_mm: r["c3_x0_ee_offset_mm"]["p99"].as_f64(),
            c3_x0_clamped_share: r["c3_x0_clamped_share"].as_f64(),
            sim_time_s: r["sim_time_s"].as_f64().unwrap_or(0.0),
            wall_time_s: summary["wall_s"].as_f64().unwrap_or(0.0),
        }
    }
}

/// Launches one run and waits for it.
fn run_one(exe: &Path, spec: &RunSpec) -> RunResult {
    if let Err(e) = std::fs::create_dir_all(&spec.dir) {
        return RunResult::failed(spec, format!("cannot create the run folder {}: {e}", spec.dir.display()));
    }
    let log_path = spec.dir.join("launch.log");
    let log = match std::fs::File::create(&log_path) {
        Ok(f) => f,
        Err(e) => return RunResult::failed(spec, format!("cannot create {}: {e}", log_path.display())),
    };
    let mut cmd = Command::new(exe);
    cmd.arg("launch").arg(&spec.graph).arg("--no-zenoh").arg("--run-dir").arg(&spec.dir);
    if !spec.record {
        cmd.arg("--no-record");
    }
    for s in &spec.set {
        cmd.arg("--set").arg(s);
    }
    let err_log = match log.try_clone() {
        Ok(f) => f,
        Err(e) => return RunResult::failed(spec, format!("cannot write {}: {e}", log_path.display())),
    };
    let status = cmd.stdin(Stdio::null()).stdout(log).stderr(err_log).status();
    // A failed task exits non-zero: its summary is in the run folder all the same.
    let summary = std::fs::read(spec.dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_slice::<serde_json::Value>(&t).ok());
    match (summary, status) {
        (Some(s), _) => RunResult::from_summary(spec, &s),
        (None, Ok(st)) => {
            RunResult::failed(spec, format!("the launch ended ({st}) without a summary: see {}", log_path.display()))
        }
        (None, Err(e)) => RunResult::failed(spec, format!("cannot start {}: {e}", exe.display())),
    }
}

/// Progress of a batch on the terminal: runs done, successes, ETA.
struct Progress {
    label: String,
    total: usize,
    done: usize,
    ok: usize,
    started: Instant,
    tty: bool,
}

impl Progress {
    fn finished(&mut self, r: &RunResult) {
        self.done += 1;
        self.ok += usize::from(r.success);
        let elapsed = self.started.elapsed().as_secs_f64();
        let eta = elapsed / self.done as f64 * (self.total - self.done) as f64;
        let width = 24;
        let filled = width * self.done / self.total.max(1);
        let bar: String = "#".repeat(filled) + &"-".repeat(width - filled);
        let verdict = if r.success { "success".to_string() } else { format!("FAILED: {}", r.reasons.join("; ")) };
        let line =
            format!("{} seed {:3}  {}  (task: {}, {:.1} s wall)", r.arm, r.seed, verdict, r.outcome, r.wall_time_s);
        let mut err = std::io::stderr().lock();
        if self.tty {
            let _ = write!(err, "\r\x1b[2K");
        }
        let _ = writeln!(err, "{line}");
        let status = format!(
            "{} [{bar}] {}/{} runs, {} succeeded, ETA {:.0} s",
            self.label, self.done, self.total, self.ok, eta
        );
        if self.tty {
            let _ = write!(err, "{status}");
        } else {
            let _ = writeln!(err, "{status}");
        }
        let _ = err.flush();
    }
}

/// Runs every spec, `jobs` at a time; results in the order of `specs`.
pub fn run_all(label: &str, specs: &[RunSpec], jobs: usize) -> Result<Vec<RunResult>, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program to launch runs: {e}"))?;
    let next = Mutex::new(0usize);
    let results: Mutex<Vec<Option<RunResult>>> = Mutex::new(vec![None; specs.len()]);
    let progress = Mutex::new(Progress {
        label: label.into(),
        total: specs.len(),
        done: 0,
        ok: 0,
        started: Instant::now(),
        tty: std::io::stderr().is_terminal(),
    });
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, specs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = {
                        let mut n = next.lock().unwrap_or_else(|e| e.into_inner());
                        let i = *n;
                        *n += 1;
                        i
                    };
                    let Some(spec) = specs.get(i) else { break };
                    let r = run_one(&exe, spec);
                    progress.lock().unwrap_or_else(|e| e.into_inner()).finished(&r);
                    results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(r);
                }
            });
        }
    });
    if progress.lock().unwrap_or_else(|e| e.into_inner()).tty {
        eprintln!();
    }
    Ok(results.into_inner().unwrap_or_else(|e| e.into_inner()).into_iter().flatten().collect())
}
