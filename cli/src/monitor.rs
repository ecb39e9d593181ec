//! Monitoring from any host that reaches the Zenoh network: `list`, `echo`, `hz`, `record`.
//! Samples are decoded by the type name in their header, looked up in the [`Registry`].

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use palmflow_messages::decode_header;
use zenoh::{Session, Wait};

use palmflow_runtime::Registry;
use palmflow_runtime::record::{McapSink, Recorded};
use palmflow_runtime::transport::{TransportError, live_tokens};

/// A live operator or stream seen through liveliness.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct Listing {
    /// `(graph, machine, operator, kind)`.
    pub operators: Vec<(String, String, String, String)>,
    /// `(stream key, type name)`.
    pub streams: Vec<(String, String)>,
}

/// Live operators and streams of every graph (or of `graph`).
pub fn list(session: &Session, graph: Option<&str>) -> Listing {
    let g = graph.unwrap_or("*");
    let mut operators = Vec::new();
    for k in live_tokens(session, &format!("{g}/@pf/op/**"), Duration::from_secs(1)) {
        if let Some(t) = palmflow_runtime::transport::OpToken::parse(&k) {
            operators.push((t.graph.into(), t.machine.into(), t.op.into(), t.kind.into()));
        }
    }
    let mut streams = Vec::new();
    for k in live_tokens(session, &format!("{g}/@pf/stream/**"), Duration::from_secs(1)) {
        let parts: Vec<&str> = k.split('/').collect();
        if parts.len() == 6 {
            streams.push((format!("{}/{}/{}", parts[0], parts[3], parts[4]), parts[5].replace(':', "/")));
        }
    }
    Listing { operators, streams }
}

/// A received sample: its key, its bytes, when it arrived.
type Raw = (String, Vec<u8>, Instant);

/// A message type's name and its JSON schema.
type Schema = (&'static str, fn() -> serde_json::Value);

/// Receives raw samples of `key_expr` into a channel.
fn subscribe(
    session: &Session,
    key_expr: &str,
) -> Result<(zenoh::pubsub::Subscriber<()>, mpsc::Receiver<Raw>), TransportError> {
    let (tx, rx) = mpsc::channel();
    let tx = Mutex::new(tx);
    let sub = session
        .declare_subscriber(key_expr.to_owned())
        .callback(move |s| {
            let _ = tx.lock().unwrap_or_else(|e| e.into_inner()).send((
                s.key_expr().as_str().to_owned(),
                s.payload().to_bytes().into_owned(),
                Instant::now(),
            ));
        })
        .wait()
        .map_err(|e| TransportError::Declare { key: key_expr.into(), reason: e.to_string() })?;
    Ok((sub, rx))
}

/// Decodes a sample to `(type name, seq, stamp_ns, json)`.
pub fn decode_json(reg: &Registry, bytes: &[u8]) -> Result<(String, u64, u64, serde_json::Value), String> {
    let (h, _) = decode_header(bytes).map_err(|e| e.to_string())?;
    let ty = reg.message(h.type_name).ok_or_else(|| format!("unknown message type `{}`", h.type_name))?;
    let (meta, json) = (ty.decode_json)(bytes).map_err(|e| e.to_string())?;
    Ok((h.type_name.to_owned(), meta.seq, meta.stamp_ns, json))
}

/// Limits of a monitoring command.
#[derive(Debug, Clone, Copy, Default)]
pub struct Limits {
    /// Stop after this many samples.
    pub count: Option<u64>,
    /// Stop after this wall time.
    pub duration: Option<Duration>,
}

fn done(limits: &Limits, n: u64, start: Instant, stop: &AtomicBool) -> bool {
    stop.load(Ordering::Acquire)
        || limits.count.is_some_and(|c| n >= c)
        || limits.duration.is_some_and(|d| start.elapsed() >= d)
}

/// Prints decoded samples of `stream` as JSON lines `{"key","type","seq","stamp_ns","value"}`.
pub fn echo(
    session: &Session,
    reg: &Registry,
    stream: &str,
    limits: Limits,
    stop: &AtomicBool,
    out: &mut dyn Write,
) -> Result<u64, TransportError> {
    let (_sub, rx) = subscribe(session, stream)?;
    let start = Instant::now();
    let mut n = 0;
    let mut bad = 0u64;
    while !done(&limits, n, start, stop) {
        let Ok((key, bytes, _)) = rx.recv_timeout(Duration::from_millis(50)) else { continue };
        match decode_json(reg, &bytes) {
            Ok((ty, seq, stamp, value)) => {
                let line = serde_json::json!({ "key": key, "type": ty, "seq": seq, "stamp_ns": stamp, "value": value });
                let _ = writeln!(out, "{line}");
                n += 1;
            }
            Err(e) => {
                bad += 1;
                if bad == 1 || bad.is_power_of_two() {
                    tracing::warn!("{key}: dropped malformed sample ({bad} so far): {e}");
                }
            }
        }
    }
    Ok(n)
}

/// Rate statistics of a stream.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Rate {
    /// Samples seen.
    pub samples: u64,
    /// Mean rate, Hz.
    pub hz: f64,
    /// Shortest period, s.
    pub min_s: f64,
    /// Longest period, s.
    pub max_s: f64,
    /// Standard deviation of the period, s.
    pub std_s: f64,
}

/// Rate of arrivals from periods between consecutive samples.
pub fn rate_of(arrivals: &[Instant]) -> Rate {
    let periods: Vec<f64> = arrivals.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect();
    if periods.is_empty() {
        return Rate { samples: arrivals.len() as u64, ..Default::default() };
    }
    let n = periods.len() as f64;
    let mean = periods.iter().sum::<f64>() / n;
    let var = periods.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / n;
    Rate {
        samples: arrivals.len() as u64,
        hz: 1.0 / mean,
        min_s: periods.iter().cloned().fold(f64::INFINITY, f64::min),
        max_s: periods.iter().cloned().fold(0.0, f64::max),
        std_s: var.sqrt(),
    }
}

/// Measures the rate of `stream`, printing a JSON line per window of one second.
pub fn hz(
    session: &Session,
    stream: &str,
    limits: Limits,
    stop: &AtomicBool,
    out: &mut dyn Write,
) -> Result<Rate, TransportError> {
    let (_sub, rx) = subscribe(session, stream)?;
    let start = Instant::now();
    let mut all = Vec::new();
    let mut window = Vec::new();
    let mut last_print = Instant::now();
    while !done(&limits, all.len() as u64, start, stop) {
        if let Ok((_, _, t)) = rx.recv_timeout(Duration::from_millis(50)) {
            all.push(t);
            window.push(t);
        }
        if last_print.elapsed() >= Duration::from_secs(1) && window.len() > 1 {
            let _ = writeln!(out, "{}", serde_json::to_string(&rate_of(&window)).unwrap_or_default());
            window.clear();
            last_print = Instant::now();
        }
    }
    let r = rate_of(&all);
    let _ = writeln!(out, "{}", serde_json::to_string(&r).unwrap_or_default());
    Ok(r)
}

/// Records `streams` (key expressions; empty: every stream) to an MCAP file with JSON messages
/// and the JSON schema of each type. Log time: the sample's stamp.
pub fn record(
    session: &Session,
    reg: &Registry,
    streams: &[String],
    path: &Path,
    limits: Limits,
    stop: &Arc<AtomicBool>,
) -> Result<u64, palmflow_runtime::launch::LaunchError> {
    let keys: Vec<String> = if streams.is_empty() { vec!["**".into()] } else { streams.to_vec() };
    let mut subs = Vec::new();
    let (tx, rx) = mpsc::channel();
    for k in &keys {
        let (sub, r) = subscribe(session, k)?;
        subs.push(sub);
        let tx = tx.clone();
        std::thread::spawn(move || {
            while let Ok(x) = r.recv() {
                if tx.send(x).is_err() {
                    break;
                }
            }
        });
    }
    drop(tx);
    let start = Instant::now();
    let schemas: Vec<Schema> = reg.messages().iter().map(|t| (t.name, t.json_schema)).collect();
    let mut sink = McapSink::create(
        path,
        Box::new(move |name| schemas.iter().find(|(n, _)| *n == name).map(|(_, schema)| schema())),
    )?;
    let mut n = 0;
    while !done(&limits, n, start, stop) {
        let Ok((key, bytes, _)) = rx.recv_timeout(Duration::from_millis(50)) else { continue };
        if let Ok((ty, seq, stamp, value)) = decode_json(reg, &bytes) {
            sink.write(&Recorded {
                topic: key,
                type_name: ty,
                seq,
                log_time_ns: stamp,
                json: serde_json::to_vec(&value).unwrap_or_default(),
            })?;
            n += 1;
        }
    }
    drop(subs);
    sink.finish()?;
    Ok(n)
}
