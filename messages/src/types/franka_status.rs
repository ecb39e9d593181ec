use crate::impl_message;

/// What the Franka I/O did with the torque commands: counters since the start of the run.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct FrankaStatus {
    /// Time of the joint state the command answered, ns.
    pub stamp_ns: u64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles without a fresh command (the last one was repeated).
    pub missed: u64,
    /// Commands rejected for NaN or infinite values (the last valid one was kept).
    pub rejected_nan: u64,
    /// Cycles in which a joint over its velocity limit was braked.
    pub velocity_braked: u64,
    /// Cycles in which a joint torque was clamped to its limit (87 / 12 N m).
    pub torque_clamped: u64,
    /// Cycles in which the 1 N m per cycle torque-rate limit clamped a joint.
    pub rate_clamped: u64,
}
impl_message!(FrankaStatus, "palmflow/FrankaStatus/1");
