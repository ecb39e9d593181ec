//! The `trajectory` operator (control loop): C3 plans in, the OSC's EE setpoint of every tick out.

use crate::{EeSample, PlanView, TrajectoryGenerator, TrajectoryMode, TrajectoryParams};
use palmflow_api::stats::Histogram;
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, RunEnd, Setup};
use palmflow_messages::{C3Plan, EeSetpoint, LcsParts, LcsState};

impl Params for TrajectoryParams {
    /// The generator's own rules, all of them (one set of rules: [`TrajectoryParams::issues`]).
    fn validate(&self, check: &mut ParamCheck) {
        for e in self.issues() {
            check.require(false, e.field, e.rule, e.value);
        }
    }
}

/// The spans in which the trajectory held because its plan had expired (run seconds): the first
/// [`Holds::KEPT`] spans, and how many there were. Allocated once.
struct Holds {
    spans: Vec<[f64; 2]>,
    count: u64,
    open_since: Option<f64>,
    last_s: f64,
}

impl Holds {
    const KEPT: usize = 32;

    fn new() -> Self {
        Self { spans: Vec::with_capacity(Self::KEPT), count: 0, open_since: None, last_s: 0.0 }
    }

    /// The mode at `t_s`.
    fn at(&mut self, t_s: f64, expired: bool) {
        self.last_s = t_s;
        match (self.open_since, expired) {
            (None, true) => {
                self.open_since = Some(t_s);
                self.count += 1;
            }
            (Some(t0), false) => {
                self.open_since = None;
                if self.spans.len() < Self::KEPT {
                    self.spans.push([t0, t_s]);
                }
            }
            _ => {}
        }
    }
}

/// Ports: `plan` (C3Plan, optional) and `state` (LcsState) in; `setpoint` (EeSetpoint, every
/// tick that has a state) out.
pub struct TrajectoryOp {
    generator: TrajectoryGenerator,
    plan: Input<C3Plan>,
    state: Input<LcsState>,
    out: Output<EeSetpoint>,
    /// Ages of the plans as they reach the loop (now minus the stamp of the state they were
    /// solved from), ns, in 0.1 ms bins up to 1 s.
    ages: Histogram,
    holds: Holds,
}

/// Writes the command of this tick into the message.
fn to_message(c: &EeSample, hold: bool, msg: &mut EeSetpoint) {
    msg.p = c.p.into();
    msg.v = c.v.into();
    msg.a = c.a.into();
    msg.f = c.f.into();
    msg.hold = hold;
}

palmflow_api::ports! {
    /// The `TrajectoryOp` kind's ports.
    pub struct TrajectoryPorts {
        inputs {
            plan: C3Plan => optional,
            state: LcsState,
        }
        outputs {
            setpoint: EeSetpoint,
        }
    }
}

impl Operator for TrajectoryOp {
    type Params = TrajectoryParams;
    type Ports = TrajectoryPorts;

    fn new(params: TrajectoryParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let generator = TrajectoryGenerator::new(params)
            .map_err(|e| OperatorError::Setup { operator: setup.operator_name().into(), message: e.to_string() })?;
        Ok(Self {
            generator,
            plan: ports.plan,
            state: ports.state,
            out: ports.setpoint,
            ages: Histogram::new(100_000, 10_000),
            holds: Holds::new(),
        })
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let now_ns = io.now_ns();
        let now = io.secs(now_ns);
        let Some(state) = io.read(&self.state) else { return Ok(()) };
        let p_ee = state.x.p_ee();
        if let Some(plan) = io.read_fresh(&self.plan) {
            self.ages.add(now_ns.saturating_sub(plan.stamp_ns));
            // C3 alone compensates its latency: it stamps knot 0 at `t_state + tau_bar` (its
            // filtered solve time), so the knots are taken as they are.
            let view = PlanView { t0_s: io.secs(plan.t0_ns), dt_s: plan.dt_s, x: &plan.x, u: &plan.u };
            // A rejected plan is counted by the generator; the previous trajectory stays.
            let _ = self.generator.on_plan(&view, now);
        }
        let command = self.generator.update(now, p_ee);
        let hold = self.generator.mode() != TrajectoryMode::Tracking;
        self.holds.at(now, self.generator.mode() == TrajectoryMode::Expired);
        let msg = io.write(&self.out);
        msg.stamp_ns = now_ns;
        to_message(&command, hold, msg);
        Ok(())
    }

    /// Plans taken and rejected (by reason) at the door, for the run summary.
    fn report(&mut self, _run: &RunEnd) -> Option<serde_json::Value> {
        let g = &self.generator;
        let rejected: serde_json::Map<String, serde_json::Value> =
            crate::PlanError::KINDS.iter().zip(g.rejections()).map(|(k, n)| ((*k).to_string(), (*n).into())).collect();
        let a = &self.ages;
        let ms = |ns: u64| ns as f64 * 1e-6;
        let age = (a.count() > 0).then(|| {
            serde_json::json!({ "plans": a.count(), "p50": ms(a.quantile(0.5)), "p99": ms(a.quantile(0.99)), "max": ms(a.max()) })
        });
        // Spans of holds on an expired plan, run seconds; a hold still on at the end ends there.
        let h = &self.holds;
        let mut spans: Vec<[f64; 2]> = h.spans.clone();
        if let Some(t0) = h.open_since
            && spans.len() < Holds::KEPT
        {
            spans.push([t0, h.last_s]);
        }
        let first: serde_json::Map<String, serde_json::Value> = crate::PlanError::KINDS
            .iter()
            .zip(g.first_rejections())
            .filter_map(|(k, e)| e.as_ref().map(|e| ((*k).to_string(), e.to_string().into())))
            .collect();
        Some(serde_json::json!({
            "plans_accepted": g.plans_accepted(),
            "plans_rejected": rejected,
            "first_rejection": first,
            "plan_age_ms": age,
            "expired_holds": h.count,
            "expired_hold_spans_s": spans,
        }))
    }
}
