//! The `osc` operator (control loop): joint state and EE trajectory in, joint torques out.

use crate::{EeTrajectory, JointState, Osc, OscParams, OscStatus, ReferenceMode};
use palmflow_messages::{
    EeTrajectory as EeTrajectoryMsg, JointState as JointStateMsg, JointTorque, OscDiagnostics, SolveStatus, TaskStatus,
};
use palmflow_model::Model;
use palmflow_runtime::{
    Input, Io, Operator, OperatorError, Output, ParamCheck, Params, PortDecl, Setup, input, output,
};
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
        Self { urdf: "models/panda_with_disk.urdf".into(), controller: OscParams::default(), schedule: Vec::new() }
    }
}

impl Params for OscOpParams {
    fn validate(&self, check: &mut ParamCheck) {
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

/// Ports: `joint_state` (JointState) and `ee_trajectory` (EeTrajectory, optional) in;
/// `torque` (JointTorque) and `diagnostics` (OscDiagnostics) out.
pub struct OscOp {
    /// The base controller, then the schedule's; `active` indexes them.
    oscs: Vec<Osc>,
    after_targets: Vec<u32>,
    active: usize,
    traj: EeTrajectory,
    joint_state: Input<JointStateMsg>,
    ee_trajectory: Input<EeTrajectoryMsg>,
    task: Input<TaskStatus>,
    torque: Output<JointTorque>,
    diagnostics: Output<OscDiagnostics>,
    seq: u64,
}

/// Copies a trajectory message into the OSC's type without judging it (the OSC validates,
/// counts and rejects). A knot count beyond capacity stays visible to that validation.
/// Knot times become seconds since the run's start ([`Io::secs`]).
fn copy_trajectory(msg: &EeTrajectoryMsg, io: &Io, tr: &mut EeTrajectory) {
    let n = (msg.n_knots as usize).min(crate::EE_TRAJECTORY_MAX_KNOTS);
    for i in 0..n {
        tr.t_s[i] = io.secs(msg.t_ns[i]);
        tr.p[i] = msg.p[i];
        tr.v[i] = msg.v[i];
        tr.f[i] = msg.f[i];
    }
    tr.n = msg.n_knots as usize;
}

impl Operator for OscOp {
    type Params = OscOpParams;
    const INPUTS: &'static [PortDecl] = &[
        input::<JointStateMsg>("joint_state"),
        input::<EeTrajectoryMsg>("ee_trajectory").optional(),
        input::<TaskStatus>("task").optional().delayed(),
    ];
    const OUTPUTS: &'static [PortDecl] = &[output::<JointTorque>("torque"), output::<OscDiagnostics>("diagnostics")];

    fn new(p: OscOpParams, setup: &mut Setup) -> Result<Self, OperatorError> {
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
        let task = setup.input("task")?;
        if !p.schedule.is_empty() && !setup.is_wired(&task) {
            return Err(err("params.schedule needs the `task` input (wire it to the task's status)".into()));
        }
        Ok(Self {
            oscs,
            after_targets: p.schedule.iter().map(|s| s.after_target).collect(),
            active: 0,
            traj: EeTrajectory::default(),
            joint_state: setup.input("joint_state")?,
            ee_trajectory: setup.input("ee_trajectory")?,
            task,
            torque: setup.output("torque")?,
            diagnostics: setup.output("diagnostics")?,
            seq: 0,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let Some(js) = io.read(&self.joint_state) else { return Ok(()) };
        let (state, stamp) = (JointState { q: js.q, v: js.v }, js.stamp_ns);
        let fresh = match io.read_fresh(&self.ee_trajectory) {
            Some(msg) => {
                copy_trajectory(msg, io, &mut self.traj);
                true
            }
            None => false,
        };
        let reached = io.read(&self.task).map_or(0, |s| s.reached_ns.iter().filter(|r| r.is_some()).count() as u32);
        let want = scheduled(&self.after_targets, reached);
        // a controller taking over gets the current trajectory
        let switched = want != self.active;
        self.active = want;
        let t_s = io.secs(io.now_ns());
        let out = *self.oscs[self.active].tick(&state, t_s, (fresh || switched).then_some(&self.traj));
        self.seq += 1;
        let tq = io.write(&self.torque);
        tq.stamp_ns = stamp;
        tq.seq = self.seq;
        tq.tau = out.tau;
        let d = &out.diagnostics;
        let dm = io.write(&self.diagnostics);
        dm.stamp_ns = stamp;
        dm.seq = self.seq;
        dm.status = match out.status {
            OscStatus::Solved => SolveStatus::Solved,
            OscStatus::QpFailed => SolveStatus::NumericalError,
            OscStatus::BadState => SolveStatus::BadInput,
        };
        dm.iterations = d.qp_iterations;
        dm.p_error = d.position_error_m;
        dm.f_ff = d.lambda_des;
        dm.tau = out.tau;
        dm.hold = d.mode == ReferenceMode::Hold;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::scheduled;

    #[test]
    fn the_schedule_picks_the_controller_of_the_targets_reached() {
        assert_eq!(scheduled(&[], 3), 0);
        assert_eq!(scheduled(&[1], 0), 0);
        assert_eq!(scheduled(&[1], 1), 1);
        assert_eq!(scheduled(&[1, 3], 2), 1);
        assert_eq!(scheduled(&[1, 3], 3), 2);
    }
}
