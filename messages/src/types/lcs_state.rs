use crate::impl_message;

/// Dimension of the LCS state.
pub const LCS_STATE_DIM: usize = 19;

/// State of the LCS of the paper's appendix:
/// `[p_ee(3), q_tray(4: w x y z), p_tray(3), v_ee(3), w_tray(3), v_tray(3)]` (m, unit quaternion,
/// m, m/s, rad/s, m/s; world frame).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct LcsState {
    /// Time of the joint state it was estimated from, ns.
    pub stamp_ns: u64,
    /// Sequence number of the producer.
    pub seq: u64,
    /// The 19-dimensional state.
    pub x: [f64; LCS_STATE_DIM],
}
impl_message!(LcsState, "palmflow/LcsState/1");
