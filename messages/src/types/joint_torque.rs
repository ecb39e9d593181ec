use crate::{N_JOINTS, impl_message};

/// Commanded joint torques.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct JointTorque {
    /// Time of the state this command answers, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Joint torques, N m (7).
    pub tau: [f64; N_JOINTS],
}
impl_message!(JointTorque, "palmflow/JointTorque/1", seq);
