//! Errors for bad input (scene files, configurations). Algorithm outcomes are status enums.

use std::path::PathBuf;

/// Bad input to the simulator: every message says what was expected, what was found and what to
/// do.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(
        "cannot read scene file {path}: {source}; check the path (relative paths are resolved against the working directory)"
    )]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("scene file {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{file}: field `{field}`: expected {expected}, found {found}; {fix}")]
    Invalid { file: String, field: String, expected: String, found: String, fix: String },
    #[error("{file}: field `{field}` names URDF {urdf}: {message}")]
    Urdf { file: String, field: String, urdf: PathBuf, message: String },
    #[error(
        "{file}: the initial state interpenetrates: {pair} overlap by {depth_m:.6} m at [{x:.4}, {y:.4}, {z:.4}]; move {what} so that they touch at most (gap >= 0)"
    )]
    Interpenetration { file: String, pair: String, what: String, depth_m: f64, x: f64, y: f64, z: f64 },
    #[error(
        "{file}: inverse kinematics for `{field}` did not reach the target: residual {residual:.3e} (position m / orientation rad) after {iterations} iterations; {fix}"
    )]
    Ik { file: String, field: String, residual: f64, iterations: usize, fix: String },
}

impl SimError {
    pub(crate) fn invalid(
        file: &str,
        field: impl Into<String>,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
        fix: impl Into<String>,
    ) -> SimError {
        SimError::Invalid {
            file: file.to_string(),
            field: field.into(),
            expected: expected.into(),
            found: found.to_string(),
            fix: fix.into(),
        }
    }
}

/// One broken rule of a value checked outside a scene file's context (a payload, a push): the
/// scene loader turns it into [`SimError::Invalid`], the sim operator into a parameter issue.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldIssue {
    /// Field inside the checked value, e.g. `mass`, `force_n`.
    pub field: &'static str,
    pub expected: String,
    pub found: String,
    pub fix: String,
}

impl FieldIssue {
    pub(crate) fn new(
        field: &'static str,
        expected: impl Into<String>,
        found: impl std::fmt::Display,
        fix: impl Into<String>,
    ) -> FieldIssue {
        FieldIssue { field, expected: expected.into(), found: found.to_string(), fix: fix.into() }
    }

    /// The issue as an error of `file`, its field prefixed with `prefix` (e.g. `tray.payloads[0] (mug)`).
    pub fn into_error(self, file: &str, prefix: &str) -> SimError {
        SimError::invalid(file, format!("{prefix}.{}", self.field), self.expected, self.found, self.fix)
    }
}
