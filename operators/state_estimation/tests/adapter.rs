//! The `state_estimation` operator ticked with the operator API alone: the LCS state from the
//! joint state and the tray filter, or (the oracle of experiments) from the simulator's truth.

use palmflow_api::OperatorBench;
use palmflow_messages::{JointState, LcsParts, LcsState, SimGroundTruth, TrayPose};
use palmflow_state_estimation::operator::{StateEstimationOp, StateEstimationParams, TraySource};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn joint_state() -> JointState {
    JointState { stamp_ns: 0, q: [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8], ..Default::default() }
}

#[test]
fn the_tray_comes_from_the_filter_or_from_the_truth() {
    let mut b = OperatorBench::<StateEstimationOp>::new(
        "state",
        StateEstimationParams::default(),
        &["joint_state", "tray_pose", "truth"],
        root(),
    )
    .unwrap();
    b.set("joint_state", &joint_state(), 0);
    let truth = SimGroundTruth {
        p_tray: [0.61, 0.02, 0.49],
        q_tray_wxyz: [1.0, 0.0, 0.0, 0.0],
        v_tray: [-0.2, 0.0, 0.0],
        ..Default::default()
    };
    b.set("truth", &truth, 0);
    b.tick(0).unwrap();
    assert!(b.output::<LcsState>("lcs_state").is_none(), "no state before the first pose");
    let pose =
        TrayPose { stamp_ns: 0, p: [0.7, 0.0, 0.485], q_wxyz: [1.0, 0.0, 0.0, 0.0], valid: true, ..Default::default() };
    b.set("tray_pose", &pose, 0);
    b.tick(1_000_000).unwrap();
    let x = b.output::<LcsState>("lcs_state").expect("a state once a pose is fused").x;
    assert!((x.p_tray()[0] - 0.7).abs() < 1e-9, "the filter's tray, not the truth: {:?}", x.p_tray());

    let oracle = StateEstimationParams { tray_source: TraySource::GroundTruth, ..Default::default() };
    let mut b = OperatorBench::<StateEstimationOp>::new(
        "state",
        oracle.clone(),
        &["joint_state", "tray_pose", "truth"],
        root(),
    )
    .unwrap();
    b.set("joint_state", &joint_state(), 0);
    b.set("truth", &truth, 0);
    b.tick(0).unwrap();
    let x = b.output::<LcsState>("lcs_state").expect("the truth needs no pose").x;
    assert_eq!((x.p_tray(), x.v_tray()), (truth.p_tray, truth.v_tray));

    let err = OperatorBench::<StateEstimationOp>::new("state", oracle, &["joint_state", "tray_pose"], root())
        .err()
        .expect("the oracle without its input is refused");
    assert!(err.to_string().contains("`truth` input is not wired"), "{err}");
}
