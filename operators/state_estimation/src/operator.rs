//! The `state_estimation` operator (control loop): joint state and tray poses in, LCS state out.

use crate::{EeKinematics, TrayEstimate, TrayFilter, TrayFilterParams, lcs_state};
use nalgebra::{UnitQuaternion, Vector3};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
use palmflow_messages::{JointState, LcsState, SimGroundTruth, TrayPose};
use palmflow_model::Model;
use serde::{Deserialize, Serialize};

/// Parameters of the `state_estimation` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StateEstimationParams {
    /// Robot URDF with the EE disk, relative to the graph file's folder. Default `models/panda_with_disk.urdf`.
    pub urdf: String,
    /// EE frame in that URDF. Default `ee_disk`.
    pub ee_frame: String,
    /// Tray filter settings.
    pub tray_filter: TrayFilterParams,
    /// Where the tray part of the state comes from: `filter` (default: the tray filter on the
    /// poses) or `ground_truth` (the simulator's true tray state on the `truth` input, with no
    /// delay: an oracle for experiments that ask what a perfect estimate would change).
    pub tray_source: TraySource,
}

/// Source of the tray's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraySource {
    Filter,
    GroundTruth,
}

impl Default for StateEstimationParams {
    fn default() -> Self {
        Self {
            urdf: "models/panda_with_disk.urdf".into(),
            ee_frame: "ee_disk".into(),
            tray_filter: TrayFilterParams::default(),
            tray_source: TraySource::Filter,
        }
    }
}

impl Params for StateEstimationParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = self.tray_filter.validate() {
            check.require(false, &format!("tray_filter.{}", e.field), "must be a positive finite number", e.value);
        }
    }
}

/// Ports: `joint_state` (JointState) and `tray_pose` (TrayPose, capture-time stamped) in;
/// `lcs_state` (LcsState) out, once the first tray pose has been fused.
pub struct StateEstimationOp {
    ee: EeKinematics,
    filter: TrayFilter,
    source: TraySource,
    joint_state: Input<JointState>,
    tray_pose: Input<TrayPose>,
    truth: Input<SimGroundTruth>,
    out: Output<LcsState>,
}

palmflow_api::ports! {
    /// The `StateEstimationOp` kind's ports.
    pub struct StateEstimationPorts {
        inputs {
            joint_state: JointState,
            tray_pose: TrayPose,
            truth: SimGroundTruth => optional,
        }
        outputs {
            lcs_state: LcsState,
        }
    }
}

impl Operator for StateEstimationOp {
    type Params = StateEstimationParams;
    type Ports = StateEstimationPorts;

    fn new(p: StateEstimationParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let setup_err = |message: String| OperatorError::Setup { operator: setup.operator_name().into(), message };
        let model = Model::from_urdf_file(&setup.resolve_path(&p.urdf)).map_err(|e| {
            setup_err(format!("params.urdf `{}`: {e} (relative paths are taken from the graph file's folder)", p.urdf))
        })?;
        let ee = EeKinematics::new(model, &p.ee_frame).map_err(|e| setup_err(format!("params.ee_frame: {e}")))?;
        let filter = TrayFilter::new(p.tray_filter).map_err(|e| setup_err(e.to_string()))?;
        if p.tray_source == TraySource::GroundTruth && !setup.is_wired(&ports.truth) {
            return Err(setup_err(
                "params.tray_source is ground_truth but the `truth` input is not wired; wire it to the simulator's ground_truth (e.g. `truth: sim/ground_truth`)".into(),
            ));
        }
        Ok(Self {
            ee,
            filter,
            source: p.tray_source,
            joint_state: ports.joint_state,
            tray_pose: ports.tray_pose,
            truth: ports.truth,
            out: ports.lcs_state,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let now_ns = io.now_ns();
        let Some(js) = io.read(&self.joint_state) else { return Ok(()) };
        let (q, v, stamp) = (js.q, js.v, js.stamp_ns);
        let ee = self.ee.compute(&q, &v).map_err(|e| io.error(e.to_string()))?;
        // The EE's motion first: a pose of this tick is fused with the EE where it was when the
        // pose was captured.
        self.filter.ee(io.secs(stamp), ee.p, ee.v);
        if let Some(pose) = io.read_fresh(&self.tray_pose)
            && pose.valid
        {
            // Rejections are counted inside the filter; the estimate keeps predicting.
            self.filter.measure(io.secs(pose.stamp_ns), pose.p.into(), pose.q_wxyz);
        }
        let tray = match self.source {
            TraySource::Filter => self.filter.estimate(io.secs(now_ns)),
            TraySource::GroundTruth => io.read(&self.truth).map(|g| {
                let q = g.q_tray_wxyz;
                TrayEstimate {
                    p: g.p_tray.into(),
                    q: UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])),
                    v: Vector3::from(g.v_tray),
                    w: Vector3::from(g.w_tray),
                    age_s: 0.0,
                }
            }),
        };
        let Some(tray) = tray else { return Ok(()) };
        let x = lcs_state(&ee.p, &ee.v, &tray);
        if !x.iter().all(|v| v.is_finite()) {
            return Ok(()); // never feed C3 a NaN; the last good state stays published
        }
        let out = io.write(&self.out);
        out.stamp_ns = stamp;
        out.x = x;
        out.tray_age_s = tray.age_s;
        Ok(())
    }
}
