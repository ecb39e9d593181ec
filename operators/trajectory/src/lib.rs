//! The EE command of every control tick, built from C3 plans: the one owner of the plan's
//! timing, its expiry and the hold on the way to the OSC.
//!
//! A C3 plan gives, at knot times `t_i = t_state + tau_bar + i * dt` (C3 stamps knot 0 after its
//! own filtered solve time `tau_bar`: C3 alone compensates its latency, paper section V-C;
//! `i = 0..N-1`), the planned EE position `p_i`, velocity `v_i` and the force `u_i` the arm
//! applies to the EE. This crate turns that into an [`EeTrajectory`]: a piecewise **cubic
//! Hermite** curve through `(t_i, p_i, v_i)` and a first-order hold of the force the EE exerts on
//! the environment, `f_i = u_i + m_ee g` ([`TrajectoryParams::ee_weight_n`]: C3's `u` includes
//! holding the EE itself, which the OSC's model already does). Each tick it samples the curve
//! into the setpoint the OSC tracks (`palmflow/EeSetpoint/1`: position, velocity, acceleration,
//! force and a hold flag), so the OSC has no spline and no hold of its own.
//!
//! [`TrajectoryGenerator`] does the bookkeeping a real robot needs:
//! - a new plan starts from the commanded position and velocity of the old one at the switch
//!   time, so the position command never jumps; the force at the switch is the new plan's (its
//!   first input is what C3 wants applied now);
//! - plans are checked at the door (shape, finite, age both ways, newer than the current one,
//!   force and EE-position bounds) and rejections counted by reason;
//! - before the first plan, and when the newest plan is older than `max_plan_age_s`, it holds
//!   the EE where it is measured, with zero velocity and zero force feed-forward, and resumes
//!   from there when plans return.
//!
//! Everything is fixed-size: no allocation per tick or per plan.

mod generator;
mod hermite;
#[cfg(feature = "operator")]
pub mod operator;

pub use generator::{
    EE_DISK_WEIGHT_N, EeBox, ParamError, PlanError, PlanStart, PlanView, RejectionCounts, TrajectoryGenerator,
    TrajectoryMode, TrajectoryParams,
};
pub use hermite::{EE_TRAJECTORY_MAX_KNOTS, EeSample, EeTrajectory, Interpolation, TrajectoryError};
