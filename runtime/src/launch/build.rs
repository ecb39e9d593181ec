//! The in-process half of [`super::prepare`], in its steps: build the local operators into
//! units, connect their inputs (in-process edges, or a remote input for a stream produced on
//! another machine), give each unit its trigger, latency and loop timing, collect the promise
//! dependents, and attach the recorder.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use palmflow_messages::LoopDiagnostics;

use super::{LaunchError, LaunchOptions, RemoteInput, UnitPlan};
use crate::edge::{Edge, Erased, Signal};
use crate::exec::{LoopTiming, Member, OutPort, Promises, Trigger, TriggerSrc, Unit};
use crate::graph::Graph;
use crate::operator::{InSlot, InputMode, SampleMeta, Setup};
use crate::record::Recorder;
use crate::registry::Registry;

/// The local operators, built.
pub(super) struct Built {
    pub(super) units: Vec<Unit>,
    /// Operator -> (local unit, member).
    pub(super) member_at: BTreeMap<usize, (usize, usize)>,
    /// Operator -> what its kind declared at build (period, latency, clock step, triggers).
    pub(super) setups: BTreeMap<usize, Setup>,
}

/// Step 1: every operator of the units placed here, built (`Operator::new` runs), in units.
pub(super) fn operators(
    graph: &mut Graph,
    reg: &Registry,
    plans: &[UnitPlan],
    is_local_unit: &[bool],
    signals: &[Arc<Signal>],
    lockstep: bool,
) -> Result<Built, LaunchError> {
    let mut units: Vec<Unit> = Vec::new();
    let mut member_at = BTreeMap::new();
    let mut setups = BTreeMap::new();
    for (gu, plan) in plans.iter().enumerate() {
        if !is_local_unit[gu] {
            continue;
        }
        let mut members = Vec::new();
        for &oi in &plan.members {
            let op = &mut graph.operators[oi];
            let kind = reg.kind(&op.kind).expect("validated kind");
            let wired: Vec<bool> = kind.inputs.iter().map(|d| op.inputs.iter().any(|e| e.port == d.name)).collect();
            let mut setup = Setup::new(&op.name, &graph.name, wired);
            setup.realtime = !lockstep;
            setup.base_dir = graph.file.parent().map(Path::to_path_buf).unwrap_or_default();
            let params = op
                .params
                .take()
                .ok_or_else(|| LaunchError::Plan(format!("operator `{}` has no parameters", op.name)))?;
            let built = (kind.build)(params, &mut setup)?;
            if kind.clock_source && setup.clock_step_ns.is_none() {
                return Err(LaunchError::Plan(format!(
                    "operator `{}` (kind `{}`) is a clock source but did not call Setup::clock_source",
                    op.name, kind.name
                )));
            }
            member_at.insert(oi, (units.len(), members.len()));
            members.push(Member::new(&op.name, built, kind.inputs, kind.outputs, &graph.name));
            setups.insert(oi, setup);
        }
        units.push(Unit {
            id: gu,
            name: plan.name.clone(),
            members,
            trigger: Trigger::Inputs(Vec::new()),
            latency_ns: 0,
            deps: Vec::new(),
            trigger_units: Vec::new(),
            signal: signals[gu].clone(),
            timing: None,
            rt_priority: None,
            rt_applied: None,
        });
    }
    Ok(Built { units, member_at, setups })
}

/// Step 2: edges. A consumer's edge is fed by its producer's output port when the producer runs
/// here, else by a remote input (a Zenoh subscriber, in `wiring.rs`).
pub(super) struct Edges<'a> {
    reg: &'a Registry,
    signals: &'a [Arc<Signal>],
    member_at: &'a BTreeMap<usize, (usize, usize)>,
    lockstep: bool,
    /// Streams produced on other machines, by key, with the edges they feed.
    pub(super) remote_inputs: BTreeMap<String, RemoteInput>,
}

impl<'a> Edges<'a> {
    pub(super) fn new(
        reg: &'a Registry,
        signals: &'a [Arc<Signal>],
        member_at: &'a BTreeMap<usize, (usize, usize)>,
        lockstep: bool,
    ) -> Edges<'a> {
        Edges { reg, signals, member_at, lockstep, remote_inputs: BTreeMap::new() }
    }

    /// Queue capacity of an edge: unbounded in lockstep (the promises bound it), else a few
    /// samples (queued inputs: 65536).
    fn capacity(&self, mode: InputMode) -> usize {
        match (self.lockstep, mode) {
            (true, _) => usize::MAX,
            (false, InputMode::Queued) => 1 << 16,
            (false, _) => 4,
        }
    }

    /// A new edge for a port of type `erased` read in `mode`.
    fn edge(&self, erased: Erased, mode: InputMode) -> Arc<dyn Edge> {
        (erased.new_edge)(self.capacity(mode))
    }

    /// Feeds `edge` (consumed by unit `consumer_gu`) from `producer_op`'s output `port` (of the
    /// edge's message type: the graph is type-checked).
    fn connect(
        &mut self,
        graph: &Graph,
        units: &mut [Unit],
        producer_op: usize,
        port: &str,
        edge: Arc<dyn Edge>,
        consumer_gu: usize,
    ) {
        let sig = self.signals[consumer_gu].clone();
        let kind = self.reg.kind(&graph.operators[producer_op].kind).expect("validated");
        let o = kind.outputs.iter().position(|p| p.name == port).expect("validated port");
        if let Some(&(lu, m)) = self.member_at.get(&producer_op) {
            units[lu].members[m].outs[o].local.push((edge, sig));
        } else {
            let key = format!("{}/{}/{}", graph.name, graph.operators[producer_op].name, port);
            self.remote_inputs
                .entry(key)
                .or_insert_with(|| RemoteInput {
                    producer: graph.operators[producer_op].name.clone(),
                    erased: kind.outputs[o].erased,
                    targets: Vec::new(),
                })
                .targets
                .push((edge, sig));
        }
    }

    /// Every input of every local operator, and the unit dependencies they make.
    pub(super) fn inputs(&mut self, graph: &Graph, units: &mut [Unit], unit_of: &[usize]) {
        for (&oi, &(lu, m)) in self.member_at {
            let op = &graph.operators[oi];
            let kind = self.reg.kind(&op.kind).expect("validated");
            let gu = unit_of[oi];
            for e in &op.inputs {
                let decl = &kind.inputs[e.port_index];
                let edge = self.edge(decl.erased, e.mode);
                units[lu].members[m].in_edges[e.port_index] = Some((edge.clone(), e.mode));
                let p = graph.op_index(&e.from.operator).expect("validated");
                if unit_of[p] != gu {
                    units[lu].deps.push((unit_of[p], e.mode == InputMode::Delayed));
                }
                self.connect(graph, units, p, &e.from.port, edge, gu);
            }
        }
    }
}

/// Step 3: when each unit runs.
pub(super) struct Schedule<'a> {
    pub(super) graph: &'a Graph,
    pub(super) reg: &'a Registry,
    pub(super) plans: &'a [UnitPlan],
    pub(super) unit_of: &'a [usize],
    pub(super) setups: &'a BTreeMap<usize, Setup>,
    pub(super) clock_unit: Option<usize>,
    pub(super) lockstep: bool,
}

impl Schedule<'_> {
    /// Triggers, latency and loop timing of every local unit; each unit's dependencies sorted,
    /// deduplicated (a dependency both ways keeps the stricter, non-delayed form) and without
    /// itself.
    pub(super) fn triggers(&self, units: &mut [Unit], edges: &mut Edges<'_>) -> Result<(), LaunchError> {
        let loops_rt = units
            .iter()
            .filter_map(|u| self.plans[u.id].loop_idx)
            .filter_map(|li| self.graph.loops[li].rt_priority)
            .max();
        for lu in 0..units.len() {
            let gu = units[lu].id;
            match self.plans[gu].loop_idx {
                Some(li) => self.loop_trigger(units, lu, li, edges),
                None => self.operator_trigger(&mut units[lu], loops_rt)?,
            }
            let mut deps = std::mem::take(&mut units[lu].deps);
            deps.sort();
            deps.dedup_by(|b, a| a.0 == b.0);
            units[lu].deps = deps.into_iter().filter(|(u, _)| *u != gu).collect();
        }
        Ok(())
    }

    /// A loop runs on every sample of its trigger stream (its own edge), publishes its timing,
    /// and in realtime never waits on a consumer's queue (see `OutPort::nonblocking`).
    fn loop_trigger(&self, units: &mut [Unit], lu: usize, li: usize, edges: &mut Edges<'_>) {
        let (graph, gu) = (self.graph, units[lu].id);
        let lp = &graph.loops[li];
        let p = graph.op_index(&lp.trigger.operator).expect("validated");
        let kind = self.reg.kind(&graph.operators[p].kind).expect("validated");
        let decl = kind.output(&lp.trigger.port).expect("validated");
        let edge = edges.edge(decl.erased, InputMode::Latest);
        edges.connect(graph, units, p, &lp.trigger.port, edge.clone(), gu);
        let slot = InSlot { value: (decl.erased.new_value)(), meta: SampleMeta::default(), has: false, fresh: false };
        let unit = &mut units[lu];
        unit.trigger = Trigger::Inputs(vec![TriggerSrc::Own(edge, slot)]);
        unit.trigger_units = vec![self.unit_of[p]];
        unit.deps.push((self.unit_of[p], false));
        let mut port = OutPort::new(format!("{}/{}/diagnostics", graph.name, lp.name), Erased::of::<LoopDiagnostics>());
        port.nonblocking = !self.lockstep;
        for m in unit.members.iter_mut() {
            m.outs.iter_mut().for_each(|o| o.nonblocking = !self.lockstep);
        }
        unit.rt_priority = lp.rt_priority;
        unit.timing = Some(LoopTiming {
            deadline_ns: lp.deadline_ns.unwrap_or(0),
            diag: LoopDiagnostics { deadline_ns: lp.deadline_ns.unwrap_or(0), ..Default::default() },
            port,
            last_publish: Instant::now(),
            max_at_ns: 0,
        });
    }

    /// A single operator runs every clock step (the clock source; in realtime at the loops'
    /// priority `loops_rt`: it stands where the robot's clock would), every period, or when one
    /// of its trigger inputs has a sample (by default every input neither delayed nor late).
    fn operator_trigger(&self, unit: &mut Unit, loops_rt: Option<u8>) -> Result<(), LaunchError> {
        let oi = self.plans[unit.id].members[0];
        let (setup, op) = (&self.setups[&oi], &self.graph.operators[oi]);
        unit.latency_ns = if self.lockstep { setup.latency_ns } else { 0 };
        if let Some(step) = setup.clock_step_ns {
            unit.trigger = Trigger::Clock(step);
            if !self.lockstep {
                unit.rt_priority = loops_rt;
            }
        } else if let Some(period) = setup.period_ns {
            unit.trigger = Trigger::Period(period);
            if self.lockstep
                && let Some(cu) = self.clock_unit
            {
                unit.deps.push((cu, true));
            }
        } else {
            let wanted: Vec<usize> = match &setup.triggers {
                Some(t) => t.clone(),
                None => op
                    .inputs
                    .iter()
                    .filter(|e| !matches!(e.mode, InputMode::Delayed | InputMode::Late))
                    .map(|e| e.port_index)
                    .collect(),
            };
            let srcs: Vec<usize> = wanted.into_iter().filter(|&i| unit.members[0].in_edges[i].is_some()).collect();
            if srcs.is_empty() {
                return Err(LaunchError::Plan(format!(
                    "operator `{}` has no wired trigger input and no period; call Setup::set_period in its kind, or wire an input",
                    op.name
                )));
            }
            unit.trigger_units = srcs
                .iter()
                .filter_map(|&i| op.inputs.iter().find(|e| e.port_index == i))
                .map(|e| self.unit_of[self.graph.op_index(&e.from.operator).expect("validated")])
                .collect();
            unit.trigger = Trigger::Inputs(srcs.into_iter().map(|i| TriggerSrc::Member(0, i)).collect());
        }
        Ok(())
    }
}

/// Step 4: each unit is woken when a unit it depends on, or is triggered by, raises its promise.
pub(super) fn promises(units: &[Unit], n_units: usize) -> Arc<Promises> {
    let mut promises = Promises::new(n_units);
    for u in units {
        for &(d, _) in &u.deps {
            promises.add_dependent(d, u.signal.clone());
        }
        for &d in &u.trigger_units {
            promises.add_dependent(d, u.signal.clone());
        }
    }
    Arc::new(promises)
}

/// Step 5: the recorder, with every output port of this process as a channel.
pub(super) fn recorder(
    opts: &LaunchOptions,
    graph: &Graph,
    reg: &Registry,
    units: &mut [Unit],
    member_at: &BTreeMap<usize, (usize, usize)>,
    lockstep: bool,
) -> Option<Recorder> {
    let mut recorder = opts.record_path().map(|p| Recorder::new(p, lockstep))?;
    for (&oi, &(lu, m)) in member_at {
        let kind = reg.kind(&graph.operators[oi].kind).expect("validated");
        for (o, out) in units[lu].members[m].outs.iter_mut().enumerate() {
            out.record = Some(recorder.add(&out.stream, kind.outputs[o].ty.name, out.erased));
        }
    }
    Some(recorder)
}
