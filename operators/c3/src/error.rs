//! Bad-input errors of palmflow-c3 (algorithm outcomes are [`crate::PlanStatus`]).

use thiserror::Error;

/// Bad input: states, targets, parameters, scene files and models, LCS shapes.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum C3Error {
    #[error("{what}: expected length {expected}, found {found}; pass a vector of the documented layout")]
    Dimension { what: &'static str, expected: usize, found: usize },
    #[error("state x[{index}] = {value} is not finite; fix the state estimate before calling C3")]
    NonFiniteState { index: usize, value: f64 },
    #[error("tray quaternion norm {norm} differs from 1 by more than {tol}; normalise it upstream")]
    QuaternionNorm { norm: f64, tol: f64 },
    #[error("{what} contains NaN or infinite entries")]
    NonFinite { what: &'static str },
    #[error("LCS {what}: expected shape {expected:?}, found {found:?}")]
    LcsShape { what: &'static str, expected: (usize, usize), found: (usize, usize) },
    #[error("parameter `{field}`: {rule}, found {value}; fix the parameter file")]
    Param { field: String, rule: String, value: String },
    #[error("parameter file: {0}")]
    Parse(String),
    #[error("scene file `{file}`, field `{field}`: {message}")]
    SceneFile { file: String, field: String, message: String },
    #[error("{what}: `{field}` {rule}, found {value}; fix the URDF or the scene file it comes from")]
    Model { what: String, field: String, rule: String, value: String },
    #[error("contact `{contact}`: no distance reported by the geometry query")]
    Geometry { contact: &'static str },
}
