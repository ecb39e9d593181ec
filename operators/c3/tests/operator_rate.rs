//! The `c3` operator's `min_period_ms`, ticked by hand with the operator API: states come every
//! millisecond (the control loop's rate); with a 20 ms period only the states 20 ms apart are
//! solved (a plan each, stamped with its state), the others are skipped; with the default 0
//! every state is.
#![cfg(feature = "operator")]

use palmflow_api::OperatorBench;
use palmflow_c3::operator::{C3Op, C3OpParams};
use palmflow_messages::{C3Plan, LcsState, Target};

/// The tray resting on the supports, the palm under its overhang (Table I's start).
fn resting() -> [f64; 19] {
    let mut x = [0.0; 19];
    x[0..3].copy_from_slice(&[0.55, 0.0, 0.469]);
    x[3] = 1.0;
    x[7..10].copy_from_slice(&[0.7, 0.0, 0.485]);
    x
}

/// The stamps of the states planned from, over states at 0, 1, ..., 59 ms.
fn planned_stamps(min_period_ms: f64) -> Vec<u64> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let p = C3OpParams { file: "params/c3_tray_tuned.yaml".into(), min_period_ms, ..Default::default() };
    let mut b = OperatorBench::<C3Op>::new("c3", p, &["state", "target"], root).unwrap();
    let mut x_des = resting();
    x_des[0..3].copy_from_slice(&[0.45, 0.0, 0.47]);
    x_des[7..10].copy_from_slice(&[0.45, 0.0, 0.485]);
    b.set("target", &Target { x_des, ..Default::default() }, 0);
    let mut stamps = vec![];
    for ms in 0..60u64 {
        let t = ms * 1_000_000;
        b.set("state", &LcsState { stamp_ns: t, x: resting(), ..Default::default() }, t);
        b.tick(t).unwrap();
        if let Some(plan) = b.output::<C3Plan>("plan") {
            stamps.push(plan.stamp_ns);
        }
    }
    stamps
}

#[test]
fn min_period_spaces_the_solves_by_their_states_stamps() {
    assert_eq!(planned_stamps(20.0), [0, 20_000_000, 40_000_000]);
    assert_eq!(planned_stamps(0.0).len(), 60, "by default every state is solved");
}
