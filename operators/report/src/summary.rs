//! The record of a task run and its summary: the traces behind the figures, the tray estimate
//! against ground truth, the contact forces, and the verdict (ground truth's in simulation).
//!
//! The tray estimate error pairs each `state` (tray position and linear velocity of the 19-dim LCS
//! layout) with the `truth` of the same stamp. Contact forces come from the simulator's pairs in
//! contact, named by their bodies (`SimContact::a`, `b`): the tray with the EE disk, the tray with
//! the supports, whatever the scene.
//!
//! Buffers are sized once for [`RESERVED_SIM_S`] of graph time; a longer run thins them (every
//! other row, twice the period), so memory stays bounded.

use std::collections::VecDeque;

use palmflow_api::UnitSummary;
use palmflow_api::{ParamCheck, Params, RunEnd};
use palmflow_messages::{
    C3Diagnostics, FrankaStatus, LcsParts, LcsState, SIM_MAX_CONTACTS, SimBody, SimGroundTruth, Target, TaskStatus,
};
use serde::{Deserialize, Serialize};

use crate::plots::{self, C3Solve, ContactForces, EstimationError, RunSeries, TargetStep};
use crate::verdict::{GroundTruthJudge, GroundTruthVerdict, VerdictParams};

/// Graph time the buffers hold without thinning, s (10 min).
pub const RESERVED_SIM_S: f64 = 600.0;
/// C3 solves a second the solve-time buffer is sized for (at [`RESERVED_SIM_S`]).
const C3_RESERVED_HZ: f64 = 200.0;
/// State / ground-truth pairs a second the error-statistics buffer is sized for.
const PAIRS_RESERVED_HZ: f64 = 1000.0;
/// Most target changes kept.
const MAX_TARGET_STEPS: usize = 64;
/// Samples of one stream waiting for the other's sample of the same stamp.
const PAIR_WINDOW: usize = 256;

/// Parameters of the `report` operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportParams {
    /// Rate of the plotted series, Hz of graph time. Default 100.
    pub plot_rate_hz: f64,
    /// Thresholds of the ground-truth verdict (used when `truth` is wired).
    pub verdict: VerdictParams,
}

impl Default for ReportParams {
    fn default() -> Self {
        Self { plot_rate_hz: 100.0, verdict: VerdictParams::default() }
    }
}

impl Params for ReportParams {
    fn validate(&self, check: &mut ParamCheck) {
        check.in_range("plot_rate_hz", self.plot_rate_hz, 0.1, 10_000.0);
        let v = &self.verdict;
        check.in_range("verdict.threshold_m", v.threshold_m, 1e-4, 1.0);
        check.in_range("verdict.yaw_threshold_deg", v.yaw_threshold_deg, 0.01, 180.0);
        check.in_range("verdict.rest_speed_mps", v.rest_speed_mps, 1e-5, 1.0);
        check.in_range("verdict.share_min", v.share_min, 0.0, 0.999);
        check.in_range("verdict.min_rest_s", v.min_rest_s, 0.0, 60.0);
    }
}

/// Nanoseconds as seconds (correctly rounded: 1_200_000_000 ns is 1.2 s).
pub(crate) fn secs(ns: u64) -> f64 {
    ns as f64 / 1e9
}

pub use palmflow_api::stats::percentile;

/// A time series of at most one row per `period_ns` in at most `cap` rows (reserved up front):
/// when full, every other row is dropped and the period doubles, so a run of any length fits.
#[derive(Debug, Clone)]
pub struct Trace<T> {
    rows: Vec<(f64, T)>,
    period_ns: u64,
    last_ns: Option<u64>,
    cap: usize,
}

impl<T: Copy> Trace<T> {
    /// `period_ns` 0 keeps every sample (until the first thinning).
    pub fn new(period_ns: u64, cap: usize) -> Self {
        let cap = cap.max(2);
        Self { rows: Vec::with_capacity(cap), period_ns, last_ns: None, cap }
    }

    /// Sized for [`RESERVED_SIM_S`] at `rate_hz`.
    fn reserved(rate_hz: f64, every_sample: bool) -> Self {
        let period_ns = if every_sample { 0 } else { (1e9 / rate_hz).round() as u64 };
        Self::new(period_ns, (RESERVED_SIM_S * rate_hz).ceil() as usize)
    }

    /// Keeps `value` at time `t_ns` if a period passed since the last kept row; returns whether.
    pub fn push(&mut self, t_ns: u64, value: T) -> bool {
        let due = |last: Option<u64>, period: u64| last.is_none_or(|l| t_ns >= l.saturating_add(period));
        if !due(self.last_ns, self.period_ns) {
            return false;
        }
        if self.rows.len() == self.cap {
            self.thin();
            if !due(self.last_ns, self.period_ns) {
                return false;
            }
        }
        self.rows.push((secs(t_ns), value));
        self.last_ns = Some(t_ns);
        true
    }

    fn thin(&mut self) {
        let mut keep = false;
        self.rows.retain(|_| {
            keep = !keep;
            keep
        });
        let n = self.rows.len();
        let spacing_ns = match (self.rows.first(), self.rows.last()) {
            (Some(a), Some(b)) if n > 1 => ((b.0 - a.0) * 1e9 / (n - 1) as f64) as u64,
            _ => 0,
        };
        self.period_ns = (2 * self.period_ns).max(spacing_ns).max(1);
        self.last_ns = self.rows.last().map(|r| (r.0 * 1e9).round() as u64);
    }

    /// The rows kept, `(t_s, value)`, in time order.
    pub fn rows(&self) -> &[(f64, T)] {
        &self.rows
    }

    /// Current spacing of kept rows, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }
}

/// Pairs the samples of two time-ordered streams that carry the same stamp (an estimate and the
/// ground truth of one instant), whichever arrives first. A sample whose partner cannot come any
/// more (the other stream has passed its stamp) is dropped.
#[derive(Debug, Clone)]
pub struct StampPairer<A, B> {
    a: VecDeque<(u64, A)>,
    b: VecDeque<(u64, B)>,
    cap: usize,
}

/// Looks for `stamp` in `other` (dropping what is older); else queues `(stamp, v)` in `mine`.
fn match_or_queue<M, O>(
    mine: &mut VecDeque<(u64, M)>,
    other: &mut VecDeque<(u64, O)>,
    cap: usize,
    stamp: u64,
    v: M,
) -> Option<O> {
    while other.front().is_some_and(|f| f.0 < stamp) {
        other.pop_front();
    }
    if other.front().is_some_and(|f| f.0 == stamp) {
        return other.pop_front().map(|f| f.1);
    }
    if mine.len() == cap {
        mine.pop_front();
    }
    mine.push_back((stamp, v));
    None
}

impl<A, B> StampPairer<A, B> {
    /// Keeps at most `cap` unmatched samples of each stream.
    pub fn new(cap: usize) -> Self {
        Self { a: VecDeque::with_capacity(cap), b: VecDeque::with_capacity(cap), cap: cap.max(1) }
    }

    /// A sample of stream A; the pair if B's sample of `stamp` came before.
    pub fn push_a(&mut self, stamp: u64, a: A) -> Option<(u64, A, B)>
    where
        A: Copy,
    {
        match_or_queue(&mut self.a, &mut self.b, self.cap, stamp, a).map(|b| (stamp, a, b))
    }

    /// A sample of stream B; the pair if A's sample of `stamp` came before.
    pub fn push_b(&mut self, stamp: u64, b: B) -> Option<(u64, A, B)>
    where
        B: Copy,
    {
        match_or_queue(&mut self.b, &mut self.a, self.cap, stamp, b).map(|a| (stamp, a, b))
    }
}

/// Statistics of an error over a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ErrorStats {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
    pub rms: f64,
}

/// Streaming max / rms of every sample plus the samples kept for the percentiles.
#[derive(Debug, Clone)]
struct ErrorAccum {
    n: u64,
    sum_sq: f64,
    max: f64,
}

impl ErrorAccum {
    fn new() -> Self {
        Self { n: 0, sum_sq: 0.0, max: 0.0 }
    }
    fn add(&mut self, e: f64) {
        self.n += 1;
        self.sum_sq += e * e;
        self.max = self.max.max(e);
    }
    fn stats(&self, kept: impl Iterator<Item = f64>) -> ErrorStats {
        let mut v: Vec<f64> = kept.collect();
        v.sort_by(f64::total_cmp);
        let rms = if self.n > 0 { (self.sum_sq / self.n as f64).sqrt() } else { 0.0 };
        ErrorStats { p50: percentile(&v, 0.5), p99: percentile(&v, 0.99), max: self.max, rms }
    }
}

/// One loop of the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopSummary {
    pub name: String,
    pub cycles: u64,
    pub deadline_misses: u64,
    /// Longest cycle, µs (wall clock).
    pub max_cycle_us: f64,
}

/// The tray state estimate against ground truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimationSummary {
    /// State / ground-truth pairs (same stamp) compared.
    pub samples: u64,
    /// `|p_est - p_true|` of the tray, mm.
    pub position_mm: ErrorStats,
    /// `|v_est - v_true|` of the tray's linear velocity, m/s.
    pub velocity_mps: ErrorStats,
}

/// What the tray rested on when the run ended (ground truth, mean of the last 10 plotted rows).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrayAtEnd {
    /// `palm`, `supports`, `palm and supports` or `nothing` (a contact carries it above 0.5 N).
    pub resting_on: String,
    pub on_palm: bool,
    /// Normal force of the EE on the tray, N.
    pub ee_tray_normal_n: f64,
    /// Normal force of the supports on the tray, N.
    pub supports_normal_n: f64,
    /// True tray position, m, world.
    pub p_tray_m: [f64; 3],
}

/// The summary of a task run (`operators.report` in `summary.json`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunSummary {
    /// The verdict of the run: by ground truth in simulation (`truth` wired), else the task's
    /// own (`judged_by` says which).
    pub success: bool,
    /// `ground truth` or `task (no ground truth: hardware)`.
    pub judged_by: String,
    /// The task sequencer's own verdict, judged on the state estimate.
    pub task_success: bool,
    /// The task's outcome (`Success`, `TrayFell`, ...).
    pub outcome: String,
    /// Sim (graph) time at which the task declared each target given reached, s (None: not
    /// reached), every cycle in order.
    pub reached_s: Vec<Option<f64>>,
    /// Task cycles whose every target the task declared reached.
    pub cycles_done: u32,
    /// The ground-truth verdict (needs `truth`): every target truly reached, the place
    /// completed, and every declaration the truth contradicts.
    pub ground_truth: Option<GroundTruthVerdict>,
    /// Times the task's palm gate put the tray back and started the drag over.
    pub retries: u32,
    /// Graph time of the last status, s.
    pub sim_time_s: f64,
    /// Wall time of the run, s (informative).
    pub wall_time_s: f64,
    /// Sim time per wall time.
    pub real_time_factor: f64,
    pub c3_solves: u64,
    pub c3_failures: u64,
    /// Plans per second of graph time.
    pub c3_rate_hz: f64,
    /// Wall-clock C3 solve time, ms.
    pub c3_solve_p50_ms: f64,
    pub c3_solve_p99_ms: f64,
    pub c3_solve_max_ms: f64,
    /// How far the EE in C3's initial state was from the measured EE, mm, over the plans: the
    /// latency compensation replaces it by the previous plan's prediction, clamped to
    /// `a dt^2` of the measurement (`c3-dairlib-notes.md` 3.6).
    pub c3_x0_ee_offset_mm: ErrorStats,
    /// Share of the plans whose prediction hit that clamp (C3 planned from the clamp's edge).
    pub c3_x0_clamped_share: f64,
    /// Franka I/O events over the run.
    pub franka_missed: u64,
    pub franka_torque_clamped: u64,
    pub franka_rate_clamped: u64,
    /// The loop groups of this process.
    pub loops: Vec<LoopSummary>,
    /// The tray estimate error (needs `state` and `truth`).
    pub estimation: Option<EstimationSummary>,
    /// Needs `truth`.
    pub tray_at_end: Option<TrayAtEnd>,
    /// Files written into the run folder.
    pub files: Vec<String>,
}

/// Tray position and linear velocity, `[p(3), v(3)]`.
type TrayPv = [f64; 6];

/// Everything the report records of a run; plain data, fed message by message.
#[derive(Debug, Clone)]
pub struct RunLog {
    status: Option<TaskStatus>,
    franka: FrankaStatus,
    targets: Vec<TargetStep>,
    c3: Trace<C3Solve>,
    c3_received: u64,
    c3_seq: u64,
    c3_failures: u64,
    p_ee: Trace<[f64; 3]>,
    p_tray_est: Trace<[f64; 3]>,
    p_tray_true: Trace<[f64; 3]>,
    forces: Trace<ContactForces>,
    estimation: Trace<EstimationError>,
    /// Every pair's errors (thinned past the reservation), for the percentiles.
    errors: Trace<[f32; 2]>,
    pos_err: ErrorAccum,
    vel_err: ErrorAccum,
    pairer: StampPairer<TrayPv, TrayPv>,
    judge: GroundTruthJudge,
    last_ns: u64,
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The tray's z axis in world from its quaternion `[w, x, y, z]` (world z if degenerate).
fn tray_z_axis(q: [f64; 4]) -> [f64; 3] {
    let n = (q.iter().map(|c| c * c).sum::<f64>()).sqrt();
    if !(n.is_finite() && n > 1e-9) {
        return [0.0, 0.0, 1.0];
    }
    let [w, x, y, z] = q.map(|c| c / n);
    [2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)]
}

/// Normal (along `n`) and tangential magnitude of `f`.
fn split_force(f: [f64; 3], n: [f64; 3]) -> (f64, f64) {
    let fn_ = f[0] * n[0] + f[1] * n[1] + f[2] * n[2];
    (fn_, norm3([f[0] - fn_ * n[0], f[1] - fn_ * n[1], f[2] - fn_ * n[2]]))
}

/// The contact forces on the tray from the EE disk and from the supports, in one ground-truth
/// sample (pairs named by their bodies; a force on the other body counts with its sign flipped).
pub fn contact_forces(gt: &SimGroundTruth) -> ContactForces {
    let (mut ee, mut sup) = ([0.0; 3], [0.0; 3]);
    for c in &gt.contacts[..(gt.n_contacts as usize).min(SIM_MAX_CONTACTS)] {
        let (other, sign) = match (c.a, c.b) {
            (SimBody::Tray, other) => (other, 1.0),
            (other, SimBody::Tray) => (other, -1.0),
            _ => continue,
        };
        let sum = match other {
            SimBody::EeDisk => &mut ee,
            SimBody::Support => &mut sup,
            _ => continue,
        };
        (0..3).for_each(|i| sum[i] += sign * c.force_w[i]);
    }
    let n = tray_z_axis(gt.q_tray_wxyz);
    let (ee_n, ee_t) = split_force(ee, n);
    let (sup_n, sup_t) = split_force(sup, n);
    ContactForces {
        ee_tray_normal_n: ee_n,
        ee_tray_tangential_n: ee_t,
        supports_normal_n: sup_n,
        supports_tangential_n: sup_t,
    }
}

impl RunLog {
    pub fn new(params: &ReportParams) -> Self {
        let r = params.plot_rate_hz;
        Self {
            status: None,
            franka: FrankaStatus::default(),
            targets: Vec::with_capacity(MAX_TARGET_STEPS),
            c3: Trace::reserved(C3_RESERVED_HZ, true),
            c3_received: 0,
            c3_seq: 0,
            c3_failures: 0,
            p_ee: Trace::reserved(r, false),
            p_tray_est: Trace::reserved(r, false),
            p_tray_true: Trace::reserved(r, false),
            forces: Trace::reserved(r, false),
            estimation: Trace::reserved(r, false),
            errors: Trace::reserved(PAIRS_RESERVED_HZ, true),
            pos_err: ErrorAccum::new(),
            vel_err: ErrorAccum::new(),
            pairer: StampPairer::new(PAIR_WINDOW),
            judge: GroundTruthJudge::new(params.verdict.clone()),
            last_ns: 0,
        }
    }

    fn saw(&mut self, stamp_ns: u64) {
        self.last_ns = self.last_ns.max(stamp_ns);
    }

    pub fn on_status(&mut self, s: &TaskStatus) {
        self.saw(s.stamp_ns);
        self.judge.on_status(s);
        self.status = Some(s.clone());
    }

    /// The ground-truth verdict so far (None without ground truth).
    pub fn ground_truth(&self) -> Option<GroundTruthVerdict> {
        let task_success = self.status.as_ref().is_some_and(|s| s.success);
        self.judge.has_truth().then(|| self.judge.verdict(task_success))
    }

    /// Records the target when its phase or a position target changed.
    pub fn on_target(&mut self, t: &Target) {
        self.saw(t.stamp_ns);
        self.judge.on_target(t);
        let step = TargetStep {
            t_s: secs(t.stamp_ns),
            phase: t.phase,
            p_ee: [t.x_des[0], t.x_des[1], t.x_des[2]],
            p_tray: [t.x_des[7], t.x_des[8], t.x_des[9]],
        };
        let changed =
            self.targets.last().is_none_or(|l| (l.phase, l.p_ee, l.p_tray) != (step.phase, step.p_ee, step.p_tray));
        if changed && self.targets.len() < MAX_TARGET_STEPS {
            self.targets.push(step);
        }
    }

    pub fn on_c3(&mut self, d: &C3Diagnostics) {
        self.saw(d.stamp_ns);
        let ok = d.failures <= self.c3_failures;
        self.c3_received += 1;
        self.c3_seq = self.c3_seq.max(d.seq);
        self.c3_failures = self.c3_failures.max(d.failures);
        let x0_offset_mm = 1e3 * d.x0_ee_offset_m;
        self.c3.push(d.stamp_ns, C3Solve { wall_ms: 1e3 * d.wall_solve_s, ok, x0_offset_mm, x0_clamped: d.x0_clamped });
    }

    pub fn on_franka(&mut self, f: &FrankaStatus) {
        self.franka = f.clone();
    }

    pub fn on_truth(&mut self, gt: &SimGroundTruth) {
        self.saw(gt.stamp_ns);
        self.judge.on_truth(gt);
        self.p_tray_true.push(gt.stamp_ns, gt.p_tray);
        self.forces.push(gt.stamp_ns, contact_forces(gt));
        let [p, v] = [gt.p_tray, gt.v_tray];
        if let Some((t, est, tru)) = self.pairer.push_b(gt.stamp_ns, [p[0], p[1], p[2], v[0], v[1], v[2]]) {
            self.on_pair(t, &est, &tru);
        }
    }

    pub fn on_state(&mut self, s: &LcsState) {
        self.saw(s.stamp_ns);
        let x = &s.x;
        let ([px, py, pz], [vx, vy, vz]) = (x.p_tray(), x.v_tray());
        self.p_ee.push(s.stamp_ns, x.p_ee());
        self.p_tray_est.push(s.stamp_ns, [px, py, pz]);
        if let Some((t, est, tru)) = self.pairer.push_a(s.stamp_ns, [px, py, pz, vx, vy, vz]) {
            self.on_pair(t, &est, &tru);
        }
    }

    fn on_pair(&mut self, t_ns: u64, est: &TrayPv, tru: &TrayPv) {
        let d = |o: usize| norm3([est[o] - tru[o], est[o + 1] - tru[o + 1], est[o + 2] - tru[o + 2]]);
        let e = EstimationError { position_mm: 1e3 * d(0), velocity_mps: d(3) };
        self.estimation.push(t_ns, e);
        if e.position_mm.is_finite() && e.velocity_mps.is_finite() {
            self.pos_err.add(e.position_mm);
            self.vel_err.add(e.velocity_mps);
            self.errors.push(t_ns, [e.position_mm as f32, e.velocity_mps as f32]);
        }
    }

    /// The figures' data.
    pub fn series<'a>(&'a self, reached_s: &'a [Option<f64>]) -> RunSeries<'a> {
        RunSeries {
            p_ee: self.p_ee.rows(),
            p_tray_est: self.p_tray_est.rows(),
            p_tray_true: self.p_tray_true.rows(),
            targets: &self.targets,
            reached_s,
            c3: self.c3.rows(),
            forces: self.forces.rows(),
            estimation: self.estimation.rows(),
            end_s: secs(self.last_ns),
        }
    }

    fn tray_at_end(&self) -> Option<TrayAtEnd> {
        let rows = self.forces.rows();
        let last = &rows[rows.len().saturating_sub(10)..];
        let p_tray_m = self.p_tray_true.rows().last()?.1;
        let n = last.len().max(1) as f64;
        let ee = last.iter().map(|r| r.1.ee_tray_normal_n).sum::<f64>() / n;
        let sup = last.iter().map(|r| r.1.supports_normal_n).sum::<f64>() / n;
        let resting_on = match (ee > plots::CONTACT_N, sup > plots::CONTACT_N) {
            (true, false) => "palm",
            (false, true) => "supports",
            (true, true) => "palm and supports",
            (false, false) => "nothing",
        };
        Some(TrayAtEnd {
            resting_on: resting_on.into(),
            on_palm: ee > plots::CONTACT_N,
            ee_tray_normal_n: ee,
            supports_normal_n: sup,
            p_tray_m,
        })
    }

    /// The summary of the run so far (`files` empty).
    pub fn summary(&self, wall_s: f64, units: &[UnitSummary]) -> RunSummary {
        let mut ms: Vec<f64> = self.c3.rows().iter().map(|r| r.1.wall_ms).filter(|v| v.is_finite()).collect();
        ms.sort_by(f64::total_cmp);
        let mut x0_offset = ErrorAccum::new();
        let solved = || self.c3.rows().iter().filter(|r| r.1.ok);
        solved().for_each(|r| x0_offset.add(r.1.x0_offset_mm));
        let clamped = solved().filter(|r| r.1.x0_clamped).count();
        let s = self.status.clone().unwrap_or_default();
        let sim_time_s = secs(s.stamp_ns);
        let c3_solves = self.c3_seq.max(self.c3_received);
        let ground_truth = self.ground_truth();
        let estimation = (self.pos_err.n > 0).then(|| EstimationSummary {
            samples: self.pos_err.n,
            position_mm: self.pos_err.stats(self.errors.rows().iter().map(|r| r.1[0] as f64)),
            velocity_mps: self.vel_err.stats(self.errors.rows().iter().map(|r| r.1[1] as f64)),
        });
        RunSummary {
            success: ground_truth.as_ref().map_or(s.success, |g| g.success),
            judged_by: if ground_truth.is_some() { "ground truth" } else { "task (no ground truth: hardware)" }.into(),
            task_success: s.success,
            outcome: format!("{:?}", s.outcome),
            reached_s: match self.judge.declared_s() {
                // No `target` input: the status's own list for this cycle (targets given so far).
                d if d.is_empty() => {
                    let given = if s.success { s.phase as usize } else { s.phase as usize + 1 };
                    s.reached_ns.iter().take(given).map(|r| r.map(secs)).collect()
                }
                d => d,
            },
            cycles_done: s.cycles_done,
            ground_truth,
            retries: s.retries,
            sim_time_s,
            wall_time_s: wall_s,
            real_time_factor: if wall_s > 0.0 { sim_time_s / wall_s } else { 0.0 },
            c3_solves,
            c3_failures: self.c3_failures,
            c3_rate_hz: if sim_time_s > 0.0 { c3_solves as f64 / sim_time_s } else { 0.0 },
            c3_solve_p50_ms: percentile(&ms, 0.5),
            c3_solve_p99_ms: percentile(&ms, 0.99),
            c3_solve_max_ms: ms.last().copied().unwrap_or(0.0),
            c3_x0_ee_offset_mm: x0_offset.stats(solved().map(|r| r.1.x0_offset_mm)),
            c3_x0_clamped_share: if x0_offset.n > 0 { clamped as f64 / x0_offset.n as f64 } else { 0.0 },
            franka_missed: self.franka.missed,
            franka_torque_clamped: self.franka.torque_clamped,
            franka_rate_clamped: self.franka.rate_clamped,
            loops: units
                .iter()
                .filter_map(|u| {
                    Some(LoopSummary {
                        name: u.name.clone(),
                        cycles: u.cycles?,
                        deadline_misses: u.deadline_misses.unwrap_or(0),
                        max_cycle_us: u.max_cycle_ns.unwrap_or(0) as f64 * 1e-3,
                    })
                })
                .collect(),
            estimation,
            tray_at_end: self.tray_at_end(),
            files: Vec::new(),
        }
    }
}

impl RunSummary {
    /// The one line printed at the end of a run.
    pub fn line(&self) -> String {
        let reached: Vec<String> =
            self.reached_s.iter().map(|r| r.map_or("-".to_string(), |t| format!("{t:.2} s"))).collect();
        let verdict = match (&self.ground_truth, self.success) {
            (Some(_), true) => "SUCCEEDED by ground truth".to_string(),
            (Some(g), false) => format!("FAILED by ground truth ({})", g.reasons.join("; ")),
            (None, true) => "SUCCEEDED (the task's own verdict: no ground truth, hardware)".to_string(),
            (None, false) => "did not succeed (the task's own verdict: no ground truth, hardware)".to_string(),
        };
        let mut line = format!(
            "palmflow: task {verdict}; the task declared {} with targets reached at [{}]; sim {:.2} s in {:.2} s wall; C3 {} plans ({:.0} Hz), solve p50 {:.2} ms p99 {:.2} ms, {} failed; franka: {} missed, {} torque-clamped, {} rate-clamped cycles",
            self.outcome,
            reached.join(", "),
            self.sim_time_s,
            self.wall_time_s,
            self.c3_solves,
            self.c3_rate_hz,
            self.c3_solve_p50_ms,
            self.c3_solve_p99_ms,
            self.c3_failures,
            self.franka_missed,
            self.franka_torque_clamped,
            self.franka_rate_clamped,
        );
        if self.c3_solves > 0 {
            line += &format!(
                "; C3's initial EE {:.1} mm p50, {:.1} mm p99 from the measured one ({:.0} % of plans at the prediction's clamp)",
                self.c3_x0_ee_offset_mm.p50,
                self.c3_x0_ee_offset_mm.p99,
                100.0 * self.c3_x0_clamped_share
            );
        }
        if self.retries > 0 {
            line += &format!("; the drag was started over {} time(s) (palm not under the tray)", self.retries);
        }
        for l in &self.loops {
            line += &format!(
                "; loop {}: {} cycles, {} deadline misses (max {:.0} us)",
                l.name, l.cycles, l.deadline_misses, l.max_cycle_us
            );
        }
        if let Some(e) = &self.estimation {
            line += &format!(
                "; tray estimate error p50 {:.1} mm p99 {:.1} mm max {:.1} mm, velocity p99 {:.3} m/s",
                e.position_mm.p50, e.position_mm.p99, e.position_mm.max, e.velocity_mps.p99
            );
        }
        if let Some(t) = &self.tray_at_end {
            line += &format!("; tray on {} at the end", t.resting_on);
        }
        if let Some(g) = &self.ground_truth {
            if let Some(c) = g.completion_s {
                line += &format!(
                    "; place completed at {c:.2} s ({:.2} s without the dwells)",
                    g.completion_without_dwells_s.unwrap_or(c)
                );
            }
            if !g.disagreements.is_empty() {
                line += &format!("; the truth contradicts the task: {}", g.disagreements.join(", "));
            }
        }
        line
    }

    /// The HTML page's tables.
    pub(crate) fn sections(&self, run: &RunEnd) -> Vec<(String, Vec<(String, String)>)> {
        let kv = |k: &str, v: String| (k.to_string(), v);
        let mut run_rows = vec![
            kv("graph", run.graph.to_string()),
            kv("machine", run.machine.to_string()),
            kv(
                "verdict",
                format!("{} (judged by {})", if self.success { "success" } else { "FAILED" }, self.judged_by),
            ),
            kv(
                "the task's own verdict",
                format!("{} ({})", self.outcome, if self.task_success { "success" } else { "no success" }),
            ),
            kv("retries of the drag", self.retries.to_string()),
        ];
        if let Some(e) = run.error {
            run_rows.push(kv("error", e.to_string()));
        }
        match &self.ground_truth {
            Some(g) => {
                for t in &g.targets {
                    run_rows.push(kv(
                        &format!("T{} (cycle {})", t.index + 1, t.cycle + 1),
                        format!(
                            "declared {}; true distance then {}; truly reached {} (closest {:.1} cm)",
                            t.declared_s.map_or("never".into(), |d| format!("at {d:.3} s")),
                            t.true_distance_at_declaration_m.map_or("-".into(), |d| format!("{:.1} cm", 100.0 * d)),
                            t.truly_reached_s.map_or("never".into(), |d| format!("at {d:.3} s")),
                            100.0 * t.min_true_distance_m
                        ),
                    ));
                }
                if let Some(p) = &g.place {
                    let state = match p.completed_s {
                        Some(t) => format!("completed at {t:.3} s"),
                        None => format!("NOT completed: {}", p.failed.join("; ")),
                    };
                    run_rows.push(kv(
                        "place",
                        format!(
                            "{state} (at the end: {:.1} cm from the target, {:.3} m/s, supports carry {:.0} %, palm {:.0} %)",
                            100.0 * p.end_distance_m,
                            p.end_speed_mps,
                            100.0 * p.end_supports_share,
                            100.0 * p.end_palm_share
                        ),
                    ));
                }
                if let (Some(c), Some(w)) = (g.completion_s, g.completion_without_dwells_s) {
                    run_rows.push(kv("completion", format!("{c:.3} s ({w:.3} s without the dwells)")));
                }
                for r in &g.reasons {
                    run_rows.push(kv("why it failed", r.clone()));
                }
                for d in &g.disagreements {
                    run_rows.push(kv("the truth contradicts the task", d.clone()));
                }
            }
            None => {
                for (k, r) in self.reached_s.iter().enumerate() {
                    run_rows
                        .push(kv(&format!("target {} declared", k + 1), r.map_or("-".into(), |t| format!("{t:.3} s"))));
                }
            }
        }
        run_rows.extend([
            kv("sim time", format!("{:.3} s", self.sim_time_s)),
            kv("wall time", format!("{:.2} s (x{:.2} real time)", self.wall_time_s, self.real_time_factor)),
        ]);
        if let Some(t) = &self.tray_at_end {
            run_rows.push(kv(
                "tray at the end",
                format!(
                    "on {} (EE normal force {:.2} N, supports {:.2} N) at [{:.3}, {:.3}, {:.3}] m",
                    t.resting_on, t.ee_tray_normal_n, t.supports_normal_n, t.p_tray_m[0], t.p_tray_m[1], t.p_tray_m[2]
                ),
            ));
        }
        let c3 = vec![
            kv(
                "plans",
                format!("{} ({:.1} Hz of sim time), {} failed", self.c3_solves, self.c3_rate_hz, self.c3_failures),
            ),
            kv(
                "wall solve time",
                format!(
                    "p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                    self.c3_solve_p50_ms, self.c3_solve_p99_ms, self.c3_solve_max_ms
                ),
            ),
            kv(
                "initial EE from the measured EE",
                format!(
                    "p50 {:.1} mm, p99 {:.1} mm, max {:.1} mm; {:.1} % of plans at the prediction's clamp",
                    self.c3_x0_ee_offset_mm.p50,
                    self.c3_x0_ee_offset_mm.p99,
                    self.c3_x0_ee_offset_mm.max,
                    100.0 * self.c3_x0_clamped_share
                ),
            ),
        ];
        let franka = vec![
            kv("missed commands", self.franka_missed.to_string()),
            kv("torque-clamped cycles", self.franka_torque_clamped.to_string()),
            kv("rate-clamped cycles", self.franka_rate_clamped.to_string()),
        ];
        let loops = (self.loops.iter())
            .map(|l| {
                kv(
                    &l.name,
                    format!(
                        "{} cycles, {} deadline misses, longest {:.0} us",
                        l.cycles, l.deadline_misses, l.max_cycle_us
                    ),
                )
            })
            .collect();
        let mut sections = vec![
            ("Run".to_string(), run_rows),
            ("C3".to_string(), c3),
            ("Franka I/O".to_string(), franka),
            ("Loops".to_string(), loops),
        ];
        if let Some(e) = &self.estimation {
            let st = |s: &ErrorStats, unit: &str, d: usize| {
                format!(
                    "p50 {:.d$} {unit}, p99 {:.d$} {unit}, max {:.d$} {unit}, rms {:.d$} {unit}",
                    s.p50, s.p99, s.max, s.rms
                )
            };
            sections.push((
                "Tray state estimate vs ground truth".to_string(),
                vec![
                    kv("samples", e.samples.to_string()),
                    kv("position error", st(&e.position_mm, "mm", 2)),
                    kv("linear velocity error", st(&e.velocity_mps, "m/s", 4)),
                ],
            ));
        }
        sections
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palmflow_messages::{SimContact, TaskOutcome};

    #[test]
    fn pairer_matches_equal_stamps_in_either_order_and_drops_orphans() {
        let mut p: StampPairer<u32, char> = StampPairer::new(4);
        assert_eq!(p.push_a(10, 1), None);
        assert_eq!(p.push_b(10, 'a'), Some((10, 1, 'a')));
        // B first, then A.
        assert_eq!(p.push_b(20, 'b'), None);
        assert_eq!(p.push_a(20, 2), Some((20, 2, 'b')));
        // A at 30 never gets its B (B jumps to 40): the 40s pair, and the orphan is gone.
        assert_eq!(p.push_a(30, 3), None);
        assert_eq!(p.push_b(40, 'd'), None);
        assert_eq!(p.push_a(40, 4), Some((40, 4, 'd')));
        assert_eq!(p.push_b(30, 'c'), None, "A's 30 was dropped when B passed it");
        // A stream running ahead by more than the window loses its oldest samples only.
        let mut p: StampPairer<u32, u32> = StampPairer::new(2);
        for t in 1..=5 {
            assert_eq!(p.push_a(t, t as u32), None);
        }
        assert_eq!(p.push_b(3, 0), None, "3 fell out of the window of 2");
        assert_eq!(p.push_b(4, 40), Some((4, 4, 40)));
        assert_eq!(p.push_b(5, 50), Some((5, 5, 50)));
    }

    #[test]
    fn trace_keeps_the_plot_rate_and_thins_when_full() {
        // 1 kHz samples into a 100 Hz trace.
        let mut t: Trace<u64> = Trace::new(10_000_000, 1000);
        for i in 0..5000u64 {
            t.push(i * 1_000_000, i);
        }
        assert_eq!(t.rows().len(), 500);
        assert!(t.rows().iter().enumerate().all(|(k, r)| r.1 == 10 * k as u64));
        // Cap 100 rows for 0..5 s: it thins to 50 rows every 20 ms, 25 every 40 ms... and stays in 100.
        let mut t: Trace<u64> = Trace::new(10_000_000, 100);
        for i in 0..5000u64 {
            t.push(i * 1_000_000, i);
        }
        let rows = t.rows();
        assert!(rows.len() <= 100 && rows.len() > 50, "{} rows", rows.len());
        assert_eq!(rows[0].1, 0);
        assert!(rows.last().unwrap().1 >= 4900, "the trace reaches the end: {:?}", rows.last());
        let gaps: Vec<u64> = rows.windows(2).map(|w| w[1].1 - w[0].1).collect();
        assert!(gaps.iter().all(|&g| g == 80), "uniform spacing after thinning: {gaps:?}");
        assert_eq!(t.period_ns(), 80_000_000);
        // Every-sample traces thin too.
        let mut t: Trace<u64> = Trace::new(0, 10);
        for i in 0..100u64 {
            t.push(i, i);
        }
        assert!(t.rows().len() <= 10 && t.rows().last().unwrap().1 >= 90);
    }

    fn truth(t_ns: u64, p: [f64; 3], v: [f64; 3], forces: &[(SimBody, SimBody, [f64; 3])]) -> SimGroundTruth {
        let mut g = SimGroundTruth {
            stamp_ns: t_ns,
            p_tray: p,
            v_tray: v,
            q_tray_wxyz: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        g.n_contacts = forces.len() as u32;
        for (k, (a, b, f)) in forces.iter().enumerate() {
            g.contacts[k] = SimContact { a: *a, b: *b, points: 1, force_w: *f };
        }
        g
    }

    fn state(t_ns: u64, p_ee: [f64; 3], p: [f64; 3], v: [f64; 3]) -> LcsState {
        let mut x = [0.0; 19];
        x[0..3].copy_from_slice(&p_ee);
        x[3] = 1.0;
        x[7..10].copy_from_slice(&p);
        x[16..19].copy_from_slice(&v);
        LcsState { stamp_ns: t_ns, x, ..Default::default() }
    }

    #[test]
    fn contact_forces_are_labelled_by_body_and_split_along_the_tray_normal() {
        use SimBody::*;
        let g = truth(
            0,
            [0.0; 3],
            [0.0; 3],
            &[
                (Tray, Support, [0.5, 0.0, 2.0]),
                (Tray, Support, [0.0, 0.0, 3.0]),
                (Tray, Floor, [0.0, 0.0, 100.0]),
                (EeDisk, Support, [0.0, 0.0, 50.0]),
                (Tray, EeDisk, [0.0, 0.4, 4.0]),
                (EeDisk, Tray, [0.0, 0.0, -1.0]),
            ],
        );
        let f = contact_forces(&g);
        assert_eq!((f.supports_normal_n, f.supports_tangential_n), (5.0, 0.5));
        assert!((f.ee_tray_normal_n - 5.0).abs() < 1e-12 && (f.ee_tray_tangential_n - 0.4).abs() < 1e-12, "{f:?}");
        // Tilted tray (90 deg about x): its z axis is world -y, so a world-z force is all tangential.
        let mut g = truth(0, [0.0; 3], [0.0; 3], &[(Tray, EeDisk, [0.0, 0.0, 5.0])]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        g.q_tray_wxyz = [h, h, 0.0, 0.0];
        let f = contact_forces(&g);
        assert!(f.ee_tray_normal_n.abs() < 1e-12 && (f.ee_tray_tangential_n - 5.0).abs() < 1e-12, "{f:?}");
    }

    #[test]
    fn summary_of_a_run_pairs_states_with_truth_and_reads_the_counters() {
        let mut log = RunLog::new(&ReportParams::default());
        // 2 s at 1 kHz; the estimate is 2 mm off in x and 0.01 m/s off in z, truth arrives first
        // on even ms, the state first on odd ms. Last 0.5 s: the tray rests on the palm.
        for i in 0..2000u64 {
            let t = i * 1_000_000;
            let p = [0.7 - 1e-4 * i as f64, 0.0, 0.485];
            let forces = if i < 1500 {
                [(SimBody::Tray, SimBody::Support, [0.0, 0.0, 4.9]), (SimBody::Tray, SimBody::Support, [0.0, 0.0, 4.9])]
            } else {
                [(SimBody::Tray, SimBody::EeDisk, [0.0, 0.0, 9.81]), (SimBody::EeDisk, SimBody::Floor, [0.0; 3])]
            };
            let g = truth(t, p, [0.0; 3], &forces);
            let s =
                state(t, [0.55, 0.0, 0.45], [p[0] + 0.002, p[1], p[2]], [0.0, 0.0, if i == 700 { 0.5 } else { 0.01 }]);
            if i % 2 == 0 {
                log.on_truth(&g);
                log.on_state(&s);
            } else {
                log.on_state(&s);
                log.on_truth(&g);
            }
            if i % 20 == 0 {
                let failures = u64::from(i >= 1000);
                log.on_c3(&C3Diagnostics {
                    stamp_ns: t,
                    seq: i / 20 + 1,
                    wall_solve_s: 1e-3 * (1 + (i / 20) % 10) as f64,
                    failures,
                    // Every fifth plan predicted at the clamp (56 mm), the others 1 mm off.
                    x0_ee_offset_m: if (i / 20) % 5 == 0 { 0.056 } else { 0.001 },
                    x0_clamped: (i / 20) % 5 == 0,
                    ..Default::default()
                });
            }
        }
        let mut target = Target { stamp_ns: 0, phase: 0, ..Default::default() };
        target.x_des[7] = 0.45;
        log.on_target(&target);
        target.stamp_ns = 1_000_000;
        target.x_des[13] = 0.3; // only the angular velocity target moved: not a new target
        log.on_target(&target);
        target.stamp_ns = 1_200_000_000;
        target.phase = 1;
        log.on_target(&target);
        log.on_franka(&FrankaStatus { missed: 2, torque_clamped: 3, rate_clamped: 4, ..Default::default() });
        let mut st = TaskStatus {
            stamp_ns: 1_999_000_000,
            phase: 1,
            done: true,
            success: true,
            outcome: TaskOutcome::Success,
            ..Default::default()
        };
        st.reached_ns[0] = Some(800_000_000);
        log.on_status(&st);
        let units = [
            UnitSummary {
                name: "control".into(),
                overflowed: 0,
                cycles: Some(2000),
                deadline_misses: Some(1),
                max_cycle_ns: Some(950_000),
                max_cycle_at_s: Some(0.5),
                rt_priority: Some(80),
                busy_dropped: Default::default(),
                busy_reads: 0,
            },
            UnitSummary {
                name: "report".into(),
                overflowed: 0,
                cycles: None,
                deadline_misses: None,
                max_cycle_ns: None,
                max_cycle_at_s: None,
                rt_priority: None,
                busy_dropped: Default::default(),
                busy_reads: 0,
            },
        ];
        let s = log.summary(4.0, &units);
        // Over the 99 plans (the solve at 1 s failed; it was one at the clamp): 19 at the clamp.
        let x0 = s.c3_x0_ee_offset_mm;
        assert!((x0.p50 - 1.0).abs() < 1e-9 && (x0.max - 56.0).abs() < 1e-9, "{x0:?}");
        assert!((s.c3_x0_clamped_share - 19.0 / 99.0).abs() < 1e-12, "{}", s.c3_x0_clamped_share);
        assert!(s.line().contains("C3's initial EE 1.0 mm p50"), "{}", s.line());
        assert!(s.task_success, "the task's own verdict");
        assert!(!s.success, "ground truth: the targets were given after the truth seen");
        assert_eq!(s.judged_by, "ground truth");
        let g = s.ground_truth.clone().expect("truth was given");
        assert_eq!(
            g.reasons,
            [
                "T1 of cycle 1 never truly reached (no ground truth while it was given)",
                "T2 of cycle 1 never truly reached (no ground truth while it was given)"
            ]
        );
        assert_eq!(s.outcome, "Success");
        assert_eq!(s.reached_s, [Some(0.8), None], "two targets given, the first declared");
        assert_eq!((s.sim_time_s, s.wall_time_s), (1.999, 4.0));
        assert!((s.real_time_factor - 1.999 / 4.0).abs() < 1e-12);
        assert_eq!((s.c3_solves, s.c3_failures), (100, 1));
        // Solve times 1..10 ms, ten of each: p50 = sorted[50] = 6 ms, p99 = sorted[98] = 10 ms.
        assert_eq!((s.c3_solve_p50_ms, s.c3_solve_p99_ms, s.c3_solve_max_ms), (6.0, 10.0, 10.0));
        assert!((s.c3_rate_hz - 100.0 / 1.999).abs() < 1e-9);
        assert_eq!(log.c3.rows().iter().filter(|r| !r.1.ok).count(), 1, "the solve that raised the failure count");
        assert_eq!((s.franka_missed, s.franka_torque_clamped, s.franka_rate_clamped), (2, 3, 4));
        assert_eq!(
            s.loops,
            [LoopSummary { name: "control".into(), cycles: 2000, deadline_misses: 1, max_cycle_us: 950.0 }]
        );
        let e = s.estimation.clone().expect("states and truth were paired");
        assert_eq!(e.samples, 2000, "every stamp paired, whichever came first");
        assert!((e.position_mm.p50 - 2.0).abs() < 1e-3 && (e.position_mm.max - 2.0).abs() < 1e-6);
        assert!((e.position_mm.rms - 2.0).abs() < 1e-6);
        assert!((e.velocity_mps.p50 - 0.01).abs() < 1e-6 && (e.velocity_mps.p99 - 0.01).abs() < 1e-6);
        assert!((e.velocity_mps.max - 0.5).abs() < 1e-9, "the max sees the single outlier");
        let rms = ((1999.0 * 1e-4 + 0.25) / 2000.0f64).sqrt();
        assert!((e.velocity_mps.rms - rms).abs() < 1e-6);
        let end = s.tray_at_end.clone().expect("ground truth was given");
        assert_eq!(end.resting_on, "palm");
        assert!(end.on_palm && (end.ee_tray_normal_n - 9.81).abs() < 1e-9 && end.supports_normal_n == 0.0);
        // Plot series at 100 Hz; two target steps.
        let series = log.series(&s.reached_s);
        assert_eq!(series.p_ee.len(), 200);
        assert_eq!(series.estimation.len(), 200);
        assert_eq!(series.targets.len(), 2);
        assert_eq!((series.targets[1].t_s, series.targets[1].phase), (1.2, 1));
        let line = s.line();
        for part in [
            "task FAILED by ground truth (",
            "the task declared Success with targets reached at [0.80 s, -]",
            "C3 100 plans",
            "loop control: 2000 cycles, 1 deadline misses",
            "tray estimate error p50 2.0 mm",
            "tray on palm",
        ] {
            assert!(line.contains(part), "`{part}` not in: {line}");
        }
        // The JSON has the fields the launch test and the sweep read.
        let v = serde_json::to_value(&s).unwrap();
        for key in [
            "success",
            "outcome",
            "reached_s",
            "sim_time_s",
            "c3_solves",
            "c3_failures",
            "franka_rate_clamped",
            "loops",
            "estimation",
            "files",
        ] {
            assert!(!v[key].is_null(), "{key}");
        }
    }

    #[test]
    fn a_run_without_optional_inputs_still_summarises() {
        let log = RunLog::new(&ReportParams::default());
        let s = log.summary(1.0, &[]);
        assert!(!s.success && s.estimation.is_none() && s.tray_at_end.is_none());
        assert_eq!((s.c3_solves, s.c3_solve_p99_ms, s.c3_rate_hz), (0, 0.0, 0.0));
        let series = log.series(&s.reached_s);
        assert!(plots::fig8_svg(&series).unwrap().contains("no data"));
        // A run that fell while pursuing the second target lists the two targets given.
        let mut log = RunLog::new(&ReportParams::default());
        let mut st = TaskStatus {
            stamp_ns: 2_500_000_000,
            phase: 1,
            done: true,
            outcome: TaskOutcome::TrayFell,
            ..Default::default()
        };
        st.reached_ns[0] = Some(1_000_000_000);
        log.on_status(&st);
        let s = log.summary(1.0, &[]);
        assert_eq!(
            (s.success, s.outcome.as_str(), s.reached_s.as_slice()),
            (false, "TrayFell", [Some(1.0), None].as_slice())
        );
        assert!(
            s.line().starts_with(
                "palmflow: task did not succeed (the task's own verdict: no ground truth, hardware); the task declared TrayFell with targets reached at [1.00 s, -]"
            ),
            "{}",
            s.line()
        );
    }

    #[test]
    fn params_are_checked() {
        let mut check = ParamCheck::default();
        ReportParams { plot_rate_hz: f64::NAN, ..Default::default() }.validate(&mut check);
        let fields: Vec<&str> = check.issues().iter().map(|i| i.field.as_str()).collect();
        assert_eq!(fields, ["plot_rate_hz"]);
    }
}
