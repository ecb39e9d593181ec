//! The Zenoh side of a prepared process ([`super::prepare`]'s last step): a publisher per output
//! port (through a realtime loop's sender thread), a subscriber per remote input, the lockstep
//! promises both ways, the liveliness tokens of operators and streams, the watch on the peers'
//! operators (a second producer, a lost peer), and the run's end from the clock's process.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use palmflow_messages::LoopDiagnostics;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Session, Wait};

use super::{LaunchError, PeerLost, RemoteInput, UnitPlan};
use crate::exec::{Promises, Unit};
use crate::graph::{Graph, OperatorDef};
use crate::operator::{InputMode, SampleMeta};
use crate::registry::Registry;
use crate::transport::{self, LoopSender, SessionConfig, StreamQos, StreamStats, TransportError, ZenohSink};

/// What [`super::prepare`] decided, and the shared state the callbacks need.
pub(super) struct Cx<'a> {
    pub graph: &'a Graph,
    pub reg: &'a Registry,
    pub plans: &'a [UnitPlan],
    pub unit_of: &'a [usize],
    /// Operator -> (local unit, member).
    pub member_at: &'a BTreeMap<usize, (usize, usize)>,
    pub is_local_unit: &'a [bool],
    /// The operator runs in this process.
    pub local: &'a dyn Fn(&OperatorDef) -> bool,
    pub lockstep: bool,
    pub clock_unit: Option<usize>,
    pub clock_op: Option<usize>,
    pub remote_units_exist: bool,
    pub machine: Option<&'a str>,
    pub promises: &'a Arc<Promises>,
    pub producers: &'a Arc<transport::Producers>,
    pub stop: &'a Arc<AtomicBool>,
    pub peer_lost: &'a PeerLost,
    pub running: &'a Arc<AtomicBool>,
    pub shutting_down: &'a Arc<AtomicBool>,
    pub local_ops: &'a BTreeSet<String>,
}

/// The process's Zenoh side: held for the run.
#[derive(Default)]
pub(super) struct Wired {
    pub session: Option<Session>,
    /// Subscribers and tokens, alive while held.
    pub keep: Vec<Box<dyn std::any::Any + Send>>,
    pub stats: Vec<(String, Arc<StreamStats>)>,
    pub senders: Vec<Option<LoopSender>>,
    pub process_id: String,
    pub process_start_ns: u64,
    pub end_publisher: Option<(zenoh::pubsub::Publisher<'static>, u64)>,
}

/// Opens the session and declares everything (see the module doc).
pub(super) fn wire(
    cx: &Cx<'_>,
    scfg: &SessionConfig,
    units: &mut [Unit],
    remote_inputs: BTreeMap<String, RemoteInput>,
) -> Result<Wired, LaunchError> {
    let session = transport::open_session(scfg)?;
    let process_start_ns = crate::exec::wall_ns();
    let process_id = format!("{process_start_ns}-{}", session.zid());
    let source = transport::source_id(&process_id);
    let mut keep: Keep = Vec::new();
    let mut stats = Vec::new();
    let (senders, has_remote_consumer, unit_priority) = outputs(cx, &session, source, units)?;
    subscribe_remote_inputs(cx, &session, remote_inputs, &mut keep, &mut stats)?;
    wire_promises(cx, &session, source, units, &has_remote_consumer, &unit_priority, &mut keep, &mut stats)?;
    declare_tokens(cx, &session, &process_id, units, &mut keep)?;
    watch_peers(cx, &session, &process_id, process_start_ns, &mut keep)?;
    let end_publisher = run_end(cx, &session, source, &mut keep)?;
    Ok(Wired { session: Some(session), keep, stats, senders, process_id, process_start_ns, end_publisher })
}

/// A declaration on `key` that Zenoh refused.
fn derr(key: &str, e: zenoh::Error) -> TransportError {
    TransportError::Declare { key: key.into(), reason: e.to_string() }
}

/// Subscribers and tokens, alive while held.
type Keep = Vec<Box<dyn std::any::Any + Send>>;

/// A publisher per output port (a realtime loop's through its sender thread), with each unit's
/// priority; which units have a consumer on another machine.
fn outputs(
    cx: &Cx<'_>,
    session: &Session,
    source: u64,
    units: &mut [Unit],
) -> Result<(Vec<Option<LoopSender>>, Vec<bool>, Vec<Priority>), LaunchError> {
    let Cx { graph, reg, plans, unit_of, local, lockstep, .. } = *cx;
    let n_units = plans.len();
    // consumers of each stream, for QoS and "always send"
    let consumer_ops = |p: usize, port: &str| -> Vec<usize> {
        let name = &graph.operators[p].name;
        graph
            .operators
            .iter()
            .enumerate()
            .filter(|(_, o)| o.inputs.iter().any(|e| &e.from.operator == name && e.from.port == port))
            .map(|(i, _)| i)
            .chain(
                graph
                    .loops
                    .iter()
                    .filter(|l| &l.trigger.operator == name && l.trigger.port == port)
                    .flat_map(|l| l.members.clone()),
            )
            .collect()
    };
    let unit_priority: Vec<Priority> = (0..n_units)
        .map(|gu| {
            let rt = plans[gu].loop_idx.is_some()
                || plans[gu].members.iter().any(|&p| {
                    let kind = reg.kind(&graph.operators[p].kind).expect("validated");
                    kind.outputs
                        .iter()
                        .any(|o| consumer_ops(p, o.name).iter().any(|&c| graph.operators[c].loop_name.is_some()))
                });
            if rt { Priority::RealTime } else { Priority::DataHigh }
        })
        .collect();
    let data_cc = if lockstep { CongestionControl::Block } else { CongestionControl::Drop };
    // A realtime loop's streams leave through a sender thread of its own (LoopSender).
    let mut senders: Vec<Option<LoopSender>> =
        units.iter().map(|u| (!lockstep && u.timing.is_some()).then(LoopSender::new)).collect();
    let mut has_remote_consumer = vec![false; n_units];
    for (&oi, &(lu, m)) in cx.member_at {
        let kind = reg.kind(&graph.operators[oi].kind).expect("validated");
        let gu = unit_of[oi];
        for (o, out) in units[lu].members[m].outs.iter_mut().enumerate() {
            let always = consumer_ops(oi, kind.outputs[o].name).iter().any(|&c| !local(&graph.operators[c]));
            has_remote_consumer[gu] |= always;
            // A remote consumer that reads every sample (queued input) must not lose any:
            // Block, except from a realtime loop, which never waits on the network (a link
            // cut or a slow reader would stop its torque output). Local queued readers do not
            // concern the Zenoh publisher.
            let port = kind.outputs[o].name;
            let pname = &graph.operators[oi].name;
            let queued_remote = graph.operators.iter().any(|c| {
                !local(c)
                    && c.inputs
                        .iter()
                        .any(|e| &e.from.operator == pname && e.from.port == port && e.mode == InputMode::Queued)
            });
            let in_loop = graph.operators[oi].loop_name.is_some();
            let congestion = if queued_remote && (lockstep || !in_loop) { CongestionControl::Block } else { data_cc };
            let qos = StreamQos { priority: unit_priority[gu], congestion };
            let sink = ZenohSink::new(session, &out.stream.clone(), qos, always, source)?;
            out.remote = Some(match senders.get_mut(lu).and_then(|s| s.as_mut()) {
                Some(sender) => Box::new(sender.add(sink)),
                None => Box::new(sink),
            });
        }
    }
    for (lu, u) in units.iter_mut().enumerate() {
        let prio = unit_priority[u.id];
        if let Some(t) = u.timing.as_mut() {
            let key = t.port.stream.clone();
            let sink = ZenohSink::new(
                session,
                &key,
                StreamQos { priority: prio, congestion: CongestionControl::Drop },
                false,
                source,
            )?;
            t.port.remote = Some(match senders.get_mut(lu).and_then(|s| s.as_mut()) {
                Some(sender) => Box::new(sender.add(sink)),
                None => Box::new(sink),
            });
        }
    }
    Ok((senders, has_remote_consumer, unit_priority))
}

/// A subscriber per stream that another machine produces and this one reads: decoded once,
/// taken only from the stream's live producer, handed to every local reader.
fn subscribe_remote_inputs(
    cx: &Cx<'_>,
    session: &Session,
    remote_inputs: BTreeMap<String, RemoteInput>,
    keep: &mut Keep,
    stats: &mut Vec<(String, Arc<StreamStats>)>,
) -> Result<(), LaunchError> {
    let producers = cx.producers;
    // remote inputs
    for (key, ri) in remote_inputs {
        let st = Arc::new(StreamStats::default());
        stats.push((key.clone(), st.clone()));
        let scratch = Mutex::new((ri.erased.new_value)());
        let erased = ri.erased;
        let targets = ri.targets;
        let k2 = key.clone();
        let (producer, prods) = (ri.producer, producers.clone());
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let src = transport::sample_source(&sample);
                if !prods.takes(&producer, src) {
                    st.foreign(&k2, &producer, src);
                    return;
                }
                let bytes = sample.payload().to_bytes();
                let mut v = scratch.lock().unwrap_or_else(|e| e.into_inner());
                match (erased.decode)(&bytes, &mut **v) {
                    Ok(meta) => {
                        st.seq(meta.seq);
                        let meta = SampleMeta { seq: meta.seq, stamp_ns: meta.stamp_ns };
                        for (edge, sig) in &targets {
                            edge.push(&**v, meta);
                            sig.notify();
                        }
                    }
                    Err(e) => st.malformed(&k2, &e),
                }
            })
            .wait()
            .map_err(|e| derr(&key, e))?;
        keep.push(Box::new(sub));
    }
    Ok(())
}

/// Lockstep promises: ours published where a remote unit depends on them, theirs received
/// (from the process that runs the unit only).
#[allow(clippy::too_many_arguments)]
fn wire_promises(
    cx: &Cx<'_>,
    session: &Session,
    source: u64,
    units: &[Unit],
    has_remote_consumer: &[bool],
    unit_priority: &[Priority],
    keep: &mut Keep,
    stats: &mut Vec<(String, Arc<StreamStats>)>,
) -> Result<(), LaunchError> {
    let Cx { graph, plans, is_local_unit, clock_unit, remote_units_exist, .. } = *cx;
    let (promises, producers) = (cx.promises, cx.producers);
    let n_units = plans.len();
    // promises: publish ours where someone remote depends on them, receive theirs
    for u in units.iter() {
        let publish = has_remote_consumer[u.id] || (clock_unit == Some(u.id) && remote_units_exist);
        if publish {
            let key = transport::promise_key(&graph.name, &u.name);
            let publisher = session
                .declare_publisher(key.clone())
                .priority(unit_priority[u.id])
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
                .map_err(|e| derr(&key, e))?;
            promises.set_remote_publisher(
                u.id,
                Box::new(move |g: u64| {
                    let _ = publisher.put(g.to_le_bytes().to_vec()).attachment(source.to_le_bytes().to_vec()).wait();
                }),
            );
        }
    }
    let mut subscribed = vec![false; n_units];
    for u in units.iter() {
        for &(d, _) in &u.deps {
            if is_local_unit[d] || subscribed[d] {
                continue;
            }
            subscribed[d] = true;
            let key = transport::promise_key(&graph.name, &plans[d].name);
            let p2 = promises.clone();
            // Only the process that runs the unit's operators may promise for it (its first
            // member stands for all: a unit runs in one process).
            let op = graph.operators[plans[d].members[0]].name.clone();
            let (prods, st, k2) = (producers.clone(), Arc::new(StreamStats::default()), key.clone());
            stats.push((key.clone(), st.clone()));
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    let src = transport::sample_source(&sample);
                    if prods.of(&op) == 0 || !prods.takes(&op, src) {
                        st.foreign(&k2, &op, src);
                        return;
                    }
                    let b = sample.payload().to_bytes();
                    match <[u8; 8]>::try_from(&b[..]) {
                        Ok(arr) => {
                            st.received.fetch_add(1, Ordering::Relaxed);
                            p2.raise(d, u64::from_le_bytes(arr));
                        }
                        Err(_) => st.malformed(&k2, &format!("a promise is 8 bytes, found {}", b.len())),
                    }
                })
                .wait()
                .map_err(|e| derr(&key, e))?;
            keep.push(Box::new(sub));
        }
    }
    Ok(())
}

/// Liveliness tokens: each local operator (with its process) and each stream it produces.
fn declare_tokens(
    cx: &Cx<'_>,
    session: &Session,
    process_id: &str,
    units: &[Unit],
    keep: &mut Keep,
) -> Result<(), LaunchError> {
    let Cx { graph, reg, .. } = *cx;
    // liveliness
    for (&oi, _) in cx.member_at {
        let op = &graph.operators[oi];
        let kind = reg.kind(&op.kind).expect("validated");
        let key = transport::op_token(&graph.name, &op.machine, &op.name, &op.kind, process_id);
        keep.push(Box::new(session.liveliness().declare_token(key.clone()).wait().map_err(|e| derr(&key, e))?));
        for p in kind.outputs {
            let key = transport::stream_token(&graph.name, &op.name, p.name, p.ty.name);
            keep.push(Box::new(session.liveliness().declare_token(key.clone()).wait().map_err(|e| derr(&key, e))?));
        }
    }
    for u in units.iter() {
        if let Some(t) = &u.timing {
            let (_, rest) = t.port.stream.split_once('/').unwrap_or(("", ""));
            let (lname, _) = rest.split_once('/').unwrap_or(("", ""));
            let key = transport::stream_token(
                &graph.name,
                lname,
                "diagnostics",
                <LoopDiagnostics as palmflow_messages::Message>::NAME,
            );
            keep.push(Box::new(session.liveliness().declare_token(key.clone()).wait().map_err(|e| derr(&key, e))?));
        }
    }
    Ok(())
}

/// The watch on the graph's operator tokens: a second process running a local operator (the
/// later one yields), and in lockstep a peer lost before it finished (the run ends, naming it).
fn watch_peers(
    cx: &Cx<'_>,
    session: &Session,
    process_id: &str,
    process_start_ns: u64,
    keep: &mut Keep,
) -> Result<(), LaunchError> {
    let Cx { graph, unit_of, lockstep, .. } = *cx;
    let (promises, producers, stop, peer_lost, running_flag, shutting_down, local_ops) =
        (cx.promises, cx.producers, cx.stop, cx.peer_lost, cx.running, cx.shutting_down, cx.local_ops);
    let machine = cx.machine.map(str::to_string);
    let watch = format!("{}/@pf/op/**", graph.name);
    let own = format!("{}/@pf/op/{}/", graph.name, machine.clone().unwrap_or_default());
    let all_local = machine.is_none();
    let quiet = shutting_down.clone();
    // Operator name -> its unit, to tell a peer that finished from one that was lost.
    let op_units: BTreeMap<String, usize> =
        graph.operators.iter().enumerate().map(|(i, o)| (o.name.clone(), unit_of[i])).collect();
    let (p3, stop2, lost2) = (promises.clone(), stop.clone(), peer_lost.clone());
    let local_ops = local_ops.clone();
    let me = process_id.to_string();
    let my_start = process_start_ns;
    let running = running_flag.clone();
    let graph_name = graph.name.clone();
    let lease = graph.lease_ns.unwrap_or(10_000_000_000); // Zenoh's default lease
    let prods = producers.clone();
    let lost = session
        .liveliness()
        .declare_subscriber(watch.clone())
        .history(true)
        .callback(move |s| {
            let key = s.key_expr().as_str();
            let mine = all_local || key.starts_with(&own);
            let Some(token) = transport::OpToken::parse(key) else { return };
            let (m, op) = (token.machine, token.op);
            let others_left = prods.token(&token, key, s.kind() == zenoh::sample::SampleKind::Put);
            if s.kind() == zenoh::sample::SampleKind::Put {
                if !local_ops.contains(op) || token.process == me {
                    return;
                }
                // Two processes run `op`: the one that started later yields (the check at the
                // start of the run catches most; this, the ones that met too late).
                if token.started_ns().is_some_and(|t| t < my_start) {
                    let why = transport::second_producer(&graph_name, op, m);
                    tracing::error!("{why}");
                    lost2.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert((op.to_string(), why));
                    stop2.store(true, Ordering::Release);
                } else if running.load(Ordering::Acquire) {
                    tracing::error!(
                        "another process (machine `{m}`) declares operator `{op}`, which runs here; it is refused (one live producer per stream)"
                    );
                }
                return;
            }
            // A refused second process leaving, while the first runs on, is no loss.
            if mine || others_left > 0 || quiet.load(Ordering::Acquire) {
                return;
            }
            let finished = op_units.get(op).is_some_and(|&u| p3.get(u) == u64::MAX);
            if !lockstep || finished {
                // Realtime: the loop holds without plans and resumes when the peer returns.
                tracing::warn!("peer lost: operator `{op}` of machine `{m}` is gone");
                return;
            }
            let why = format!(
                "machine `{m}` was lost: its operator `{op}` left before finishing (the process ended or was killed, or the link was down for longer than the graph's lease, {:.1} s); a lockstep run cannot go on without it",
                lease as f64 * 1e-9
            );
            tracing::error!("{why}");
            lost2.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert((op.to_string(), why));
            stop2.store(true, Ordering::Release);
        })
        .wait()
        .map_err(|e| derr(&watch, e))?;
    keep.push(Box::new(lost));
    Ok(())
}

/// The run's end: published by the clock's process, heard by the others.
fn run_end(
    cx: &Cx<'_>,
    session: &Session,
    source: u64,
    keep: &mut Keep,
) -> Result<Option<(zenoh::pubsub::Publisher<'static>, u64)>, LaunchError> {
    let Cx { graph, clock_op, remote_units_exist, .. } = *cx;
    let (producers, stop) = (cx.producers, cx.stop);
    let member_at = cx.member_at;
    let mut end_publisher = None;
    // The run ends where its clock runs: the process of the clock source tells the others
    // when its run is over (they stop; a realtime peer would otherwise wait for it forever,
    // and its promise of the end does not come when it ended with an error).
    let end_key = transport::end_key(&graph.name);
    match clock_op {
        Some(c) if member_at.contains_key(&c) && remote_units_exist => {
            let publisher = session
                .declare_publisher(end_key.clone())
                .congestion_control(CongestionControl::Block)
                .express(true)
                .wait()
                .map_err(|e| derr(&end_key, e))?;
            end_publisher = Some((publisher, source));
        }
        Some(c) if member_at.contains_key(&c) => {}
        Some(c) => {
            let (clock, machine) = (graph.operators[c].name.clone(), graph.operators[c].machine.clone());
            let (prods, stop3) = (producers.clone(), stop.clone());
            let sub = session
                .declare_subscriber(end_key.clone())
                .callback(move |sample| {
                    if prods.of(&clock) == 0 || !prods.takes(&clock, transport::sample_source(&sample)) {
                        return;
                    }
                    let why = String::from_utf8_lossy(&sample.payload().to_bytes()).into_owned();
                    let how = if why.is_empty() { "normally".to_string() } else { format!("with an error: {why}") };
                    tracing::info!("machine `{machine}` (the clock, `{clock}`) ended the run {how}; stopping");
                    stop3.store(true, Ordering::Release);
                })
                .wait()
                .map_err(|e| derr(&end_key, e))?;
            keep.push(Box::new(sub));
        }
        None => {}
    }
    Ok(end_publisher)
}
