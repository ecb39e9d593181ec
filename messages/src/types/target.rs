use crate::{LCS_STATE_DIM, impl_message};

/// Desired LCS state for the MPC, from the task sequencer.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct Target {
    /// Time of the state the sequencer decided on, ns.
    pub stamp_ns: u64,
    /// Sequence number of the producer.
    pub seq: u64,
    /// Desired LCS state (layout of [`crate::LcsState`]).
    pub x_des: [f64; LCS_STATE_DIM],
    /// Task phase index (0-based).
    pub phase: u32,
}
impl_message!(Target, "palmflow/Target/1");
