//! palmflow-franka-io: the Franka Panda's command limits, and the simulated Franka.
//!
//! # The problem
//!
//! Every 1 ms cycle `k` the controller may send a joint torque command `tau_cmd[k]` (7, N m).
//! The robot applies `tau[k] = L(tau_cmd[k], tau[k-1], v[k])` where [`Limiter`] enforces, in this
//! order and exactly (no filtering):
//! 1. a missing command repeats the last applied torque `tau[k-1]` and counts a miss; a command
//!    with a NaN or infinite entry is rejected as a whole (counted, last applied torque kept), never
//!    integrated;
//! 2. joint velocity limits `|v_i| <= v_max_i` (2.175 rad/s joints 1-4, 2.61 rad/s joints 5-7): a
//!    joint above its limit gets a braking torque `-d_i (v_i - clamp(v_i, -v_max_i, v_max_i))`
//!    added (the real robot would instead stop with a velocity reflex; in simulation we brake and
//!    count, so a run can go on and report it);
//! 3. torque limits `|tau_i| <= tau_max_i` (87 N m joints 1-4, 12 N m joints 5-7): clamped;
//! 4. torque rate `|tau_i[k] - tau_i[k-1]| <= dtau_max` (1 N m per 1 ms cycle = 1000 N m/s): clamped.
//!
//! Each clamp is counted per cycle and per joint ([`LimitCounters`]). Since `tau[k-1]` already
//! satisfies the torque limits and step 4 moves toward a point that does, the output satisfies
//! 3 and 4 together. The limiter allocates nothing.
//!
//! In simulation the torque is the full joint torque (gravity included): the simulated robot adds
//! no gravity compensation, unlike the real one (whose backend subtracts the model's gravity before
//! sending).

pub mod limiter;
#[cfg(feature = "operator")]
pub mod operator;

pub use limiter::{CycleReport, FrankaIoError, FrankaLimits, LimitCounters, Limiter, NJ};
