//! Building a process from a validated graph: the units placed on this machine, in-process edges,
//! Zenoh publishers and subscribers for streams that cross machines, the promise channel, and the
//! unit threads.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::{Session, Wait};

mod build;
mod wiring;

pub use crate::UnitSummary;
use crate::edge::{Edge, Erased, Signal};
use crate::exec::{Promises, RunCtx, Unit};
use crate::graph::{ClockMode, Graph};
use crate::operator::OperatorError;
use crate::record::{Recorder, RecordingSummary};
use crate::registry::Registry;
use crate::transport::{self, LoopSender, SessionConfig, StreamStats, TransportError};

/// Launch failures.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// An operator failed to build or to tick.
    #[error(transparent)]
    Operator(#[from] OperatorError),
    /// Zenoh failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The graph cannot run as asked.
    #[error("{0}")]
    Plan(String),
    /// Recording failed.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
}

/// How to launch.
#[derive(Debug, Clone, Default)]
pub struct LaunchOptions {
    /// Run only the operators placed on this machine (None: the whole graph).
    pub machine: Option<String>,
    /// Stop after this much graph time, ns (sim time in lockstep, wall time in realtime).
    pub duration_ns: Option<u64>,
    /// Zenoh session (None: in-process only, nothing is visible from outside).
    pub session: Option<SessionConfig>,
    /// Record every stream produced here to this MCAP file ([`crate::record`]: streamed in realtime
    /// graphs, sorted and deterministic in lockstep ones).
    pub record: Option<PathBuf>,
    /// No `recording.mcap` in the run folder. An explicit `record` file still wins (the CLI's
    /// `--no-record` refuses `--record`).
    pub no_record: bool,
    /// Run folder: `summary.json`, `recording.mcap` (unless `record` names another file or
    /// `no_record` is set) and what operators write at the end ([`crate::Operator::report`]).
    /// Created if missing.
    pub run_dir: Option<PathBuf>,
    /// Also write the run summary (the `summary.json` of the run folder) here.
    pub summary_json: Option<PathBuf>,
    /// Set to stop the graph from outside.
    pub stop: Option<Arc<AtomicBool>>,
    /// How long to wait for the other machines (default 60 s).
    pub ready_timeout: Option<Duration>,
}

/// Counters of one stream received over Zenoh.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StreamReport {
    /// Key.
    pub key: String,
    /// Accepted samples.
    pub received: u64,
    /// Dropped malformed samples.
    pub malformed: u64,
    /// Lost samples (sequence gaps).
    pub gaps: u64,
    /// Out-of-order samples.
    pub reordered: u64,
    /// Samples dropped because they came from another process than the one that runs the
    /// stream's producer (a second or rogue publisher).
    pub foreign: u64,
}

impl LaunchOptions {
    /// Where the recording goes: `record`, else `<run_dir>/recording.mcap` unless `no_record`.
    pub fn record_path(&self) -> Option<PathBuf> {
        self.record
            .clone()
            .or_else(|| self.run_dir.as_ref().filter(|_| !self.no_record).map(|d| d.join("recording.mcap")))
    }
}

/// What a finished launch reports (the run summary, `summary.json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct LaunchReport {
    /// Graph name.
    pub graph: String,
    /// Machine this process ran (`all`: the whole graph).
    pub machine: String,
    /// The first error that ended the run (None: it ended normally).
    pub error: Option<String>,
    /// What operators reported at the end ([`crate::Operator::report`]), by operator name.
    pub operators: BTreeMap<String, serde_json::Value>,
    /// Units that ran here.
    pub units: Vec<UnitSummary>,
    /// Streams received from other processes.
    pub streams: Vec<StreamReport>,
    /// The recording of the streams produced here, if any.
    pub recording: Option<RecordingSummary>,
    /// Wall time, s.
    pub wall_s: f64,
}

struct UnitPlan {
    name: String,
    members: Vec<usize>,
    loop_idx: Option<usize>,
}

/// Units of the graph: one per loop group, one per other operator (same on every machine).
fn plan_units(graph: &Graph) -> (Vec<UnitPlan>, Vec<usize>) {
    let mut units: Vec<UnitPlan> = Vec::new();
    let mut unit_of = vec![0; graph.operators.len()];
    for (i, op) in graph.operators.iter().enumerate() {
        match &op.loop_name {
            Some(l) => {
                let li = graph.loops.iter().position(|x| &x.name == l).expect("validated");
                let u = match units.iter().position(|u| u.loop_idx == Some(li)) {
                    Some(u) => u,
                    None => {
                        units.push(UnitPlan {
                            name: l.clone(),
                            members: graph.loops[li].members.clone(),
                            loop_idx: Some(li),
                        });
                        units.len() - 1
                    }
                };
                unit_of[i] = u;
            }
            None => {
                units.push(UnitPlan { name: op.name.clone(), members: vec![i], loop_idx: None });
                unit_of[i] = units.len() - 1;
            }
        }
    }
    (units, unit_of)
}

/// The units placed on one machine, wired and ready to run.
pub struct Prepared {
    pub(crate) units: Vec<Unit>,
    pub(crate) promises: Arc<Promises>,
    pub(crate) lockstep: bool,
    recorder: Option<Recorder>,
    session: Option<Session>,
    keep: Vec<Box<dyn std::any::Any + Send>>,
    stats: Vec<(String, Arc<StreamStats>)>,
    remote_machines: Vec<String>,
    shutting_down: Arc<AtomicBool>,
    graph_name: String,
    machine: String,
    /// Per unit: the sender thread of a realtime loop's Zenoh streams.
    senders: Vec<Option<LoopSender>>,
    /// Stops the graph (from outside, or on a lost peer).
    stop: Arc<AtomicBool>,
    peer_lost: PeerLost,
    /// Operators run by this process.
    local_ops: std::collections::BTreeSet<String>,
    /// This process in its operator tokens (`<start ns>-<Zenoh id>`; empty without Zenoh), and
    /// that start.
    process_id: String,
    process_start_ns: u64,
    /// Set once the run has started (past the one-producer check).
    running: Arc<AtomicBool>,
    /// The live producer of each operator (samples and promises are taken from it only).
    producers: Arc<transport::Producers>,
    /// Where the process of the clock source says the run is over (with its source id).
    end_publisher: Option<(zenoh::pubsub::Publisher<'static>, u64)>,
}

/// A lost peer of a lockstep run: (operator, what happened).
type PeerLost = Arc<Mutex<Option<(String, String)>>>;

struct RemoteInput {
    /// The operator that produces the stream.
    producer: String,
    erased: Erased,
    targets: Vec<(Arc<dyn Edge>, Arc<Signal>)>,
}

/// Builds the process for `opts.machine` (operators are constructed here: `new` runs).
pub fn prepare(mut graph: Graph, reg: &Registry, opts: &LaunchOptions) -> Result<Prepared, LaunchError> {
    let lockstep = graph.clock == ClockMode::Lockstep;
    let machine = match &opts.machine {
        Some(m) => {
            if !graph.machines.iter().any(|x| &x.name == m) {
                let known: Vec<&str> = graph.machines.iter().map(|x| x.name.as_str()).collect();
                return Err(LaunchError::Plan(format!(
                    "--machine {m}: the graph defines machines {}",
                    known.join(", ")
                )));
            }
            Some(m.clone())
        }
        None => None,
    };
    let local = |op: &crate::graph::OperatorDef| machine.as_ref().is_none_or(|m| &op.machine == m);
    let (plans, unit_of) = plan_units(&graph);
    let n_units = plans.len();
    let clock_op = graph.operators.iter().position(|o| reg.kind(&o.kind).is_some_and(|k| k.clock_source));
    let clock_unit = clock_op.map(|i| unit_of[i]);
    let is_local_unit: Vec<bool> =
        plans.iter().map(|u| u.members.iter().any(|&m| local(&graph.operators[m]))).collect();
    let remote_units_exist = is_local_unit.iter().any(|l| !l);
    let mut remote_machines: Vec<String> =
        graph.operators.iter().filter(|o| !local(o)).map(|o| o.machine.clone()).collect();
    remote_machines.sort();
    remote_machines.dedup();

    let signals: Vec<Arc<Signal>> = (0..n_units).map(|_| Arc::new(Signal::default())).collect();
    let built = build::operators(&mut graph, reg, &plans, &is_local_unit, &signals, lockstep)?;
    let (mut units, member_at, setups) = (built.units, built.member_at, built.setups);
    let mut edges = build::Edges::new(reg, &signals, &member_at, lockstep);
    edges.inputs(&graph, &mut units, &unit_of);
    let sched =
        build::Schedule { graph: &graph, reg, plans: &plans, unit_of: &unit_of, setups: &setups, clock_unit, lockstep };
    sched.triggers(&mut units, &mut edges)?;
    let remote_inputs = edges.remote_inputs;
    let promises = build::promises(&units, n_units);
    let recorder = build::recorder(opts, &graph, reg, &mut units, &member_at, lockstep);

    // 6. zenoh (wiring.rs)
    let stop = opts.stop.clone().unwrap_or_default();
    let peer_lost: PeerLost = Arc::default();
    let running_flag = Arc::new(AtomicBool::new(false));
    let local_ops: std::collections::BTreeSet<String> =
        member_at.keys().map(|&oi| graph.operators[oi].name.clone()).collect();
    let shutting_down = Arc::new(AtomicBool::new(false));
    let producers = Arc::new(transport::Producers::new(graph.operators.iter().map(|o| o.name.as_str())));
    let wired = match &opts.session {
        Some(scfg) => {
            let cx = wiring::Cx {
                graph: &graph,
                reg,
                plans: &plans,
                unit_of: &unit_of,
                member_at: &member_at,
                is_local_unit: &is_local_unit,
                local: &local,
                lockstep,
                clock_unit,
                clock_op,
                remote_units_exist,
                machine: machine.as_deref(),
                promises: &promises,
                producers: &producers,
                stop: &stop,
                peer_lost: &peer_lost,
                running: &running_flag,
                shutting_down: &shutting_down,
                local_ops: &local_ops,
            };
            wiring::wire(&cx, scfg, &mut units, remote_inputs)?
        }
        None if !remote_inputs.is_empty() => {
            return Err(LaunchError::Plan("operators of other machines feed this one, but Zenoh is disabled".into()));
        }
        None => wiring::Wired::default(),
    };
    Ok(Prepared {
        units,
        promises,
        lockstep,
        recorder,
        session: wired.session,
        keep: wired.keep,
        stats: wired.stats,
        remote_machines,
        shutting_down,
        senders: wired.senders,
        stop,
        peer_lost,
        local_ops,
        process_id: wired.process_id,
        process_start_ns: wired.process_start_ns,
        running: running_flag,
        graph_name: graph.name.clone(),
        machine: machine.unwrap_or_else(|| "all".into()),
        producers,
        end_publisher: wired.end_publisher,
    })
}

/// Runs a prepared process to the end.
pub fn run(mut prep: Prepared, opts: &LaunchOptions) -> Result<LaunchReport, LaunchError> {
    let started = Instant::now();
    if let Some(session) = &prep.session {
        let key = transport::ready_token(&prep.graph_name, &prep.machine);
        prep.keep.push(Box::new(
            session
                .liveliness()
                .declare_token(key.clone())
                .wait()
                .map_err(|e| TransportError::Declare { key, reason: e.to_string() })?,
        ));
        if !prep.remote_machines.is_empty() {
            tracing::info!("waiting for machines {:?}", prep.remote_machines);
            transport::wait_ready(
                session,
                &prep.graph_name,
                &prep.remote_machines,
                opts.ready_timeout.unwrap_or(Duration::from_secs(60)),
            )?;
        }
        // One live producer per stream: an operator that already runs in another process of this
        // graph (its liveliness token is up) is not started a second time. After the wait above,
        // so the other machines are reachable.
        let watch = format!("{}/@pf/op/**", prep.graph_name);
        let tokens = transport::live_tokens(session, &watch, Duration::from_millis(500));
        prep.producers.seed(&tokens);
        for k in tokens {
            // Of two processes that both see the other, the later one yields.
            if let Some(t) = transport::OpToken::parse(&k)
                && t.process != prep.process_id
                && prep.local_ops.contains(t.op)
                && t.started_ns().is_some_and(|s| s < prep.process_start_ns)
            {
                return Err(LaunchError::Plan(transport::second_producer(&prep.graph_name, t.op, t.machine)));
            }
        }
    }
    if !prep.lockstep
        && prep.units.iter().any(|u| u.rt_priority.is_some())
        && let Err(e) = crate::rt::lock_memory()
    {
        tracing::warn!(
            "cannot lock the process's memory ({e}): a real-time loop may stall on page faults. Allow it with CAP_IPC_LOCK or `ulimit -l unlimited` (a `memlock` line in /etc/security/limits.conf)"
        );
    }
    prep.running.store(true, Ordering::Release);
    tracing::info!(
        "running graph `{}` (machine `{}`, {} clock)",
        prep.graph_name,
        prep.machine,
        if prep.lockstep { "lockstep" } else { "realtime" }
    );
    if let Some(dir) = &opts.run_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| LaunchError::Plan(format!("cannot create the run folder {}: {e}", dir.display())))?;
    }
    let recording = match prep.recorder.take() {
        Some(r) => Some(r.start(Box::new(|name| palmflow_messages::find_type(name).map(|t| (t.json_schema)())))?),
        None => None,
    };
    let stop = prep.stop.clone();
    let ctx = Arc::new(RunCtx {
        lockstep: prep.lockstep,
        promises: prep.promises.clone(),
        stop: stop.clone(),
        duration_ns: opts.duration_ns,
        start_instant: Instant::now(),
        origin_ns: if prep.lockstep { 0 } else { crate::exec::wall_ns() },
    });
    let senders_stop = Arc::new(AtomicBool::new(false));
    let mut sender_threads = Vec::new();
    for (sender, unit) in std::mem::take(&mut prep.senders).into_iter().zip(&prep.units) {
        if let Some(s) = sender {
            sender_threads.push(
                s.spawn(
                    &unit.name,
                    unit.timing.as_ref().and(unit.rt_priority).map(|p| p.saturating_sub(1).max(1)),
                    senders_stop.clone(),
                )
                .map_err(|e| LaunchError::Plan(format!("cannot spawn a thread: {e}")))?,
            );
        }
    }
    let mut handles = Vec::new();
    for unit in std::mem::take(&mut prep.units) {
        let ctx = ctx.clone();
        let name = unit.name.clone();
        handles.push(
            std::thread::Builder::new()
                .name(name)
                .spawn(move || unit.run(&ctx))
                .map_err(|e| LaunchError::Plan(format!("cannot spawn a thread: {e}")))?,
        );
    }
    let mut ends = Vec::new();
    let shutting = prep.shutting_down.clone();
    let mut first_err = None;
    for h in handles {
        match h.join() {
            Ok(end) => {
                if let Err(e) = &end.result {
                    tracing::error!("{e}");
                    first_err.get_or_insert(e.clone());
                }
                ends.push(end);
            }
            Err(_) => {
                first_err.get_or_insert(OperatorError::Tick {
                    operator: "?".into(),
                    message: "a unit thread panicked".into(),
                });
            }
        }
    }
    if let Some((operator, message)) = prep.peer_lost.lock().unwrap_or_else(|e| e.into_inner()).take() {
        first_err = Some(OperatorError::Tick { operator, message });
    }
    if let Some((publisher, source)) = &prep.end_publisher {
        let why = first_err.as_ref().map(|e| e.to_string()).unwrap_or_default();
        let _ = publisher.put(why.into_bytes()).attachment(source.to_le_bytes().to_vec()).wait();
    }
    senders_stop.store(true, Ordering::Release);
    for t in sender_threads {
        t.thread().unpark();
        let _ = t.join();
    }
    shutting.store(true, Ordering::Release);
    if prep.session.is_some() && !prep.remote_machines.is_empty() {
        std::thread::sleep(Duration::from_millis(300)); // let final promises and samples flush
    }
    let streams = prep
        .stats
        .iter()
        .map(|(k, s)| StreamReport {
            key: k.clone(),
            received: s.received.load(Ordering::Relaxed),
            malformed: s.malformed.load(Ordering::Relaxed),
            gaps: s.gaps.load(Ordering::Relaxed),
            reordered: s.reordered.load(Ordering::Relaxed),
            foreign: s.foreign.load(Ordering::Relaxed),
        })
        .collect();
    drop(std::mem::take(&mut prep.keep));
    if let Some(s) = prep.session.take() {
        let _ = s.close().wait();
    }
    let recording = recording.map(|h| h.finish()).transpose()?;
    let units: Vec<UnitSummary> = ends.iter().map(|e| e.report.clone()).collect();
    let error = first_err.as_ref().map(|e| e.to_string());
    let wall_s = started.elapsed().as_secs_f64();
    let mut operators = BTreeMap::new();
    let run_end = crate::operator::RunEnd {
        graph: &prep.graph_name,
        machine: &prep.machine,
        run_dir: opts.run_dir.as_deref(),
        wall_s,
        units: &units,
        error: error.as_deref(),
    };
    for (name, op) in ends.iter_mut().flat_map(|e| e.ops.iter_mut()) {
        if let Some(v) = op.report(&run_end) {
            operators.insert(name.clone(), v);
        }
    }
    let report = LaunchReport {
        graph: prep.graph_name.clone(),
        machine: prep.machine.clone(),
        error,
        operators,
        units,
        streams,
        recording,
        wall_s,
    };
    let text = serde_json::to_string_pretty(&report).unwrap_or_default();
    for path in opts.run_dir.iter().map(|d| d.join("summary.json")).chain(opts.summary_json.clone()) {
        std::fs::write(&path, &text)
            .map_err(|e| LaunchError::Plan(format!("cannot write the run summary {}: {e}", path.display())))?;
    }
    match first_err {
        Some(e) => Err(e.into()),
        None => Ok(report),
    }
}

/// Prepares and runs.
pub fn launch(graph: Graph, reg: &Registry, opts: &LaunchOptions) -> Result<LaunchReport, LaunchError> {
    let prep = prepare(graph, reg, opts)?;
    run(prep, opts)
}

/// Test and benchmark access: activate units by hand, one thread, no Zenoh.
pub struct Harness {
    prep: Prepared,
}

impl Harness {
    /// The whole graph in this process, in-process edges only.
    pub fn new(graph: Graph, reg: &Registry) -> Result<Harness, LaunchError> {
        Harness::with_options(graph, reg, &LaunchOptions::default())
    }
    /// Same with launch options (e.g. `record`: output ports then push into recorder queues, which
    /// no writer drains here).
    pub fn with_options(graph: Graph, reg: &Registry, opts: &LaunchOptions) -> Result<Harness, LaunchError> {
        let mut prep = prepare(graph, reg, opts)?;
        for u in &mut prep.units {
            u.start_all(0, 0)?;
        }
        Ok(Harness { prep })
    }
    /// Runs one activation of unit `name` (a loop or an operator) at graph time `t_ns`, seeing the
    /// samples visible at `t_ns` (lockstep rule).
    pub fn activate(&mut self, name: &str, t_ns: u64) -> Result<(), LaunchError> {
        let u = self
            .prep
            .units
            .iter_mut()
            .find(|u| u.name == name)
            .ok_or_else(|| LaunchError::Plan(format!("no unit `{name}`")))?;
        u.activate(t_ns, false)?;
        Ok(())
    }

    /// The end-of-run report of operator `name` so far (its [`crate::Operator::report`] with no
    /// run folder); None for an unknown operator or one that reports nothing.
    pub fn report(&mut self, name: &str) -> Option<serde_json::Value> {
        let run = crate::operator::RunEnd {
            graph: &self.prep.graph_name,
            machine: &self.prep.machine,
            run_dir: None,
            wall_s: 0.0,
            units: &[],
            error: None,
        };
        let m = self.prep.units.iter_mut().flat_map(|u| u.members.iter_mut()).find(|m| m.io.operator == name)?;
        m.op.report(&run)
    }
}
