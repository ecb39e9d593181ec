//! The OSC controller: per tick, kinematics and dynamics from the model, the four objectives,
//! the QP, and the torque command with its fallbacks.

use nalgebra::{Matrix6xX, SMatrix, SVector, UnitQuaternion, Vector3};
use palmflow_model::{Data, FrameId, Model, ReferenceFrame, crba, forward_kinematics, gravity, nonlinear_effects};
use serde::{Deserialize, Serialize};

use crate::clarabel_backend::{ClarabelAccuracy, ClarabelSolver};
use crate::dense::DenseSolver;
use crate::error::OscError;
use crate::params::{OscParams, SolverKind};
use crate::qp::{BoundState, NV, OscQp, QpSolution, QpStatus, Vector7};

/// Measured arm state.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Joint positions (7), rad.
    pub q: [f64; NV],
    /// Joint velocities (7), rad/s.
    pub v: [f64; NV],
}

/// The EE command of one tick: the trajectory operator's setpoint (world frame, SI units). The
/// OSC tracks it as given; timing, expiry and holds are the trajectory's.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
pub struct EeReference {
    /// Desired EE position, m.
    pub p: [f64; 3],
    /// Desired EE velocity, m/s.
    pub v: [f64; 3],
    /// Desired EE acceleration (feed-forward), m/s^2.
    pub a: [f64; 3],
    /// Force the EE exerts on the environment (`lambda_des`), N.
    pub f: [f64; 3],
    /// The producer holds (no plan, or it expired); reported in the diagnostics.
    pub hold: bool,
}

impl EeReference {
    /// Holding `p` still, with force `f` (e.g. `[0, 0, m g]` to carry a mass m).
    pub fn at(p: [f64; 3], f: [f64; 3]) -> Self {
        Self { p, f, ..Self::default() }
    }

    fn is_finite(&self) -> bool {
        [self.p, self.v, self.a, self.f].iter().flatten().all(|x| x.is_finite())
    }
}

/// What the OSC tracks this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ReferenceMode {
    /// No reference this tick (none yet, stale, or not finite): the EE is only damped (target
    /// velocity zero, no position target, zero force), flat, with the joint objective. Nothing
    /// is latched: the trajectory owns holding a position.
    #[default]
    Damp,
    /// Tracking a reference that is a hold.
    Hold,
    /// Tracking a moving reference.
    Track,
}

/// Outcome of one tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum OscStatus {
    /// The QP solution is commanded.
    #[default]
    Solved,
    /// The QP failed or its torque was not finite (see `diagnostics.qp_status`): the previous
    /// command is sent again.
    QpFailed,
    /// The joint state was not finite: the previous command is sent again.
    BadState,
}

/// Diagnostics of the last tick, plus counters since construction.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
pub struct OscDiagnostics {
    /// Damp, hold or track.
    pub mode: ReferenceMode,
    /// QP solver outcome.
    pub qp_status: QpStatus,
    /// Solver iterations (dense: subproblem solves; clarabel: interior-point iterations).
    pub qp_iterations: u32,
    /// Active torque bound per joint.
    pub active_limits: [BoundState; NV],
    /// Measured EE position, m.
    pub p_w_ee: [f64; 3],
    /// Desired EE position, m.
    pub p_des_w_ee: [f64; 3],
    /// Position error `p_des - p`, m.
    pub position_error_m: [f64; 3],
    /// Velocity error `v_des - v`, m/s.
    pub velocity_error_m_per_s: [f64; 3],
    /// Angle between the EE frame and flat (identity), rad.
    pub orientation_error_rad: f64,
    /// Joint objective error `target - q_j`, rad.
    pub joint_error_rad: f64,
    /// Whether the commanded EE acceleration hit its bound on some axis.
    pub acceleration_clamped: bool,
    /// Desired EE force this tick, N.
    pub lambda_des: [f64; 3],
    /// EE force of the QP solution, N.
    pub lambda: [f64; 3],
    /// Ticks run.
    pub ticks: u64,
    /// Ticks whose QP failed (previous command sent).
    pub qp_failures: u64,
    /// Ticks with a non-finite joint state (previous command sent).
    pub bad_states: u64,
    /// References refused because a value was not finite (the tick damps instead).
    pub bad_references: u64,
}

/// What one tick produces.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize)]
pub struct OscOutput {
    /// Torque command (7), N m: the total joint torque `u`, gravity included (a robot that adds
    /// gravity itself has its backend subtract it: franka_io, not the OSC).
    pub tau: [f64; NV],
    /// Outcome of the tick.
    pub status: OscStatus,
    /// Diagnostics and counters.
    pub diagnostics: OscDiagnostics,
}

/// The operational space controller. Construction allocates; [`Osc::tick`] does not (with the
/// dense solver).
pub struct Osc {
    model: Model,
    data: Data,
    params: OscParams,
    ee: FrameId,
    j_ee: Matrix6xX<f64>,
    qp: OscQp,
    sol: QpSolution,
    dense: DenseSolver,
    clarabel: ClarabelSolver,
    last_tau: Option<[f64; NV]>,
    out: OscOutput,
}

impl Osc {
    /// An OSC for `model` (the arm with the EE, e.g. `models/panda_with_disk.urdf`; 7 joints)
    /// with validated `params`; adds `params.reflected_inertia_kg_m2` to the model if given.
    pub fn new(model: Model, params: OscParams) -> Result<Self, OscError> {
        params.validate()?;
        if model.nv() != NV {
            return Err(OscError::Dof { expected: NV, found: model.nv() });
        }
        let model = match &params.reflected_inertia_kg_m2 {
            Some(a) => model.with_armature(a)?,
            None => model,
        };
        let ee = model.frame(&params.ee_frame)?;
        let data = Data::new(&model);
        let mut qp = OscQp { force_enabled: params.force.enabled, ..OscQp::default() };
        qp.w_lambda = params.force.weight.into();
        let mut osc = Self {
            data,
            ee,
            j_ee: Matrix6xX::zeros(NV),
            qp,
            sol: QpSolution::default(),
            dense: DenseSolver::new(params.dense_max_iterations),
            clarabel: ClarabelSolver::new(ClarabelAccuracy::Default),
            last_tau: None,
            out: OscOutput::default(),
            model,
            params,
        };
        osc.set_torque_bounds();
        Ok(osc)
    }

    /// The parameters in use.
    pub fn params(&self) -> &OscParams {
        &self.params
    }

    /// The model in use (with reflected inertia if configured).
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The last output.
    pub fn output(&self) -> &OscOutput {
        &self.out
    }

    /// The QP of the last tick (for inspection and tests).
    pub fn qp(&self) -> &OscQp {
        &self.qp
    }

    /// One control cycle for the measured `state`, tracking `reference` (this tick's setpoint;
    /// `None` when there is none or it is stale: the EE is then damped, see
    /// [`ReferenceMode::Damp`]). A reference with a non-finite value is refused the same way and
    /// counted. Returns the torque command, status and diagnostics.
    pub fn tick(&mut self, state: &JointState, reference: Option<&EeReference>) -> &OscOutput {
        self.out.diagnostics.ticks += 1;
        let finite = state.q.iter().chain(state.v.iter()).all(|x| x.is_finite());
        if !finite {
            self.out.diagnostics.bad_states += 1;
            self.fallback(state, OscStatus::BadState);
            return &self.out;
        }
        let reference = match reference {
            Some(r) if !r.is_finite() => {
                self.out.diagnostics.bad_references += 1;
                None
            }
            r => r.copied(),
        };
        self.build_qp(state, reference.as_ref());
        self.set_torque_bounds();
        match self.params.solver {
            SolverKind::Dense => self.dense.solve(&self.qp, &mut self.sol),
            SolverKind::Clarabel => self.clarabel.solve(&self.qp, &mut self.sol),
        }
        let d = &mut self.out.diagnostics;
        d.qp_status = self.sol.status;
        d.qp_iterations = self.sol.iterations;
        d.active_limits = self.sol.active;
        d.lambda = self.sol.lambda.into();
        let within = (0..NV).all(|i| {
            let slack = 1e-6 * (1.0 + self.qp.u_max[i].abs());
            self.sol.u[i] >= self.qp.u_min[i] - slack && self.sol.u[i] <= self.qp.u_max[i] + slack
        });
        if !(self.sol.status.is_usable() && self.sol.is_finite() && within) {
            d.qp_failures += 1;
            self.fallback(state, OscStatus::QpFailed);
            return &self.out;
        }
        let mut tau = [0.0; NV];
        for i in 0..NV {
            tau[i] = self.sol.u[i].clamp(self.qp.u_min[i], self.qp.u_max[i]);
        }
        self.out.tau = tau;
        self.out.status = OscStatus::Solved;
        self.last_tau = Some(tau);
        &self.out
    }

    /// Fills the QP for this tick and the tracking diagnostics.
    fn build_qp(&mut self, state: &JointState, reference: Option<&EeReference>) {
        let (q, v) = (&state.q, &state.v);
        let lwa = ReferenceFrame::LocalWorldAligned;
        let zero = Vector3::zeros();
        let kin = forward_kinematics(&self.model, &mut self.data, q, v);
        let mut kin = kin.expect("q and v have nv = 7 entries (checked at construction)");
        let pose = kin.frame_pose(self.ee);
        kin.point_jacobian(self.ee, &zero, lwa, &mut self.j_ee);
        let vel = kin.frame_velocity(self.ee, lwa);
        let jdot_v = kin.point_jdot_v(self.ee, &zero, lwa);
        let p_w_ee = pose.translation.vector;
        let v_w_ee: Vector3<f64> = vel.fixed_rows::<3>(0).into_owned();
        let w_w_ee: Vector3<f64> = vel.fixed_rows::<3>(3).into_owned();

        let m = crba(&self.model, &mut self.data, q).expect("q has nq entries");
        self.qp.mass_matrix.copy_from(m);
        let h = nonlinear_effects(&self.model, &mut self.data, q, v).expect("q, v have nv entries");
        self.qp.bias.copy_from(h);

        // Without a reference, damp: the measured position is the target (no position error),
        // zero velocity, acceleration and force.
        let v3 = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        let (r_p, r_v, r_a, r_f, mode) = match reference {
            Some(r) => {
                (v3(r.p), v3(r.v), v3(r.a), v3(r.f), if r.hold { ReferenceMode::Hold } else { ReferenceMode::Track })
            }
            None => (p_w_ee, zero, zero, zero, ReferenceMode::Damp),
        };
        self.out.diagnostics.mode = mode;

        let prm = &self.params;
        self.qp.clear_cost();
        // EE position (eq. 13), clamped to the acceleration bound per axis.
        let e_p = r_p - p_w_ee;
        let e_v = r_v - v_w_ee;
        let mut ydd_p = Vector3::zeros();
        let mut clamped = false;
        let a_max = prm.ee_acceleration_limit_m_per_s2;
        for i in 0..3 {
            let a = r_a[i] + prm.position.kp_per_s2[i] * e_p[i] + prm.position.kd_per_s[i] * e_v[i];
            clamped |= a.abs() > a_max;
            ydd_p[i] = a.clamp(-a_max, a_max);
        }
        let mut j_pos = SMatrix::<f64, 3, NV>::zeros();
        let mut j_rot = SMatrix::<f64, 3, NV>::zeros();
        j_pos.copy_from(&self.j_ee.fixed_rows::<3>(0));
        j_rot.copy_from(&self.j_ee.fixed_rows::<3>(3));
        self.qp.add_task(&j_pos, &jdot_v.fixed_rows::<3>(0).into_owned(), &ydd_p, &prm.position.weight.into());
        // EE orientation: identity target; error as the rotation vector of R_des R^T (world).
        let e_r = pose.rotation.inverse().scaled_axis();
        let ydd_r =
            Vector3::from_fn(|i, _| prm.orientation.kp_per_s2[i] * e_r[i] - prm.orientation.kd_per_s[i] * w_w_ee[i]);
        self.qp.add_task(&j_rot, &jdot_v.fixed_rows::<3>(3).into_owned(), &ydd_r, &prm.orientation.weight.into());
        // Joint objective.
        let jo = &prm.joint;
        let mut j_joint = SMatrix::<f64, 1, NV>::zeros();
        j_joint[jo.joint_index] = 1.0;
        let e_j = jo.target_rad - q[jo.joint_index];
        let ydd_j = SVector::<f64, 1>::new(jo.kp_per_s2 * e_j - jo.kd_per_s * v[jo.joint_index]);
        self.qp.add_task(&j_joint, &SVector::zeros(), &ydd_j, &SVector::<f64, 1>::new(jo.weight));
        self.qp.add_acceleration_regularization(prm.acceleration_regularization);
        // EE force.
        self.qp.j_lambda = j_pos;
        self.qp.lambda_des = if prm.force.enabled { r_f } else { Vector3::zeros() };

        let d = &mut self.out.diagnostics;
        d.p_w_ee = p_w_ee.into();
        d.p_des_w_ee = r_p.into();
        d.position_error_m = e_p.into();
        d.velocity_error_m_per_s = e_v.into();
        d.orientation_error_rad = UnitQuaternion::identity().angle_to(&pose.rotation);
        d.joint_error_rad = e_j;
        d.acceleration_clamped = clamped;
        d.lambda_des = self.qp.lambda_des.into();
    }

    /// This tick's torque box (and, before the first tick, the fallback's): the joint limits,
    /// within `torque_step_limit_nm` of the previous command (none before the first).
    fn set_torque_bounds(&mut self) {
        for i in 0..NV {
            let lim = self.params.torque_limit_nm[i];
            let (mut lo, mut hi) = (-lim, lim);
            if let (Some(step), Some(prev)) = (self.params.torque_step_limit_nm, self.last_tau) {
                lo = lo.max(prev[i] - step);
                hi = hi.min(prev[i] + step);
            }
            self.qp.u_min[i] = lo;
            self.qp.u_max[i] = hi;
        }
    }

    /// Sends the previous command again; before any command exists, gravity compensation
    /// (`g(q)` clamped to the limits, if q is finite; else zero).
    fn fallback(&mut self, state: &JointState, status: OscStatus) {
        self.dense.reset_warm_start();
        self.out.status = status;
        self.out.tau = match self.last_tau {
            Some(tau) => tau,
            None => {
                let mut tau = [0.0; NV];
                let finite = state.q.iter().all(|x| x.is_finite());
                if finite && let Ok(g) = gravity(&self.model, &mut self.data, &state.q) {
                    for i in 0..NV {
                        tau[i] = g[i].clamp(self.qp.u_min[i], self.qp.u_max[i]);
                    }
                }
                tau
            }
        };
    }

    /// Total joint torque `u` of the last QP solution (7), N m (including gravity).
    pub fn last_qp_torque(&self) -> Vector7 {
        self.sol.u
    }

    /// Takes `tau` as the previous command (the torque-rate bound's reference and the
    /// fallback's), e.g. when this controller takes over from another one of a gain schedule.
    pub fn continue_from(&mut self, tau: [f64; NV]) {
        self.last_tau = Some(tau);
    }

    /// Forgets the previous command (e.g. after a restart).
    pub fn reset(&mut self) {
        self.last_tau = None;
        self.dense.reset_warm_start();
    }
}
