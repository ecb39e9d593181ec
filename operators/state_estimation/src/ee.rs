//! EE pose and twist from the joint state by forward kinematics.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use palmflow_model::{Data, FrameId, Model, ModelError, ReferenceFrame, forward_kinematics};

/// Forward kinematics of the EE frame (the `ee_disk` origin of `models/panda_with_disk.urdf`).
#[derive(Debug)]
pub struct EeKinematics {
    model: Model,
    data: Data,
    frame: FrameId,
}

/// EE pose and twist, world frame (the twist in `LocalWorldAligned`: velocity of the EE origin
/// and angular velocity, both in world axes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EeState {
    /// `p_w_ee`: EE origin (centre of the disk), m.
    pub p: Vector3<f64>,
    /// `R_w_ee`: EE orientation (columns are the EE axes in world; z is the palm normal).
    pub r: UnitQuaternion<f64>,
    /// Linear velocity of the EE origin, m/s.
    pub v: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub w: Vector3<f64>,
}

impl EeState {
    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        let q = &self.r.coords;
        self.p.iter().chain(self.v.iter()).chain(self.w.iter()).chain(q.iter()).all(|x| x.is_finite())
    }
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
        let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(kin.frame_rotation(self.frame)));
        let twist = kin.frame_velocity(self.frame, ReferenceFrame::LocalWorldAligned);
        Ok(EeState {
            p,
            r,
            v: Vector3::new(twist[0], twist[1], twist[2]),
            w: Vector3::new(twist[3], twist[4], twist[5]),
        })
    }
}
