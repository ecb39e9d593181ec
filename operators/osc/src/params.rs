//! Typed OSC parameters with units; defaults are the values of the paper's authors
//! (dairlib `franka_osc_controller_params.yaml`, see `c3-dairlib-notes.md` section 4).

use serde::{Deserialize, Serialize};

use crate::error::OscError;
use crate::qp::NV;

/// PD gains and weight of a 3-dimensional task-space objective (per axis, world axes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskGains {
    /// Proportional gain Kp per axis, 1/s^2 (acceleration per metre or per radian).
    pub kp_per_s2: [f64; 3],
    /// Derivative gain Kd per axis, 1/s.
    pub kd_per_s: [f64; 3],
    /// Diagonal of the tracking weight W_i (relative, dimensionless).
    pub weight: [f64; 3],
}

/// The joint-space objective keeping one joint at a fixed angle ("elbow down").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointObjective {
    /// Index of the joint in the model's joint order (0-based); default 1 (`panda_joint2`).
    pub joint_index: usize,
    /// Target angle, rad; default 1.6 (elbow down).
    pub target_rad: f64,
    /// Proportional gain, 1/s^2; default 200.
    pub kp_per_s2: f64,
    /// Derivative gain, 1/s; default 10.
    pub kd_per_s: f64,
    /// Tracking weight; default 1.
    pub weight: f64,
}

impl Default for JointObjective {
    fn default() -> Self {
        Self { joint_index: 1, target_rad: 1.6, kp_per_s2: 200.0, kd_per_s: 10.0, weight: 1.0 }
    }
}

/// The EE force objective `||lambda - lambda_des||^2_W`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceObjective {
    /// Track the trajectory's EE force; default true. `false` is the paper's ablation: lambda
    /// is removed from the QP (no force feed-forward).
    pub enabled: bool,
    /// Diagonal of W_lambda, 1/N^2 relative to the task weights; default [1, 1, 1].
    pub weight: [f64; 3],
}

impl Default for ForceObjective {
    fn default() -> Self {
        Self { enabled: true, weight: [1.0; 3] }
    }
}

/// Which QP solver the OSC uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// Exact dense active-set method ([`crate::DenseSolver`]); allocation-free. Default.
    Dense,
    /// Clarabel interior point ([`crate::ClarabelSolver`]); allocates every solve.
    Clarabel,
}

/// All OSC parameters. Unknown fields are errors; missing ones take their defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OscParams {
    /// URDF frame whose origin is the EE point (position task, force point) and whose
    /// orientation is held flat; default `ee_disk`.
    pub ee_frame: String,
    /// EE position objective; default Kp 200 1/s^2, Kd 20 1/s, weight 1.
    pub position: TaskGains,
    /// EE orientation objective (identity quaternion of `ee_frame`, zero angular velocity);
    /// default Kp 800 1/s^2, Kd 40 1/s, weight 10.
    pub orientation: TaskGains,
    /// Joint-space objective; default joint 2 (index 1) at 1.6 rad, Kp 200, Kd 10, weight 1.
    pub joint: JointObjective,
    /// EE force objective; default on, weight 1.
    pub force: ForceObjective,
    /// Bound on each axis of the commanded EE acceleration `ydd_cmd`, m/s^2; default 10.
    pub ee_acceleration_limit_m_per_s2: f64,
    /// Weight w of the regularization `1/2 w ||qdd||^2` (> 0, keeps the QP strictly convex at
    /// task singularities); default 1e-7 (dairlib's 1e-5 * 0.01).
    pub acceleration_regularization: f64,
    /// Symmetric joint torque bounds `|u_i| <= limit_i`, N m; default the Franka limits
    /// [87, 87, 87, 87, 12, 12, 12]. They bound the total torque including gravity.
    pub torque_limit_nm: [f64; NV],
    /// Largest change of each joint's torque from one tick to the next, N m, as a bound of the
    /// QP; default 1 (the Franka's 1000 N m/s at 1 kHz); `null` for none (the paper's authors:
    /// libfranka's rate limiter, like `franka_io`, then clamps each joint on its own, which
    /// turns the commanded EE acceleration aside: measured in the throw to the third target,
    /// where half the cycles were clamped and the EE drifted 3 cm sideways off its setpoint).
    /// Inside the QP the limited change goes where the weighted tasks need it.
    pub torque_step_limit_nm: Option<f64>,
    /// Reflected rotor inertia added to M's diagonal, kg m^2 (e.g.
    /// `palmflow_model::PANDA_REFLECTED_INERTIA`); default none (as the paper's authors).
    pub reflected_inertia_kg_m2: Option<[f64; NV]>,
    /// QP backend; default `dense`.
    pub solver: SolverKind,
    /// Iteration limit of the dense active-set solver (subproblem solves); default 50.
    pub dense_max_iterations: u32,
}

impl Default for OscParams {
    fn default() -> Self {
        Self {
            ee_frame: "ee_disk".to_string(),
            position: TaskGains { kp_per_s2: [200.0; 3], kd_per_s: [20.0; 3], weight: [1.0; 3] },
            orientation: TaskGains { kp_per_s2: [800.0; 3], kd_per_s: [40.0; 3], weight: [10.0; 3] },
            joint: JointObjective::default(),
            force: ForceObjective::default(),
            ee_acceleration_limit_m_per_s2: 10.0,
            acceleration_regularization: 1e-7,
            torque_limit_nm: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
            torque_step_limit_nm: Some(1.0),
            reflected_inertia_kg_m2: None,
            solver: SolverKind::Dense,
            dense_max_iterations: 50,
        }
    }
}

fn check(field: &'static str, value: f64, ok: bool, rule: &'static str) -> Result<(), OscError> {
    if ok && value.is_finite() { Ok(()) } else { Err(OscError::Param { field, rule, value: value.to_string() }) }
}

fn check_gains(name: [&'static str; 3], g: &TaskGains) -> Result<(), OscError> {
    for i in 0..3 {
        check(name[0], g.kp_per_s2[i], g.kp_per_s2[i] >= 0.0, "finite and >= 0")?;
        check(name[1], g.kd_per_s[i], g.kd_per_s[i] >= 0.0, "finite and >= 0")?;
        check(name[2], g.weight[i], g.weight[i] >= 0.0, "finite and >= 0")?;
    }
    Ok(())
}

impl OscParams {
    /// Checks every field (finite, signs, ranges); the error names the field, the rule and the
    /// value found.
    pub fn validate(&self) -> Result<(), OscError> {
        if self.ee_frame.is_empty() {
            return Err(OscError::Param {
                field: "ee_frame",
                rule: "a non-empty URDF link name",
                value: "\"\"".to_string(),
            });
        }
        check_gains(["position.kp_per_s2", "position.kd_per_s", "position.weight"], &self.position)?;
        check_gains(["orientation.kp_per_s2", "orientation.kd_per_s", "orientation.weight"], &self.orientation)?;
        let j = &self.joint;
        if j.joint_index >= NV {
            return Err(OscError::Param {
                field: "joint.joint_index",
                rule: "a joint index in 0..7",
                value: j.joint_index.to_string(),
            });
        }
        check("joint.target_rad", j.target_rad, true, "finite")?;
        check("joint.kp_per_s2", j.kp_per_s2, j.kp_per_s2 >= 0.0, "finite and >= 0")?;
        check("joint.kd_per_s", j.kd_per_s, j.kd_per_s >= 0.0, "finite and >= 0")?;
        check("joint.weight", j.weight, j.weight >= 0.0, "finite and >= 0")?;
        for &w in &self.force.weight {
            check("force.weight", w, w > 0.0, "finite and > 0")?;
        }
        let a = self.ee_acceleration_limit_m_per_s2;
        check("ee_acceleration_limit_m_per_s2", a, a > 0.0, "finite and > 0")?;
        let r = self.acceleration_regularization;
        check("acceleration_regularization", r, r > 0.0, "finite and > 0")?;
        if let Some(step) = self.torque_step_limit_nm {
            check("torque_step_limit_nm", step, step > 0.0, "finite and > 0 (or null for none)")?;
        }
        for &t in &self.torque_limit_nm {
            check("torque_limit_nm", t, t > 0.0, "finite and > 0")?;
        }
        if let Some(arm) = &self.reflected_inertia_kg_m2 {
            for &x in arm {
                check("reflected_inertia_kg_m2", x, x >= 0.0, "finite and >= 0")?;
            }
        }
        if self.dense_max_iterations == 0 {
            return Err(OscError::Param { field: "dense_max_iterations", rule: ">= 1", value: "0".to_string() });
        }
        Ok(())
    }
}
