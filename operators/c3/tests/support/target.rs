//! A tray target `x_des` for C3's tests (the live one is the task's, `palmflow-task`, built from
//! its target file): tray flat at `p_target`, the palm under its bottom face with x clamped to
//! `ee_x_max` (the authors' `end_effector_thickness`, `c3-dairlib-notes.md` 3.8), the tray's
//! orientation error as its desired angular velocity, every other velocity 0.

use nalgebra::{Quaternion, UnitQuaternion};
use palmflow_c3::PlantModel;
use palmflow_messages::{LCS_STATE_DIM, LcsParts};

/// `x_des` for the paper's EE and tray ([`PlantModel::default`]).
pub fn tray_target(p_target: &[f64; 3], x: &[f64], ee_x_max: f64) -> [f64; LCS_STATE_DIM] {
    tray_target_for(&PlantModel::default(), p_target, x, ee_x_max)
}

/// `x_des` with the palm under `model`'s tray.
pub fn tray_target_for(model: &PlantModel, p_target: &[f64; 3], x: &[f64], ee_x_max: f64) -> [f64; LCS_STATE_DIM] {
    let mut xd = [0.0; LCS_STATE_DIM];
    let off = model.ee.palm_offset + model.object.bottom_depth;
    xd.set_p_ee([p_target[0].min(ee_x_max), p_target[1], p_target[2] - off]);
    xd.set_q_tray_wxyz([1.0, 0.0, 0.0, 0.0]);
    xd.set_p_tray(*p_target);
    let q = &x[3..7];
    let q_tray = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    xd.set_w_tray(q_tray.inverse().scaled_axis().into());
    xd
}
