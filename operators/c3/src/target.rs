//! The target state `x_des` of the tray task (`c3-dairlib-notes.md` 3.8).
//!
//! Tray target `[1, 0, 0, 0, p_target]` (flat); EE target `p_target - [0, 0, palm offset + tray
//! bottom depth]` (0.016 = 0.005 + 0.011 for the paper's EE and tray, the authors'
//! `end_effector_thickness`) with its x clamped to `ee_x_max`; tray angular-velocity target
//! = the axis-angle vector of `q_des q_tray^-1` (orientation error as desired angular velocity,
//! paper X-B); all other velocities 0.

use nalgebra::{Quaternion, UnitQuaternion};

use crate::dynamics::{I_P_EE, I_P_TRAY, I_Q_TRAY, I_W_TRAY, NX};
use crate::error::C3Error;
use crate::lcs::check_state;
use crate::plant::PlantModel;

/// [`tray_target_for`] with the paper's EE and tray ([`PlantModel::default`]).
pub fn tray_target(p_w_tray_target: &[f64; 3], x: &[f64], ee_x_max: f64) -> Result<[f64; NX], C3Error> {
    tray_target_for(&PlantModel::default(), p_w_tray_target, x, ee_x_max)
}

/// Builds `x_des` (19) for tray position target `p_w_tray_target` (m) from the current state `x`
/// (19); the EE target is the palm under the bottom face of `model`'s tray. `ee_x_max`: upper
/// clamp of the EE target's x (the workspace's `q_ee_max[0]`), m.
pub fn tray_target_for(
    model: &PlantModel,
    p_w_tray_target: &[f64; 3],
    x: &[f64],
    ee_x_max: f64,
) -> Result<[f64; NX], C3Error> {
    check_state(x)?;
    if p_w_tray_target.iter().any(|v| !v.is_finite()) || !ee_x_max.is_finite() {
        return Err(C3Error::NonFinite { what: "tray target" });
    }
    let mut xd = [0.0; NX];
    let off = model.ee.palm_offset + model.object.bottom_depth;
    xd[I_P_EE] = p_w_tray_target[0].min(ee_x_max);
    xd[I_P_EE + 1] = p_w_tray_target[1];
    xd[I_P_EE + 2] = p_w_tray_target[2] - off;
    xd[I_Q_TRAY] = 1.0;
    xd[I_P_TRAY..I_P_TRAY + 3].copy_from_slice(p_w_tray_target);
    let q = &x[I_Q_TRAY..I_Q_TRAY + 4];
    let q_tray = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let err = q_tray.inverse(); // q_des = identity
    let w = err.scaled_axis();
    xd[I_W_TRAY..I_W_TRAY + 3].copy_from_slice(w.as_slice());
    Ok(xd)
}
