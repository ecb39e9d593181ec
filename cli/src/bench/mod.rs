//! `palmflow bench transport`: in-process hop, Zenoh hop between two processes at 1 kHz (with
//! real gaps between sends) beside a raw TCP hop of the same payload ([`hop`]), and the runtime
//! overhead of one loop tick with four trivial operators.

pub mod hop;

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use palmflow_messages::JointState;

use palmflow_api::SampleMeta;
use palmflow_api::edge::InSlot;
use palmflow_api::edge::{Erased, Signal};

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
    let at = |q: f64| palmflow_api::stats::percentile_u64(&ns, q) as f64 / 1e3;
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
/// The consumer reads the edge as a queue, so a late wake-up still measures every sample.
pub fn in_process_cross_thread(n: usize) -> Pcts {
    let erased = Erased::of::<JointState>();
    let edge = (erased.new_edge)(64);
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
            if e2.pull(u64::MAX, true, &mut slot) {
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
    // the consumer ends by itself once it has every sample; a stuck one is given up after 2 s
    let t0 = Instant::now();
    while !consumer.is_finished() && t0.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(5));
    }
    done.store(true, std::sync::atomic::Ordering::Release);
    signal.notify();
    let _ = consumer.join();
    pcts(rx.try_iter().collect())
}

/// Runtime cost of one activation of a loop of four trivial operators (toy estimator, ctrl,
/// relay, relay), plant excluded.
pub fn loop_tick(n: usize) -> Result<Pcts, String> {
    let mut reg = palmflow_runtime::Registry::new();
    palmflow_toy::register(&mut reg);
    let g = palmflow_runtime::graph::load(
        std::path::Path::new("bench.yaml"),
        palmflow_toy::FOUR_OP_LOOP,
        &reg,
        &Default::default(),
    )
    .map_err(|e| e.to_string())?;
    let mut h = palmflow_runtime::launch::Harness::new(g, &reg).map_err(|e| e.to_string())?;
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

/// The CLI entry: the whole bench, or one role process of the cross-process hop.
pub fn transport_cli(json: bool, samples: usize, only: &[String], role: Option<RoleArgs>) -> ExitCode {
    if let Some(r) = role {
        return hop::role_main(r.role, &r.endpoint, &r.setup, r.cpu, samples);
    }
    if let Err(e) = hop::check_setups(only) {
        eprintln!("palmflow bench: --setup: {e}");
        return ExitCode::FAILURE;
    }
    let same = in_process_same_thread(samples * 10);
    tracing::info!("in-process same-thread hop done");
    let cross = in_process_cross_thread(samples);
    tracing::info!("in-process cross-thread hop done");
    let tick = match loop_tick(samples * 5) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("palmflow bench: loop tick failed: {e}");
            return ExitCode::FAILURE;
        }
    };
    tracing::info!("loop tick done");
    let (placements, skipped) = hop::placements();
    let mut hops = Vec::new();
    for setup in hop::SETUPS.iter().filter(|s| only.is_empty() || only.iter().any(|o| o == s.name)) {
        for &placement in &placements {
            match hop::measure(setup, placement, samples) {
                Ok(x) => hops.extend(x),
                Err(e) => {
                    eprintln!("palmflow bench: cross-process hop ({}, {}) failed: {e}", setup.name, placement.name());
                    return ExitCode::FAILURE;
                }
            }
            tracing::info!("cross-process hop ({}, {}) done", setup.name, placement.name());
        }
    }
    let setups: Vec<_> = hop::SETUPS
        .iter()
        .map(|s| serde_json::json!({ "name": s.name, "zenoh_config": s.keys, "zenoh_runtime": s.runtime, "what": s.what }))
        .collect();
    let report = serde_json::json!({
        "payload_bytes": hop::payload_bytes(),
        "in_process_hop_same_thread": same,
        "in_process_hop_cross_thread_1khz": cross,
        "loop_tick_4_trivial_ops": tick,
        "cross_process_setups": setups,
        "cross_process_skipped": skipped,
        "cross_process_hops_1khz": hops,
    });
    if json {
        println!("{report}");
    } else {
        print_table(same, cross, tick, &hops, skipped.as_deref());
    }
    ExitCode::SUCCESS
}

/// The CLI's hidden arguments of a hop role process.
pub struct RoleArgs {
    /// Echo or client.
    pub role: hop::Role,
    /// Zenoh endpoint of the echo peer.
    pub endpoint: String,
    /// Setup name.
    pub setup: String,
    /// Core to pin to.
    pub cpu: Option<usize>,
}

fn print_table(same: Pcts, cross: Pcts, tick: Pcts, hops: &[hop::HopRun], skipped: Option<&str>) {
    let row = |what: &str, p: Pcts| println!("{what:<58} p50 {:>7.2} us  p99 {:>7.2} us", p.p50_us, p.p99_us);
    row("in-process hop, same thread", same);
    row("in-process hop, to another thread at 1 kHz", cross);
    row("loop tick, 4 trivial operators", tick);
    println!("\ncross-process hop at 1 kHz, one way (p50 / p99 us); zenoh / raw TCP ratio of the p50s");
    println!("{:<26} {:<14} {:<22} {:>15} {:>15} {:>6}", "setup", "placement", "qos", "zenoh", "raw tcp", "ratio");
    for h in hops {
        println!(
            "{:<26} {:<14} {:<22} {:>7.1} / {:>5.1} {:>7.1} / {:>5.1} {:>6.2}",
            h.setup,
            h.placement,
            h.qos,
            h.zenoh_one_way.p50_us,
            h.zenoh_one_way.p99_us,
            h.raw_tcp_one_way.p50_us,
            h.raw_tcp_one_way.p99_us,
            h.ratio_one_way_p50
        );
    }
    if let Some(s) = skipped {
        println!("{s}");
    }
}
