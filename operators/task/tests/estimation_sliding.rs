//! State estimation against ground truth while the tray slides off the supports onto the palm.
//!
//! The closed loop runs the first phase of the task (until target 1 is reached) with the
//! realistic measurement pipeline of the harness: tray poses captured at 10 Hz from the sim,
//! seeded Gaussian noise (1 mm, 0.01 rad), delivered 50 ms late to the tray filter. At every 1 ms
//! tick in which the tray really slides (ground-truth speed above [`SLIDING_M_PER_S`]) the
//! filter's position and linear velocity are compared with the sim's.
//!
//! The same ticks are scored for the paper authors' estimator, computed here from the ground
//! truth (no noise, so it is flattered): the newest delivered pose, held, and a velocity of zero.
//! The bounds below separate the two, so a filter that lost its velocity (or stopped
//! compensating the latency) fails them.

use palmflow_task::TaskOutcome;
use palmflow_task::closed_loop::{ClosedLoop, ClosedLoopConfig, sweep_config};

/// The tray counts as sliding above this ground-truth speed, m/s.
const SLIDING_M_PER_S: f64 = 0.05;

/// RMS, 99th percentile and maximum of a set of errors.
#[derive(Debug, Clone, Copy)]
struct Stats {
    rms: f64,
    p99: f64,
    max: f64,
}

fn stats(e: &[f64]) -> Stats {
    assert!(!e.is_empty());
    let mut s = e.to_vec();
    s.sort_by(f64::total_cmp);
    let rms = (s.iter().map(|x| x * x).sum::<f64>() / s.len() as f64).sqrt();
    let p99 = s[((s.len() - 1) as f64 * 0.99).round() as usize];
    Stats { rms, p99, max: s[s.len() - 1] }
}

impl std::fmt::Display for Stats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "rms {:.4} p99 {:.4} max {:.4}", self.rms, self.p99, self.max)
    }
}

/// Errors of the filter and of the zero-velocity baseline over the sliding ticks of one run.
struct SlidingErrors {
    /// Sliding ticks scored.
    n: usize,
    /// Largest true tray speed, m/s.
    max_speed: f64,
    /// When target 1 was reached, s.
    reached_s: f64,
    filter_v: Stats,
    filter_p: Stats,
    zero_v: Stats,
    held_p: Stats,
}

fn sliding_errors(cfg: &ClosedLoopConfig) -> SlidingErrors {
    let mut cl = ClosedLoop::new(cfg).unwrap();
    let dt = cl.dt_s();
    let period = (cfg.pose_period_s / dt).round() as usize;
    let latency = (cfg.pose_latency_s / dt).round() as usize;
    let max_ticks = (1.0 / dt).round() as usize;
    // Ground-truth tray position of every tick (the baseline holds the newest delivered one).
    let mut p_truth = Vec::with_capacity(max_ticks);
    let (mut e_v, mut e_p, mut e_v0, mut e_p0) = (vec![], vec![], vec![], vec![]);
    let mut max_speed = 0.0f64;
    let mut reached_s = f64::NAN;
    for k in 0..max_ticks {
        let (pose, v_true) = cl.tray_truth();
        let p_true = pose.translation.vector;
        p_truth.push(p_true);
        assert_eq!(cl.tick(), TaskOutcome::Running, "the first phase ends in neither success nor failure");
        let speed = v_true.norm();
        max_speed = max_speed.max(speed);
        if speed > SLIDING_M_PER_S {
            let est = cl.tray_estimate().expect("poses arrive from 50 ms on; the tray slides later");
            e_v.push((est.v - v_true).norm());
            e_p.push((est.p - p_true).norm());
            // The authors' estimator: the pose captured at the newest capture tick delivered by
            // now (captures at multiples of `period`, delivered `latency` later), velocity zero.
            let c = (k - latency) / period * period;
            e_v0.push(v_true.norm());
            e_p0.push((p_truth[c] - p_true).norm());
        }
        let at = cl.task().output().reached_at_s[0];
        if !at.is_nan() {
            reached_s = at;
            break;
        }
    }
    assert!(!e_v.is_empty(), "the tray never slid faster than {SLIDING_M_PER_S} m/s (max {max_speed:.3})");
    SlidingErrors {
        n: e_v.len(),
        max_speed,
        reached_s,
        filter_v: stats(&e_v),
        filter_p: stats(&e_p),
        zero_v: stats(&e_v0),
        held_p: stats(&e_p0),
    }
}

/// Bounds on the filter's errors over the sliding ticks, each violated by the zero-velocity
/// baseline (measured, seeds 1-10 of the sweep: filter velocity RMS 0.16-0.18 m/s, p99 0.35-0.41,
/// position RMS 12-14 mm, max 32-42 mm; baseline velocity RMS 0.37-0.41 m/s, p99 0.68-0.74,
/// held position RMS 33-37 mm, max 81-100 mm). The filter lags the tray's acceleration (it is a
/// constant-velocity model fed 10 Hz poses), so its errors are far from zero; what it must do is
/// recover most of the velocity and compensate most of the 50-150 ms age of the newest pose.
const V_RMS_MAX: f64 = 0.25;
const V_P99_MAX: f64 = 0.5;
const P_RMS_MAX: f64 = 0.02;
const P_MAX_MAX: f64 = 0.06;

#[test]
fn tray_filter_tracks_the_sliding_tray_with_delayed_noisy_poses() {
    let base = ClosedLoopConfig::paper().unwrap();
    // The sweep's seeds: noise 1 mm / 0.01 rad from the seed, initial tray offset within +-1 cm.
    for seed in 1..=10 {
        let cfg = sweep_config(&base, seed);
        assert!(cfg.pose_noise.pos_std_m > 0.0 && cfg.pose_period_s == 0.1 && cfg.pose_latency_s == 0.05);
        let e = sliding_errors(&cfg);
        eprintln!(
            "seed {seed} (offset [{:+.4}, {:+.4}]): target 1 at {:.3} s; {} sliding ticks (> {SLIDING_M_PER_S} m/s, max {:.3} m/s)\n  \
             filter    |v - v_true| m/s: {}\n  filter    |p - p_true| m:   {}\n  \
             zero vel  |v_true|     m/s: {}\n  held pose |p - p_true| m:   {}",
            cfg.tray_offset_m[0],
            cfg.tray_offset_m[1],
            e.reached_s,
            e.n,
            e.max_speed,
            e.filter_v,
            e.filter_p,
            e.zero_v,
            e.held_p
        );
        // The phase really is a slide: target 1 reached within the second, after > 0.3 s of sliding.
        assert!(e.reached_s < 1.0, "seed {seed}: target 1 not reached in 1 s");
        assert!(e.n >= 300, "seed {seed}: only {} sliding ticks", e.n);
        assert!(e.max_speed > 0.4, "seed {seed}: max tray speed {:.3} m/s", e.max_speed);

        let ctx = format!("seed {seed}: filter v {} / p {}", e.filter_v, e.filter_p);
        assert!(e.filter_v.rms <= V_RMS_MAX, "{ctx}");
        assert!(e.filter_v.p99 <= V_P99_MAX, "{ctx}");
        assert!(e.filter_p.rms <= P_RMS_MAX, "{ctx}");
        assert!(e.filter_p.max <= P_MAX_MAX, "{ctx}");
        // The bounds can fail: the authors' zero velocity and held pose violate every one of them.
        let ctx = format!("seed {seed}: zero velocity {} / held pose {}", e.zero_v, e.held_p);
        assert!(e.zero_v.rms > V_RMS_MAX, "{ctx}");
        assert!(e.zero_v.p99 > V_P99_MAX, "{ctx}");
        assert!(e.held_p.rms > P_RMS_MAX, "{ctx}");
        assert!(e.held_p.max > P_MAX_MAX, "{ctx}");
    }
}
