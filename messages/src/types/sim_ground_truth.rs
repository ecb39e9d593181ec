use crate::impl_message;

/// Largest number of contact pairs reported by [`SimGroundTruth`].
pub const SIM_MAX_CONTACTS: usize = 8;

/// Simulator ground truth (never an input of the controller; for evaluation and plots).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct SimGroundTruth {
    /// Sim time, ns.
    pub stamp_ns: u64,
    /// Sequence number of the producer.
    pub seq: u64,
    /// Tray position, m, world.
    pub p_tray: [f64; 3],
    /// Tray orientation, unit quaternion w x y z.
    pub q_tray_wxyz: [f64; 4],
    /// Tray linear velocity, m/s, world.
    pub v_tray: [f64; 3],
    /// Tray angular velocity, rad/s, world.
    pub w_tray: [f64; 3],
    /// Number of valid contact entries.
    pub n_contacts: u32,
    /// Per contact entry: `[index of the pair in the scene's contact-pair list, points in contact]`
    /// (the list order of the simulator's scene, e.g. `tray_supports.yaml`: 0, 1 the supports, 3 the EE disk).
    pub contact_bodies: [[u32; 2]; SIM_MAX_CONTACTS],
    /// Contact force on the first body of each pair, N, world.
    pub contact_force_w: [[f64; 3]; SIM_MAX_CONTACTS],
}
impl_message!(SimGroundTruth, "palmflow/SimGroundTruth/1");
