//! The `task` operator: LCS state in; the C3 target and the task status out.

use crate::{TaskParams, TaskSequencer};
use palmflow_api::{Input, Io, Operator, OperatorError, Output, ParamCheck, Params, Setup};
use palmflow_messages::{LcsState, TASK_MAX_TARGETS, Target, TaskOutcome, TaskStatus};

impl Params for TaskParams {
    fn validate(&self, check: &mut ParamCheck) {
        if let Err(e) = TaskParams::validate(self) {
            check.require(false, &e.field, e.rule, e.value);
        }
        check.require(
            self.targets.len() <= TASK_MAX_TARGETS,
            "targets",
            "at most 8 targets a cycle fit the status message",
            self.targets.len(),
        );
    }
}

/// Ports: `state` (LcsState) in; `target` (Target) and `status` (TaskStatus) out.
pub struct TaskOp {
    seq_fsm: TaskSequencer,
    state: Input<LcsState>,
    target: Output<Target>,
    status: Output<TaskStatus>,
}

palmflow_api::ports! {
    /// The `TaskOp` kind's ports.
    pub struct TaskPorts {
        inputs {
            state: LcsState,
        }
        outputs {
            target: Target,
            status: TaskStatus,
        }
    }
}

impl Operator for TaskOp {
    type Params = TaskParams;
    type Ports = TaskPorts;

    fn new(params: TaskParams, ports: Self::Ports, setup: &mut Setup) -> Result<Self, OperatorError> {
        let seq_fsm = TaskSequencer::new(params)
            .map_err(|e| OperatorError::Setup { operator: setup.operator_name().into(), message: e.to_string() })?;
        Ok(Self { seq_fsm, state: ports.state, target: ports.target, status: ports.status })
    }

    fn start(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        // Publish the first target right away so C3 can start before the first state.
        let (x_des, now_ns) = (self.seq_fsm.output().x_des, io.now_ns());
        let first = self.seq_fsm.params().targets[0];
        let t = io.write(&self.target);
        t.stamp_ns = now_ns;
        t.x_des = x_des;
        t.idle_s = first.idle_s;
        t.yaw_deg = first.yaw_deg;
        Ok(())
    }

    fn tick(&mut self, io: &mut Io) -> Result<(), OperatorError> {
        let now_ns = io.now_ns();
        let Some((x, tray_age_s)) = io.read_fresh(&self.state).map(|s| (s.x, s.tray_age_s)) else { return Ok(()) };
        self.seq_fsm.watch_tray_age(tray_age_s);
        let out = *self.seq_fsm.update(io.secs(now_ns), &x);
        // The target given: the retry's, or target `phase` of the cycle (the last while settling).
        let p = self.seq_fsm.params();
        let last = p.targets.len() - 1;
        let given = match p.palm_gate {
            Some(g) if out.retrying => g.retry,
            _ => p.targets[out.phase.min(last)],
        };
        let t = io.write(&self.target);
        t.stamp_ns = now_ns;
        t.x_des = out.x_des;
        t.cycle = out.cycle;
        t.phase = out.phase.min(last) as u32;
        t.retrying = out.retrying;
        t.idle_s = given.idle_s;
        t.yaw_deg = given.yaw_deg;
        t.release = out.releasing;
        let ns = |t_s: f64| (!t_s.is_nan()).then(|| io.ns_at(t_s));
        let reached_ns = out.reached_at_s.map(ns);
        let succeeded_ns = ns(out.succeeded_at_s);
        let s = io.write(&self.status);
        s.stamp_ns = now_ns;
        s.cycle = out.cycle;
        s.phase = out.phase as u32;
        for (dst, r) in s.reached_ns.iter_mut().zip(reached_ns) {
            *dst = r;
        }
        s.cycles_done = out.cycles_done;
        s.succeeded_ns = succeeded_ns;
        s.retries = out.retries;
        s.retrying = out.retrying;
        s.done = out.finished;
        s.success = out.outcome == TaskOutcome::Success;
        s.outcome = out.outcome;
        Ok(())
    }
}
