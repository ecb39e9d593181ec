//! State estimation for C3: the 19-dim LCS state at 1 kHz.
//!
//! `x` in the layout of [`palmflow_messages::lcs`] (paper appendix X-A, world frame). The EE part
//! comes from forward kinematics of the measured joint state ([`EeKinematics`]: the `ee_disk`
//! origin and its linear velocity). The tray part comes from [`TrayFilter`], which fuses delayed
//! 30 Hz tray pose measurements with the EE's 1 kHz pose and twist: an interacting multiple model
//! filter whose modes are "at rest", "stuck to the palm" (the tray moves with the EE; the filter
//! estimates the tray-in-EE offset) and "free" (sliding or flying, velocity decaying with
//! friction), so the tray's velocity comes from the encoders while it rides the palm and is never
//! extrapolated at its last value when it stops. Each measurement is fused at its capture time
//! against the EE at that time ([`EeHistory`]); the present is predicted from there every tick.
//! (The paper's authors fed C3 a tray velocity of zero; this estimates it.)

mod contact;
mod ee;
mod ee_history;
#[cfg(feature = "operator")]
pub mod operator;
mod tray_filter;

pub use contact::ContactGeometry;
pub use ee::{EeKinematics, EeState};
pub use ee_history::{EeHistory, EePush, EeSample};
pub use tray_filter::{FilterParamError, MeasurementStatus, Mode, N_MODES, TrayEstimate, TrayFilter, TrayFilterParams};

use palmflow_messages::{LcsParts, lcs};

/// Writes the LCS state from the EE state and a tray estimate.
pub fn lcs_state(ee: &EeState, tray: &TrayEstimate) -> [f64; lcs::NX] {
    let mut x = [0.0; lcs::NX];
    x.set_p_ee(ee.p.into());
    x.set_q_tray_wxyz([tray.q.w, tray.q.i, tray.q.j, tray.q.k]);
    x.set_p_tray(tray.p.into());
    x.set_v_ee(ee.v.into());
    x.set_w_tray(tray.w.into());
    x.set_v_tray(tray.v.into());
    x
}
