//! Zenoh transport: one session per process, publishers per output stream, subscribers per
//! remote input stream, liveliness tokens, and the promise channel of lockstep graphs.
//!
//! Keys: streams `<graph>/<operator>/<port>`; runtime-internal keys live under the verbatim chunk
//! `@pf` (`<graph>/@pf/op/<machine>/<operator>/<kind>/<start ns>-<zenoh id>`, `<graph>/@pf/stream/<operator>/<port>/<type>`,
//! `<graph>/@pf/ready/<machine>`, `<graph>/@pf/g/<unit>`, `<graph>/@pf/end`), so `**` subscriptions of monitors never
//! see them.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Config, Session, Wait};

use crate::exec::RemoteSink;

/// Transport failures.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// Bad Zenoh configuration.
    #[error("zenoh configuration {what}: {reason}")]
    Config { what: String, reason: String },
    /// Session could not open.
    #[error("cannot open the zenoh session: {0}; check the listen/connect endpoints")]
    Open(String),
    /// A declaration failed.
    #[error("zenoh declaration on `{key}` failed: {reason}")]
    Declare { key: String, reason: String },
    /// Peers did not show up.
    #[error(
        "timed out after {secs} s waiting for machines {missing:?} to come up (start `palmflow launch --machine NAME` on each)"
    )]
    NotReady { secs: u64, missing: Vec<String> },
}

/// How to open the session.
#[derive(Debug, Clone, Default)]
pub struct SessionConfig {
    /// A Zenoh JSON5 configuration file (the machine's `zenoh:` in the graph).
    pub file: Option<PathBuf>,
    /// Endpoints to listen on (override the file), e.g. `tcp/127.0.0.1:7447`.
    pub listen: Vec<String>,
    /// Endpoints to connect to (override the file).
    pub connect: Vec<String>,
    /// `transport/link/tx/lease`, ns.
    pub lease_ns: Option<u64>,
    /// Further configuration keys, applied last: (key path, JSON5 value).
    pub extra: Vec<(String, String)>,
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "[]".into())
}

/// Opens the process's (only) Zenoh session: a peer, multicast scouting off unless the file
/// says otherwise, explicit endpoints.
pub fn open_session(cfg: &SessionConfig) -> Result<Session, TransportError> {
    let cerr = |what: &str, e: zenoh::Error| TransportError::Config { what: what.into(), reason: e.to_string() };
    let mut config = match &cfg.file {
        Some(p) => Config::from_file(p).map_err(|e| cerr(&p.display().to_string(), e))?,
        None => {
            let mut c = Config::default();
            c.insert_json5("mode", "\"peer\"").map_err(|e| cerr("mode", e))?;
            c.insert_json5("scouting/multicast/enabled", "false").map_err(|e| cerr("scouting", e))?;
            c.insert_json5("listen/endpoints", "[]").map_err(|e| cerr("listen", e))?;
            c
        }
    };
    if !cfg.listen.is_empty() {
        config.insert_json5("listen/endpoints", &json_list(&cfg.listen)).map_err(|e| cerr("listen", e))?;
    }
    if !cfg.connect.is_empty() {
        config.insert_json5("connect/endpoints", &json_list(&cfg.connect)).map_err(|e| cerr("connect", e))?;
    }
    if let Some(lease) = cfg.lease_ns {
        let ms = (lease / 1_000_000).max(100);
        config.insert_json5("transport/link/tx/lease", &ms.to_string()).map_err(|e| cerr("lease", e))?;
        let keep_alive = 4;
        config
            .insert_json5("transport/link/tx/keep_alive", &keep_alive.to_string())
            .map_err(|e| cerr("keep_alive", e))?;
    }
    for (k, v) in &cfg.extra {
        config
            .insert_json5(k, v)
            .map_err(|e| cerr(&format!("key `{k}` = `{v}` (the value must be JSON5 of the key's type)"), e))?;
    }
    zenoh::open(config).wait().map_err(|e| TransportError::Open(e.to_string()))
}

/// QoS of a stream.
#[derive(Debug, Clone, Copy)]
pub struct StreamQos {
    /// Zenoh priority.
    pub priority: Priority,
    /// Drop (latest-value streams in realtime) or Block (lockstep: no loss allowed).
    pub congestion: CongestionControl,
}

/// Publisher of one stream: encodes only when someone listens (matching status) unless a remote
/// operator consumes it.
/// Every sample carries its process's [`source_id`] as its attachment, so a receiver takes a
/// stream only from the process that runs its producer ([`Producers`]).
pub(crate) struct ZenohSink {
    publisher: zenoh::pubsub::Publisher<'static>,
    matching: Arc<AtomicBool>,
    always: bool,
    source: u64,
}

impl ZenohSink {
    pub(crate) fn new(
        session: &Session,
        key: &str,
        qos: StreamQos,
        always: bool,
        source: u64,
    ) -> Result<ZenohSink, TransportError> {
        let derr = |e: zenoh::Error| TransportError::Declare { key: key.into(), reason: e.to_string() };
        let publisher = session
            .declare_publisher(key.to_owned())
            .priority(qos.priority)
            .congestion_control(qos.congestion)
            .express(true)
            .wait()
            .map_err(derr)?;
        let matching =
            Arc::new(AtomicBool::new(publisher.matching_status().wait().map(|m| m.matching()).unwrap_or(true)));
        let m2 = matching.clone();
        publisher
            .matching_listener()
            .callback(move |s| m2.store(s.matching(), Ordering::Release))
            .background()
            .wait()
            .map_err(derr)?;
        Ok(ZenohSink { publisher, matching, always, source })
    }
}

impl RemoteSink for ZenohSink {
    fn wanted(&self) -> bool {
        self.always || self.matching.load(Ordering::Acquire)
    }
    fn send(&mut self, bytes: &[u8]) {
        if let Err(e) = self.publisher.put(bytes.to_vec()).attachment(self.source.to_le_bytes().to_vec()).wait() {
            tracing::warn!("put on {} failed: {e}", self.publisher.key_expr());
        }
    }
}

/// One stream's hand-off slot between a loop and its sender thread: the newest encoded sample
/// not yet sent (drop-oldest).
struct Mailbox {
    slot: Mutex<(Vec<u8>, bool)>,
    /// Samples replaced before the sender took them, or not handed over (slot busy).
    dropped: AtomicU64,
}

/// The sending side of a loop's streams: a thread that makes the Zenoh puts, so the loop thread
/// never waits on the network (a link cut, a slow reader). Each stream keeps only its newest
/// unsent sample; older ones are dropped and counted. A stream's three buffers (the loop's, the
/// mailbox's, the sender's) are swapped, never shared with another stream, so once they have
/// grown to its sample size the hand-off copies without allocating.
pub(crate) struct LoopSender {
    streams: Vec<(Arc<Mailbox>, ZenohSink, Vec<u8>)>,
    signal: Arc<crate::edge::Signal>,
}

/// The loop's end of one stream of a [`LoopSender`].
pub(crate) struct HandOffSink {
    mailbox: Arc<Mailbox>,
    signal: Arc<crate::edge::Signal>,
    matching: Arc<AtomicBool>,
    always: bool,
    spare: Vec<u8>,
}

impl LoopSender {
    pub(crate) fn new() -> LoopSender {
        LoopSender { streams: Vec::new(), signal: Arc::new(crate::edge::Signal::default()) }
    }

    /// Routes a publisher through this sender; the returned sink goes on the loop's port.
    pub(crate) fn add(&mut self, sink: ZenohSink) -> HandOffSink {
        let mailbox =
            Arc::new(Mailbox { slot: Mutex::new((Vec::with_capacity(256), false)), dropped: AtomicU64::new(0) });
        let h = HandOffSink {
            mailbox: mailbox.clone(),
            signal: self.signal.clone(),
            matching: sink.matching.clone(),
            always: sink.always,
            spare: Vec::with_capacity(256),
        };
        self.streams.push((mailbox, sink, Vec::with_capacity(256)));
        h
    }

    /// Starts the thread (at SCHED_FIFO `rt_priority` where allowed: the loop's priority less
    /// one, so the other threads of the process do not starve it); it ends when `stop` is set
    /// (after a last flush).
    pub(crate) fn spawn(
        self,
        name: &str,
        rt_priority: Option<u8>,
        stop: Arc<AtomicBool>,
    ) -> std::io::Result<std::thread::JoinHandle<()>> {
        std::thread::Builder::new().name(format!("{name}-send")).spawn(move || {
            if let Some(p) = rt_priority {
                // Without the privilege the thread runs at the default priority (the loop warns).
                let _ = crate::rt::set_current_thread_fifo(p);
            }
            let mut streams = self.streams;
            let mut seen = 0;
            loop {
                let stopping = stop.load(Ordering::Acquire);
                for (mb, sink, buf) in streams.iter_mut() {
                    let full = {
                        let mut slot = mb.slot.lock().unwrap_or_else(|e| e.into_inner());
                        let full = std::mem::replace(&mut slot.1, false);
                        if full {
                            std::mem::swap(&mut slot.0, buf);
                        }
                        full
                    };
                    if full {
                        sink.send(buf);
                    }
                }
                if stopping {
                    return;
                }
                self.signal.wait(&mut seen, Duration::from_millis(50));
            }
        })
    }
}

impl RemoteSink for HandOffSink {
    fn wanted(&self) -> bool {
        self.always || self.matching.load(Ordering::Acquire)
    }
    fn dropped(&self) -> u64 {
        self.mailbox.dropped.load(Ordering::Relaxed)
    }
    fn send(&mut self, bytes: &[u8]) {
        self.spare.clear();
        self.spare.extend_from_slice(bytes);
        let Ok(mut slot) = self.mailbox.slot.try_lock() else {
            self.mailbox.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        if slot.1 {
            self.mailbox.dropped.fetch_add(1, Ordering::Relaxed);
        }
        std::mem::swap(&mut slot.0, &mut self.spare);
        slot.1 = true;
        drop(slot);
        self.signal.notify();
    }
}

/// Counters of a received stream.
#[derive(Debug, Default)]
pub struct StreamStats {
    /// Samples accepted.
    pub received: AtomicU64,
    /// Samples dropped as malformed (bad bytes, wrong type or schema).
    pub malformed: AtomicU64,
    /// Sequence numbers skipped (lost samples).
    pub gaps: AtomicU64,
    /// Samples that arrived with a sequence number not above the previous one.
    pub reordered: AtomicU64,
    /// Samples dropped because another process than the stream's live producer sent them.
    pub foreign: AtomicU64,
    pub(crate) last_seq: Mutex<Option<u64>>,
    pub(crate) last_log: Mutex<Option<Instant>>,
}

impl StreamStats {
    /// Records a sequence number.
    pub(crate) fn seq(&self, seq: u64) {
        self.received.fetch_add(1, Ordering::Relaxed);
        let mut last = self.last_seq.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(prev) = *last {
            if seq > prev + 1 {
                self.gaps.fetch_add(seq - prev - 1, Ordering::Relaxed);
            } else if seq <= prev {
                self.reordered.fetch_add(1, Ordering::Relaxed);
            }
        }
        *last = Some(seq);
    }
    /// Counts a malformed sample and logs at most once per second.
    pub(crate) fn malformed(&self, key: &str, err: &dyn std::fmt::Display) {
        let n = self.malformed.fetch_add(1, Ordering::Relaxed) + 1;
        let mut last = self.last_log.lock().unwrap_or_else(|e| e.into_inner());
        if last.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            *last = Some(Instant::now());
            tracing::warn!("stream {key}: dropped malformed sample ({n} so far): {err}");
        }
    }
}

impl StreamStats {
    /// Counts a sample from a process that does not run the stream's producer `op`, and logs at
    /// most once per second.
    pub(crate) fn foreign(&self, key: &str, op: &str, source: Option<u64>) {
        let n = self.foreign.fetch_add(1, Ordering::Relaxed) + 1;
        let mut last = self.last_log.lock().unwrap_or_else(|e| e.into_inner());
        if last.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            *last = Some(Instant::now());
            let from =
                source.map_or_else(|| "a publisher that is no palmflow process".into(), |s| format!("source {s:016x}"));
            tracing::warn!(
                "stream {key}: dropped a sample from {from}, which does not run operator `{op}` ({n} so far); only the process that runs `{op}` feeds this stream. Stop the other publisher"
            );
        }
    }
}

/// A process's source id: 64 bits of its process id (`<start ns>-<zenoh id>`, FNV-1a), never 0.
pub fn source_id(process: &str) -> u64 {
    let h = process.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
    h.max(1)
}

/// The source id in a sample's attachment (None: no attachment of 8 bytes).
pub(crate) fn sample_source(sample: &zenoh::sample::Sample) -> Option<u64> {
    let a = sample.attachment()?.to_bytes();
    <[u8; 8]>::try_from(&a[..]).ok().map(u64::from_le_bytes)
}

/// The live producer of every operator, from the operators' liveliness tokens: of the processes
/// whose token for an operator is up, the one that started first (the others yield, see
/// [`second_producer`]). A receiver takes an operator's samples only from that process; while no
/// process runs the operator (the producer is down, or a hand-started publisher feeds the
/// stream during bring-up), it takes them from anyone and the consumer's own checks apply.
pub(crate) struct Producers {
    live: Mutex<std::collections::BTreeMap<String, std::collections::BTreeSet<String>>>,
    source: std::collections::BTreeMap<String, AtomicU64>,
}

impl Producers {
    /// A table for the graph's operators.
    pub(crate) fn new<'a>(ops: impl IntoIterator<Item = &'a str>) -> Producers {
        Producers {
            live: Mutex::default(),
            source: ops.into_iter().map(|o| (o.to_string(), AtomicU64::new(0))).collect(),
        }
    }

    /// A token appeared (`up`) or left; returns how many processes now run its operator.
    pub(crate) fn token(&self, token: &OpToken<'_>, key: &str, up: bool) -> usize {
        let mut live = self.live.lock().unwrap_or_else(|e| e.into_inner());
        let keys = live.entry(token.op.to_string()).or_default();
        if up {
            keys.insert(key.to_string());
        } else {
            keys.remove(key);
        }
        let first = keys
            .iter()
            .filter_map(|k| OpToken::parse(k))
            .min_by_key(|t| (t.started_ns().unwrap_or(u64::MAX), t.process.to_string()))
            .map_or(0, |t| source_id(t.process));
        if let Some(s) = self.source.get(token.op)
            && s.swap(first, Ordering::AcqRel) != first
        {
            tracing::debug!("operator `{}`: producer now {first:016x}", token.op);
        }
        keys.len()
    }

    /// Tokens found by a query: taken for the operators no token event has named yet.
    pub(crate) fn seed(&self, keys: &[String]) {
        let known: std::collections::BTreeSet<String> =
            self.live.lock().unwrap_or_else(|e| e.into_inner()).keys().cloned().collect();
        for k in keys {
            if let Some(t) = OpToken::parse(k)
                && !known.contains(t.op)
            {
                self.token(&t, k, true);
            }
        }
    }

    /// The source id of the process that runs `op` (0: none runs it).
    pub(crate) fn of(&self, op: &str) -> u64 {
        self.source.get(op).map_or(0, |s| s.load(Ordering::Acquire))
    }

    /// Whether a sample of `op` from `source` is taken: from its producer, or from anyone while
    /// no process runs `op`.
    pub(crate) fn takes(&self, op: &str, source: Option<u64>) -> bool {
        let want = self.of(op);
        want == 0 || source == Some(want)
    }
}

/// Liveliness key of an operator.
/// `session`: the declaring process, `<start time, UNIX ns>-<Zenoh id>`, so two processes
/// running the same operator declare different tokens and can tell which started first.
pub fn op_token(graph: &str, machine: &str, op: &str, kind: &str, session: &str) -> String {
    format!("{graph}/@pf/op/{machine}/{op}/{kind}/{session}")
}

/// The parts of an operator's liveliness key ([`op_token`]).
pub struct OpToken<'a> {
    pub graph: &'a str,
    pub machine: &'a str,
    pub op: &'a str,
    pub kind: &'a str,
    /// `<start time, UNIX ns>-<Zenoh id>` of the declaring process.
    pub process: &'a str,
}

impl<'a> OpToken<'a> {
    /// Splits `<graph>/@pf/op/<machine>/<operator>/<kind>/<process>`; None for other keys.
    pub fn parse(key: &'a str) -> Option<OpToken<'a>> {
        let parts: Vec<&str> = key.split('/').collect();
        match parts[..] {
            [graph, "@pf", "op", machine, op, kind, process] => Some(OpToken { graph, machine, op, kind, process }),
            _ => None,
        }
    }

    /// When the declaring process started, UNIX ns.
    pub fn started_ns(&self) -> Option<u64> {
        self.process.split('-').next()?.parse().ok()
    }
}

/// Why a process does not run operator `op`: it already runs in another one.
pub(crate) fn second_producer(graph: &str, op: &str, machine: &str) -> String {
    format!(
        "operator `{op}` of graph `{graph}` already runs in another process (on machine `{machine}`), started before this one: a second one would feed the same consumers with a second stream of samples. Stop that process first, or run this one with another --machine"
    )
}

/// Liveliness key of a stream (type name with `/` as `:`).
pub fn stream_token(graph: &str, op: &str, port: &str, ty: &str) -> String {
    format!("{graph}/@pf/stream/{op}/{port}/{}", ty.replace('/', ":"))
}

/// Liveliness key of a ready machine.
pub fn ready_token(graph: &str, machine: &str) -> String {
    format!("{graph}/@pf/ready/{machine}")
}

/// Key on which the process of the clock source says that the run is over (empty payload: it
/// ended normally; else its error).
pub fn end_key(graph: &str) -> String {
    format!("{graph}/@pf/end")
}

/// Key of a unit's promise.
pub fn promise_key(graph: &str, unit: &str) -> String {
    format!("{graph}/@pf/g/{unit}")
}

/// Keys of live liveliness tokens matching `key_expr`.
pub fn live_tokens(session: &Session, key_expr: &str, timeout: Duration) -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(replies) = session.liveliness().get(key_expr.to_owned()).timeout(timeout).wait() {
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                out.push(sample.key_expr().as_str().to_owned());
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

/// Waits until every machine in `machines` has declared its ready token.
pub fn wait_ready(
    session: &Session,
    graph: &str,
    machines: &[String],
    timeout: Duration,
) -> Result<(), TransportError> {
    let start = Instant::now();
    loop {
        let live = live_tokens(session, &format!("{graph}/@pf/ready/*"), Duration::from_millis(500));
        let missing: Vec<String> =
            machines.iter().filter(|m| !live.contains(&ready_token(graph, m))).cloned().collect();
        if missing.is_empty() {
            return Ok(());
        }
        if start.elapsed() > timeout {
            return Err(TransportError::NotReady { secs: timeout.as_secs(), missing });
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}
