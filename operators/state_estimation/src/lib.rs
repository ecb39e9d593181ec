//! State estimation for C3: the 19-dim LCS state at 1 kHz.
//!
//! `x` in the layout of [`palmflow_messages::lcs`] (paper appendix X-A, world frame). The EE part comes from forward kinematics of the measured joint state (the
//! `ee_disk` origin and its linear velocity); the tray part from [`TrayFilter`], which turns
//! delayed 30 Hz pose measurements and the EE's 1 kHz motion into a pose and a velocity at the
//! present, knowing that the tray slides, rests, or sticks to the palm. (The paper's authors fed
//! C3 a tray velocity of zero; this estimates it.)

mod ee;
mod motion_models;
#[cfg(feature = "operator")]
pub mod operator;
mod tray_filter;

pub use ee::{EeKinematics, EeState};
pub use tray_filter::{FilterParamError, MeasurementStatus, TrayEstimate, TrayFilter, TrayFilterParams, TrayModel};

use palmflow_messages::{LcsParts, lcs};

/// Writes the LCS state from the EE position/velocity and a tray estimate.
pub fn lcs_state(p_ee: &[f64; 3], v_ee: &[f64; 3], tray: &TrayEstimate) -> [f64; lcs::NX] {
    let mut x = [0.0; lcs::NX];
    x.set_p_ee(*p_ee);
    x.set_q_tray_wxyz([tray.q.w, tray.q.i, tray.q.j, tray.q.k]);
    x.set_p_tray(tray.p.into());
    x.set_v_ee(*v_ee);
    x.set_w_tray(tray.w.into());
    x.set_v_tray(tray.v.into());
    x
}
