use crate::{N_JOINTS, impl_message};

/// Commanded joint torques.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct JointTorque {
    /// Time of the state this command answers, ns.
    pub stamp_ns: u64,
    /// Sequence number of the producer.
    pub seq: u64,
    /// Joint torques, N m (7).
    pub tau: [f64; N_JOINTS],
}
impl_message!(JointTorque, "palmflow/JointTorque/1");
