//! End-effector trajectories for the OSC, built from C3 plans.
//!
//! A C3 plan gives, at knot times `t_i = t_state + tau_bar + i * dt` (`tau_bar` the filtered solve
//! time, `i = 0..N-1`), the planned EE position `p_i` (x[0..3]), velocity `v_i` (x[10..13]) and the
//! force `u_i` the arm applies to the EE. This crate turns that into an [`EeTrajectory`]: a
//! piecewise **cubic Hermite** curve through `(t_i, p_i, v_i)` — so the OSC gets a position, a
//! velocity and an acceleration consistent with the plan — and a first-order hold of the force
//! the EE exerts on the environment, `f_i = u_i + m_ee g` ([`TrajectoryParams::ee_weight_n`]: C3's
//! `u` includes holding the EE itself, which the OSC's model already does).
//!
//! [`TrajectoryGenerator`] does the bookkeeping a real robot needs:
//! - knot times are shifted by the filtered solve time (paper section V-C);
//! - a new plan starts from the commanded position and velocity of the old one at the switch
//!   time, so the position command never jumps; the force at the switch is the new plan's (its
//!   first input is what C3 wants applied now);
//! - plans are checked at the door (shape, finite, age both ways, newer than the current one,
//!   force and EE-position bounds) and rejections counted by reason;
//! - when the newest plan is older than `max_plan_age_s` it holds the last commanded position with
//!   zero velocity and zero force feed-forward, and resumes when plans return.
//!
//! Everything is fixed-size: no allocation per tick or per plan.

mod generator;
mod hermite;
#[cfg(feature = "operator")]
pub mod operator;

pub use generator::{
    EE_DISK_WEIGHT_N, EeBox, ParamError, PlanError, PlanView, RejectionCounts, TrajectoryGenerator, TrajectoryMode,
    TrajectoryParams,
};
pub use hermite::{EE_TRAJECTORY_MAX_KNOTS, EeSample, EeTrajectory, TrajectoryError};
