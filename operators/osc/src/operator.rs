//! The `osc` operator (control loop): joint state and the EE setpoint in, joint torques out.

use crate::{EeReference, JointState, Osc, OscParams, OscStatus, ReferenceMode};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
use palmflow_messages::{
    EeSetpoint, JointState as JointStateMsg, JointTorque, OscDiagnostics, SolveStatus, TaskStatus,
};
use palmflow_model::Model;
use serde::{Deserialize, Serialize};

/// Parameters of the `osc` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OscOpParams {
    /// Robot URDF with the EE disk, relative to the graph file's folder. Default `models/panda_with_disk.urdf`.
    pub urdf: String,
    /// Controller gains, weights and limits (defaults: the paper's authors' values).
    pub controller: OscParams,
    /// Gain schedule on task progress (needs the `task` input): from the tick the task reports
    /// target `after_target` (1-based) reached, `controller` replaces the one before. In order.
    pub schedule: Vec<ScheduledController>,
    /// A setpoint older than this is not tracked: the OSC damps the EE until a fresh one comes
    /// (a watchdog on the trajectory, whose setpoints come every tick), ms. Default 5.
    pub setpoint_timeout_ms: f64,
}

/// One step of the gain schedule of [`OscOpParams::schedule`].
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScheduledController {
    /// Switch once this many targets are reached (1: the first).
    pub after_target: u32,
    /// The controller from then on.
    pub controller: OscParams,
}

impl Default for OscOpParams {
    fn default() -> Self {
        Self {
            urdf: "models/panda_with_disk.urdf".into(),
            controller: OscParams::default(),
            schedule: Vec::new(),
            setpoint_timeout_ms: 5.0,
        }
    }
}

impl Params for OscOpParams {
    fn validate(&self, check: &mut ParamCheck) {
        check.positive("setpoint_timeout_ms", self.setpoint_timeout_ms);
        if let Err(e) = self.controller.validate() {
            check.require(false, "controller", &e.to_string(), "(see message)");
        }
        let mut last = 0;
        for (i, step) in self.schedule.iter().enumerate() {
            if let Err(e) = step.controller.validate() {
                check.require(false, &format!("schedule[{i}].controller"), &e.to_string(), "(see message)");
            }
            check.require(
                step.after_target > last,
                &format!("schedule[{i}].after_target"),
                "must be >= 1 and increase along the schedule",
                step.after_target,
            );
            last = step.after_target;
        }
    }
}

/// Index into `[controller, schedule...]` of the controller for `reached` targets reached.
fn scheduled(schedule: &[u32], reached: u32) -> usize {
    schedule.iter().take_while(|&&after| after <= reached).count()
}

/// Ports: `joint_state` (JointState), `setpoint` (EeSetpoint, optional) and `task` (TaskStatus,
/// optional, for the gain schedule) in; `torque` (JointTorque) and `diagnostics`
/// (OscDiagnostics) out.
pub struct OscOp {
    /// The base controller, then the schedule's; `active` indexes them.
    oscs: Vec<Osc>,
    after_targets: Vec<u32>,
    active: usize,
    /// The last torque sent: every controller of the schedule continues from it.
    last_tau: Option<[f64; crate::NV]>,
    timeout_ns: u64,
    joint_state: Input<JointStateMsg>,
    setpoint: Input<EeSetpoint>,
    task: Input<TaskStatus>,
    torque: Output<JointTorque>,
    diagnostics: Output<OscDiagnostics>,
}

/// The OSC's reference of a setpoint message (its one converter; the OSC judges the values),
/// if the setpoint is at most `timeout_ns` older than `now_ns`; a stale one is not tracked.
fn fresh_reference(msg: &EeSetpoint, now_ns: u64, timeout_ns: u64) -> Option<EeReference> {
    (now_ns.saturating_sub(msg.stamp_ns) <= timeout_ns).then_some(EeReference {
        p: msg.p,
        v: msg.v,
        a: msg.a,
        f: msg.f,
        hold: msg.hold,
    })
}

palmflow_api::ports! {
    /// The `OscOp` kind's ports.
    pub struct OscPorts {
        inputs {
            joint_state: JointStateMsg,
            setpoint: EeSetpoint => optional,
            task: TaskStatus => optional delayed,
        }
        outputs {
            torque: JointTorque,
            diagnostics: OscDiagnostics,
        }
    }
}

impl Operator for OscOp {
    type Params = OscOpParams;
    type Ports = OscPorts;

    fn new(p: OscOpParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let name = setup.operator_name().to_string();
        let err = |message: String| OperatorError::Setup { operator: name.clone(), message };
        let model = Model::from_urdf_file(&setup.resolve_path(&p.urdf)).map_err(|e| {
            err(format!("params.urdf `{}`: {e} (relative paths are taken from the graph file's folder)", p.urdf))
        })?;
        let mut oscs = vec![Osc::new(model.clone(), p.controller).map_err(|e| err(e.to_string()))?];
        for (i, step) in p.schedule.iter().enumerate() {
            oscs.push(
                Osc::new(model.clone(), step.controller.clone())
                    .map_err(|e| err(format!("params.schedule[{i}]: {e}")))?,
            );
        }
        let task = ports.task;
        if !p.schedule.is_empty() && !setup.is_wired(&task) {
            return Err(err("params.schedule needs the `task` input (wire it to the task's status)".into()));
        }
        Ok(Self {
            oscs,
            after_targets: p.schedule.iter().map(|s| s.after_target).collect(),
            active: 0,
            last_tau: None,
            timeout_ns: (p.setpoint_timeout_ms * 1e6) as u64,
            joint_state: ports.joint_state,
            setpoint: ports.setpoint,
            task,
            torque: ports.torque,
            diagnostics: ports.diagnostics,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(js) = io.read(&self.joint_state) else { return Ok(()) };
        let (state, stamp) = (JointState { q: js.q, v: js.v }, js.stamp_ns);
        let now_ns = io.now_ns();
        let r = io.read(&self.setpoint).and_then(|s| fresh_reference(s.value, now_ns, self.timeout_ns));
        let reached = io.read(&self.task).map_or(0, |s| s.reached_ns.iter().filter(|r| r.is_some()).count() as u32);
        self.active = scheduled(&self.after_targets, reached);
        let osc = &mut self.oscs[self.active];
        if let Some(tau) = self.last_tau {
            osc.continue_from(tau);
        }
        let out = *osc.tick(&state, r.as_ref());
        self.last_tau = Some(out.tau);
        let tq = io.write(&self.torque);
        tq.stamp_ns = stamp;
        tq.tau = out.tau;
        let d = &out.diagnostics;
        let dm = io.write(&self.diagnostics);
        dm.stamp_ns = stamp;
        dm.status = match out.status {
            OscStatus::Solved => SolveStatus::Solved,
            OscStatus::QpFailed => SolveStatus::NumericalError,
            OscStatus::BadState => SolveStatus::BadInput,
        };
        dm.iterations = d.qp_iterations;
        dm.p_error = d.position_error_m;
        dm.f_ff = d.lambda_des;
        dm.tau = out.tau;
        dm.hold = d.mode != ReferenceMode::Track;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::{EeSetpoint, fresh_reference, scheduled};

    /// A setpoint up to the timeout old is tracked with its values; an older one is not.
    #[test]
    fn a_stale_setpoint_is_not_tracked() {
        let sp = EeSetpoint {
            stamp_ns: 1_000_000,
            p: [0.5, 0.0, 0.45],
            f: [0.0, 0.0, 9.81],
            hold: true,
            ..Default::default()
        };
        let r = fresh_reference(&sp, 1_000_000, 5_000_000).expect("same tick");
        assert_eq!((r.p, r.f, r.hold), (sp.p, sp.f, true));
        assert!(fresh_reference(&sp, 6_000_000, 5_000_000).is_some(), "exactly the timeout old");
        assert!(fresh_reference(&sp, 6_000_001, 5_000_000).is_none(), "older than the timeout");
    }

    #[test]
    fn the_schedule_picks_the_controller_of_the_targets_reached() {
        assert_eq!(scheduled(&[], 3), 0);
        assert_eq!(scheduled(&[1], 0), 0);
        assert_eq!(scheduled(&[1], 1), 1);
        assert_eq!(scheduled(&[1, 3], 2), 1);
        assert_eq!(scheduled(&[1, 3], 3), 2);
    }
}
