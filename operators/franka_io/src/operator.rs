//! The `franka_io` operator: the robot boundary of the control loop, in two phases per cycle
//! (ros2_control's read / update / write).
//!
//! 1. `tick` (first in the loop): the robot's measured joint state (`robot_state`) goes out on
//!    `joint_state`, which the rest of the stack (state estimation, OSC) reads. Nothing else in
//!    a graph talks to the robot.
//! 2. `tick_late` (after the rest of the loop): the OSC torque of this cycle (`torque`, a late
//!    input) goes through the Franka's limits exactly as the robot applies them (torque 87/12
//!    N m, rate 1 N m per 1 ms cycle, joint velocity); a cycle without a command repeats the last
//!    one, a NaN command is rejected; every event is counted; the result goes to the robot on
//!    `torque_cmd`, in the same cycle.
//!
//! Backend `sim`: the robot is the `sim` operator (`robot_state: sim/joint_state`, and the sim's
//! `torque` input reads `franka/torque_cmd`); the torque is the full joint torque, gravity
//! included. A `libfranka` backend would talk to the robot itself and subtract the robot's
//! gravity model before sending (the Franka adds gravity); it is not built yet.

use crate::{FrankaLimits, Limiter, NJ};
use palmflow_api::{Io, Operator, OperatorError, ParamCheck, Params, Setup};
use palmflow_messages::{FrankaStatus, JointState, JointTorque};
use serde::{Deserialize, Serialize};

/// Which robot the operator talks to (the `libfranka` backend for the real robot is not built
/// yet: a graph naming it is rejected at load with the list of backends).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Backend {
    /// The `sim` operator of the same graph.
    Sim,
}

/// Parameters of the `franka_io` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrankaIoParams {
    /// Default `sim`.
    pub backend: Backend,
    /// Franka limits (defaults: the published Panda limits).
    pub limits: FrankaLimits,
}

impl Default for FrankaIoParams {
    fn default() -> Self {
        Self { backend: Backend::Sim, limits: FrankaLimits::default() }
    }
}

impl Params for FrankaIoParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = self.limits.validate() {
            check.require(false, "limits", &e.to_string(), "(see message)");
        }
    }
}

/// Ports: `robot_state` (JointState, from the backend) and `torque` (JointTorque, optional,
/// late) in; `joint_state` (JointState, to the stack), `torque_cmd` (JointTorque, to the robot)
/// and `status` (FrankaStatus: limit events) out.
pub struct FrankaIoOp {
    limits: FrankaLimits,
    limiter: Option<Limiter>,
    /// Joint velocity and stamp of this cycle's measurement (read by the late phase).
    v: [f64; NJ],
    stamp_ns: u64,
    measured: bool,
    ports: FrankaIoPorts,
}

palmflow_api::ports! {
    /// The `FrankaIoOp` kind's ports.
    pub struct FrankaIoPorts {
        inputs {
            robot_state: JointState,
            torque: JointTorque => optional late,
        }
        outputs {
            joint_state: JointState,
            torque_cmd: JointTorque,
            status: FrankaStatus,
        }
    }
}

impl Operator for FrankaIoOp {
    type Params = FrankaIoParams;
    type Ports = FrankaIoPorts;

    fn new(p: FrankaIoParams, ports: Self::Ports, _setup: &mut Setup) -> Result<Self, OperatorError> {
        Ok(Self { limits: p.limits, limiter: None, v: [0.0; NJ], stamp_ns: 0, measured: false, ports })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        self.measured = false;
        let Some(js) = io.read(&self.ports.robot_state).map(|js| js.value.clone()) else { return Ok(()) };
        (self.v, self.stamp_ns) = (js.v, js.stamp_ns);
        // The rate limit starts from the torque the robot applies now (e.g. its gravity hold).
        if self.limiter.is_none() {
            self.limiter = Some(Limiter::new(self.limits, &js.tau_measured).map_err(|e| io.error(e.to_string()))?);
        }
        io.write(&self.ports.joint_state).clone_from(&js);
        self.measured = true;
        Ok(())
    }

    fn tick_late(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(limiter) = self.limiter.as_mut().filter(|_| self.measured) else { return Ok(()) };
        let cmd: Option<[f64; NJ]> = io.read_fresh(&self.ports.torque).map(|t| t.tau);
        let (tau, _) = limiter.apply(cmd.as_ref(), &self.v);
        let c = *limiter.counters();
        let out = io.write(&self.ports.torque_cmd);
        out.stamp_ns = self.stamp_ns;
        out.tau = tau;
        let s = io.write(&self.ports.status);
        s.stamp_ns = self.stamp_ns;
        s.cycles = c.cycles;
        s.missed = c.missed;
        s.rejected_nan = c.rejected_nan;
        s.velocity_braked = c.velocity_braked;
        s.torque_clamped = c.torque_clamped;
        s.rate_clamped = c.rate_clamped;
        Ok(())
    }
}
