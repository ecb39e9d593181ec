//! The `franka_io` operator (control loop, last): the Franka's limits on the torque command.
//!
//! Backend `sim`: takes the OSC torque and the measured joint state, enforces the limits exactly
//! as the robot does (torque 87/12 N m, rate 1 N m per 1 ms cycle, joint velocity), repeats the
//! last command when none arrived this cycle, rejects NaN, counts every event, and sends the
//! result to the simulator. (The `libfranka` backend, for the real robot, is not built yet.)

use crate::{FrankaLimits, Limiter, NJ};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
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

/// Ports: `joint_state` (JointState) and `torque` (JointTorque, optional) in; `torque_cmd`
/// (JointTorque, to the robot) and `status` (FrankaStatus: limit events) out.
pub struct FrankaIoOp {
    limits: FrankaLimits,
    limiter: Option<Limiter>,
    joint_state: Input<JointState>,
    torque: Input<JointTorque>,
    torque_cmd: Output<JointTorque>,
    status: Output<FrankaStatus>,
}

palmflow_api::ports! {
    /// The `FrankaIoOp` kind's ports.
    pub struct FrankaIoPorts {
        inputs {
            joint_state: JointState,
            torque: JointTorque => optional,
        }
        outputs {
            torque_cmd: JointTorque,
            status: FrankaStatus,
        }
    }
}

impl Operator for FrankaIoOp {
    type Params = FrankaIoParams;
    type Ports = FrankaIoPorts;

    fn new(p: FrankaIoParams, ports: Self::Ports, _setup: &mut Setup) -> Result<Self, OperatorError> {
        Ok(Self {
            limits: p.limits,
            limiter: None,
            joint_state: ports.joint_state,
            torque: ports.torque,
            torque_cmd: ports.torque_cmd,
            status: ports.status,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(js) = io.read(&self.joint_state) else { return Ok(()) };
        let (v, tau_measured, stamp) = (js.v, js.tau_measured, js.stamp_ns);
        // The rate limit starts from the torque the robot applies now (e.g. its gravity hold).
        let limiter = match &mut self.limiter {
            Some(l) => l,
            None => self.limiter.insert(Limiter::new(self.limits, &tau_measured).map_err(|e| io.error(e.to_string()))?),
        };
        let cmd: Option<[f64; NJ]> = io.read_fresh(&self.torque).map(|t| t.tau);
        let (tau, _) = limiter.apply(cmd.as_ref(), &v);
        let c = *limiter.counters();
        let out = io.write(&self.torque_cmd);
        out.stamp_ns = stamp;
        out.tau = tau;
        let s = io.write(&self.status);
        s.stamp_ns = stamp;
        s.cycles = c.cycles;
        s.missed = c.missed;
        s.rejected_nan = c.rejected_nan;
        s.velocity_braked = c.velocity_braked;
        s.torque_clamped = c.torque_clamped;
        s.rate_clamped = c.rate_clamped;
        Ok(())
    }
}
