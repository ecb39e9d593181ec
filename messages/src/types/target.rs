use crate::{LCS_STATE_DIM, impl_message};

/// Desired LCS state for the MPC, from the task sequencer.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct Target {
    /// Time of the state the sequencer decided on, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Desired LCS state (layout of [`crate::LcsState`]; `x_des[3..7]` is the tray's target
    /// orientation, w x y z).
    pub x_des: [f64; LCS_STATE_DIM],
    /// Task cycle, 0-based.
    pub cycle: u32,
    /// Target index in the cycle (0-based).
    pub phase: u32,
    /// The palm gate's retry target (the tray put back on the supports), not target `phase`.
    pub retrying: bool,
    /// The target's idle time: how long the task stays once it is reached, s.
    pub idle_s: f64,
    /// The target's tray yaw, degrees, when the task judges it (None: the yaw is free).
    pub yaw_deg: Option<f64>,
    /// The tray is placed and the palm lets go: the planner moves the EE to `x_des`'s EE
    /// position without pushing (no contact plan, no force), leaving the tray where it lies.
    pub release: bool,
}
impl_message!(Target, "palmflow/Target/3", seq);
