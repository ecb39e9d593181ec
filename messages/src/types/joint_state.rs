use crate::impl_message;

/// Number of arm joints (Franka Panda).
pub const N_JOINTS: usize = 7;

/// Measured arm state, published by the simulator / robot at 1 kHz.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct JointState {
    /// Measurement time, ns (sim time in lockstep graphs).
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Joint positions, rad (7).
    pub q: [f64; N_JOINTS],
    /// Joint velocities, rad/s (7).
    pub v: [f64; N_JOINTS],
    /// Measured joint torques, N m (7).
    pub tau_measured: [f64; N_JOINTS],
}
impl_message!(JointState, "palmflow/JointState/1", seq);
