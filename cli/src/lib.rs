//! palmflow-cli: the `palmflow` commands over the runtime (`launch`, `check`, `graph`, `list`,
//! `echo`, `hz`, `record`, `bench`), the monitors ([`monitor`]), the Mermaid printer
//! ([`mermaid`]) and the benches ([`bench`]). A binary calls [`main_with`] with its
//! [`Registry`] and its own subcommands.

pub mod bench;
pub mod mermaid;
pub mod monitor;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use palmflow_runtime::Registry;
use palmflow_runtime::graph::{Overrides, load_file};

/// palmflow: run and inspect dataflow graphs of typed operators over Zenoh.
#[derive(Parser, Debug)]
#[command(name = "palmflow", version)]
pub struct Cli<E: Subcommand> {
    #[command(subcommand)]
    command: Command<E>,
}

/// A binary without commands of its own.
#[derive(Subcommand, Debug)]
pub enum NoCommands {}

/// The runtime's commands, then the binary's own.
// Parsed once per process: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand, Debug)]
enum Command<E: Subcommand> {
    #[command(flatten)]
    Runtime(RuntimeCommand),
    #[command(flatten)]
    Binary(E),
}

#[derive(Subcommand, Debug)]
enum RuntimeCommand {
    /// Validate a graph file; prints every error as FILE:LINE:COL: message. Exit 0 if valid.
    Check {
        /// Graph file.
        file: PathBuf,
    },
    /// Print a Mermaid diagram of a graph (operators, streams, machines).
    Graph {
        /// Graph file.
        file: PathBuf,
    },
    /// Run a graph (the operators of one machine, or all of it).
    Launch(LaunchArgs),
    /// Live operators (with their machine) and streams (with their types).
    List {
        #[command(flatten)]
        net: NetArgs,
        /// Only this graph.
        #[arg(long)]
        graph: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Print decoded samples of a stream (key expression) as JSON lines.
    Echo {
        /// Stream key, e.g. `tray-retrieval/c3/plan` (wildcards allowed).
        stream: String,
        #[command(flatten)]
        net: NetArgs,
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Rate of a stream: Hz and min/max/std of the period, one JSON line per second.
    Hz {
        /// Stream key.
        stream: String,
        #[command(flatten)]
        net: NetArgs,
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Record streams (default: all) to MCAP, JSON messages with a JSON schema per type.
    Record {
        /// Output file.
        #[arg(short = 'o', long = "output")]
        output: PathBuf,
        /// Stream keys (default: every stream).
        streams: Vec<String>,
        #[command(flatten)]
        net: NetArgs,
        #[command(flatten)]
        limits: LimitArgs,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchWhat,
    },
}

#[derive(Subcommand, Debug)]
enum BenchWhat {
    /// In-process hop, Zenoh hop between two processes at 1 kHz beside raw TCP, loop tick cost.
    Transport {
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Samples per measurement.
        #[arg(long, default_value_t = 2000)]
        samples: usize,
        /// Only these session setups of the cross-process hop (repeatable; default all: default,
        /// batching_off_net_runtime, lowlatency_net_runtime).
        #[arg(long)]
        setup: Vec<String>,
        /// (internal) run as one process of the cross-process hop.
        #[arg(long, hide = true, value_enum)]
        hop_role: Option<crate::bench::hop::Role>,
        /// (internal) the echo peer's Zenoh endpoint.
        #[arg(long, hide = true, default_value = "")]
        hop_endpoint: String,
        /// (internal) the session setup.
        #[arg(long, hide = true, default_value = "default")]
        hop_setup: String,
        /// (internal) the core to pin to.
        #[arg(long, hide = true)]
        hop_cpu: Option<usize>,
    },
}

#[derive(clap::Args, Debug)]
struct NetArgs {
    /// Zenoh endpoint of a running graph (repeatable; default tcp/127.0.0.1:7447).
    #[arg(long)]
    connect: Vec<String>,
    /// Zenoh configuration key, `KEY:VALUE` with a JSON5 value, as the graph's processes use it
    /// (repeatable), e.g. `transport/unicast/lowlatency:true`.
    #[arg(long = "zenoh-cfg", value_parser = parse_zenoh_cfg)]
    zenoh_cfg: Vec<(String, String)>,
}

impl NetArgs {
    fn session(&self) -> Result<zenoh::Session, palmflow_runtime::transport::TransportError> {
        let connect = if self.connect.is_empty() { vec![DEFAULT_ENDPOINT.to_string()] } else { self.connect.clone() };
        palmflow_runtime::transport::open_session(&palmflow_runtime::transport::SessionConfig {
            connect,
            extra: self.zenoh_cfg.clone(),
            ..Default::default()
        })
    }
}

/// `KEY:VALUE` of `--zenoh-cfg` (the key is a Zenoh config path, the value JSON5).
fn parse_zenoh_cfg(s: &str) -> Result<(String, String), String> {
    match s.split_once(':') {
        Some((k, v)) if !k.trim().is_empty() && !v.trim().is_empty() => Ok((k.trim().into(), v.trim().into())),
        _ => Err(format!(
            "`{s}` is not KEY:VALUE (a Zenoh config path and a JSON5 value), e.g. transport/unicast/lowlatency:true"
        )),
    }
}

#[derive(clap::Args, Debug)]
struct LimitArgs {
    /// Stop after this many samples.
    #[arg(long)]
    count: Option<u64>,
    /// Stop after this long (`5s`).
    #[arg(long, value_parser = palmflow_runtime::graph::parse_duration)]
    duration: Option<u64>,
}

impl LimitArgs {
    fn limits(&self) -> crate::monitor::Limits {
        crate::monitor::Limits { count: self.count, duration: self.duration.map(std::time::Duration::from_nanos) }
    }
}

#[derive(clap::Args, Debug)]
struct LaunchArgs {
    /// Graph file.
    file: PathBuf,
    /// Run only the operators placed on this machine; the rest is reached over Zenoh.
    #[arg(long)]
    machine: Option<String>,
    /// Override a placement: `op=machine` (repeatable).
    #[arg(long = "place", value_parser = Overrides::parse_place)]
    place: Vec<(String, String)>,
    /// Override a parameter: `op.param=value`, value in YAML (repeatable).
    #[arg(long = "set", value_parser = Overrides::parse_set)]
    set: Vec<(String, String, String)>,
    /// Stop after this much graph time (`10s`, `500ms`; sim time in lockstep graphs).
    #[arg(long, value_parser = palmflow_runtime::graph::parse_duration)]
    duration: Option<u64>,
    /// Run with this clock instead of the file's `clock:` (`lockstep` or `realtime`).
    #[arg(long, value_parser = parse_clock)]
    clock: Option<palmflow_runtime::ClockMode>,
    /// Zenoh endpoint to listen on (repeatable; overrides the machine's config file).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable; overrides the machine's config file).
    #[arg(long)]
    connect: Vec<String>,
    /// Zenoh configuration key, `KEY:VALUE` with a JSON5 value, applied over the machine's config
    /// file (repeatable), e.g. `transport/unicast/lowlatency:true`.
    #[arg(long = "zenoh-cfg", value_parser = parse_zenoh_cfg)]
    zenoh_cfg: Vec<(String, String)>,
    /// No Zenoh session at all (in-process only; needs the whole graph in this process).
    #[arg(long)]
    no_zenoh: bool,
    /// Record every stream produced by this process to this MCAP file (default: `recording.mcap`
    /// in the run folder). Realtime graphs stream it to disk as they run; lockstep graphs write it
    /// sorted by graph time at the end (byte-identical for identical runs).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Keep the run folder but write no recording (a lockstep run of the tray task records
    /// about 8 MB per simulated second).
    #[arg(long, conflicts_with = "record")]
    no_record: bool,
    /// Run folder: the summary, the recording and the operators' reports. Default for lockstep
    /// graphs: `runs/<graph>-<UTC date-time>` (realtime graphs: none unless given).
    #[arg(long, conflicts_with = "no_run_dir")]
    run_dir: Option<PathBuf>,
    /// No run folder (and no recording unless `--record`).
    #[arg(long)]
    no_run_dir: bool,
    /// Write the run summary as JSON to this file (also `summary.json` in the run folder).
    #[arg(long)]
    summary_json: Option<PathBuf>,
}

/// `runs/<graph>-<UTC yyyymmdd-hhmmss>[-<machine>]`.
pub fn default_run_dir(graph: &str, machine: Option<&str>) -> PathBuf {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // civil date from days since 1970-01-01 (H. Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let mut name = format!("{graph}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem / 60 % 60, rem % 60);
    if let Some(m) = machine {
        name.push('-');
        name.push_str(m);
    }
    PathBuf::from("runs").join(name)
}

/// Runs the CLI with `registry`: the runtime's commands and the binary's own, `E` (a clap
/// subcommand enum, [`NoCommands`] for none), which `binary` runs.
pub fn main_with<E: Subcommand>(registry: Registry, binary: impl FnOnce(E) -> ExitCode) -> ExitCode {
    let cli = match Cli::<E>::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { ExitCode::from(2) } else { ExitCode::SUCCESS };
        }
    };
    match cli.command {
        Command::Binary(e) => binary(e),
        Command::Runtime(command) => run(command, &registry),
    }
}

fn run(command: RuntimeCommand, reg: &Registry) -> ExitCode {
    match command {
        RuntimeCommand::Check { file } => match load_file(&file, reg, &Overrides::default()) {
            Ok(g) => {
                println!(
                    "{}: ok ({} operators, {} machines, {} loops)",
                    file.display(),
                    g.operators.len(),
                    g.machines.len(),
                    g.loops.len()
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                eprintln!("{}: {} error(s)", file.display(), e.diagnostics.len());
                ExitCode::FAILURE
            }
        },
        RuntimeCommand::Launch(args) => launch(args, reg),
        RuntimeCommand::List { net, graph, json } => with_session(&net, |session| {
            let l = crate::monitor::list(&session, graph.as_deref());
            if json {
                println!("{}", serde_json::to_string(&l).unwrap_or_default());
            } else {
                println!("operators:");
                for (g, m, o, k) in &l.operators {
                    println!("  {g}/{o}  kind {k}  on {m}");
                }
                println!("streams:");
                for (k, t) in &l.streams {
                    println!("  {k}  {t}");
                }
            }
            ExitCode::SUCCESS
        }),
        RuntimeCommand::Echo { stream, net, limits } => with_session(&net, |session| {
            let stop = stop_on_signal();
            let mut out = std::io::stdout().lock();
            match crate::monitor::echo(&session, reg, &stream, limits.limits(), &stop, &mut out) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => fail(e),
            }
        }),
        RuntimeCommand::Hz { stream, net, limits } => with_session(&net, |session| {
            let stop = stop_on_signal();
            let mut out = std::io::stdout().lock();
            match crate::monitor::hz(&session, &stream, limits.limits(), &stop, &mut out) {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => fail(e),
            }
        }),
        RuntimeCommand::Record { output, streams, net, limits } => with_session(&net, |session| {
            let stop = stop_on_signal();
            match crate::monitor::record(&session, reg, &streams, &output, limits.limits(), &stop) {
                Ok(n) => {
                    eprintln!("palmflow: recorded {n} samples to {}", output.display());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            }
        }),
        RuntimeCommand::Bench {
            what: BenchWhat::Transport { json, samples, setup, hop_role, hop_endpoint, hop_setup, hop_cpu },
        } => {
            init_logging();
            let role = hop_role.map(|role| crate::bench::RoleArgs {
                role,
                endpoint: hop_endpoint,
                setup: hop_setup,
                cpu: hop_cpu,
            });
            crate::bench::transport_cli(json, samples, &setup, role)
        }
        RuntimeCommand::Graph { file } => match load_file(&file, reg, &Overrides::default()) {
            Ok(g) => {
                print!("{}", crate::mermaid::mermaid(&g, reg));
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("{e}");
                ExitCode::FAILURE
            }
        },
    }
}

/// Default endpoint of a single-machine launch (and of monitors without `--connect`).
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Installs the log subscriber (`RUST_LOG` overrides; default warnings, runtime info).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,palmflow_runtime=info"));
    let _ =
        tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).try_init();
}

/// A flag set on Ctrl-C or SIGTERM.
pub fn stop_on_signal() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = stop.clone();
    let _ = std::thread::Builder::new().name("signals".into()).spawn(move || {
        let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_all().build() else { return };
        rt.block_on(async move {
            #[cfg(unix)]
            {
                let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
                    Ok(t) => t,
                    Err(_) => return,
                };
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {},
                    _ = term.recv() => {},
                }
            }
            #[cfg(not(unix))]
            let _ = tokio::signal::ctrl_c().await;
            s2.store(true, std::sync::atomic::Ordering::Release);
        });
    });
    stop
}

fn parse_clock(s: &str) -> Result<palmflow_runtime::ClockMode, String> {
    match s {
        "lockstep" => Ok(palmflow_runtime::ClockMode::Lockstep),
        "realtime" => Ok(palmflow_runtime::ClockMode::Realtime),
        _ => Err(format!("`{s}`: expected `lockstep` or `realtime`")),
    }
}

fn launch(args: LaunchArgs, reg: &Registry) -> ExitCode {
    init_logging();
    let ov = Overrides { place: args.place.clone(), set: args.set.clone(), clock: args.clock };
    let graph = match load_file(&args.file, reg, &ov) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let machine_file = match &args.machine {
        Some(m) => graph.machines.iter().find(|x| &x.name == m).and_then(|x| x.zenoh.clone()),
        None if graph.machines.len() == 1 => graph.machines[0].zenoh.clone(),
        None => None,
    };
    let session = if args.no_zenoh {
        None
    } else {
        let mut cfg = palmflow_runtime::transport::SessionConfig {
            file: machine_file.clone(),
            listen: args.listen.clone(),
            connect: args.connect.clone(),
            lease_ns: graph.lease_ns,
            extra: args.zenoh_cfg.clone(),
        };
        if cfg.file.is_none() && cfg.listen.is_empty() && cfg.connect.is_empty() {
            // one machine, no configuration: listen on loopback so monitors can attach
            match std::net::TcpListener::bind("127.0.0.1:7447") {
                Ok(l) => {
                    drop(l);
                    cfg.listen = vec![DEFAULT_ENDPOINT.into()];
                }
                Err(_) => tracing::warn!(
                    "{DEFAULT_ENDPOINT} is taken: running without a listening endpoint (give --listen to attach monitors)"
                ),
            }
        }
        Some(cfg)
    };
    let run_dir = match (&args.run_dir, args.no_run_dir, graph.clock) {
        (Some(d), _, _) => Some(d.clone()),
        (None, false, palmflow_runtime::ClockMode::Lockstep) => {
            Some(default_run_dir(&graph.name, args.machine.as_deref()))
        }
        _ => None,
    };
    let opts = palmflow_runtime::launch::LaunchOptions {
        machine: args.machine.clone(),
        duration_ns: args.duration,
        session,
        record: args.record.clone(),
        no_record: args.no_record,
        run_dir: run_dir.clone(),
        summary_json: args.summary_json.clone(),
        stop: Some(stop_on_signal()),
        ready_timeout: None,
    };
    let result = palmflow_runtime::launch::launch(graph, reg, &opts);
    if let Some(d) = &run_dir {
        eprintln!("palmflow: run folder {}", d.display());
    }
    match result {
        Ok(report) => {
            eprintln!("palmflow: summary {}", serde_json::to_string(&report).unwrap_or_default());
            // operators that report (the task's `report`) print their own summary, loops included
            let loops = if report.operators.is_empty() { &report.units[..] } else { &[] };
            for u in loops.iter().filter(|u| u.cycles.is_some()) {
                eprintln!(
                    "palmflow: loop `{}`: {} cycles, {} deadline misses, longest {:.0} us",
                    u.name,
                    u.cycles.unwrap_or(0),
                    u.deadline_misses.unwrap_or(0),
                    u.max_cycle_ns.unwrap_or(0) as f64 * 1e-3
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("palmflow: {e}");
            ExitCode::FAILURE
        }
    }
}

fn fail(e: impl std::fmt::Display) -> ExitCode {
    eprintln!("palmflow: {e}");
    ExitCode::FAILURE
}

fn with_session(net: &NetArgs, f: impl FnOnce(zenoh::Session) -> ExitCode) -> ExitCode {
    init_logging();
    match net.session() {
        Ok(s) => {
            // give the peer discovery a moment before subscribing / querying
            std::thread::sleep(std::time::Duration::from_millis(300));
            let code = f(s.clone());
            use zenoh::Wait;
            let _ = s.close().wait();
            code
        }
        Err(e) => fail(e),
    }
}
