//! The paper's tray retrieval in closed loop (sim + Franka limiter + state estimation + task +
//! C3 + trajectory + OSC at 1 kHz, no runtime): the task succeeds, every target is reached, runs
//! are reproducible, and a small robustness sweep passes.

use palmflow_task::TaskOutcome;
use palmflow_task::closed_loop::{ClosedLoopConfig, PoseNoise, robustness_sweep, run};

fn paper() -> ClosedLoopConfig {
    ClosedLoopConfig::paper().expect("the repository's scene and parameters load")
}

#[test]
fn tray_retrieval_succeeds_and_reaches_every_target() {
    let cfg = paper();
    let (s, _) = run(&cfg).unwrap();
    eprintln!("tray retrieval: {s}");
    assert_eq!(s.run.outcome, TaskOutcome::Success, "{s}");
    let t: Vec<f64> = s.run.reached_at_s.iter().map(|r| r.expect("every target reached")).collect();
    assert_eq!(t.len(), 3);
    // In order, with the idle times of the task between them (0.5 s, 3 s).
    assert!(t[1] >= t[0] + cfg.task.targets[0].idle_s - 1e-9, "{t:?}");
    assert!(t[2] >= t[1] + cfg.task.targets[1].idle_s - 1e-9, "{t:?}");
    // The tray was held at each target during its idle time (it did not slide off the palm).
    assert!(s.run.held_every_target, "{s}");
    assert!(s.success());
    // Ground truth: the tray comes to rest on the supports, flat, within the threshold of the
    // last target (the sequencer decided on the delayed, filtered estimate).
    let last = cfg.task.targets[2].tray;
    let st = s.run.settled.expect("a success settles");
    let d = ((st.p_m[0] - last[0]).powi(2) + (st.p_m[1] - last[1]).powi(2)).sqrt();
    assert!(d < cfg.task.threshold_m, "settled tray {:?}", st.p_m);
    assert!((st.p_m[2] - 0.485).abs() < 0.005, "on the supports: {:?}", st.p_m);
    assert!(st.tilt_deg < 2.0, "{st:?}"); // (C3 may still be nudging it towards the target)
    assert!(s.run.max_tray_tilt_deg < 30.0, "{s}");
    assert_eq!(s.run.osc_qp_failures, 0);
    assert_eq!(s.run.c3_failed, 0);
    assert_eq!(s.run.trajectory_expired_ticks, 0);
}

#[test]
fn two_runs_with_the_same_seed_are_identical() {
    let mut cfg = paper();
    cfg.max_sim_time_s = 1.5;
    cfg.pose_noise = PoseNoise { pos_std_m: 0.001, rot_std_rad: 0.01, seed: 7 };
    cfg.tray_offset_m = [0.004, -0.003, 0.0];
    let (a, sa) = run(&cfg).unwrap();
    let (b, sb) = run(&cfg).unwrap();
    assert_eq!(a.run, b.run, "same configuration, same run");
    assert_eq!(sa, sb);
    // A different noise seed changes the run (the comparison above can fail).
    cfg.pose_noise.seed = 8;
    let (c, _) = run(&cfg).unwrap();
    assert_ne!(a.run, c.run);
}

#[test]
fn sweep_over_noise_and_initial_offset_succeeds() {
    let cfg = paper();
    let runs = robustness_sweep(&cfg, &[1, 2]).unwrap();
    for r in &runs {
        eprintln!("sweep seed {} offset {:?}: {}", r.seed, r.tray_offset_m, r.summary);
        assert!(r.tray_offset_m[0].abs() <= 0.01 && r.tray_offset_m[1].abs() <= 0.01 && r.tray_offset_m[2] == 0.0);
        assert!(r.summary.success(), "seed {}: {}", r.seed, r.summary);
    }
    assert_ne!(runs[0].tray_offset_m, runs[1].tray_offset_m);
}
