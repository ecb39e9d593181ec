//! `palmflow bench transport`: in-process hop, Zenoh hop between two processes at 1 kHz (with
//! real gaps between sends) beside a raw TCP hop of the same payload, and the runtime overhead of
//! one loop tick with four trivial operators.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use palmflow_messages::{JointState, WireMeta, encode};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

use crate::exec::{Erased, Signal};
use crate::operator::{InSlot, SampleMeta};

/// p50 / p99 / max of samples, µs.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Pcts {
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
    /// Samples.
    pub n: usize,
}

/// Percentiles of durations in ns.
pub fn pcts(mut ns: Vec<u64>) -> Pcts {
    ns.sort_unstable();
    let at = |q: f64| ns.get(((ns.len() as f64 - 1.0) * q).round() as usize).copied().unwrap_or(0) as f64 / 1e3;
    Pcts { p50_us: at(0.5), p99_us: at(0.99), max_us: at(1.0), n: ns.len() }
}

/// Same-thread hop: publish into an edge and pull into the consumer's slot (a loop-internal hop).
pub fn in_process_same_thread(n: usize) -> Pcts {
    let erased = Erased::of::<JointState>();
    let edge = (erased.new_edge)(4);
    let mut slot = InSlot { value: (erased.new_value)(), meta: SampleMeta::default(), has: false, fresh: false };
    let msg = JointState::default();
    let mut v = Vec::with_capacity(n);
    for i in 0..n + 100 {
        let t = Instant::now();
        edge.push(&msg, SampleMeta { seq: i as u64, stamp_ns: 0 });
        edge.pull(u64::MAX, false, &mut slot);
        if i >= 100 {
            v.push(t.elapsed().as_nanos() as u64);
        }
    }
    pcts(v)
}

/// Cross-thread hop: publish in one thread, the consumer thread is woken and pulls (1 kHz, gaps).
pub fn in_process_cross_thread(n: usize) -> Pcts {
    let erased = Erased::of::<JointState>();
    let edge = (erased.new_edge)(4);
    let signal = Arc::new(Signal::default());
    let (tx, rx) = mpsc::channel::<u64>();
    let (e2, s2) = (edge.clone(), signal.clone());
    let origin = Instant::now();
    let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
    let d2 = done.clone();
    let consumer = std::thread::spawn(move || {
        let mut slot = InSlot { value: (erased.new_value)(), meta: SampleMeta::default(), has: false, fresh: false };
        let mut seen = 0;
        let mut got = 0;
        while got < n {
            if e2.pull(u64::MAX, false, &mut slot) {
                let now = origin.elapsed().as_nanos() as u64;
                let _ = tx.send(now - slot.meta.stamp_ns);
                got += 1;
            } else if d2.load(std::sync::atomic::Ordering::Acquire) {
                break;
            } else {
                s2.wait(&mut seen, Duration::from_millis(100));
            }
        }
    });
    let msg = JointState::default();
    for i in 0..n {
        std::thread::sleep(Duration::from_micros(1000));
        edge.push(&msg, SampleMeta { seq: i as u64, stamp_ns: origin.elapsed().as_nanos() as u64 });
        signal.notify();
    }
    std::thread::sleep(Duration::from_millis(5));
    done.store(true, std::sync::atomic::Ordering::Release);
    let _ = consumer.join();
    pcts(rx.try_iter().collect())
}

/// Runtime cost of one activation of a loop of four trivial operators (toy estimator, ctrl,
/// relay, relay), plant excluded.
pub fn loop_tick(n: usize) -> Result<Pcts, String> {
    let mut reg = crate::Registry::new();
    crate::toy::register(&mut reg);
    let g = crate::graph::load(std::path::Path::new("bench.yaml"), FOUR_OP_LOOP, &reg, &Default::default())
        .map_err(|e| e.to_string())?;
    let mut h = crate::launch::Harness::new(g, &reg).map_err(|e| e.to_string())?;
    let mut v = Vec::with_capacity(n);
    for k in 0..(n + 200) as u64 {
        let t_ns = k * 1_000_000;
        h.activate("plant", t_ns).map_err(|e| e.to_string())?;
        let t = Instant::now();
        h.activate("control", t_ns).map_err(|e| e.to_string())?;
        if k >= 200 {
            v.push(t.elapsed().as_nanos() as u64);
        }
    }
    Ok(pcts(v))
}

/// A plant and a loop of four trivial operators.
pub const FOUR_OP_LOOP: &str = r#"
name: bench
clock: lockstep
loops:
  control: { trigger: plant/joint_state }
operators:
  plant: { kind: toy_plant, inputs: { torque: relay2/torque } }
  est: { kind: toy_estimator, loop: control, inputs: { joint_state: plant/joint_state } }
  ctrl: { kind: toy_ctrl, loop: control, inputs: { state: est/lcs_state } }
  relay: { kind: toy_relay, loop: control, inputs: { torque: ctrl/torque } }
  relay2: { kind: toy_relay, loop: control, inputs: { torque: relay/torque } }
"#;

fn payload() -> Vec<u8> {
    let mut buf = Vec::new();
    let _ = encode(&JointState { q: [0.5; 7], ..Default::default() }, WireMeta::default(), &mut buf);
    buf
}

/// A QoS of the Zenoh hop benchmark (both directions use it).
struct HopQos {
    name: &'static str,
    priority: Priority,
    congestion: CongestionControl,
    express: bool,
}

const QOS: [HopQos; 2] = [
    HopQos {
        name: "express_realtime_drop",
        priority: Priority::RealTime,
        congestion: CongestionControl::Drop,
        express: true,
    },
    HopQos { name: "zenoh_default", priority: Priority::Data, congestion: CongestionControl::Drop, express: false },
];

/// Zenoh session settings of the hop benchmark (both processes use them): (name, config keys).
const SETUPS: [(&str, &[(&str, &str)]); 2] =
    [("default_config", &[]), ("batching_off", &[("transport/link/tx/queue/batching/enabled", "false")])];

fn setup_keys(name: &str) -> Vec<(String, String)> {
    SETUPS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, keys)| keys.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect())
        .unwrap_or_default()
}

/// Echo peer (child process): for every QoS, zenoh `pfbench/ping/<qos>` -> `pfbench/pong/<qos>`
/// answered from the subscriber callback (no thread hop), and a TCP echo on the endpoint's port + 1.
fn echo_peer(endpoint: &str, setup: &str) -> ExitCode {
    let session = match crate::transport::open_session(&crate::transport::SessionConfig {
        listen: vec![endpoint.into()],
        extra: setup_keys(setup),
        ..Default::default()
    }) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let port: u16 = endpoint.rsplit(':').next().and_then(|p| p.parse().ok()).unwrap_or(7447);
    let Ok(listener) = TcpListener::bind(("127.0.0.1", port + 1)) else { return ExitCode::FAILURE };
    let mut subs = Vec::new();
    for q in &QOS {
        let Ok(pong) = session
            .declare_publisher(format!("pfbench/pong/{}", q.name))
            .priority(q.priority)
            .congestion_control(q.congestion)
            .express(q.express)
            .wait()
        else {
            return ExitCode::FAILURE;
        };
        let Ok(sub) = session
            .declare_subscriber(format!("pfbench/ping/{}", q.name))
            .callback(move |s| {
                let _ = pong.put(s.payload().clone()).wait();
            })
            .wait()
        else {
            return ExitCode::FAILURE;
        };
        subs.push(sub);
    }
    println!("ready");
    let _ = std::io::stdout().flush();
    if let Ok((mut sock, _)) = listener.accept() {
        let _ = sock.set_nodelay(true);
        let mut buf = vec![0u8; payload().len()];
        while sock.read_exact(&mut buf).is_ok() {
            if sock.write_all(&buf).is_err() {
                break;
            }
        }
    }
    std::thread::sleep(Duration::from_secs(600));
    drop(subs);
    ExitCode::SUCCESS
}

/// Zenoh hops of one session setup and one QoS, and the raw TCP hop measured beside them.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HopRun {
    /// Session settings (`default_config`, `batching_off`).
    pub setup: String,
    /// QoS of both directions.
    pub qos: String,
    /// Zenoh hop (round trip / 2; the time is taken in the subscriber callback).
    pub zenoh: Pcts,
    /// Raw TCP hop of the same payload, same processes, measured right after.
    pub raw_tcp: Pcts,
    /// zenoh.p50 / raw_tcp.p50.
    pub ratio_p50: f64,
}

/// Round trips (/2) over Zenoh (every QoS) and raw TCP to a child echo process that uses session
/// settings `setup`, one send per ms (real gaps).
pub fn cross_process(n: usize, setup: &str) -> Result<Vec<HopRun>, String> {
    let port =
        TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?.local_addr().map_err(|e| e.to_string())?.port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut child = std::process::Command::new(exe)
        .args(["bench", "transport", "--echo-peer", &endpoint, "--echo-setup", setup])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    let mut line = [0u8; 6];
    if let Some(out) = child.stdout.as_mut() {
        let _ = out.read_exact(&mut line);
    }
    let result = (|| {
        let session = crate::transport::open_session(&crate::transport::SessionConfig {
            connect: vec![endpoint.clone()],
            extra: setup_keys(setup),
            ..Default::default()
        })
        .map_err(|e| e.to_string())?;
        let bytes = payload();
        let mut zen_runs = Vec::new();
        for q in &QOS {
            let ping = session
                .declare_publisher(format!("pfbench/ping/{}", q.name))
                .priority(q.priority)
                .congestion_control(q.congestion)
                .express(q.express)
                .wait()
                .map_err(|e| e.to_string())?;
            let (tx, rx) = mpsc::channel::<Instant>();
            let tx = std::sync::Mutex::new(tx);
            let _sub = session
                .declare_subscriber(format!("pfbench/pong/{}", q.name))
                .callback(move |_| {
                    let now = Instant::now();
                    let _ = tx.lock().map(|t| t.send(now));
                })
                .wait()
                .map_err(|e| e.to_string())?;
            let t0 = Instant::now();
            while !ping.matching_status().wait().map(|m| m.matching()).unwrap_or(false) {
                if t0.elapsed() > Duration::from_secs(10) {
                    return Err("the echo peer did not subscribe within 10 s".to_string());
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            std::thread::sleep(Duration::from_millis(200));
            let mut zen = Vec::with_capacity(n);
            for i in 0..n + 50 {
                std::thread::sleep(Duration::from_millis(1));
                let t = Instant::now();
                ping.put(bytes.clone()).wait().map_err(|e| e.to_string())?;
                if let Ok(back) = rx.recv_timeout(Duration::from_millis(500)) {
                    if i >= 50 {
                        zen.push((back - t).as_nanos() as u64 / 2);
                    }
                }
            }
            zen_runs.push((q.name, pcts(zen)));
        }
        let mut sock = TcpStream::connect(("127.0.0.1", port + 1)).map_err(|e| e.to_string())?;
        sock.set_nodelay(true).map_err(|e| e.to_string())?;
        let mut back = vec![0u8; bytes.len()];
        let mut tcp = Vec::with_capacity(n);
        for i in 0..n + 50 {
            std::thread::sleep(Duration::from_millis(1));
            let t = Instant::now();
            sock.write_all(&bytes).map_err(|e| e.to_string())?;
            sock.read_exact(&mut back).map_err(|e| e.to_string())?;
            if i >= 50 {
                tcp.push(t.elapsed().as_nanos() as u64 / 2);
            }
        }
        let raw_tcp = pcts(tcp);
        let _ = session.close().wait();
        Ok(zen_runs
            .into_iter()
            .map(|(q, zenoh)| HopRun {
                setup: setup.into(),
                qos: q.into(),
                zenoh,
                raw_tcp,
                ratio_p50: zenoh.p50_us / raw_tcp.p50_us.max(1e-3),
            })
            .collect())
    })();
    let _ = child.kill();
    let _ = child.wait();
    result
}

/// The CLI entry.
pub fn transport_cli(json: bool, samples: usize, echo: Option<String>, echo_setup: &str) -> ExitCode {
    if let Some(ep) = echo {
        return echo_peer(&ep, echo_setup);
    }
    let same = in_process_same_thread(samples * 10);
    tracing::info!("in-process same-thread hop done");
    let cross = in_process_cross_thread(samples);
    tracing::info!("in-process cross-thread hop done");
    let tick = match loop_tick(samples * 5) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("loop tick bench failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    tracing::info!("loop tick done");
    let mut hops = Vec::new();
    for (setup, _) in &SETUPS {
        match cross_process(samples, setup) {
            Ok(x) => hops.extend(x),
            Err(e) => {
                eprintln!("cross-process bench ({setup}) failed: {e}");
                return ExitCode::FAILURE;
            }
        }
        tracing::info!("cross-process hops ({setup}) done");
    }
    let report = serde_json::json!({
        "payload_bytes": payload().len(),
        "in_process_hop_same_thread": same,
        "in_process_hop_cross_thread_1khz": cross,
        "loop_tick_4_trivial_ops": tick,
        "cross_process_hops_1khz_rtt_half": hops,
    });
    if json {
        println!("{report}");
    } else {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
    }
    ExitCode::SUCCESS
}
