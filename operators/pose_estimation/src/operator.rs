//! The `pose_estimation` operator: camera images (or motion-capture poses) in, tray poses (stamped
//! with the capture time) out.

use std::time::Duration;

use crate::{MocapPose, MonoImageView, PoseEstimator, PoseEstimatorParams};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
use palmflow_messages::{Image, TrayPose};
use serde::{Deserialize, Serialize};

/// Parameters of the `pose_estimation` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PoseOpParams {
    /// Modelled time of one detection, ms: in `clock: lockstep` the pose of an image (or mocap
    /// pose) that arrives at `t` is published at `t + latency_ms`, and an input arriving while
    /// it is busy waits (only the newest is kept). The camera's own capture-to-delivery delay is
    /// the simulator's (`sim.camera.latency_s`), in both clocks; in realtime the detection takes
    /// what it takes. Default 20 (detection + pose of a 640 x 480 frame on the README's 2-core
    /// VM: 13 ms median, 20 ms p99), within the camera's 33 ms frame period, so no frame waits.
    pub latency_ms: f64,
    /// Camera model, tag layout and gating (must match the camera that took the images).
    pub estimator: PoseEstimatorParams,
}

impl Default for PoseOpParams {
    fn default() -> Self {
        Self { latency_ms: 20.0, estimator: PoseEstimatorParams::default() }
    }
}

impl Params for PoseOpParams {
    fn validate(&self, check: &mut ParamCheck) {
        check.in_range("latency_ms", self.latency_ms, 0.0, 1000.0);
        if let Err(e) = self.estimator.validate() {
            check.require(false, "estimator", &e.to_string(), "(see message)");
        }
    }
}

/// Ports: `image` (Image, mono8) or `mocap` (TrayPose from a motion-capture system; wire one of
/// them) in; `tray_pose` (TrayPose) out. A frame with no usable tags, an invalid or non-finite
/// mocap pose, or a pose jump, publishes `valid: false` with the last accepted pose (never NaN).
pub struct PoseOp {
    estimator: PoseEstimator,
    image: Input<Image>,
    mocap: Input<TrayPose>,
    tray_pose: Output<TrayPose>,
}

palmflow_api::ports! {
    /// The `PoseOp` kind's ports.
    pub struct PosePorts {
        inputs {
            image: Image => optional,
            mocap: TrayPose => optional,
        }
        outputs {
            tray_pose: TrayPose,
        }
    }
}

impl Operator for PoseOp {
    type Params = PoseOpParams;
    type Ports = PosePorts;

    fn new(p: PoseOpParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let estimator = PoseEstimator::new(p.estimator)
            .map_err(|e| OperatorError::Setup { operator: setup.operator_name().into(), message: e.to_string() })?;
        setup.set_latency(Duration::from_secs_f64(p.latency_ms * 1e-3));
        let (image, mocap) = (ports.image, ports.mocap);
        if !setup.is_wired(&image) && !setup.is_wired(&mocap) {
            return Err(OperatorError::Setup {
                operator: setup.operator_name().into(),
                message: "no pose source: wire `image` (a camera) or `mocap` (motion-capture poses)".into(),
            });
        }
        Ok(Self { estimator, image, mocap, tray_pose: ports.tray_pose })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let est = if let Some(img) = io.read_fresh(&self.image) {
            let view = MonoImageView { width: img.width, height: img.height, data: &img.data };
            match self.estimator.estimate(&view, img.stamp_ns) {
                Ok(est) => est,
                // A malformed image (wrong size): reported as a missing frame, the run goes on.
                Err(_) => self.estimator.missing_frame(img.stamp_ns),
            }
        } else if let Some(m) = io.read_fresh(&self.mocap) {
            let pose = MocapPose { stamp_ns: m.stamp_ns, p: m.p, q_wxyz: m.q_wxyz };
            match m.valid.then(|| self.estimator.accept_mocap(&pose)) {
                Some(Ok(est)) => est,
                // The mocap system lost the tray, or sent garbage: a missing frame.
                _ => self.estimator.missing_frame(m.stamp_ns),
            }
        } else {
            return Ok(());
        };
        let out = io.write(&self.tray_pose);
        out.stamp_ns = est.stamp_ns;
        out.p = est.p;
        out.q_wxyz = est.q_wxyz;
        out.valid = est.status.is_accepted();
        Ok(())
    }
}
