//! The trajectory operator's adapter, built and ticked with the operator API alone
//! (`palmflow-api`'s bench: no runtime, no Zenoh), and the proof that the adapter's dependency
//! tree has no transport in it.

use palmflow_api::OperatorBench;
use palmflow_messages::{C3Plan, EeSetpoint, LCS_STATE_DIM, LcsParts, LcsState};
use palmflow_trajectory::TrajectoryParams;
use palmflow_trajectory::operator::TrajectoryOp;

const MS: u64 = 1_000_000;

fn state(p_ee: [f64; 3], stamp_ns: u64) -> LcsState {
    let mut x = [0.0; LCS_STATE_DIM];
    x.set_p_ee(p_ee);
    LcsState { stamp_ns, x, ..Default::default() }
}

/// A plan solved from the state at `stamp_ns`: the EE moves along -x at 0.1 m/s from `p0`,
/// pressing up with 5 N, knots every 75 ms from `t0_ns`.
fn plan(p0: [f64; 3], stamp_ns: u64, t0_ns: u64) -> C3Plan {
    let x = (0..5)
        .map(|i| {
            let mut x = [0.0; LCS_STATE_DIM];
            x.set_p_ee([p0[0] - 0.1 * 0.075 * i as f64, p0[1], p0[2]]);
            x.set_v_ee([-0.1, 0.0, 0.0]);
            x
        })
        .collect();
    C3Plan { stamp_ns, t0_ns, dt_s: 0.075, n_knots: 5, x, u: vec![[0.0, 0.0, 5.0]; 5], ..Default::default() }
}

#[test]
fn the_adapter_holds_tracks_expires_and_reports_with_the_api_alone() {
    let p_ee = [0.55, 0.0, 0.45];
    let mut b = OperatorBench::<TrajectoryOp>::new("trajectory", TrajectoryParams::default(), &["plan", "state"], ".")
        .expect("the trajectory operator builds on the bench");

    // No state: nothing to hold at, no setpoint.
    b.tick(MS).unwrap();
    assert!(b.output::<EeSetpoint>("setpoint").is_none());

    // A state and no plan: hold where the EE is, zero velocity and force.
    b.set("state", &state(p_ee, 2 * MS), 2 * MS);
    b.tick(2 * MS).unwrap();
    let s = b.output::<EeSetpoint>("setpoint").expect("a setpoint every tick with a state").clone();
    assert!(s.hold && s.p == p_ee && s.v == [0.0; 3] && s.f == [0.0; 3], "{s:?}");
    assert_eq!(s.seq, 1, "the first sample on the stream, numbered by the runtime's rules");

    // A plan: tracked, with the EE's weight taken out of C3's force (it includes holding the EE).
    b.set("plan", &plan(p_ee, 2 * MS, 60 * MS), 3 * MS);
    b.tick(3 * MS).unwrap();
    let s = b.output::<EeSetpoint>("setpoint").unwrap().clone();
    assert!(!s.hold, "{s:?}");
    assert!((s.f[2] - (5.0 - 0.37 * 9.81)).abs() < 1e-9, "force {:?}", s.f);
    // Later along the plan the command has moved toward -x.
    b.tick(200 * MS).unwrap();
    let s = b.output::<EeSetpoint>("setpoint").unwrap().clone();
    assert!(!s.hold && s.p[0] < p_ee[0] - 0.005, "{s:?}");
    assert_eq!(s.seq, 3);

    // A plan with a NaN is refused at the door; past the plan-age limit the trajectory holds.
    let mut bad = plan(p_ee, 250 * MS, 300 * MS);
    bad.x[2][0] = f64::NAN;
    b.set("plan", &bad, 250 * MS);
    b.tick(500 * MS).unwrap();
    assert!(b.output::<EeSetpoint>("setpoint").unwrap().hold, "the only plan expired (0.15 s old)");

    let r = b.report().expect("the trajectory reports");
    assert_eq!(r["plans_accepted"], 1, "{r}");
    assert_eq!(r["plans_rejected"]["not_finite"], 1, "{r}");
    assert_eq!(r["expired_holds"], 1, "{r}");
}

#[test]
fn a_bad_parameter_is_refused_naming_the_field() {
    let p = TrajectoryParams { max_plan_age_s: -1.0, ..Default::default() };
    let e = OperatorBench::<TrajectoryOp>::new("trajectory", p, &["state"], ".").err().expect("refused");
    assert!(e.to_string().contains("params.max_plan_age_s"), "{e}");
    let e = OperatorBench::<TrajectoryOp>::new("trajectory", TrajectoryParams::default(), &[], ".").err().unwrap();
    assert!(e.to_string().contains("required input `state`"), "{e}");
}

/// `cargo tree -e normal` of the adapter: the operator API and the messages, no transport, no
/// async runtime, no recorder, no palmflow runtime.
#[test]
fn the_adapter_depends_on_no_transport() {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../../Cargo.toml");
    let o = std::process::Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(["tree", "--offline", "--manifest-path", manifest, "-p", "palmflow-trajectory", "--features", "operator"])
        .args(["-e", "normal", "--prefix", "none", "--format", "{p}"])
        .output()
        .expect("cargo tree runs");
    let tree = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "cargo tree: {}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<&str> = tree.lines().filter_map(|l| l.split_whitespace().next()).collect();
    assert!(names.contains(&"palmflow-api") && names.contains(&"palmflow-messages"), "{tree}");
    for heavy in ["zenoh", "tokio", "mcap", "palmflow-runtime"] {
        assert!(!names.iter().any(|n| n.starts_with(heavy)), "{heavy} in the adapter's tree:\n{tree}");
    }
}
