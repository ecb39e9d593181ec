use crate::impl_message;

/// Largest number of knots of an [`EeTrajectory`].
pub const EE_TRAJECTORY_MAX_KNOTS: usize = 16;

/// EE position and force trajectory for the OSC (knots `0..n_knots` are valid).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct EeTrajectory {
    /// Time of the plan it came from, ns.
    pub stamp_ns: u64,
    /// Sequence number of the producer.
    pub seq: u64,
    /// Number of valid knots (<= 16).
    pub n_knots: u32,
    /// Knot times, ns.
    pub t_ns: [u64; EE_TRAJECTORY_MAX_KNOTS],
    /// EE positions, m, world.
    pub p: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
    /// EE velocities, m/s, world.
    pub v: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
    /// EE contact force feed-forward, N, world.
    pub f: [[f64; 3]; EE_TRAJECTORY_MAX_KNOTS],
    /// True when the trajectory is a safe hold (no plan or plan expired): hold pose, no force.
    pub hold: bool,
}
impl_message!(EeTrajectory, "palmflow/EeTrajectory/1");
