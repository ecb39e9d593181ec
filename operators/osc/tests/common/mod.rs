//! Shared fixtures of the closed-loop tests: the shipped models, the paper's initial arm
//! configuration, and a model-only plant (forward dynamics by the model crate's ABA,
//! semi-implicit Euler) for tests that do not need contact.
#![allow(dead_code, clippy::needless_range_loop)]

use std::path::PathBuf;

use nalgebra::{Matrix6xX, Vector3};
use palmflow_model::{Data, FrameId, Model, ReferenceFrame, aba, forward_kinematics};
use palmflow_osc::{EeReference, JointState, NV};
use palmflow_trajectory::EeTrajectory;

/// Franka initial configuration of the paper's authors (dairlib `q_init_franka`).
pub const Q_INIT: [f64; NV] = [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81];
/// Control period, s.
pub const DT_S: f64 = 1e-3;

pub fn model_path(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models").join(file)
}

pub fn panda_with_disk() -> Model {
    Model::from_urdf_file(&model_path("panda_with_disk.urdf")).expect("shipped model loads")
}

/// Mass of the shipped tray, kg.
pub fn tray_mass_kg() -> f64 {
    let tray = Model::from_urdf_file(&model_path("tray.urdf")).expect("tray loads");
    tray.link_inertial("tray").unwrap().expect("tray has an inertial").mass
}

/// The arm integrated with ABA at 1 kHz (semi-implicit Euler: v first, then q with the new v).
pub struct AbaPlant {
    pub model: Model,
    data: Data,
    ee: FrameId,
    j: Matrix6xX<f64>,
    pub state: JointState,
}

impl AbaPlant {
    pub fn new(q: [f64; NV]) -> Self {
        let model = panda_with_disk();
        let data = Data::new(&model);
        let ee = model.frame("ee_disk").unwrap();
        Self { model, data, ee, j: Matrix6xX::zeros(NV), state: JointState { q, v: [0.0; NV] } }
    }

    /// EE position (ee_disk origin), m.
    pub fn p_w_ee(&mut self) -> Vector3<f64> {
        let s = self.state;
        forward_kinematics(&self.model, &mut self.data, &s.q, &s.v).unwrap().frame_position(self.ee)
    }

    /// EE linear velocity (world), m/s.
    pub fn v_w_ee(&mut self) -> Vector3<f64> {
        let s = self.state;
        let kin = forward_kinematics(&self.model, &mut self.data, &s.q, &s.v).unwrap();
        kin.frame_velocity(self.ee, ReferenceFrame::LocalWorldAligned).fixed_rows::<3>(0).into_owned()
    }

    /// EE rotation angle away from flat, rad.
    pub fn tilt_rad(&mut self) -> f64 {
        let s = self.state;
        let kin = forward_kinematics(&self.model, &mut self.data, &s.q, &s.v).unwrap();
        kin.frame_pose(self.ee).rotation.angle()
    }

    /// One step of `dt_s` with joint torques `tau` and an external force `f_w` (world, N) on
    /// the EE origin.
    pub fn step(&mut self, tau: &[f64; NV], f_w: Vector3<f64>, dt_s: f64) {
        let s = self.state;
        let mut kin = forward_kinematics(&self.model, &mut self.data, &s.q, &s.v).unwrap();
        kin.point_jacobian(self.ee, &Vector3::zeros(), ReferenceFrame::LocalWorldAligned, &mut self.j);
        let mut tau_total = [0.0; NV];
        for i in 0..NV {
            tau_total[i] = tau[i] + (0..3).map(|r| self.j[(r, i)] * f_w[r]).sum::<f64>();
        }
        let qdd = aba(&self.model, &mut self.data, &s.q, &s.v, &tau_total).unwrap();
        for i in 0..NV {
            self.state.v[i] += dt_s * qdd[i];
            self.state.q[i] += dt_s * self.state.v[i];
        }
    }
}

/// The reference of `tr` at `t`, sampled as the trajectory operator samples its curve each tick.
pub fn at(tr: &EeTrajectory, t: f64) -> EeReference {
    let s = tr.evaluate(t);
    EeReference { p: s.p.into(), v: s.v.into(), a: s.a.into(), f: s.f.into(), hold: false }
}
