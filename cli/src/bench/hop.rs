//! The cross-process hop: Zenoh between two processes at 1 kHz with real gaps between sends,
//! beside a raw TCP hop of the same payload between the same two processes.
//!
//! Every (session setup, core placement) pair gets two fresh processes: an echo peer and a client.
//! The client stamps each message with CLOCK_MONOTONIC just before `put` / `write`; the echo peer
//! takes the one-way hop in its subscriber callback (or after `read`) and answers, so the client
//! also gets the round trip. Placements: `shared_cores` lets the scheduler place both processes
//! (on an idle 2-core VM it runs them on one core, where a wake-up is a cheap context switch);
//! `one_core_each` pins them to different cores, as two machines would run them, so every hop
//! wakes an idle core, for TCP and Zenoh alike.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, ChildStdout, Command, ExitCode, Stdio};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use palmflow_messages::{JointState, WireMeta, decode_header, encode};
use zenoh::Wait;
use zenoh::qos::{CongestionControl, Priority};

use super::{Pcts, pcts};

/// Zenoh runtime layout (`ZENOH_RUNTIME`) that runs socket reads, accepts and application tasks on
/// one `net` worker, the thread that owns the sockets' reactor: a received message reaches the
/// callback without a hand-off between Zenoh's thread pools.
pub const NET_RUNTIME: &str =
    "(rx: (handover: net), acc: (handover: net), app: (handover: net), net: (worker_threads: 1))";

/// A session setup of the hop: Zenoh config keys (JSON5 values) and the runtime layout, used by
/// both processes.
pub struct Setup {
    /// Name in the report and for `--setup`.
    pub name: &'static str,
    /// Zenoh config keys.
    pub keys: &'static [(&'static str, &'static str)],
    /// `ZENOH_RUNTIME`, or Zenoh's default layout.
    pub runtime: Option<&'static str>,
    /// What it is, for the report.
    pub what: &'static str,
}

/// The measured setups.
pub const SETUPS: [Setup; 3] = [
    Setup { name: "default", keys: &[], runtime: None, what: "Zenoh's defaults" },
    Setup {
        name: "batching_off_net_runtime",
        keys: &[("transport/link/tx/queue/batching/enabled", "false")],
        runtime: Some(NET_RUNTIME),
        what: "batching off, reads on the reactor's thread; priorities kept",
    },
    Setup {
        name: "lowlatency_net_runtime",
        keys: &[("transport/unicast/lowlatency", "true"), ("transport/unicast/qos/enabled", "false")],
        runtime: Some(NET_RUNTIME),
        what: "Zenoh's low-latency transport (the publishing thread writes the socket; no priorities), reads on the reactor's thread",
    },
];

/// Where the two processes run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Placement {
    /// The scheduler's choice.
    SharedCores,
    /// Client on core 0, echo peer on core 1.
    OneCoreEach,
}

impl Placement {
    /// Name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Placement::SharedCores => "shared_cores",
            Placement::OneCoreEach => "one_core_each",
        }
    }
    fn cpu(self, role: Role) -> Option<usize> {
        match (self, role) {
            (Placement::SharedCores, _) => None,
            (Placement::OneCoreEach, Role::Client) => Some(0),
            (Placement::OneCoreEach, Role::Echo) => Some(1),
        }
    }
}

/// The two processes of a hop measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    /// Answers pings, records one-way hops.
    Echo,
    /// Sends pings, records round trips.
    Client,
}

/// A QoS of the Zenoh hop (both directions use it).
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

/// Warm-up messages of every stream, not counted.
const WARMUP: u64 = 50;

/// CLOCK_MONOTONIC, ns. All processes of a host share it, so a one-way hop is the receiver's
/// clock minus the stamp the sender wrote into the message just before sending it.
fn mono_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime only writes the timespec it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Pins the calling thread, and the threads it creates afterwards, to one core.
fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET and sched_setaffinity only read or
    // write the set they are given.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 { Ok(()) } else { Err(format!("cannot pin to core {cpu}: {}", std::io::Error::last_os_error())) }
}

/// The hop's payload: an encoded JointState whose wire stamp is the send time.
fn stamped(seq: u64, out: &mut Vec<u8>) {
    out.clear();
    let _ = encode(&JointState { q: [0.5; 7], ..Default::default() }, WireMeta { seq, stamp_ns: mono_ns() }, out);
}

/// Size of the hop's payload, bytes.
pub fn payload_bytes() -> usize {
    let mut b = Vec::new();
    stamped(0, &mut b);
    b.len()
}

/// One-way hop of a received payload, ns; `None` for warm-up messages and foreign bytes.
fn one_way_ns(bytes: &[u8]) -> Option<u64> {
    let now = mono_ns();
    let (header, _) = decode_header(bytes).ok()?;
    (header.meta.seq >= WARMUP).then(|| now.saturating_sub(header.meta.stamp_ns))
}

fn setup_named(name: &str) -> Result<&'static Setup, String> {
    SETUPS.iter().find(|s| s.name == name).ok_or_else(|| {
        let names: Vec<&str> = SETUPS.iter().map(|s| s.name).collect();
        format!("unknown setup `{name}`; known setups: {}", names.join(", "))
    })
}

fn open(setup: &Setup, listen: Option<&str>, connect: Option<&str>) -> Result<zenoh::Session, String> {
    palmflow_runtime::transport::open_session(&palmflow_runtime::transport::SessionConfig {
        listen: listen.map(|e| vec![e.to_string()]).unwrap_or_default(),
        connect: connect.map(|e| vec![e.to_string()]).unwrap_or_default(),
        extra: setup.keys.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        ..Default::default()
    })
    .map_err(|e| e.to_string())
}

/// TCP port of the raw hop: the Zenoh endpoint's port + 1.
fn tcp_port(endpoint: &str) -> Result<u16, String> {
    endpoint
        .rsplit(':')
        .next()
        .and_then(|p| p.parse::<u16>().ok())
        .map(|p| p + 1)
        .ok_or_else(|| format!("bad endpoint `{endpoint}`"))
}

/// One-way hops seen by the echo peer, printed as one JSON line when the TCP client hangs up.
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct EchoReport {
    /// Per QoS name, one-way Zenoh hops, ns.
    zenoh: Vec<(String, Vec<u64>)>,
    /// One-way raw TCP hops, ns.
    tcp: Vec<u64>,
}

/// Round trips seen by the client, printed as one JSON line at its end.
#[derive(Debug, Default, serde::Serialize, serde::Deserialize)]
struct ClientReport {
    /// Per QoS name, Zenoh round trips, ns.
    zenoh: Vec<(String, Vec<u64>)>,
    /// Raw TCP round trips, ns.
    tcp: Vec<u64>,
}

fn print_line<T: serde::Serialize>(what: &str, v: &T) {
    println!("{what} {}", serde_json::to_string(v).unwrap_or_default());
    let _ = std::io::stdout().flush();
}

/// A role's process (`palmflow bench transport --hop-role ...`).
pub fn role_main(role: Role, endpoint: &str, setup: &str, cpu: Option<usize>, samples: usize) -> ExitCode {
    let run = || -> Result<(), String> {
        if let Some(c) = cpu {
            pin_to_cpu(c)?;
        }
        let setup = setup_named(setup)?;
        match role {
            Role::Echo => echo(endpoint, setup),
            Role::Client => client(endpoint, setup, samples),
        }
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("palmflow bench ({role:?}): {e}");
            ExitCode::FAILURE
        }
    }
}

/// Echo peer: every QoS's `pfbench/ping/<qos>` answered on `pfbench/pong/<qos>` from the
/// subscriber callback, and a TCP echo; prints the one-way hops when the TCP client hangs up.
fn echo(endpoint: &str, setup: &Setup) -> Result<(), String> {
    let session = open(setup, Some(endpoint), None)?;
    let listener = TcpListener::bind(("127.0.0.1", tcp_port(endpoint)?)).map_err(|e| e.to_string())?;
    let mut subs = Vec::new();
    let mut seen = Vec::new();
    for q in &QOS {
        let pong = session
            .declare_publisher(format!("pfbench/pong/{}", q.name))
            .priority(q.priority)
            .congestion_control(q.congestion)
            .express(q.express)
            .wait()
            .map_err(|e| e.to_string())?;
        let hops = Arc::new(Mutex::new(Vec::<u64>::with_capacity(100_000)));
        let h2 = hops.clone();
        let sub = session
            .declare_subscriber(format!("pfbench/ping/{}", q.name))
            .callback(move |s| {
                let ns = one_way_ns(&s.payload().to_bytes());
                if let (Some(ns), Ok(mut h)) = (ns, h2.lock()) {
                    h.push(ns);
                }
                let _ = pong.put(s.payload().clone()).wait();
            })
            .wait()
            .map_err(|e| e.to_string())?;
        subs.push(sub);
        seen.push((q.name.to_string(), hops));
    }
    print_line("ready", &());
    let mut tcp = Vec::with_capacity(100_000);
    let (mut sock, _) = listener.accept().map_err(|e| e.to_string())?;
    sock.set_nodelay(true).map_err(|e| e.to_string())?;
    let mut len = [0u8; 4];
    let mut buf = Vec::new();
    while sock.read_exact(&mut len).is_ok() {
        buf.resize(u32::from_le_bytes(len) as usize, 0);
        sock.read_exact(&mut buf).map_err(|e| e.to_string())?;
        if let Some(ns) = one_way_ns(&buf) {
            tcp.push(ns);
        }
        sock.write_all(&len).and_then(|_| sock.write_all(&buf)).map_err(|e| e.to_string())?;
    }
    drop(subs);
    let zenoh = seen.into_iter().map(|(q, h)| (q, h.lock().map(|v| v.clone()).unwrap_or_default())).collect();
    print_line("echo", &EchoReport { zenoh, tcp });
    let _ = session.close().wait();
    Ok(())
}

/// Client: `samples` pings per QoS then over TCP, one per ms; prints the round trips.
fn client(endpoint: &str, setup: &Setup, samples: usize) -> Result<(), String> {
    let session = open(setup, None, Some(endpoint))?;
    let total = samples as u64 + WARMUP;
    let mut bytes = Vec::new();
    let mut report = ClientReport::default();
    for q in &QOS {
        let ping = session
            .declare_publisher(format!("pfbench/ping/{}", q.name))
            .priority(q.priority)
            .congestion_control(q.congestion)
            .express(q.express)
            .wait()
            .map_err(|e| e.to_string())?;
        let (tx, rx) = mpsc::channel::<Instant>();
        let tx = Mutex::new(tx);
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
        let mut rtt = Vec::with_capacity(samples);
        for seq in 0..total {
            std::thread::sleep(Duration::from_millis(1));
            let t = Instant::now();
            stamped(seq, &mut bytes);
            ping.put(bytes.clone()).wait().map_err(|e| e.to_string())?;
            if let Ok(back) = rx.recv_timeout(Duration::from_millis(500))
                && seq >= WARMUP
            {
                rtt.push((back - t).as_nanos() as u64);
            }
        }
        report.zenoh.push((q.name.to_string(), rtt));
    }
    let mut sock = TcpStream::connect(("127.0.0.1", tcp_port(endpoint)?)).map_err(|e| e.to_string())?;
    sock.set_nodelay(true).map_err(|e| e.to_string())?;
    let mut frame = Vec::new();
    let mut back = Vec::new();
    for seq in 0..total {
        std::thread::sleep(Duration::from_millis(1));
        let t = Instant::now();
        stamped(seq, &mut bytes);
        frame.clear();
        frame.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
        frame.extend_from_slice(&bytes);
        sock.write_all(&frame).map_err(|e| e.to_string())?;
        back.resize(frame.len(), 0);
        sock.read_exact(&mut back).map_err(|e| e.to_string())?;
        if seq >= WARMUP {
            report.tcp.push(t.elapsed().as_nanos() as u64);
        }
    }
    sock.shutdown(std::net::Shutdown::Write).map_err(|e| e.to_string())?;
    let _ = session.close().wait();
    print_line("client", &report);
    Ok(())
}

/// Zenoh hop of one setup, placement and QoS, and the raw TCP hop measured beside it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HopRun {
    /// Session setup ([`SETUPS`]).
    pub setup: String,
    /// `shared_cores` or `one_core_each`.
    pub placement: String,
    /// QoS of both directions.
    pub qos: String,
    /// Zenoh hop, one way: from just before `put` to the subscriber callback in the other process.
    pub zenoh_one_way: Pcts,
    /// Raw TCP hop of the same payload, one way: from just before `write` to the return of `read`
    /// in the other process; same processes, measured right after the Zenoh hops.
    pub raw_tcp_one_way: Pcts,
    /// zenoh_one_way.p50 / raw_tcp_one_way.p50.
    pub ratio_one_way_p50: f64,
    /// Zenoh round trip / 2 (the echo answers from its subscriber callback).
    pub zenoh_rtt_half: Pcts,
    /// Raw TCP round trip / 2.
    pub raw_tcp_rtt_half: Pcts,
}

/// Reads lines of a role's stdout until one starts with `what `; returns the rest.
fn expect_line(out: &mut BufReader<ChildStdout>, what: &str) -> Result<String, String> {
    let mut line = String::new();
    loop {
        line.clear();
        if out.read_line(&mut line).map_err(|e| e.to_string())? == 0 {
            return Err(format!("the {what} process ended without its report"));
        }
        if let Some(rest) = line.trim().strip_prefix(what) {
            return Ok(rest.trim().to_string());
        }
    }
}

fn spawn(role: Role, endpoint: &str, setup: &Setup, placement: Placement, samples: usize) -> Result<Child, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(exe);
    cmd.args(["bench", "transport", "--hop-endpoint", endpoint, "--hop-setup", setup.name])
        .args(["--hop-role", if role == Role::Echo { "echo" } else { "client" }])
        .args(["--samples", &samples.to_string()])
        .stdout(Stdio::piped());
    if let Some(cpu) = placement.cpu(role) {
        cmd.args(["--hop-cpu", &cpu.to_string()]);
    }
    match setup.runtime {
        Some(r) => cmd.env("ZENOH_RUNTIME", r),
        None => cmd.env_remove("ZENOH_RUNTIME"),
    };
    cmd.spawn().map_err(|e| format!("cannot start the {role:?} process: {e}"))
}

/// Measures one setup and placement with `samples` sends per stream.
pub fn measure(setup: &Setup, placement: Placement, samples: usize) -> Result<Vec<HopRun>, String> {
    let port =
        TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?.local_addr().map_err(|e| e.to_string())?.port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut echo = spawn(Role::Echo, &endpoint, setup, placement, samples)?;
    let result = (|| {
        let mut echo_out = BufReader::new(echo.stdout.take().ok_or("no stdout of the echo process")?);
        expect_line(&mut echo_out, "ready")?;
        let mut client = spawn(Role::Client, &endpoint, setup, placement, samples)?;
        let mut client_out = BufReader::new(client.stdout.take().ok_or("no stdout of the client process")?);
        let c = expect_line(&mut client_out, "client");
        let _ = client.wait();
        let c: ClientReport = serde_json::from_str(&c?).map_err(|e| format!("client report: {e}"))?;
        let e: EchoReport =
            serde_json::from_str(&expect_line(&mut echo_out, "echo")?).map_err(|e| format!("echo report: {e}"))?;
        let half = |v: &[u64]| pcts(v.iter().map(|ns| ns / 2).collect());
        let raw_tcp_one_way = pcts(e.tcp.clone());
        let raw_tcp_rtt_half = half(&c.tcp);
        Ok(QOS
            .iter()
            .map(|q| {
                let find = |v: &[(String, Vec<u64>)]| {
                    v.iter().find(|(n, _)| n == q.name).map(|(_, x)| x.clone()).unwrap_or_default()
                };
                let zenoh_one_way = pcts(find(&e.zenoh));
                HopRun {
                    setup: setup.name.into(),
                    placement: placement.name().into(),
                    qos: q.name.into(),
                    zenoh_one_way,
                    raw_tcp_one_way,
                    ratio_one_way_p50: zenoh_one_way.p50_us / raw_tcp_one_way.p50_us.max(1e-3),
                    zenoh_rtt_half: half(&find(&c.zenoh)),
                    raw_tcp_rtt_half,
                }
            })
            .collect())
    })();
    let _ = echo.kill();
    let _ = echo.wait();
    result
}

/// The placements this machine can run: `one_core_each` needs two cores.
pub fn placements() -> (Vec<Placement>, Option<String>) {
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    if cores >= 2 {
        (vec![Placement::SharedCores, Placement::OneCoreEach], None)
    } else {
        (vec![Placement::SharedCores], Some(format!("one_core_each skipped: {cores} core available")))
    }
}

/// Checks `--setup` names.
pub fn check_setups(only: &[String]) -> Result<(), String> {
    only.iter().try_for_each(|o| setup_named(o).map(|_| ()))
}
