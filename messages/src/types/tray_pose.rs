use crate::impl_message;

/// Measured tray pose (camera / motion capture, about 10 Hz, delayed).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct TrayPose {
    /// Capture time (not arrival time), ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Tray position in world, m.
    pub p: [f64; 3],
    /// Tray orientation, unit quaternion w x y z.
    pub q_wxyz: [f64; 4],
    /// False when no tag was detected in the image.
    pub valid: bool,
}
impl_message!(TrayPose, "palmflow/TrayPose/1", seq);
