//! State estimation for C3: the 19-dim LCS state at 1 kHz.
//!
//! `x = [p_ee(3), q_tray(4: w x y z), p_tray(3), v_ee(3), w_tray(3), v_tray(3)]` (paper appendix
//! X-A, world frame). The EE part comes from forward kinematics of the measured joint state (the
//! `ee_disk` origin and its linear velocity); the tray part from [`TrayFilter`], which turns
//! delayed 10 Hz pose measurements into a pose and a velocity at the present. (The paper's authors
//! fed C3 a tray velocity of zero; this estimates it.)

mod ee;
#[cfg(feature = "operator")]
pub mod operator;
mod tray_filter;

pub use ee::{EeKinematics, EeState};
pub use tray_filter::{FilterParamError, MeasurementStatus, TrayEstimate, TrayFilter, TrayFilterParams};

/// Index ranges of the LCS state.
pub mod layout {
    use std::ops::Range;
    pub const P_EE: Range<usize> = 0..3;
    pub const Q_TRAY: Range<usize> = 3..7;
    pub const P_TRAY: Range<usize> = 7..10;
    pub const V_EE: Range<usize> = 10..13;
    pub const W_TRAY: Range<usize> = 13..16;
    pub const V_TRAY: Range<usize> = 16..19;
    pub const NX: usize = 19;
}

/// Writes the LCS state from the EE position/velocity and a tray estimate.
pub fn lcs_state(p_ee: &[f64; 3], v_ee: &[f64; 3], tray: &TrayEstimate) -> [f64; layout::NX] {
    let mut x = [0.0; layout::NX];
    x[layout::P_EE].copy_from_slice(p_ee);
    x[layout::Q_TRAY].copy_from_slice(&[tray.q.w, tray.q.i, tray.q.j, tray.q.k]);
    x[layout::P_TRAY].copy_from_slice(tray.p.as_slice());
    x[layout::V_EE].copy_from_slice(v_ee);
    x[layout::W_TRAY].copy_from_slice(tray.w.as_slice());
    x[layout::V_TRAY].copy_from_slice(tray.v.as_slice());
    x
}
