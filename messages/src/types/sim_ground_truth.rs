use crate::impl_message;

/// Largest number of contact pairs reported by [`SimGroundTruth`].
pub const SIM_MAX_CONTACTS: usize = 8;

/// A body of the simulated scene, by the scene section that made it (stable across scenes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SimBody {
    /// Not made by a scene file.
    #[default]
    Other,
    /// The tray.
    Tray,
    /// The EE disk.
    EeDisk,
    /// A collision capsule of an arm link.
    ArmLink,
    /// A box of the supports.
    Support,
    /// A box of the wall.
    Wall,
    /// The floor.
    Floor,
}

/// One pair of bodies in contact.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct SimContact {
    /// The body the force acts on.
    pub a: SimBody,
    /// The other body.
    pub b: SimBody,
    /// Points of the pair with a positive normal force.
    pub points: u32,
    /// Total contact force on `a` from `b`, N, world.
    pub force_w: [f64; 3],
}

/// Simulator ground truth (never an input of the controller; for evaluation and plots).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct SimGroundTruth {
    /// Sim time, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// Tray position, m, world.
    pub p_tray: [f64; 3],
    /// Tray orientation, unit quaternion w x y z.
    pub q_tray_wxyz: [f64; 4],
    /// Tray linear velocity, m/s, world.
    pub v_tray: [f64; 3],
    /// Tray angular velocity, rad/s, world.
    pub w_tray: [f64; 3],
    /// Number of valid entries of `contacts`.
    pub n_contacts: u32,
    /// The pairs in contact this step (scene order; at most [`SIM_MAX_CONTACTS`], those of the tray first).
    pub contacts: [SimContact; SIM_MAX_CONTACTS],
    /// Pairs in contact that did not fit in `contacts`.
    pub contacts_omitted: u32,
}
impl_message!(SimGroundTruth, "palmflow/SimGroundTruth/2", seq);
