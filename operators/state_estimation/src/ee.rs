//! EE position and velocity from the joint state by forward kinematics.

use palmflow_model::{Data, FrameId, Model, ModelError, ReferenceFrame, forward_kinematics};

/// Forward kinematics of the EE frame (the `ee_disk` origin of `models/panda_with_disk.urdf`).
#[derive(Debug)]
pub struct EeKinematics {
    model: Model,
    data: Data,
    frame: FrameId,
}

/// EE position (m) and linear velocity (m/s), world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeState {
    pub p: [f64; 3],
    pub v: [f64; 3],
}

impl EeKinematics {
    /// `frame` names the EE frame in `model` (error lists the frames that exist).
    pub fn new(model: Model, frame: &str) -> Result<Self, ModelError> {
        let frame = model.frame(frame)?;
        let data = Data::new(&model);
        Ok(Self { model, data, frame })
    }

    pub fn model(&self) -> &Model {
        &self.model
    }

    /// EE state at joint positions `q` (nq) and velocities `v` (nv). No allocation.
    pub fn compute(&mut self, q: &[f64], v: &[f64]) -> Result<EeState, ModelError> {
        let kin = forward_kinematics(&self.model, &mut self.data, q, v)?;
        let p = kin.frame_position(self.frame);
        let vel = kin.frame_velocity(self.frame, ReferenceFrame::LocalWorldAligned);
        Ok(EeState { p: [p.x, p.y, p.z], v: [vel[0], vel[1], vel[2]] })
    }
}
