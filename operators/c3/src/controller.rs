//! The tray-task C3 controller: LCS at the measured state, latency compensation, C3 solve, plan.
//!
//! Per call ([`C3Controller::step`]):
//! 1. check `x` (19, finite, unit quaternion) and `x_des` (19);
//! 2. filter the solve time: `tau_bar <- (1 - alpha) tau + alpha tau_bar` (`tau` = the caller's
//!    measured or modelled solve time, s; no wall clock here);
//! 3. build the LCS at the measured `x` (with the tray's angular and linear velocity set to 0 if
//!    `zero_object_velocity`: the authors' code never estimated them and published zeros, so both
//!    their LCS and their `x0` had them zero);
//! 4. `x0 = x` (same zeroing), except (if enabled, the EE moves faster than `min_ee_speed` and a previous plan
//!    exists) the EE part is the previous plan interpolated at `t_state + tau_bar`, clamped to
//!    `p_meas +- a dt^2`, `v_meas +- a dt`;
//! 5. C3 solve; plan knot `k` at time `t_state + tau_bar + k dt`.

use nalgebra::{DMatrix, DVector};

use crate::admm::{AdmmOptions, C3Solver, SolveStatus, consensus_kind};
use crate::dynamics::{I_P_EE, I_V_EE, I_V_TRAY, I_W_TRAY, NU, NX};
use crate::error::C3Error;
use crate::lcs::{Lcs, LcsFactory, RAYS_PER_CONTACT, check_state};
use crate::params::C3Params;
use crate::plant::PlantModel;
use crate::qp::{QpWeights, StateBound};
use crate::scene::{GRAVITY, Scene};

/// A C3 plan. Knot `k` is at `t_s[k] = t0_s + k dt_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Outcome; when `!status.has_plan()` the plan holds `x0` with zero input and forces.
    pub status: SolveStatus,
    /// Time of knot 0, s (`t_state + tau_bar`).
    pub t0_s: f64,
    /// Knot spacing, s.
    pub dt_s: f64,
    /// Planned states, 19 x (N+1) (final QP).
    pub x: DMatrix<f64>,
    /// Planned EE forces `u` (the arm's force on the EE, N, world), 3 x N (last projection).
    pub u: DMatrix<f64>,
    /// Planned contact forces in newtons (edge multipliers of the friction pyramid), m x N.
    pub lambda: DMatrix<f64>,
    /// The initial state used (after latency compensation), 19.
    pub x0: DVector<f64>,
    /// The latency compensation's EE prediction hit its clamp (`p_meas +- a dt^2` or
    /// `v_meas +- a dt`) on some axis: C3 planned from the clamp's edge, not from the prediction.
    pub x0_clamped: bool,
    /// Filtered solve time used, s.
    pub tau_bar_s: f64,
    /// MIQP branch-and-bound nodes of this solve (0 for C3+).
    pub miqp_nodes: usize,
}

impl Plan {
    fn new(nh: usize, m: usize) -> Plan {
        Plan {
            status: SolveStatus::Solved,
            t0_s: 0.0,
            dt_s: 0.0,
            x: DMatrix::zeros(NX, nh + 1),
            u: DMatrix::zeros(NU, nh),
            lambda: DMatrix::zeros(m, nh),
            x0: DVector::zeros(NX),
            x0_clamped: false,
            tau_bar_s: 0.0,
            miqp_nodes: 0,
        }
    }

    /// State at time `t_s` by linear interpolation between knots (clamped to the plan's span).
    pub fn state_at(&self, t_s: f64, i: usize) -> f64 {
        let nk = self.x.ncols();
        let s = ((t_s - self.t0_s) / self.dt_s).clamp(0.0, (nk - 1) as f64);
        let j = (s.floor() as usize).min(nk - 2);
        let w = s - j as f64;
        (1.0 - w) * self.x[(i, j)] + w * self.x[(i, j + 1)]
    }

    /// Total force of contact `c` (sum of its pyramid edges `J_c^T lambda`, world) is not stored;
    /// this returns the sum of its edge multipliers at knot `k` (= its normal force, N).
    pub fn normal_force(&self, contact: usize, k: usize) -> f64 {
        (0..RAYS_PER_CONTACT).map(|r| self.lambda[(RAYS_PER_CONTACT * contact + r, k)]).sum()
    }
}

/// Builds the ADMM options of the tray task from parameters.
pub fn admm_options(params: &C3Params, m: usize) -> AdmmOptions {
    let n = NX;
    let nq = 10;
    let mut q = DVector::zeros(n);
    for i in 0..nq {
        q[i] = params.w_Q * params.Q_q[i];
    }
    for i in 0..(n - nq) {
        q[nq + i] = params.w_Q * params.Q_v[i];
    }
    let blocks = |b: &crate::params::BlockWeights| {
        let mut x = DVector::zeros(n);
        for i in 0..n {
            x[i] = if i < nq { b.q } else { b.v };
        }
        x
    };
    let qp = QpWeights {
        horizon: params.N,
        q,
        r: DVector::from_iterator(NU, params.R.iter().map(|r| r * params.w_R)),
        gamma: params.gamma,
        g_x: blocks(&params.w_G),
        g_lambda: DVector::from_element(m, params.w_G.lambda),
        g_u: DVector::from_element(NU, params.w_G.u),
        g_eta: DVector::from_element(m, params.g_eta()),
        u_min: DVector::from_column_slice(&params.u_min),
        u_max: DVector::from_column_slice(&params.u_max),
        state_bounds: (0..3)
            .map(|i| StateBound { index: I_P_EE + i, lo: params.q_ee_min[i], hi: params.q_ee_max[i] })
            .collect(),
        consensus: consensus_kind(params.projection),
    };
    AdmmOptions {
        rho: params.rho,
        admm_iterations: params.admm_iterations,
        projection: params.projection,
        backend: params.qp_backend,
        qp,
        u_x: blocks(&params.w_U),
        u_lambda: DVector::from_element(m, params.w_U.lambda),
        u_u: DVector::from_element(NU, params.w_U.u),
        u_eta: DVector::from_element(m, params.u_eta()),
        miqp: params.miqp.clone(),
        warm_start: params.warm_start,
    }
}

/// The C3 controller of the tray scenes (model, workspace and warm starts; see the module doc).
#[derive(Clone, Debug)]
pub struct C3Controller {
    params: C3Params,
    factory: LcsFactory,
    lcs: Lcs,
    solver: C3Solver,
    tau_bar: Option<f64>,
    x_meas: DVector<f64>,
    x0: DVector<f64>,
    x_des: DVector<f64>,
    plan: Plan,
    have_plan: bool,
    /// The release's line: when it began (s), from where and to where (world, m).
    release_line: Option<(f64, [f64; 3], [f64; 3])>,
}

impl C3Controller {
    /// [`C3Controller::with_model`] with the paper's EE and tray ([`PlantModel::default`]).
    pub fn new(params: C3Params, scene: Scene) -> Result<C3Controller, C3Error> {
        C3Controller::with_model(params, scene, &PlantModel::default())
    }

    /// Validates `params` against `scene` and `model` (EE and object: masses, inertia, contact
    /// cylinder; e.g. [`PlantModel::from_scene_file`]) and sizes every buffer. Build `scene` with
    /// the same EE ([`Scene::for_model`]).
    pub fn with_model(params: C3Params, scene: Scene, model: &PlantModel) -> Result<C3Controller, C3Error> {
        params.validate()?;
        if params.scene != scene.kind {
            return Err(C3Error::Param {
                field: "scene".into(),
                rule: format!("must match the scene passed to C3Controller::new ({:?})", scene.kind),
                value: format!("{:?}", params.scene),
            });
        }
        let factory = LcsFactory::with_model(model, &scene, &params.mu, params.dt)?;
        let m = factory.m();
        let lcs = factory.empty_lcs();
        let mut solver = C3Solver::new(admm_options(&params, m), NX, m, NU);
        // The input-change penalty starts from holding the EE against gravity.
        solver.set_u_bar(&DVector::from_column_slice(&[0.0, 0.0, -model.ee.mass * GRAVITY[2]]));
        let nh = params.N;
        Ok(C3Controller {
            factory,
            lcs,
            solver,
            tau_bar: None,
            x_meas: DVector::zeros(NX),
            x0: DVector::zeros(NX),
            x_des: DVector::zeros(NX),
            plan: Plan::new(nh, m),
            have_plan: false,
            release_line: None,
            params,
        })
    }

    /// The EE and object model of the LCS.
    pub fn model(&self) -> &PlantModel {
        self.factory.model()
    }

    /// Parameters.
    pub fn params(&self) -> &C3Params {
        &self.params
    }

    /// The LCS of the last step.
    pub fn lcs(&self) -> &Lcs {
        &self.lcs
    }

    /// The last plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The ADMM solver (its final QP, warm-start state).
    pub fn solver(&self) -> &C3Solver {
        &self.solver
    }

    /// Forgets warm starts, the previous plan and the solve-time filter.
    pub fn reset(&mut self) {
        self.solver.reset_warm_start();
        let m_ee = self.factory.model().ee.mass;
        self.solver.set_u_bar(&DVector::from_column_slice(&[0.0, 0.0, -m_ee * GRAVITY[2]]));
        self.tau_bar = None;
        self.have_plan = false;
    }

    /// One MPC step. `x`: measured state (19, layout of [`crate::dynamics`]); `x_des`: target
    /// (19); `t_state_s`: the state's timestamp, s; `solve_time_s`: measured or modelled solve
    /// time, s (>= 0). Errors on bad input; algorithm outcomes are in `Plan::status`.
    pub fn step(&mut self, x: &[f64], x_des: &[f64], t_state_s: f64, solve_time_s: f64) -> Result<&Plan, C3Error> {
        check_state(x)?;
        if x_des.len() != NX {
            return Err(C3Error::Dimension { what: "target x_des", expected: NX, found: x_des.len() });
        }
        if x_des.iter().any(|v| !v.is_finite()) {
            return Err(C3Error::NonFinite { what: "target x_des" });
        }
        if !t_state_s.is_finite() || !solve_time_s.is_finite() || solve_time_s < 0.0 {
            return Err(C3Error::NonFinite { what: "t_state_s / solve_time_s (finite, solve time >= 0)" });
        }
        self.release_line = None;
        let alpha = self.params.latency.solve_time_filter_alpha;
        let tau = match self.tau_bar {
            None => solve_time_s,
            Some(tb) => (1.0 - alpha) * solve_time_s + alpha * tb,
        };
        self.tau_bar = Some(tau);
        self.x_meas.copy_from_slice(x);
        if self.params.zero_object_velocity {
            // The authors' estimator publishes the tray pose with zero velocity.
            for i in (I_W_TRAY..I_W_TRAY + 3).chain(I_V_TRAY..I_V_TRAY + 3) {
                self.x_meas[i] = 0.0;
            }
        }
        self.x_des.copy_from_slice(x_des);
        self.factory.build(self.x_meas.as_slice(), &mut self.lcs)?;
        self.x0.copy_from(&self.x_meas);
        let lat = &self.params.latency;
        let v_meas = (x[I_V_EE].powi(2) + x[I_V_EE + 1].powi(2) + x[I_V_EE + 2].powi(2)).sqrt();
        let mut clamped = false;
        if lat.use_predicted_x0 && self.have_plan && self.plan.status.has_plan() && v_meas > lat.min_ee_speed {
            let dt = self.params.dt;
            let t = t_state_s + tau;
            let (dp, dv) = (lat.max_accel * dt * dt, lat.max_accel * dt);
            for i in 0..3 {
                let p = self.plan.state_at(t, I_P_EE + i);
                let v = self.plan.state_at(t, I_V_EE + i);
                self.x0[I_P_EE + i] = p.clamp(x[I_P_EE + i] - dp, x[I_P_EE + i] + dp);
                self.x0[I_V_EE + i] = v.clamp(x[I_V_EE + i] - dv, x[I_V_EE + i] + dv);
                clamped |= (p - x[I_P_EE + i]).abs() > dp || (v - x[I_V_EE + i]).abs() > dv;
            }
        }
        let status = self.solver.solve(&self.lcs, &self.x0, &self.x_des);
        let s = self.lcs.lambda_scale;
        let plan = &mut self.plan;
        plan.status = status;
        plan.t0_s = t_state_s + tau;
        plan.dt_s = self.params.dt;
        plan.x.copy_from(&self.solver.plan_x);
        plan.u.copy_from(&self.solver.plan_u);
        plan.lambda.copy_from(&self.solver.plan_lambda);
        plan.lambda.scale_mut(s);
        plan.x0.copy_from(&self.x0);
        plan.x0_clamped = clamped;
        plan.tau_bar_s = tau;
        plan.miqp_nodes = self.solver.miqp_nodes;
        let finite = plan.x.iter().chain(plan.u.iter()).chain(plan.lambda.iter()).all(|v| v.is_finite());
        if !finite {
            // Never hand out NaN: hold x0.
            for k in 0..plan.x.ncols() {
                plan.x.column_mut(k).copy_from(&self.x0);
            }
            plan.u.fill(0.0);
            plan.lambda.fill(0.0);
            plan.status = SolveStatus::QpFailed(crate::qp::QpStatus::NumericalError);
        }
        self.have_plan = true;
        Ok(&self.plan)
    }

    /// A free EE motion instead of a contact plan (the task's release, after the place): the
    /// knots take the EE along one straight line, from its position when the release began
    /// (the first call since a contact plan) toward `p_ee_target` (world, m) at `speed_mps`,
    /// stopping there; the tray's state is held as measured; the input only
    /// carries the EE's own weight (`u = -m_ee g`: no force on the tray) and no contact force.
    /// The plan starts at `t_state_s + solve_time_s` like a C3 plan; warm starts are kept.
    pub fn release(
        &mut self,
        x: &[f64],
        p_ee_target: [f64; 3],
        t_state_s: f64,
        solve_time_s: f64,
        speed_mps: f64,
    ) -> Result<&Plan, C3Error> {
        check_state(x)?;
        if p_ee_target.iter().any(|v| !v.is_finite()) {
            return Err(C3Error::NonFinite { what: "release target p_ee" });
        }
        if !(t_state_s.is_finite() && solve_time_s.is_finite() && solve_time_s >= 0.0 && speed_mps > 0.0) {
            return Err(C3Error::NonFinite { what: "t_state_s / solve_time_s / speed_mps (finite, >= 0, speed > 0)" });
        }
        let dt = self.params.dt;
        // One line for the whole release, from where the EE was when it began: knots anchored
        // to each new measured EE would carry the EE's own momentum into its setpoint (with
        // soft lateral gains the EE then drifted out of the workspace).
        let p_now: [f64; 3] = std::array::from_fn(|i| x[I_P_EE + i]);
        let (t_start, p_start, _) = match self.release_line {
            Some(line) if line.2 == p_ee_target => line,
            _ => *self.release_line.insert((t_state_s, p_now, p_ee_target)),
        };
        let plan = &mut self.plan;
        let d: [f64; 3] = std::array::from_fn(|i| p_ee_target[i] - p_start[i]);
        let dist = d.iter().map(|v| v * v).sum::<f64>().sqrt();
        let dir: [f64; 3] = std::array::from_fn(|i| if dist > 0.0 { d[i] / dist } else { 0.0 });
        for k in 0..plan.x.ncols() {
            let t = (t_state_s - t_start + solve_time_s + k as f64 * dt).max(0.0);
            let s = (speed_mps * t).min(dist);
            let moving = speed_mps * t < dist;
            let mut col = plan.x.column_mut(k);
            col.copy_from_slice(x);
            for i in 0..3 {
                col[I_P_EE + i] = p_start[i] + dir[i] * s;
                col[I_V_EE + i] = if moving { dir[i] * speed_mps } else { 0.0 };
            }
        }
        let m_ee = self.factory.model().ee.mass;
        for k in 0..plan.u.ncols() {
            for i in 0..3 {
                plan.u[(i, k)] = -m_ee * GRAVITY[i];
            }
        }
        plan.lambda.fill(0.0);
        plan.status = SolveStatus::Solved;
        plan.t0_s = t_state_s + solve_time_s;
        plan.dt_s = dt;
        plan.x0.copy_from_slice(x);
        plan.x0_clamped = false;
        plan.tau_bar_s = solve_time_s;
        plan.miqp_nodes = 0;
        self.have_plan = true;
        Ok(&self.plan)
    }
}
