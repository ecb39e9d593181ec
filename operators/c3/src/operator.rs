//! The `c3` operator: LCS state and target in, C3 plans out (30-200 Hz, any machine).

use std::time::{Duration, Instant};

use crate::dynamics::I_P_EE;
use crate::qp::QpStatus;
use crate::{C3Controller, C3Params, PlantModel, Scene, SolveStatus, TrayInertia};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
use palmflow_messages::{C3Diagnostics, C3Plan, LcsParts, LcsState, SolveStatus as PlanStatus, Target};
use serde::{Deserialize, Serialize};

/// Where the solve time used for latency compensation comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolveTime {
    /// The graph's clock decides (default): modelled in lockstep, measured in real time.
    Auto,
    /// `latency_ms`: the modelled delay (lockstep simulation: deterministic).
    Modelled,
    /// The measured wall time of the previous solve (realtime graphs, hardware).
    Measured,
}

/// Parameters of the `c3` operator.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct C3OpParams {
    /// C3 parameter file (paper Table III / IV terms), relative to the graph file's folder.
    /// Default `params/c3_tray.yaml`.
    pub file: String,
    /// Modelled computation delay, ms: in `clock: lockstep` a plan solved from the state at `t`
    /// is delivered at `t + latency_ms`, and the operator is busy until then. Default 10.
    pub latency_ms: f64,
    /// Solve time fed to C3's latency compensation: `auto` (default: `modelled` in lockstep
    /// graphs, where computation takes no graph time, `measured` in realtime ones), `modelled`
    /// or `measured`.
    pub solve_time: SolveTime,
    /// Scene file whose `tray` (URDF and payloads) is C3's object model (and whose `robot.urdf`
    /// gives the EE disk's mass and radius): point it at the simulator's scene to model its
    /// payloads, leave the default to leave them unmodelled. Relative to the graph file's folder.
    /// Default `models/scenes/tray_supports.yaml` (the paper's tray: the same LCS as the built-in
    /// model).
    pub object_scene: String,
    /// How the tray's own body is modelled: `uniform_cylinder` (the URDF mass spread over its
    /// collision cylinder, as the paper) or `urdf` (the URDF `<inertial>` as written). Default
    /// `uniform_cylinder`.
    pub tray_inertia: TrayInertia,
    /// EE speed of the free motion planned for a releasing target (the task's release after the
    /// place, `Target::release`), m/s. Default 0.1.
    pub release_speed_mps: f64,
    /// The supports' contact points in C3's model this much below the supports' tops, m (a
    /// gap the LCS sees between the resting tray and them; negative: above). Default 0 (the
    /// simulator's geometry).
    pub support_gap_m: f64,
    /// Least time between the states of two solves, ms: a state newer than the last solved one
    /// by less is skipped. Default 0 (every state C3 is free for: in real time as fast as it
    /// solves). The paper's authors got plans at 30-60 Hz; a lockstep graph solves every
    /// `latency_ms` of graph time.
    pub min_period_ms: f64,
}

impl Default for C3OpParams {
    fn default() -> Self {
        Self {
            file: "params/c3_tray.yaml".into(),
            latency_ms: 10.0,
            solve_time: SolveTime::Auto,
            object_scene: "models/scenes/tray_supports.yaml".into(),
            tray_inertia: TrayInertia::UniformCylinder,
            release_speed_mps: 0.1,
            support_gap_m: 0.0,
            min_period_ms: 0.0,
        }
    }
}

impl Params for C3OpParams {
    fn validate(&self, check: &mut ParamCheck) {
        check.in_range("latency_ms", self.latency_ms, 0.0, 1000.0);
        check.in_range("release_speed_mps", self.release_speed_mps, 1e-3, 1.0);
        check.in_range("support_gap_m", self.support_gap_m, -0.02, 0.02);
        check.in_range("min_period_ms", self.min_period_ms, 0.0, 1000.0);
    }
}

/// Ports: `state` (LcsState) and `target` (Target) in; `plan` (C3Plan) and `diagnostics`
/// (C3Diagnostics: wall solve time, failures) out. A failed solve publishes no plan (the loop
/// keeps the last one) and is counted.
pub struct C3Op {
    c3: C3Controller,
    params: C3OpParams,
    state: Input<LcsState>,
    target: Input<Target>,
    plan: Output<C3Plan>,
    diagnostics: Output<C3Diagnostics>,
    last_solve_s: f64,
    /// Latency compensation uses the previous solve's wall time (else `latency_ms`).
    measured_solve_time: bool,
    failures: u64,
    /// Stamp of the last state solved from, ns (the `min_period_ms` spacing).
    last_state_ns: Option<u64>,
}

palmflow_api::ports! {
    /// The `C3Op` kind's ports.
    pub struct C3Ports {
        inputs {
            state: LcsState,
            target: Target,
        }
        outputs {
            plan: C3Plan,
            diagnostics: C3Diagnostics,
        }
    }
}

impl Operator for C3Op {
    type Params = C3OpParams;
    type Ports = C3Ports;

    fn new(p: C3OpParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let err = |message: String| OperatorError::Setup { operator: setup.operator_name().into(), message };
        let params = C3Params::from_yaml_file(&setup.resolve_path(&p.file)).map_err(|e| {
            err(format!("params.file `{}`: {e} (relative paths are taken from the graph file's folder)", p.file))
        })?;
        let model = PlantModel::from_scene_file(&setup.resolve_path(&p.object_scene), p.tray_inertia).map_err(|e| {
            err(format!(
                "params.object_scene `{}`: {e} (relative paths are taken from the graph file's folder)",
                p.object_scene
            ))
        })?;
        let scene = Scene::for_model(params.scene, &model).with_static_gap(p.support_gap_m);
        let c3 = C3Controller::with_model(params, scene, &model).map_err(|e| err(e.to_string()))?;
        let state = ports.state;
        setup.trigger_on(&state);
        setup.set_latency(Duration::from_secs_f64(p.latency_ms * 1e-3));
        let measured_solve_time = match p.solve_time {
            SolveTime::Auto => setup.realtime(),
            SolveTime::Measured => true,
            SolveTime::Modelled => false,
        };
        Ok(Self {
            c3,
            last_solve_s: p.latency_ms * 1e-3,
            measured_solve_time,
            params: p,
            state,
            target: ports.target,
            plan: ports.plan,
            diagnostics: ports.diagnostics,
            failures: 0,
            last_state_ns: None,
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let (Some(state), Some(target)) = (io.read(&self.state), io.read(&self.target)) else { return Ok(()) };
        let (x, x_des, t_state_ns, release) = (state.x, target.x_des, state.stamp_ns, target.release);
        let period_ns = (self.params.min_period_ms * 1e6) as u64;
        if self.last_state_ns.is_some_and(|last| t_state_ns < last.saturating_add(period_ns)) {
            return Ok(());
        }
        self.last_state_ns = Some(t_state_ns);
        let solve_time_s = if self.measured_solve_time { self.last_solve_s } else { self.params.latency_ms * 1e-3 };
        let started = Instant::now();
        let t_state_s = io.secs(t_state_ns);
        let result = if release {
            self.c3.release(&x, x_des.p_ee(), t_state_s, solve_time_s, self.params.release_speed_mps)
        } else {
            self.c3.step(&x, &x_des, t_state_s, solve_time_s)
        };
        let wall_s = started.elapsed().as_secs_f64();
        self.last_solve_s = wall_s;
        let status = match &result {
            Ok(plan) => plan_status(&plan.status),
            Err(_) => PlanStatus::BadInput,
        };
        let plan = match result {
            Ok(plan) if plan.status.has_plan() => Some(plan),
            Ok(_) | Err(_) => None,
        };
        self.failures += plan.is_none() as u64;
        let d = io.write(&self.diagnostics);
        d.stamp_ns = t_state_ns;
        d.wall_solve_s = wall_s;
        d.failures = self.failures;
        d.status = status;
        d.x0_ee_offset_m =
            plan.as_ref().map_or(0.0, |p| (I_P_EE..I_P_EE + 3).map(|i| (p.x0[i] - x[i]).powi(2)).sum::<f64>().sqrt());
        d.x0_clamped = plan.as_ref().is_some_and(|p| p.x0_clamped);
        let Some(plan) = plan else { return Ok(()) };
        let (nh, m) = (plan.u.ncols(), plan.lambda.nrows());
        let t0_ns = io.ns_at(plan.t0_s);
        let msg = io.write(&self.plan);
        msg.stamp_ns = t_state_ns;
        msg.t0_ns = t0_ns;
        msg.dt_s = plan.dt_s;
        // Knots 0..=N: the final state gets the last input (the plan ends there).
        msg.n_knots = (nh + 1) as u32;
        msg.x.clear();
        msg.u.clear();
        msg.lambda.clear();
        for k in 0..=nh {
            let mut xk = [0.0; 19];
            xk.iter_mut().enumerate().for_each(|(i, v)| *v = plan.x[(i, k)]);
            msg.x.push(xk);
            let ku = k.min(nh - 1);
            msg.u.push([plan.u[(0, ku)], plan.u[(1, ku)], plan.u[(2, ku)]]);
        }
        for k in 0..nh {
            msg.lambda.extend((0..m).map(|i| plan.lambda[(i, k)]));
        }
        msg.n_lambda = m as u32;
        msg.solve_time_s = solve_time_s;
        // ADMM runs exactly admm_iterations (no early stop), so this is the count that ran.
        msg.iterations = self.c3.params().admm_iterations as u32;
        msg.status = status;
        Ok(())
    }
}

/// The wire status of a C3 solve, one for one (a failed QP keeps its own reason).
fn plan_status(s: &SolveStatus) -> PlanStatus {
    match s {
        SolveStatus::Solved => PlanStatus::Solved,
        SolveStatus::ProjectionNodeLimit => PlanStatus::NodeLimit,
        SolveStatus::ProjectionInfeasible => PlanStatus::Infeasible,
        SolveStatus::QpFailed(q) => match q {
            QpStatus::Solved => PlanStatus::Solved,
            QpStatus::Infeasible => PlanStatus::Infeasible,
            QpStatus::MaxIterations => PlanStatus::MaxIterations,
            QpStatus::NumericalError => PlanStatus::NumericalError,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_solve_status_reaches_the_wire_with_its_own_reason() {
        let cases = [
            (SolveStatus::Solved, PlanStatus::Solved),
            (SolveStatus::ProjectionNodeLimit, PlanStatus::NodeLimit),
            (SolveStatus::ProjectionInfeasible, PlanStatus::Infeasible),
            (SolveStatus::QpFailed(QpStatus::Infeasible), PlanStatus::Infeasible),
            (SolveStatus::QpFailed(QpStatus::MaxIterations), PlanStatus::MaxIterations),
            (SolveStatus::QpFailed(QpStatus::NumericalError), PlanStatus::NumericalError),
        ];
        for (s, wire) in cases {
            assert_eq!(plan_status(&s), wire, "{s:?}");
        }
    }
}
