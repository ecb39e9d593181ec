//! The `osc` operator (control loop): joint state and EE trajectory in, joint torques out.

use crate::{EeTrajectory, JointState, Osc, OscParams, OscStatus, ReferenceMode};
use palmflow_messages::{
    EeTrajectory as EeTrajectoryMsg, JointState as JointStateMsg, JointTorque, OscDiagnostics, SolveStatus,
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
    /// Robot URDF with the EE disk, relative to the working directory. Default `models/panda_with_disk.urdf`.
    pub urdf: String,
    /// Controller gains, weights and limits (defaults: the paper's authors' values).
    pub controller: OscParams,
}

impl Default for OscOpParams {
    fn default() -> Self {
        Self { urdf: "models/panda_with_disk.urdf".into(), controller: OscParams::default() }
    }
}

impl Params for OscOpParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = self.controller.validate() {
            check.require(false, "controller", &e.to_string(), "(see message)");
        }
    }
}

/// Ports: `joint_state` (JointState) and `ee_trajectory` (EeTrajectory, optional) in;
/// `torque` (JointTorque) and `diagnostics` (OscDiagnostics) out.
pub struct OscOp {
    osc: Osc,
    traj: EeTrajectory,
    joint_state: Input<JointStateMsg>,
    ee_trajectory: Input<EeTrajectoryMsg>,
    torque: Output<JointTorque>,
    diagnostics: Output<OscDiagnostics>,
    seq: u64,
}

/// Copies a trajectory message into the OSC's type without judging it (the OSC validates,
/// counts and rejects). A knot count beyond capacity stays visible to that validation.
fn copy_trajectory(msg: &EeTrajectoryMsg, tr: &mut EeTrajectory) {
    let n = (msg.n_knots as usize).min(crate::EE_TRAJECTORY_MAX_KNOTS);
    for i in 0..n {
        tr.t_s[i] = msg.t_ns[i] as f64 * 1e-9;
        tr.p[i] = msg.p[i];
        tr.v[i] = msg.v[i];
        tr.f[i] = msg.f[i];
    }
    tr.n = msg.n_knots as usize;
}

impl Operator for OscOp {
    type Params = OscOpParams;
    const INPUTS: &'static [PortDecl] =
        &[input::<JointStateMsg>("joint_state"), input::<EeTrajectoryMsg>("ee_trajectory").optional()];
    const OUTPUTS: &'static [PortDecl] = &[output::<JointTorque>("torque"), output::<OscDiagnostics>("diagnostics")];

    fn new(p: OscOpParams, setup: &mut Setup) -> Result<Self, OperatorError> {
        let err = |message: String| OperatorError::Setup { operator: setup.operator_name().into(), message };
        let model = Model::from_urdf_file(p.urdf.as_ref())
            .map_err(|e| err(format!("params.urdf `{}`: {e} (paths are relative to the working directory)", p.urdf)))?;
        let osc = Osc::new(model, p.controller).map_err(|e| err(e.to_string()))?;
        Ok(Self {
            osc,
            traj: EeTrajectory::default(),
            joint_state: setup.input("joint_state")?,
            ee_trajectory: setup.input("ee_trajectory")?,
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
                copy_trajectory(msg, &mut self.traj);
                true
            }
            None => false,
        };
        let t_s = io.now_ns() as f64 * 1e-9;
        let out = *self.osc.tick(&state, t_s, fresh.then_some(&self.traj));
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
            OscStatus::BadState => SolveStatus::Infeasible,
        };
        dm.iterations = d.qp_iterations;
        dm.p_error = d.position_error_m;
        dm.f_ff = d.lambda_des;
        dm.tau = out.tau;
        dm.hold = d.mode == ReferenceMode::Hold;
        Ok(())
    }
}
