//! Execution: in-process edges, units of work (loop groups and single operators), the lockstep
//! promise protocol and the unit threads.
//!
//! Lockstep protocol. Every unit `U` publishes a promise `G_U`: every output of `U` whose visible
//! time is `< G_U` has been delivered. `U` runs an activation at time `t` only when each producer
//! `P` of its inputs promises `G_P > t` (`G_P >= t` over a `.delayed()` edge), so it sees exactly
//! the samples visible at `t`, whatever the wall-clock speed of the machines. Between activations
//! `G_U = t_next + L_U`, where `t_next` is the earliest time `U` can run next (its next step or
//! period, or its earliest pending trigger, bounded below by what its trigger producers promise
//! and by `busy_until` after a tick with latency `L_U`). The clock source runs step `t + step`
//! only when its feedback producers promise `G >= t + step`, so it never passes a time at which
//! an output is due before that output is out.

use std::any::Any;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use palmflow_messages::{LoopDiagnostics, WireMeta};

use crate::UnitSummary;
use crate::edge::{Edge, Erased, InSlot, SampleMeta, Signal};
use crate::operator::{DynOperator, InputMode, Io, OperatorError};

/// Promises of every unit of the graph (local ones computed here, remote ones received).
pub(crate) struct Promises {
    g: Vec<AtomicU64>,
    dependents: Vec<Vec<Arc<Signal>>>,
    remote: Vec<Mutex<Option<Box<dyn FnMut(u64) + Send>>>>,
}

impl Promises {
    pub(crate) fn new(n: usize) -> Promises {
        Promises {
            g: (0..n).map(|_| AtomicU64::new(0)).collect(),
            dependents: vec![Vec::new(); n],
            remote: (0..n).map(|_| Mutex::new(None)).collect(),
        }
    }
    pub(crate) fn add_dependent(&mut self, unit: usize, s: Arc<Signal>) {
        if !self.dependents[unit].iter().any(|x| Arc::ptr_eq(x, &s)) {
            self.dependents[unit].push(s);
        }
    }
    pub(crate) fn set_remote_publisher(&self, unit: usize, f: Box<dyn FnMut(u64) + Send>) {
        *self.remote[unit].lock().unwrap_or_else(|e| e.into_inner()) = Some(f);
    }
    pub(crate) fn get(&self, unit: usize) -> u64 {
        self.g[unit].load(Ordering::Acquire)
    }
    /// Raises the promise of `unit` (promises never go back) and wakes its dependents.
    pub(crate) fn raise(&self, unit: usize, value: u64) {
        let old = self.g[unit].fetch_max(value, Ordering::AcqRel);
        if value > old {
            if let Some(f) = self.remote[unit].lock().unwrap_or_else(|e| e.into_inner()).as_mut() {
                f(value);
            }
            for s in &self.dependents[unit] {
                s.notify();
            }
        }
    }
}

/// Where a published sample goes besides local edges.
pub(crate) trait RemoteSink: Send {
    /// Someone (a remote operator or a monitor) listens.
    fn wanted(&self) -> bool;
    /// Sends an encoded sample.
    fn send(&mut self, bytes: &[u8]);
    /// Samples that never reached the network (a hand-off to a sender thread that was full).
    fn dropped(&self) -> u64 {
        0
    }
}

/// One output port of a local operator.
pub(crate) struct OutPort {
    pub(crate) stream: String,
    pub(crate) erased: Erased,
    pub(crate) seq: u64,
    pub(crate) local: Vec<(Arc<dyn Edge>, Arc<Signal>)>,
    pub(crate) remote: Option<Box<dyn RemoteSink>>,
    /// The recorder's queue of this stream ([`crate::record::Recorder`]).
    pub(crate) record: Option<Arc<dyn Edge>>,
    pub(crate) buf: Vec<u8>,
    /// Never wait on a consumer's queue (a loop's ports in a realtime graph): a sample whose
    /// queue stays locked is dropped for that consumer and counted in `busy_dropped`.
    pub(crate) nonblocking: bool,
    /// Samples not handed to a consumer (or the recorder) whose queue was busy.
    pub(crate) busy_dropped: u64,
}

impl OutPort {
    pub(crate) fn new(stream: String, erased: Erased) -> OutPort {
        OutPort {
            stream,
            erased,
            seq: 0,
            local: Vec::new(),
            remote: None,
            record: None,
            buf: Vec::with_capacity(256),
            nonblocking: false,
            busy_dropped: 0,
        }
    }

    /// Publishes `value` as the stream's next sample: numbered 1, 2, ... (the number is written
    /// into the message too, [`palmflow_messages::Message::set_seq`]) and stamped `stamp_ns`.
    pub(crate) fn publish(&mut self, value: &mut (dyn Any + Send), stamp_ns: u64) {
        self.seq += 1;
        (self.erased.set_seq)(value, self.seq);
        let value: &dyn Any = value;
        let meta = SampleMeta { seq: self.seq, stamp_ns };
        let nonblocking = self.nonblocking;
        let push = |edge: &dyn Edge, dropped: &mut u64| {
            if !nonblocking {
                edge.push(value, meta);
                return true;
            }
            let pushed = edge.try_push(value, meta);
            *dropped += (!pushed) as u64;
            pushed
        };
        for (edge, signal) in &self.local {
            if push(&**edge, &mut self.busy_dropped) {
                signal.notify();
            }
        }
        if let Some(remote) = self.remote.as_mut() {
            if remote.wanted() {
                self.buf.clear();
                match (self.erased.encode)(value, WireMeta { seq: meta.seq, stamp_ns }, &mut self.buf) {
                    Ok(()) => remote.send(&self.buf),
                    Err(e) => tracing::error!("stream {}: {e}", self.stream),
                }
            }
        }
        if let Some(queue) = &self.record {
            push(&**queue, &mut self.busy_dropped);
        }
    }
}

/// An operator inside a unit.
pub(crate) struct Member {
    pub(crate) op: Box<dyn DynOperator>,
    pub(crate) io: Io,
    pub(crate) in_edges: Vec<Option<(Arc<dyn Edge>, InputMode)>>,
    pub(crate) outs: Vec<OutPort>,
    pub(crate) finished: bool,
    /// Reads of a realtime loop that found the input's queue locked (retried next cycle).
    pub(crate) busy_reads: u64,
    /// The kind has [`InputMode::Late`] inputs (a second phase, [`DynOperator::tick_late`]).
    has_late: bool,
}

impl Member {
    /// Pulls the inputs of one phase (`late`: the [`InputMode::Late`] ones, else the others)
    /// visible at `t`.
    fn pull(&mut self, t: u64, realtime: bool, nonblocking: bool, late: bool) {
        for (slot, e) in self.io.inputs.iter_mut().zip(&self.in_edges) {
            let Some((edge, mode)) = e else { continue };
            if (*mode == InputMode::Late) != late {
                continue;
            }
            slot.fresh = false;
            let t_vis = match (realtime, mode) {
                (true, _) => Some(u64::MAX),
                (false, InputMode::Delayed) => t.checked_sub(1),
                (false, _) => Some(t),
            };
            if let Some(tv) = t_vis {
                let queued = *mode == InputMode::Queued;
                let changed = if nonblocking {
                    edge.try_pull(tv, queued, slot).unwrap_or_else(|| {
                        self.busy_reads += 1;
                        false
                    })
                } else {
                    edge.pull(tv, queued, slot)
                };
                if changed {
                    slot.fresh = true;
                    slot.has = true;
                }
            }
        }
    }

    /// Publishes the outputs the last phase wrote.
    fn publish(&mut self, stamp: u64) {
        for (slot, out) in self.io.outputs.iter_mut().zip(self.outs.iter_mut()) {
            if slot.dirty {
                slot.dirty = false;
                out.publish(&mut *slot.value, stamp);
            }
        }
    }

    pub(crate) fn new(
        name: &str,
        op: Box<dyn DynOperator>,
        inputs: &[crate::PortDecl],
        outputs: &[crate::PortDecl],
        graph: &str,
    ) -> Member {
        let io = Io::new(name, inputs, outputs);
        Member {
            op,
            io,
            in_edges: vec![None; inputs.len()],
            has_late: inputs.iter().any(|p| p.mode == InputMode::Late),
            outs: outputs.iter().map(|p| OutPort::new(format!("{graph}/{name}/{}", p.name), p.erased)).collect(),
            finished: false,
            busy_reads: 0,
        }
    }
}

/// When a unit runs.
#[derive(Debug)]
pub(crate) enum Trigger {
    /// The clock source, every `step` ns.
    Clock(u64),
    /// Every `period` ns.
    Period(u64),
    /// When one of these has a pending sample.
    Inputs(Vec<TriggerSrc>),
}

/// A trigger of a unit.
pub(crate) enum TriggerSrc {
    /// Input `1` of member `0`.
    Member(usize, usize),
    /// A dedicated edge (a loop's trigger stream), drained into its slot at each activation.
    Own(Arc<dyn Edge>, InSlot),
}

impl std::fmt::Debug for TriggerSrc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TriggerSrc::Member(m, i) => write!(f, "Member({m}, {i})"),
            TriggerSrc::Own(..) => write!(f, "Own"),
        }
    }
}

/// Loop timing, published on `<graph>/<loop>/diagnostics`.
pub(crate) struct LoopTiming {
    pub(crate) deadline_ns: u64,
    pub(crate) diag: LoopDiagnostics,
    pub(crate) port: OutPort,
    pub(crate) last_publish: Instant,
    /// Graph time of the longest cycle, ns.
    pub(crate) max_at_ns: u64,
}

/// A unit of work: one loop group or one operator, run by one thread.
pub(crate) struct Unit {
    pub(crate) id: usize,
    pub(crate) name: String,
    pub(crate) members: Vec<Member>,
    pub(crate) trigger: Trigger,
    pub(crate) latency_ns: u64,
    /// (producer unit, delayed)
    pub(crate) deps: Vec<(usize, bool)>,
    pub(crate) trigger_units: Vec<usize>,
    pub(crate) signal: Arc<Signal>,
    pub(crate) timing: Option<LoopTiming>,
    /// Requested SCHED_FIFO priority of the unit's thread: a loop's `rt_priority`, and in
    /// realtime the clock source's (the simulator stands where the robot's own 1 kHz clock
    /// would, so it gets the loops' priority: a busy machine must not slow the robot down).
    pub(crate) rt_priority: Option<u8>,
    /// The priority the thread got (None: default scheduler).
    pub(crate) rt_applied: Option<u8>,
}

/// Shared run settings.
pub(crate) struct RunCtx {
    pub(crate) lockstep: bool,
    pub(crate) promises: Arc<Promises>,
    pub(crate) stop: Arc<AtomicBool>,
    /// Stop at this graph time (ns since start in realtime, sim time in lockstep).
    pub(crate) duration_ns: Option<u64>,
    pub(crate) start_instant: Instant,
    /// Graph time of the run's start: 0 in lockstep, the wall clock at launch in realtime.
    pub(crate) origin_ns: u64,
}

/// UNIX time, ns.
pub(crate) fn wall_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

impl Unit {
    /// Runs one activation at time `t` (`realtime`: every sample is visible).
    pub(crate) fn activate(&mut self, t: u64, realtime: bool) -> Result<(), OperatorError> {
        let started = Instant::now();
        let stamp = if realtime { t } else { t.saturating_add(self.latency_ns) };
        if let Trigger::Inputs(srcs) = &mut self.trigger {
            for src in srcs {
                if let TriggerSrc::Own(edge, slot) = src {
                    edge.pull(if realtime { u64::MAX } else { t }, false, slot);
                }
            }
        }
        // A realtime loop reads its inputs without waiting on their producers' threads.
        let nonblocking = realtime && self.timing.is_some();
        for m in &mut self.members {
            if m.finished {
                continue;
            }
            m.io.now_ns = t;
            m.pull(t, realtime, nonblocking, false);
            m.op.tick(&mut m.io)?;
            m.publish(stamp);
        }
        // The second phase: members with late inputs (the robot boundary's command) read what
        // the rest of the loop produced in this activation.
        for m in &mut self.members {
            if m.has_late && !m.finished {
                m.pull(t, realtime, nonblocking, true);
                m.op.tick_late(&mut m.io)?;
                m.publish(stamp);
            }
        }
        for m in &mut self.members {
            if m.io.finished {
                m.finished = true;
            }
        }
        if let Some(timing) = self.timing.as_mut() {
            let dt = started.elapsed().as_nanos() as u64;
            let d = &mut timing.diag;
            d.stamp_ns = t;
            d.cycles += 1;
            d.last_cycle_ns = dt;
            if dt > d.max_cycle_ns {
                d.max_cycle_ns = dt;
                timing.max_at_ns = t;
            }
            if timing.deadline_ns > 0 && dt > timing.deadline_ns {
                d.deadline_misses += 1;
            }
            if timing.last_publish.elapsed() >= Duration::from_millis(100) {
                timing.last_publish = Instant::now();
                let mut diag = timing.diag.clone();
                timing.port.publish(&mut diag, t);
            }
        }
        Ok(())
    }

    fn all_finished(&self) -> bool {
        self.members.iter().all(|m| m.finished)
    }

    fn deps_ready(&self, p: &Promises, t: u64) -> bool {
        self.deps.iter().all(|&(u, delayed)| {
            let g = p.get(u);
            if delayed { g >= t } else { g > t }
        })
    }

    fn pending(&self) -> Option<u64> {
        match &self.trigger {
            Trigger::Inputs(list) => list
                .iter()
                .filter_map(|src| match src {
                    TriggerSrc::Member(m, i) => self.members[*m].in_edges[*i].as_ref().and_then(|(e, _)| e.earliest()),
                    TriggerSrc::Own(e, _) => e.earliest(),
                })
                .min(),
            _ => None,
        }
    }

    fn trigger_promise(&self, p: &Promises) -> u64 {
        self.trigger_units.iter().map(|&u| p.get(u)).min().unwrap_or(u64::MAX)
    }

    /// Calls every member's `start` at graph time `now_ns` (lockstep 0, realtime the wall clock),
    /// with `origin_ns` the process's run start ([`Io::secs`]).
    pub(crate) fn start_all(&mut self, now_ns: u64, origin_ns: u64) -> Result<(), OperatorError> {
        for m in &mut self.members {
            m.io.now_ns = now_ns;
            m.io.origin_ns = origin_ns;
            m.op.start(&mut m.io)?;
        }
        Ok(())
    }

    fn stop_all(&mut self) {
        for m in &mut self.members {
            m.op.stop();
        }
    }

    /// The unit's thread body. Returns the unit's report, how it ended, and its operators (for
    /// their end-of-run [`crate::Operator::report`]).
    pub(crate) fn run(mut self, ctx: &RunCtx) -> UnitEnd {
        self.signal.register_waiter();
        if let Some(p) = self.rt_priority {
            if !ctx.lockstep {
                crate::rt::prefault_stack(256 * 1024);
            }
            match crate::rt::set_current_thread_fifo(p) {
                Ok(()) => self.rt_applied = Some(p),
                Err(e) => tracing::warn!(
                    "`{}`: cannot run at SCHED_FIFO priority {p} ({e}); it runs at the default priority. Allow it with CAP_SYS_NICE, `ulimit -r {p}`, or an `rtprio` line in /etc/security/limits.conf",
                    self.name
                ),
            }
        }
        let r = self
            .start_all(if ctx.lockstep { 0 } else { wall_ns() }, ctx.origin_ns)
            .and_then(|_| if ctx.lockstep { self.run_lockstep(ctx) } else { self.run_realtime(ctx) });
        // Only a unit that finished promises that nothing more comes: one stopped early (an
        // error, a signal, a lost peer) must not release a lockstep peer, which would run on
        // without it; that peer sees this process leave and ends with an error.
        if r.is_ok() && !ctx.stop.load(Ordering::Acquire) {
            ctx.promises.raise(self.id, u64::MAX);
        }
        self.stop_all();
        if r.is_err() {
            ctx.stop.store(true, Ordering::Release);
        }
        let diag = self.timing.as_ref().map(|t| &t.diag);
        let report = UnitSummary {
            name: self.name.clone(),
            overflowed: self
                .members
                .iter()
                .flat_map(|m| m.in_edges.iter().flatten().map(|(e, _)| e.overflowed()))
                .sum(),
            cycles: diag.map(|d| d.cycles),
            deadline_misses: diag.map(|d| d.deadline_misses),
            max_cycle_ns: diag.map(|d| d.max_cycle_ns),
            max_cycle_at_s: self.timing.as_ref().map(|t| t.max_at_ns.saturating_sub(ctx.origin_ns) as f64 * 1e-9),
            rt_priority: self.rt_applied,
            busy_dropped: self
                .members
                .iter()
                .flat_map(|m| m.outs.iter())
                .map(|o| (o.stream.clone(), o.busy_dropped + o.remote.as_ref().map_or(0, |r| r.dropped())))
                .filter(|(_, n)| *n > 0)
                .collect(),
            busy_reads: self.members.iter().map(|m| m.busy_reads).sum(),
        };
        let ops = self.members.into_iter().map(|m| (m.io.operator, m.op)).collect();
        UnitEnd { report, result: r, ops }
    }

    fn run_lockstep(&mut self, ctx: &RunCtx) -> Result<(), OperatorError> {
        let p = &*ctx.promises;
        let end = ctx.duration_ns.unwrap_or(u64::MAX);
        let mut next_tick = 0u64;
        let mut busy_until = 0u64;
        let mut seen = 0u64;
        loop {
            if ctx.stop.load(Ordering::Acquire) || self.all_finished() {
                return Ok(());
            }
            let (t_next, t_act) = match self.trigger {
                Trigger::Clock(_) | Trigger::Period(_) => (next_tick, Some(next_tick)),
                Trigger::Inputs(_) => {
                    let pending = self.pending();
                    let tg = self.trigger_promise(p);
                    if pending.is_none() && tg == u64::MAX {
                        return Ok(());
                    }
                    let t_next = busy_until.max(pending.unwrap_or(u64::MAX).min(tg));
                    (t_next, pending.map(|d| d.max(busy_until)))
                }
            };
            if t_next >= end {
                return Ok(());
            }
            p.raise(self.id, t_next.saturating_add(self.latency_ns));
            if let Some(t) = t_act {
                if t < end && self.deps_ready(p, t) {
                    self.activate(t, false)?;
                    match self.trigger {
                        Trigger::Clock(step) => next_tick = t + step,
                        Trigger::Period(period) => next_tick = t + period,
                        Trigger::Inputs(_) => busy_until = t + self.latency_ns,
                    }
                    continue;
                }
            }
            self.signal.wait(&mut seen, Duration::from_millis(50));
        }
    }

    fn run_realtime(&mut self, ctx: &RunCtx) -> Result<(), OperatorError> {
        let p = &*ctx.promises;
        let end = ctx.duration_ns.map(|d| ctx.start_instant + Duration::from_nanos(d));
        let mut seen = 0u64;
        match self.trigger {
            Trigger::Clock(period) | Trigger::Period(period) => {
                let mut next = Instant::now();
                loop {
                    if ctx.stop.load(Ordering::Acquire)
                        || self.all_finished()
                        || end.is_some_and(|e| Instant::now() >= e)
                    {
                        return Ok(());
                    }
                    let now = Instant::now();
                    if next > now {
                        std::thread::sleep((next - now).min(Duration::from_millis(50)));
                        continue;
                    }
                    self.activate(wall_ns(), true)?;
                    next += Duration::from_nanos(period);
                    if Instant::now() > next + Duration::from_nanos(period * 10) {
                        next = Instant::now(); // far behind: do not burst to catch up
                    }
                }
            }
            Trigger::Inputs(_) => loop {
                if ctx.stop.load(Ordering::Acquire) || self.all_finished() || end.is_some_and(|e| Instant::now() >= e) {
                    return Ok(());
                }
                if self.pending().is_some() {
                    self.activate(wall_ns(), true)?;
                    continue;
                }
                if self.trigger_promise(p) == u64::MAX {
                    return Ok(());
                }
                self.signal.wait(&mut seen, Duration::from_millis(50));
            },
        }
    }
}

/// How a unit ended.
pub(crate) struct UnitEnd {
    pub(crate) report: UnitSummary,
    pub(crate) result: Result<(), OperatorError>,
    pub(crate) ops: Vec<(String, Box<dyn DynOperator>)>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edge::TypedEdge;

    /// A consumer thread holding its queue's lock (preempted, or slow) for 300 ms: a blocking
    /// port waits that long; a realtime loop's port drops the sample for it, counts it, and goes
    /// on within microseconds.
    #[test]
    fn a_nonblocking_port_never_waits_on_a_locked_queue() {
        let publish_while_locked = |nonblocking: bool| {
            let edge = Arc::new(TypedEdge::<LoopDiagnostics>::new(8));
            let mut port = OutPort::new("g/op/out".into(), Erased::of::<LoopDiagnostics>());
            port.nonblocking = nonblocking;
            port.local.push((edge.clone(), Arc::new(Signal::default())));
            let (locked_tx, locked_rx) = std::sync::mpsc::channel();
            let holder = {
                let edge = edge.clone();
                std::thread::spawn(move || {
                    let _q = edge.q.lock().unwrap();
                    locked_tx.send(()).unwrap();
                    std::thread::sleep(Duration::from_millis(300));
                })
            };
            locked_rx.recv().unwrap();
            let t = Instant::now();
            port.publish(&mut LoopDiagnostics::default(), 1);
            let waited = t.elapsed();
            holder.join().unwrap();
            port.publish(&mut LoopDiagnostics::default(), 2);
            let queued = edge.q.lock().unwrap().items.len();
            (waited, port.busy_dropped, queued)
        };
        let (waited, dropped, queued) = publish_while_locked(true);
        assert!(waited < Duration::from_millis(5), "the loop's port waited {waited:?}");
        assert_eq!((dropped, queued), (1, 1), "the locked sample is dropped and counted, the next delivered");
        let (waited, dropped, queued) = publish_while_locked(false);
        assert!(waited >= Duration::from_millis(200), "a blocking port waits for the lock ({waited:?})");
        assert_eq!((dropped, queued), (0, 2));
    }

    /// The notifying side of a signal takes no lock; the waiter wakes on a notify, not only at
    /// its timeout.
    #[test]
    fn a_signal_wakes_its_waiter() {
        let s = Arc::new(Signal::default());
        let waiter = {
            let s = s.clone();
            std::thread::spawn(move || {
                s.register_waiter();
                let mut seen = 0;
                let t = Instant::now();
                s.wait(&mut seen, Duration::from_secs(5));
                (seen, t.elapsed())
            })
        };
        std::thread::sleep(Duration::from_millis(50));
        s.notify();
        let (seen, waited) = waiter.join().unwrap();
        assert_eq!(seen, 1);
        assert!(waited < Duration::from_secs(2), "woke after {waited:?} (the timeout, not the notify)");
    }
}
