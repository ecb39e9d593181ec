//! C3 parameters in the paper's terms (Tables III and IV), loaded from YAML.
//!
//! Cost matrices: `Q = w_Q diag(Q_q ++ Q_v)`, `R = w_R diag(R)`,
//! `G = diag(w_G.q I_10, w_G.v I_9, w_G.lambda I_m, w_G.u I_3)` (+ `w_G.eta I_m` for C3+), and the
//! same for `U` with `w_U`. Table III's `w_Gx = w_Ux = 0.1` are the position entries; the
//! authors' velocity entries are 10x smaller (`c3-dairlib-notes.md` 3.3), hence separate `q`/`v`.

use serde::{Deserialize, Serialize};

use crate::dynamics::{NQ, NU, NV};
use crate::error::C3Error;
use crate::scene::{Scene, SceneKind};

/// Which projection the ADMM uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProjectionKind {
    /// The paper's exact big-M MIQP, solved by branch-and-bound over the complementarity pairs.
    Miqp,
    /// The closed-form C3+ projection (adds `eta = E x + F lambda + H u + c` to the QP).
    C3Plus,
}

/// Which solver the QP step uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum QpBackend {
    /// Riccati recursion on the horizon with an exact dual active-set for the bounds (default).
    Riccati,
    /// Clarabel interior point on the sparse QP (oracle; allocates).
    Clarabel,
}

/// Diagonal weights per block of `z_k = [x_k; lambda_k; u_k; (eta_k)]`.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BlockWeights {
    /// Configuration entries (10).
    pub q: f64,
    /// Velocity entries (9).
    pub v: f64,
    /// Contact forces (m).
    pub lambda: f64,
    /// Inputs (3).
    pub u: f64,
    /// C3+ slack `eta` (m); ignored by the MIQP projection. Default: equal to `lambda`.
    #[serde(default)]
    pub eta: Option<f64>,
}

/// Exact MIQP projection settings (`c3-dairlib-notes.md` 1.4 a).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct MiqpParams {
    /// Big-M constant. Default 1e5 (paper-era code).
    pub big_m: f64,
    /// Box on every projected variable, `|delta_i| <= box_bound`. Default 100.
    pub box_bound: f64,
    /// Branch-and-bound node limit per projection (status `NodeLimit` when hit). Default 5000.
    pub max_nodes: usize,
}

impl Default for MiqpParams {
    fn default() -> Self {
        MiqpParams { big_m: 1.0e5, box_bound: 100.0, max_nodes: 5000 }
    }
}

/// Latency compensation (paper V-C, `c3-dairlib-notes.md` 3.6).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LatencyParams {
    /// Replace the EE part of x0 by the previous plan's prediction. Default true.
    pub use_predicted_x0: bool,
    /// Solve-time filter `tau_bar <- (1 - alpha) tau + alpha tau_bar`. Default 0.95.
    pub solve_time_filter_alpha: f64,
    /// Clamp of the prediction: `|p - p_meas| <= a dt^2`, `|v - v_meas| <= a dt`, m/s^2. Default 10.
    pub max_accel: f64,
    /// Predict only if the measured EE speed exceeds this, m/s. Default 0.01.
    pub min_ee_speed: f64,
}

impl Default for LatencyParams {
    fn default() -> Self {
        LatencyParams { use_predicted_x0: true, solve_time_filter_alpha: 0.95, max_accel: 10.0, min_ee_speed: 0.01 }
    }
}

fn default_gamma() -> f64 {
    1.0
}
fn default_true() -> bool {
    true
}
fn default_backend() -> QpBackend {
    QpBackend::Riccati
}

/// All C3 parameters (see the module doc). Field names follow the paper's tables.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct C3Params {
    /// Scene whose contacts the LCS models.
    pub scene: SceneKind,
    /// Horizon (knots with forces and inputs).
    pub N: usize,
    /// LCS time step, s.
    pub dt: f64,
    /// Friction coefficient per contact (scene order: EE rim x3, then supports or wall).
    pub mu: Vec<f64>,
    /// `rho`: G is multiplied by it after every ADMM iteration (the authors' `rho_scale`).
    pub rho: f64,
    /// ADMM iterations (each: QP + projection); a final QP follows.
    pub admm_iterations: usize,
    /// Discount: `Q_k = gamma^k Q`, `R_k = gamma^k R`. Default 1.
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    pub w_Q: f64,
    /// Configuration weights (10).
    pub Q_q: Vec<f64>,
    /// Velocity weights (9).
    pub Q_v: Vec<f64>,
    pub w_R: f64,
    /// Input(-change) weights (3).
    pub R: Vec<f64>,
    pub w_G: BlockWeights,
    pub w_U: BlockWeights,
    /// Input limits, N (3 each).
    pub u_min: Vec<f64>,
    pub u_max: Vec<f64>,
    /// EE workspace limits on knots 1..N-1, m (3 each).
    pub q_ee_min: Vec<f64>,
    pub q_ee_max: Vec<f64>,
    pub projection: ProjectionKind,
    #[serde(default = "default_backend")]
    pub qp_backend: QpBackend,
    /// Warm starts between calls (MIQP incumbents). Default true.
    #[serde(default = "default_true")]
    pub warm_start: bool,
    #[serde(default)]
    pub miqp: MiqpParams,
    #[serde(default)]
    pub latency: LatencyParams,
    /// Set the tray's angular and linear velocity (`w_w_tray`, `v_w_tray`) of the measured state
    /// to 0 before planning (the LCS linearisation point and `x0`), as the paper-era code of the
    /// authors did: its tray velocity was never estimated and was published as zeros
    /// (`c3-dairlib-notes.md` 3.9 and 7.6). Default false (use the measured velocity).
    #[serde(default)]
    pub zero_object_velocity: bool,
}

fn bad(field: &str, rule: &str, value: impl std::fmt::Debug) -> C3Error {
    C3Error::Param { field: field.to_string(), rule: rule.to_string(), value: format!("{value:?}") }
}

fn finite(field: &str, v: f64) -> Result<(), C3Error> {
    if v.is_finite() { Ok(()) } else { Err(bad(field, "must be a finite number", v)) }
}
fn positive(field: &str, v: f64) -> Result<(), C3Error> {
    finite(field, v)?;
    if v > 0.0 { Ok(()) } else { Err(bad(field, "must be > 0", v)) }
}
fn nonneg(field: &str, v: f64) -> Result<(), C3Error> {
    finite(field, v)?;
    if v >= 0.0 { Ok(()) } else { Err(bad(field, "must be >= 0", v)) }
}
fn vec_len(field: &str, v: &[f64], len: usize) -> Result<(), C3Error> {
    if v.len() != len {
        return Err(bad(field, &format!("must have length {len}"), format!("length {}", v.len())));
    }
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

impl C3Params {
    /// Parses YAML and validates.
    pub fn from_yaml_str(yaml: &str) -> Result<C3Params, C3Error> {
        let p: C3Params = serde_saphyr::from_str(yaml).map_err(|e| C3Error::Parse(e.to_string()))?;
        p.validate()?;
        Ok(p)
    }

    /// Reads a YAML file and validates.
    pub fn from_yaml_file(path: &std::path::Path) -> Result<C3Params, C3Error> {
        let s = std::fs::read_to_string(path).map_err(|e| C3Error::Parse(format!("{}: {e}", path.display())))?;
        Self::from_yaml_str(&s)
    }

    /// Checks every field (names the field, the rule and the value).
    pub fn validate(&self) -> Result<(), C3Error> {
        if self.N == 0 || self.N > 100 {
            return Err(bad("N", "must be in 1..=100", self.N));
        }
        positive("dt", self.dt)?;
        let nc = Scene::from_kind(self.scene).num_contacts();
        vec_len("mu", &self.mu, nc)?;
        for (i, m) in self.mu.iter().enumerate() {
            nonneg(&format!("mu[{i}]"), *m)?;
        }
        positive("rho", self.rho)?;
        if self.admm_iterations == 0 || self.admm_iterations > 1000 {
            return Err(bad("admm_iterations", "must be in 1..=1000", self.admm_iterations));
        }
        positive("gamma", self.gamma)?;
        nonneg("w_Q", self.w_Q)?;
        vec_len("Q_q", &self.Q_q, NQ)?;
        vec_len("Q_v", &self.Q_v, NV)?;
        for (n, v) in self.Q_q.iter().chain(self.Q_v.iter()).enumerate() {
            nonneg(&format!("Q[{n}]"), *v)?;
        }
        positive("w_R", self.w_R)?;
        vec_len("R", &self.R, NU)?;
        for (i, v) in self.R.iter().enumerate() {
            positive(&format!("R[{i}]"), *v)?;
        }
        for (name, w) in [("w_G", &self.w_G), ("w_U", &self.w_U)] {
            nonneg(&format!("{name}.q"), w.q)?;
            nonneg(&format!("{name}.v"), w.v)?;
            positive(&format!("{name}.lambda"), w.lambda)?;
            nonneg(&format!("{name}.u"), w.u)?;
            if let Some(e) = w.eta {
                positive(&format!("{name}.eta"), e)?;
            }
        }
        if self.projection == ProjectionKind::Miqp {
            // The exact projection needs a strictly convex objective.
            positive("w_U.q", self.w_U.q)?;
            positive("w_U.v", self.w_U.v)?;
            positive("w_U.u", self.w_U.u)?;
        }
        vec_len("u_min", &self.u_min, NU)?;
        vec_len("u_max", &self.u_max, NU)?;
        vec_len("q_ee_min", &self.q_ee_min, 3)?;
        vec_len("q_ee_max", &self.q_ee_max, 3)?;
        for i in 0..3 {
            if self.u_min[i] > self.u_max[i] {
                return Err(bad(&format!("u_min[{i}]"), "must be <= u_max", (self.u_min[i], self.u_max[i])));
            }
            if self.q_ee_min[i] > self.q_ee_max[i] {
                return Err(bad(
                    &format!("q_ee_min[{i}]"),
                    "must be <= q_ee_max",
                    (self.q_ee_min[i], self.q_ee_max[i]),
                ));
            }
        }
        positive("miqp.big_m", self.miqp.big_m)?;
        positive("miqp.box_bound", self.miqp.box_bound)?;
        if self.miqp.max_nodes == 0 {
            return Err(bad("miqp.max_nodes", "must be >= 1", 0));
        }
        let a = self.latency.solve_time_filter_alpha;
        finite("latency.solve_time_filter_alpha", a)?;
        if !(0.0..1.0).contains(&a) {
            return Err(bad("latency.solve_time_filter_alpha", "must be in [0, 1)", a));
        }
        nonneg("latency.max_accel", self.latency.max_accel)?;
        nonneg("latency.min_ee_speed", self.latency.min_ee_speed)?;
        Ok(())
    }

    /// `w_G.eta` or its default (`w_G.lambda`).
    pub fn g_eta(&self) -> f64 {
        self.w_G.eta.unwrap_or(self.w_G.lambda)
    }
    /// `w_U.eta` or its default (`w_U.lambda`).
    pub fn u_eta(&self) -> f64 {
        self.w_U.eta.unwrap_or(self.w_U.lambda)
    }
}
