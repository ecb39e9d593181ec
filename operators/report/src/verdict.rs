//! The ground-truth verdict of a simulated run: what really happened to the tray, beside what
//! the task sequencer declared from its estimate.
//!
//! - **Each target truly reached**: the true tray came within `threshold_m` of the target's tray
//!   position (and, for a target with an orientation, within `yaw_threshold_deg` of its yaw) at
//!   some moment while the target was being pursued or held. Every declaration of the task is
//!   checked against the truth of the same instant; one made with the true tray outside the
//!   thresholds is a *disagreement* ("declared T3 at 5.13 s, true distance 7.4 cm"), listed
//!   whatever the verdict.
//! - **The place completed**: after the task's success the run goes on for its settle time with
//!   the final target held; the place is completed at the moment `t_c` from which, until the
//!   run's end and for at least `min_rest_s`, the true tray is at rest (speed below
//!   `rest_speed_mps`), carried by what it must rest on (the supports carry more than
//!   `supports_share_min` of the normal force on the tray: the supports carry most of its weight),
//!   and within the final target's thresholds.
//!
//! A run succeeds by ground truth when the task declared success, every target of every cycle
//! was truly reached, and the place was completed. Fed message by message, in time order.

use std::collections::VecDeque;

use palmflow_messages::{SimGroundTruth, Target, TaskStatus};
use serde::{Deserialize, Serialize};

use crate::summary::contact_forces;

/// What the tray must rest on when the place is completed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RestOn {
    /// The supports carry most of the normal force on the tray (the tray retrieval's place).
    Supports,
    /// The palm carries it (the wall rotation ends with the tray balanced on the palm).
    Palm,
}

/// Thresholds of the ground-truth verdict (the `report` operator's `verdict` parameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VerdictParams {
    /// True distance of the tray to a target that counts as reached, m. Default 0.05 (Table I).
    pub threshold_m: f64,
    /// True yaw error that counts as reached for a target with an orientation, degrees.
    /// Default 10.
    pub yaw_threshold_deg: f64,
    /// The tray is at rest below this speed, m/s. Default 0.02.
    pub rest_speed_mps: f64,
    /// What it must rest on at the end. Default `supports`.
    pub rest_on: RestOn,
    /// Share of the normal force on the tray that its resting place must carry (more than this).
    /// Default 0.5: most of its weight.
    pub share_min: f64,
    /// The place conditions must hold this long, up to the end of the run, s. Default 0.5.
    pub min_rest_s: f64,
}

impl Default for VerdictParams {
    fn default() -> Self {
        Self {
            threshold_m: 0.05,
            yaw_threshold_deg: 10.0,
            rest_speed_mps: 0.02,
            rest_on: RestOn::Supports,
            share_min: 0.5,
            min_rest_s: 0.5,
        }
    }
}

/// One target of one cycle, judged by the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TargetVerdict {
    /// Task cycle, 0-based.
    pub cycle: u32,
    /// Target index in the cycle, 0-based (T1 is 0).
    pub index: u32,
    /// The target's tray position, m.
    pub tray_m: [f64; 3],
    /// The target's tray yaw, degrees (None: yaw not judged).
    pub yaw_deg: Option<f64>,
    /// The target's idle time (its dwell once reached), s.
    pub idle_s: f64,
    /// When the target was first given, s.
    pub given_s: f64,
    /// When the task last declared it reached, s (None: never).
    pub declared_s: Option<f64>,
    /// True distance of the tray to the target at that declaration, m.
    pub true_distance_at_declaration_m: Option<f64>,
    /// Closest the true tray came while the target was pursued or held, m.
    pub min_true_distance_m: f64,
    /// First time the true tray was within the thresholds, s.
    pub truly_reached_s: Option<f64>,
}

impl TargetVerdict {
    pub fn truly_reached(&self) -> bool {
        self.truly_reached_s.is_some()
    }
}

/// The place after the task's success, judged by the truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaceVerdict {
    pub completed: bool,
    /// When the tray came to rest to stay (`t_c`), s.
    pub completed_s: Option<f64>,
    /// What was wrong at the end of the run when not completed (empty when completed).
    pub failed: Vec<String>,
    /// True tray at the end: distance to the final target, m; speed, m/s; yaw error, degrees.
    pub end_distance_m: f64,
    pub end_speed_mps: f64,
    pub end_yaw_error_deg: f64,
    /// Share of the normal force on the tray carried by the supports and by the palm at the end.
    pub end_supports_share: f64,
    pub end_palm_share: f64,
}

/// The ground-truth verdict of a run (`ground_truth` in the report's summary).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundTruthVerdict {
    pub success: bool,
    /// Why not, in words (empty on success).
    pub reasons: Vec<String>,
    /// Every target given, per cycle, in order.
    pub targets: Vec<TargetVerdict>,
    /// Declarations the truth contradicts, e.g. "declared T3 at 5.13 s, true distance 7.4 cm".
    pub disagreements: Vec<String>,
    /// None when the task never declared success.
    pub place: Option<PlaceVerdict>,
    /// Cycles whose every target was truly reached, counted from the first up to the first that
    /// was not.
    pub cycles_truly_completed: u32,
    /// From the start to the place completed, s.
    pub completion_s: Option<f64>,
    /// The same without the targets' idle times (the 0.5 s and 3.0 s dwells of Table I), s.
    pub completion_without_dwells_s: Option<f64>,
}

/// A declaration waiting for the truth of its instant.
#[derive(Debug, Clone, Copy)]
struct Declaration {
    t_ns: u64,
    target: usize,
}

/// Recent truth samples kept to check declarations that arrive after them.
const TRUTH_HISTORY: usize = 4096;

/// Feeds on targets, statuses and ground truth; decides the verdict.
#[derive(Debug, Clone)]
pub struct GroundTruthJudge {
    params: VerdictParams,
    targets: Vec<TargetVerdict>,
    /// Index into `targets` of the target being pursued (None during a retry or before any).
    current: Option<usize>,
    /// The task's status: reached times seen per (cycle, index), to spot new declarations.
    seen_reached: Vec<(u32, u32, u64)>,
    pending: Vec<Declaration>,
    /// `(t_ns, p_tray, yaw)` of recent truth samples.
    history: VecDeque<(u64, [f64; 3], f64)>,
    disagreements: Vec<String>,
    succeeded_ns: Option<u64>,
    start_ns: Option<u64>,
    /// Place: since when the conditions hold.
    ok_since_ns: Option<u64>,
    last_truth_ns: u64,
    end: Option<PlaceVerdict>,
    truth_seen: bool,
}

fn secs(ns: u64) -> f64 {
    ns as f64 / 1e9
}

/// Yaw of a `[w, x, y, z]` quaternion, rad.
fn yaw_wxyz(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// `a - b` wrapped into (-180, 180], degrees.
fn yaw_error_deg(a_rad: f64, b_deg: f64) -> f64 {
    palmflow_task::angle_diff(a_rad, b_deg.to_radians()).to_degrees()
}

impl GroundTruthJudge {
    pub fn new(params: VerdictParams) -> Self {
        Self {
            params,
            targets: Vec::with_capacity(64),
            current: None,
            seen_reached: Vec::with_capacity(64),
            pending: Vec::with_capacity(8),
            history: VecDeque::with_capacity(TRUTH_HISTORY),
            disagreements: Vec::new(),
            succeeded_ns: None,
            start_ns: None,
            ok_since_ns: None,
            last_truth_ns: 0,
            end: None,
            truth_seen: false,
        }
    }

    /// When the task declared each target given reached, s, every cycle in order.
    pub fn declared_s(&self) -> Vec<Option<f64>> {
        self.targets.iter().map(|t| t.declared_s).collect()
    }

    /// Whether any ground truth was seen (a hardware run has none).
    pub fn has_truth(&self) -> bool {
        self.truth_seen
    }

    fn within(&self, t: &TargetVerdict, p: [f64; 3], yaw: f64) -> bool {
        dist(p, t.tray_m) < self.params.threshold_m
            && t.yaw_deg.is_none_or(|y| yaw_error_deg(yaw, y).abs() <= self.params.yaw_threshold_deg)
    }

    pub fn on_target(&mut self, t: &Target) {
        self.start_ns.get_or_insert(t.stamp_ns);
        if t.retrying {
            self.current = None;
            return;
        }
        let found = self.targets.iter().position(|v| (v.cycle, v.index) == (t.cycle, t.phase));
        let k = found.unwrap_or_else(|| {
            self.targets.push(TargetVerdict {
                cycle: t.cycle,
                index: t.phase,
                tray_m: [t.x_des[7], t.x_des[8], t.x_des[9]],
                yaw_deg: t.yaw_deg,
                idle_s: t.idle_s,
                given_s: secs(t.stamp_ns),
                declared_s: None,
                true_distance_at_declaration_m: None,
                min_true_distance_m: f64::INFINITY,
                truly_reached_s: None,
            });
            self.targets.len() - 1
        });
        self.current = Some(k);
    }

    pub fn on_status(&mut self, s: &TaskStatus) {
        self.start_ns.get_or_insert(s.stamp_ns);
        for (i, r) in s.reached_ns.iter().enumerate() {
            let Some(t_ns) = *r else { continue };
            let key = (s.cycle, i as u32, t_ns);
            if self.seen_reached.contains(&key) {
                continue;
            }
            self.seen_reached.push(key);
            let Some(k) = self.targets.iter().position(|v| (v.cycle, v.index) == (s.cycle, i as u32)) else {
                continue;
            };
            self.targets[k].declared_s = Some(secs(t_ns));
            match self.history.iter().rev().find(|h| h.0 <= t_ns) {
                Some(&(_, p, yaw)) => self.check_declaration(k, t_ns, p, yaw),
                None => self.pending.push(Declaration { t_ns, target: k }),
            }
        }
        if self.succeeded_ns.is_none() {
            self.succeeded_ns = s.succeeded_ns;
        }
    }

    fn check_declaration(&mut self, k: usize, t_ns: u64, p: [f64; 3], yaw: f64) {
        let d = dist(p, self.targets[k].tray_m);
        self.targets[k].true_distance_at_declaration_m = Some(d);
        let t = &self.targets[k];
        if !self.within(t, p, yaw) {
            let mut what = format!(
                "declared T{} of cycle {} at {:.2} s, true distance {:.1} cm",
                t.index + 1,
                t.cycle + 1,
                secs(t_ns),
                100.0 * d
            );
            if let Some(y) = t.yaw_deg {
                what += &format!(", true yaw error {:.1} deg", yaw_error_deg(yaw, y));
            }
            self.disagreements.push(what);
        }
    }

    pub fn on_truth(&mut self, gt: &SimGroundTruth) {
        self.truth_seen = true;
        let t_ns = gt.stamp_ns;
        self.last_truth_ns = self.last_truth_ns.max(t_ns);
        let (p, yaw) = (gt.p_tray, yaw_wxyz(gt.q_tray_wxyz));
        if self.history.len() == TRUTH_HISTORY {
            self.history.pop_front();
        }
        self.history.push_back((t_ns, p, yaw));
        let mut i = 0;
        while i < self.pending.len() {
            if self.pending[i].t_ns <= t_ns {
                let d = self.pending.swap_remove(i);
                self.check_declaration(d.target, d.t_ns, p, yaw);
            } else {
                i += 1;
            }
        }
        if let Some(k) = self.current {
            let inside = self.within(&self.targets[k], p, yaw);
            let t = &mut self.targets[k];
            t.min_true_distance_m = t.min_true_distance_m.min(dist(p, t.tray_m));
            if inside && t.truly_reached_s.is_none() {
                t.truly_reached_s = Some(secs(t_ns));
            }
        }
        if self.succeeded_ns.is_some_and(|s| t_ns >= s)
            && let Some(k) = self.current
        {
            let end = self.place_state(gt, k);
            if end.failed.is_empty() {
                self.ok_since_ns.get_or_insert(t_ns);
            } else {
                self.ok_since_ns = None;
            }
            self.end = Some(end);
        }
    }

    /// The place conditions in one truth sample, against target `k` (the final one).
    fn place_state(&self, gt: &SimGroundTruth, k: usize) -> PlaceVerdict {
        let t = &self.targets[k];
        let f = contact_forces(gt);
        let total = f.supports_normal_n.max(0.0) + f.ee_tray_normal_n.max(0.0);
        let share = |n: f64| if total > 1e-9 { n.max(0.0) / total } else { 0.0 };
        let (sup, palm) = (share(f.supports_normal_n), share(f.ee_tray_normal_n));
        let d = dist(gt.p_tray, t.tray_m);
        let v = gt.v_tray;
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let yaw_err = t.yaw_deg.map_or(0.0, |y| yaw_error_deg(yaw_wxyz(gt.q_tray_wxyz), y));
        let mut failed = Vec::new();
        let p = &self.params;
        if d >= p.threshold_m {
            failed.push(format!("{:.1} cm from T{} (needs < {:.1} cm)", 100.0 * d, t.index + 1, 100.0 * p.threshold_m));
        }
        if t.yaw_deg.is_some() && yaw_err.abs() > p.yaw_threshold_deg {
            failed.push(format!("yaw {yaw_err:.1} deg off (needs within {:.1} deg)", p.yaw_threshold_deg));
        }
        if speed >= p.rest_speed_mps {
            failed.push(format!("moving at {speed:.3} m/s (at rest below {:.3} m/s)", p.rest_speed_mps));
        }
        let (carried, on) = match p.rest_on {
            RestOn::Supports => (sup, "supports"),
            RestOn::Palm => (palm, "palm"),
        };
        if carried <= p.share_min {
            failed.push(format!(
                "the {on} carry {:.0} % of the normal force on the tray (supports {:.2} N, palm {:.2} N; need > {:.0} %)",
                100.0 * carried,
                f.supports_normal_n,
                f.ee_tray_normal_n,
                100.0 * p.share_min
            ));
        }
        PlaceVerdict {
            completed: false,
            completed_s: None,
            failed,
            end_distance_m: d,
            end_speed_mps: speed,
            end_yaw_error_deg: yaw_err,
            end_supports_share: sup,
            end_palm_share: palm,
        }
    }

    /// The verdict from everything seen so far (`task_success`: the task's own verdict).
    pub fn verdict(&self, task_success: bool) -> GroundTruthVerdict {
        let mut reasons = Vec::new();
        if !task_success {
            reasons.push("the task did not declare success".to_string());
        }
        for t in self.targets.iter().filter(|t| !t.truly_reached()) {
            let closest = if t.min_true_distance_m.is_finite() {
                format!("closest {:.1} cm", 100.0 * t.min_true_distance_m)
            } else {
                "no ground truth while it was given".into()
            };
            reasons.push(format!("T{} of cycle {} never truly reached ({closest})", t.index + 1, t.cycle + 1));
        }
        let place = self.succeeded_ns.map(|_| {
            let mut p = self.end.clone().unwrap_or(PlaceVerdict {
                completed: false,
                completed_s: None,
                failed: vec!["no ground truth after the declared success".into()],
                end_distance_m: f64::NAN,
                end_speed_mps: f64::NAN,
                end_yaw_error_deg: f64::NAN,
                end_supports_share: f64::NAN,
                end_palm_share: f64::NAN,
            });
            let min_rest_ns = (self.params.min_rest_s * 1e9).round() as u64;
            match self.ok_since_ns {
                Some(since) if self.last_truth_ns - since >= min_rest_ns => {
                    p.completed = true;
                    p.completed_s = Some(secs(since));
                }
                Some(since) => p.failed.push(format!(
                    "at rest only for the last {:.2} s (needs {:.2} s)",
                    secs(self.last_truth_ns - since),
                    self.params.min_rest_s
                )),
                None => {}
            }
            p
        });
        match &place {
            Some(p) if !p.completed => reasons.push(format!("place not completed: {}", p.failed.join("; "))),
            _ => {}
        }
        let mut cycles_truly_completed = 0;
        if let Some(last_index) = self.targets.iter().map(|t| t.index).max() {
            let cycles = self.targets.iter().map(|t| t.cycle).max().unwrap_or(0) + 1;
            for c in 0..cycles {
                let of_cycle: Vec<_> = self.targets.iter().filter(|t| t.cycle == c).collect();
                let whole = of_cycle.iter().any(|t| t.index == last_index);
                if whole && of_cycle.iter().all(|t| t.truly_reached()) {
                    cycles_truly_completed += 1;
                } else {
                    break;
                }
            }
        }
        let completion_s = place.as_ref().and_then(|p| p.completed_s).map(|t| t - secs(self.start_ns.unwrap_or(0)));
        // The dwells the run really had: the idle time of every target the task declared.
        let dwells: f64 = self.targets.iter().filter(|t| t.declared_s.is_some()).map(|t| t.idle_s).sum();
        GroundTruthVerdict {
            success: reasons.is_empty(),
            reasons,
            targets: self.targets.clone(),
            disagreements: self.disagreements.clone(),
            place,
            cycles_truly_completed,
            completion_s,
            completion_without_dwells_s: completion_s.map(|c| c - dwells),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use palmflow_messages::{SimBody, SimContact, TaskOutcome};

    const T: [[f64; 3]; 3] = [[0.45, 0.0, 0.485], [0.45, 0.0, 0.60], [0.7, 0.0, 0.485]];
    const IDLE: [f64; 3] = [0.5, 3.0, 0.0];
    const MS: u64 = 1_000_000;

    fn target(t_ms: u64, k: usize) -> Target {
        let mut x_des = [0.0; 19];
        x_des[3] = 1.0;
        x_des[7..10].copy_from_slice(&T[k]);
        Target { stamp_ns: t_ms * MS, x_des, phase: k as u32, idle_s: IDLE[k], ..Default::default() }
    }

    /// Truth at `t_ms`: the tray at `p` moving at `v`, carried by the palm and the supports with
    /// these normal forces.
    fn truth(t_ms: u64, p: [f64; 3], v: [f64; 3], palm_n: f64, supports_n: f64) -> SimGroundTruth {
        let mut g = SimGroundTruth {
            stamp_ns: t_ms * MS,
            p_tray: p,
            v_tray: v,
            q_tray_wxyz: [1.0, 0.0, 0.0, 0.0],
            n_contacts: 2,
            ..Default::default()
        };
        g.contacts[0] = SimContact { a: SimBody::Tray, b: SimBody::EeDisk, points: 3, force_w: [0.0, 0.0, palm_n] };
        g.contacts[1] =
            SimContact { a: SimBody::Tray, b: SimBody::Support, points: 4, force_w: [0.0, 0.0, supports_n] };
        g
    }

    fn status(t_ms: u64, reached_ms: &[u64], success_ms: Option<u64>, done: bool) -> TaskStatus {
        let mut s = TaskStatus { stamp_ns: t_ms * MS, phase: reached_ms.len() as u32, ..Default::default() };
        for (k, r) in reached_ms.iter().enumerate() {
            s.reached_ns[k] = Some(r * MS);
        }
        s.succeeded_ns = success_ms.map(|t| t * MS);
        s.success = success_ms.is_some();
        s.outcome = if s.success { TaskOutcome::Success } else { TaskOutcome::Running };
        s.done = done;
        s
    }

    /// A run that follows Table I: T1 at 0.75 s, T2 at 1.45 s, T3 declared at `t3_ms`; the true
    /// tray takes `truth_at(t_ms)` (position, velocity, palm and supports normal force); the run
    /// ends 2 s after the declaration.
    fn run(t3_ms: u64, truth_at: impl Fn(u64) -> ([f64; 3], [f64; 3], f64, f64)) -> GroundTruthVerdict {
        let mut j = GroundTruthJudge::new(VerdictParams::default());
        let (t1, t2) = (750, 1450);
        let end = t3_ms + 2000;
        for t in 0..=end {
            let k = if t < t1 + 500 {
                0
            } else if t < t2 + 3000 {
                1
            } else {
                2
            };
            j.on_target(&target(t, k));
            let (p, v, palm, sup) = truth_at(t);
            j.on_truth(&truth(t, p, v, palm, sup));
            let reached: Vec<u64> = [t1, t2, t3_ms].into_iter().filter(|&r| r <= t).collect();
            j.on_status(&status(t, &reached, (t >= t3_ms).then_some(t3_ms), t == end));
        }
        j.verdict(true)
    }

    /// The truth of a good run: at each target when declared, then resting on the supports.
    fn good(t_ms: u64) -> ([f64; 3], [f64; 3], f64, f64) {
        match t_ms {
            0..750 => (T[0], [0.0; 3], 3.0, 6.8),
            750..1450 => (T[0], [0.0; 3], 9.81, 0.0),
            1450..5000 => (T[1], [0.0; 3], 9.81, 0.0),
            5000..5400 => ([0.69, 0.0, 0.485], [0.1, 0.0, 0.0], 5.0, 4.8),
            _ => ([0.695, 0.0, 0.485], [0.0; 3], 0.3, 9.5),
        }
    }

    #[test]
    fn a_true_success_is_accepted_with_its_completion_times() {
        let v = run(5000, good);
        assert!(v.success, "{:?}", v.reasons);
        assert!(v.disagreements.is_empty(), "{:?}", v.disagreements);
        assert_eq!(v.targets.len(), 3);
        assert!(v.targets.iter().all(|t| t.truly_reached()));
        let p = v.place.expect("the task succeeded");
        assert!(p.completed && p.failed.is_empty(), "{p:?}");
        assert_eq!(p.completed_s, Some(5.4), "at rest on the supports from 5.4 s");
        assert_eq!(v.completion_s, Some(5.4));
        assert!((v.completion_without_dwells_s.unwrap() - 1.9).abs() < 1e-9, "5.4 - 0.5 - 3.0");
        assert_eq!(v.cycles_truly_completed, 1);
        assert!((p.end_supports_share - 9.5 / 9.8).abs() < 1e-9);
    }

    #[test]
    fn the_false_success_of_an_estimate_ahead_of_the_truth_is_rejected() {
        // The task declares T3 at 5.13 s from an estimate 2-3 cm ahead; the true tray is 7.4 cm
        // short, still on the palm (29 N) and moving at 0.27 m/s; then it stops on the palm.
        let v = run(5130, |t| match t {
            0..4450 => good(t),
            4450..5500 => ([0.626, 0.0, 0.49], [0.27, 0.0, 0.0], 29.0, 0.0),
            _ => ([0.64, 0.0, 0.49], [0.0; 3], 9.8, 0.0),
        });
        assert!(!v.success);
        assert_eq!(v.disagreements, ["declared T3 of cycle 1 at 5.13 s, true distance 7.4 cm"]);
        let p = v.place.clone().unwrap();
        assert!(!p.completed && p.completed_s.is_none());
        assert!(p.failed.iter().any(|f| f.contains("6.0 cm from T3")), "{:?}", p.failed);
        assert!(p.failed.iter().any(|f| f.contains("the supports carry 0 %")), "{:?}", p.failed);
        assert!(v.reasons.iter().any(|r| r.starts_with("place not completed")), "{:?}", v.reasons);
        assert!(!v.targets[2].truly_reached(), "never within 5 cm of T3");
        assert_eq!(v.completion_s, None);
    }

    #[test]
    fn a_tray_still_sliding_or_on_the_palm_at_the_end_fails() {
        // Sliding at the target until the end.
        let v = run(5000, |t| if t < 5000 { good(t) } else { ([0.69, 0.0, 0.485], [0.05, 0.0, 0.0], 0.0, 9.8) });
        let p = v.place.clone().unwrap();
        assert!(!v.success && !p.completed);
        assert_eq!(p.failed.len(), 1, "{:?}", p.failed);
        assert!(p.failed[0].starts_with("moving at 0.050 m/s"), "{:?}", p.failed);
        // At rest at the target, but the palm carries most of the weight.
        let v = run(5000, |t| if t < 5000 { good(t) } else { ([0.69, 0.0, 0.485], [0.0; 3], 6.0, 3.8) });
        let p = v.place.unwrap();
        assert!(
            !v.success && p.failed.len() == 1 && p.failed[0].starts_with("the supports carry 39 %"),
            "{:?}",
            p.failed
        );
        // At rest on the supports only for the last 0.3 s: it has not stayed.
        let v = run(5000, |t| if t < 6700 { good(t.min(5200)) } else { ([0.695, 0.0, 0.485], [0.0; 3], 0.0, 9.8) });
        let p = v.place.unwrap();
        assert!(!v.success && p.failed.iter().any(|f| f.starts_with("at rest only for the last 0.30 s")), "{p:?}");
        // Off the supports (fallen): nothing carries it.
        let v = run(5000, |t| if t < 5000 { good(t) } else { ([0.9, 0.0, 0.1], [0.0; 3], 0.0, 0.0) });
        assert!(!v.success);
    }

    #[test]
    fn a_task_that_did_not_succeed_fails_and_a_declaration_before_the_truth_is_checked_later() {
        let mut j = GroundTruthJudge::new(VerdictParams::default());
        j.on_target(&target(0, 0));
        // The status declaring T1 arrives before the truth of its instant.
        j.on_status(&status(10, &[10], None, false));
        assert!(j.verdict(false).disagreements.is_empty());
        j.on_truth(&truth(10, [0.52, 0.0, 0.485], [0.0; 3], 0.0, 9.8));
        let v = j.verdict(false);
        assert_eq!(v.disagreements, ["declared T1 of cycle 1 at 0.01 s, true distance 7.0 cm"]);
        assert!(!v.success && v.reasons[0] == "the task did not declare success" && v.place.is_none());
        assert_eq!(v.cycles_truly_completed, 0);
    }

    #[test]
    fn a_turned_target_is_judged_on_its_yaw() {
        let mut j = GroundTruthJudge::new(VerdictParams { rest_on: RestOn::Palm, ..Default::default() });
        let mut t = target(0, 0);
        t.x_des[7..10].copy_from_slice(&[0.55, 0.0, 0.485]);
        t.yaw_deg = Some(30.0);
        let mut g = truth(0, [0.55, 0.0, 0.485], [0.0; 3], 9.8, 0.0);
        j.on_target(&t);
        j.on_truth(&g); // in position, yaw 0: 30 deg off
        assert!(!j.verdict(true).targets[0].truly_reached());
        assert!((j.verdict(true).targets[0].yaw_deg.unwrap() - 30.0).abs() < 1e-9);
        let half = 12.5f64.to_radians(); // 25 deg about z
        g.stamp_ns = MS;
        g.q_tray_wxyz = [half.cos(), 0.0, 0.0, half.sin()];
        j.on_truth(&g);
        assert_eq!(j.verdict(true).targets[0].truly_reached_s, Some(0.001), "within 10 deg");
    }
}
