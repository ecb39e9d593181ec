//! What decides the lift: the palm must be under the tray when it starts.
//!
//! The drag leaves the EE at its x limit 13-17 cm behind the tray's centre; during the 0.5 s
//! idle at target 1 the palm has to get back under the tray. If the lift starts with the tray's
//! centre farther from the palm's than about its radius (7.25 cm), the tray tips over the palm's
//! rim and slides back onto the supports (measured over sweep seeds 1-30: lifted flat up to a
//! 6 cm offset, tipped from 7 cm on, no exception). Sweep seed 8 with the soft lateral OSC
//! throughout starts the lift 7.9 cm off and loses the tray; with the authors' stiff lateral OSC
//! gains from target 1 on (`osc_after_first_target`, graph.yaml's schedule and the harness
//! default) the palm gets under the tray and it is held.

use palmflow_osc::OscParams;
use palmflow_task::closed_loop::{ClosedLoopConfig, Sample, run, sweep_config};

/// Horizontal distance of the tray's frame origin from the EE disk's centre when the lift
/// (phase 1) starts, m (ground truth of the recorded time series).
fn offset_at_lift(samples: &[Sample]) -> f64 {
    let s = samples.iter().find(|s| s.phase == 1).expect("the lift started");
    ((s.p_tray[0] - s.p_ee[0]).powi(2) + (s.p_tray[1] - s.p_ee[1]).powi(2)).sqrt()
}

#[test]
fn the_tray_is_lifted_only_with_the_palm_under_it() {
    // Without the palm gate (it would stop the lift this test measures).
    let mut carry = ClosedLoopConfig::paper().unwrap();
    carry.task.palm_gate = None;
    assert_eq!(carry.osc_after_first_target, Some(OscParams::default()), "the harness default mirrors graph.yaml");
    let soft = ClosedLoopConfig { osc_after_first_target: None, ..carry.clone() };
    let mut held = vec![];
    for (name, cfg) in [("soft lateral OSC throughout", &soft), ("authors' OSC from target 1 on", &carry)] {
        let mut cfg = sweep_config(cfg, 8);
        cfg.record_every = 10;
        let (s, samples) = run(&cfg).unwrap();
        let offset = offset_at_lift(&samples);
        let lift_held = s.run.reached_at_s[1].is_some() && s.run.max_idle_excursion_m[1] <= 2.0 * cfg.task.threshold_m;
        eprintln!("seed 8, {name}: palm {:.1} cm from the tray's centre at the lift; {s}", offset * 1e2);
        // Clear of the boundary between the two regimes, and on the side its outcome says.
        assert!(!(0.06..0.07).contains(&offset), "{name}: offset {offset:.3} m");
        assert_eq!(offset < 0.06, lift_held, "{name}: offset {offset:.3} m, held at target 2: {lift_held}");
        held.push(s.success());
    }
    assert!(held[1], "stiff lateral gains from target 1 on hold the tray in sweep seed 8");
}
