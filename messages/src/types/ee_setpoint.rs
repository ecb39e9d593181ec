use crate::impl_message;

/// The EE command of one control tick, from the trajectory operator to the OSC: where the EE
/// should be, how it should move and the force it should exert. The trajectory owns the plan,
/// its expiry and the hold; the OSC tracks this and nothing else.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct EeSetpoint {
    /// Time of the tick it is for, ns.
    pub stamp_ns: u64,
    /// Sample number on its stream (1, 2, ...), set by the runtime as it publishes.
    pub seq: u64,
    /// EE position, m, world.
    pub p: [f64; 3],
    /// EE velocity, m/s, world.
    pub v: [f64; 3],
    /// EE acceleration (feed-forward), m/s^2, world.
    pub a: [f64; 3],
    /// Force the EE exerts on the environment (feed-forward), N, world.
    pub f: [f64; 3],
    /// True when this is a hold (no plan yet, or the plan expired): `p` held, `v`, `a`, `f` zero.
    pub hold: bool,
}
impl_message!(EeSetpoint, "palmflow/EeSetpoint/1", seq);
