//! The project's message types, one module each.

mod c3_diagnostics;
mod c3_plan;
mod ee_setpoint;
mod franka_status;
mod image;
mod joint_state;
mod joint_torque;
mod lcs_state;
mod loop_diagnostics;
mod osc_diagnostics;
mod sim_ground_truth;
mod solve_status;
mod target;
mod task_status;
mod tray_pose;

pub use c3_diagnostics::C3Diagnostics;
pub use c3_plan::C3Plan;
pub use ee_setpoint::EeSetpoint;
pub use franka_status::FrankaStatus;
pub use image::Image;
pub use joint_state::{JointState, N_JOINTS};
pub use joint_torque::JointTorque;
pub use lcs_state::{LCS_STATE_DIM, LcsParts, LcsState, lcs};
pub use loop_diagnostics::LoopDiagnostics;
pub use osc_diagnostics::OscDiagnostics;
pub use sim_ground_truth::{SIM_MAX_CONTACTS, SimBody, SimContact, SimGroundTruth};
pub use solve_status::SolveStatus;
pub use target::Target;
pub use task_status::{TASK_MAX_TARGETS, TaskOutcome, TaskStatus};
pub use tray_pose::TrayPose;
