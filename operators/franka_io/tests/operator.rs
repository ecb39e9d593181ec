//! The `franka_io` operator's two phases, ticked by hand with the operator API alone: the robot's
//! joint state goes out to the stack in `tick`, and the torque the stack computed from it goes
//! through the limits to the robot in `tick_late`, in the same cycle.

use palmflow_api::OperatorBench;
use palmflow_franka_io::operator::{FrankaIoOp, FrankaIoParams};
use palmflow_messages::{FrankaStatus, JointState, JointTorque};

fn bench() -> OperatorBench<FrankaIoOp> {
    OperatorBench::new("franka", FrankaIoParams::default(), &["robot_state", "torque"], ".").unwrap()
}

fn robot(t_ns: u64, tau_measured: [f64; 7]) -> JointState {
    JointState { stamp_ns: t_ns, q: [0.1; 7], v: [0.0; 7], tau_measured, ..Default::default() }
}

#[test]
fn the_joint_state_goes_out_first_and_this_cycles_torque_goes_to_the_robot() {
    let mut b = bench();
    let hold = [1.0, -2.0, 0.5, 3.0, 0.1, 0.2, 0.3];
    b.set("robot_state", &robot(1_000_000, hold), 1_000_000);
    // The command of this cycle asks 0.4 N m more on joint 1 and 5 N m more on joint 4: the
    // rate limit (1 N m per cycle, from the torque the robot applies now) passes the first and
    // clamps the second.
    let mut tau = hold;
    tau[0] += 0.4;
    tau[3] += 5.0;
    b.set("torque", &JointTorque { stamp_ns: 1_000_000, tau, ..Default::default() }, 1_000_000);
    b.tick(1_000_000).unwrap();
    let js = b.output::<JointState>("joint_state").expect("the joint state out to the stack");
    assert_eq!((js.stamp_ns, js.q, js.tau_measured, js.seq), (1_000_000, [0.1; 7], hold, 1));
    let cmd = b.output::<JointTorque>("torque_cmd").expect("a command to the robot in the same cycle").clone();
    assert_eq!(cmd.stamp_ns, 1_000_000);
    assert_eq!(cmd.tau[0], hold[0] + 0.4);
    assert_eq!(cmd.tau[3], hold[3] + 1.0);
    let s = b.output::<FrankaStatus>("status").unwrap();
    assert_eq!((s.cycles, s.missed, s.rate_clamped), (1, 0, 1));

    // A cycle without a new command repeats the last applied torque and counts a miss; a NaN
    // command is rejected as a whole.
    b.set("robot_state", &robot(2_000_000, cmd.tau), 2_000_000);
    let last = cmd.tau;
    b.tick(2_000_000).unwrap();
    assert_eq!(b.output::<JointTorque>("torque_cmd").unwrap().tau, last);
    assert_eq!(b.output::<FrankaStatus>("status").unwrap().missed, 1);
    let mut nan = last;
    nan[2] = f64::NAN;
    b.set("robot_state", &robot(3_000_000, last), 3_000_000);
    b.set("torque", &JointTorque { stamp_ns: 3_000_000, tau: nan, ..Default::default() }, 3_000_000);
    b.tick(3_000_000).unwrap();
    assert_eq!(b.output::<JointTorque>("torque_cmd").unwrap().tau, last);
    assert_eq!(b.output::<FrankaStatus>("status").unwrap().rejected_nan, 1);
    assert_eq!(b.output::<JointState>("joint_state").unwrap().seq, 3);
}

#[test]
fn nothing_goes_to_the_robot_before_the_robot_has_reported() {
    let mut b = bench();
    b.set("torque", &JointTorque { tau: [1.0; 7], ..Default::default() }, 0);
    b.tick(0).unwrap();
    assert!(b.output::<JointState>("joint_state").is_none());
    assert!(b.output::<JointTorque>("torque_cmd").is_none(), "no command without a measured state");
}
