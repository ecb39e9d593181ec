//! Bad-input errors of the OSC: parameters and the model it is given.

/// Errors of [`crate::Osc::new`] and [`crate::OscParams::validate`]. (A refused reference is
/// counted in [`crate::OscDiagnostics::bad_references`]; solver outcomes are [`crate::QpStatus`]
/// / [`crate::OscStatus`].)
#[derive(Debug, thiserror::Error)]
pub enum OscError {
    /// A parameter breaks its rule.
    #[error("osc parameter `{field}` must be {rule}, found {value}; fix it in the OSC parameters")]
    Param {
        /// The parameter (dotted path).
        field: &'static str,
        /// The rule it must satisfy.
        rule: &'static str,
        /// The value found.
        value: String,
    },
    /// The model does not have the 7 joints the OSC is built for.
    #[error(
        "osc needs a model with {expected} joints (Franka Panda), found {found}; load \
         models/panda_with_disk.urdf"
    )]
    Dof {
        /// 7.
        expected: usize,
        /// The model's nv.
        found: usize,
    },
    /// The model rejected something (unknown EE frame, bad reflected inertia).
    #[error("osc model: {0}")]
    Model(#[from] palmflow_model::ModelError),
}
