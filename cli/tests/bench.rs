//! `bench transport` end to end, with few samples: every measurement runs (the cross-process hop
//! as real echo and client processes per setup and core placement) and reports what it measured.
//! Speed is not asserted here; the figures are in the README.

mod common;
use common::*;

fn pcts_ok(p: &serde_json::Value, n: u64, what: &str) {
    assert_eq!(p["n"], n, "{what}: every sample measured: {p}");
    let (p50, p99, max) = (p["p50_us"].as_f64().unwrap(), p["p99_us"].as_f64().unwrap(), p["max_us"].as_f64().unwrap());
    assert!(p50 > 0.0 && p50 <= p99 && p99 <= max, "{what}: ordered percentiles: {p}");
}

#[test]
fn bench_transport_measures_every_hop() {
    let out = std::process::Command::new(bin())
        .args(["bench", "transport", "--json", "--samples", "40"])
        .args(["--setup", "default", "--setup", "lowlatency_net_runtime"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    pcts_ok(&r["in_process_hop_same_thread"], 400, "same thread");
    pcts_ok(&r["in_process_hop_cross_thread_1khz"], 40, "cross thread");
    pcts_ok(&r["loop_tick_4_trivial_ops"], 200, "loop tick");
    let hops = r["cross_process_hops_1khz"].as_array().unwrap();
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let placements: &[&str] = if cores >= 2 { &["shared_cores", "one_core_each"] } else { &["shared_cores"] };
    assert_eq!(hops.len(), 2 * placements.len() * 2, "setups x placements x QoS: {hops:?}");
    for setup in ["default", "lowlatency_net_runtime"] {
        for placement in placements {
            for qos in ["express_realtime_drop", "zenoh_default"] {
                let h = hops
                    .iter()
                    .find(|h| h["setup"] == setup && h["placement"] == *placement && h["qos"] == qos)
                    .unwrap_or_else(|| panic!("no hop {setup} {placement} {qos}"));
                for k in ["zenoh_one_way", "raw_tcp_one_way", "zenoh_rtt_half", "raw_tcp_rtt_half"] {
                    pcts_ok(&h[k], 40, &format!("{setup} {placement} {qos} {k}"));
                }
                let ratio = h["ratio_one_way_p50"].as_f64().unwrap();
                let expect =
                    h["zenoh_one_way"]["p50_us"].as_f64().unwrap() / h["raw_tcp_one_way"]["p50_us"].as_f64().unwrap();
                assert!((ratio - expect).abs() < 1e-9 * expect.max(1.0), "ratio of the p50s: {h}");
            }
        }
    }
}

#[test]
fn bench_transport_rejects_an_unknown_setup() {
    let out = std::process::Command::new(bin())
        .args(["bench", "transport", "--samples", "10", "--setup", "fastest"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let e = stderr(&out);
    assert!(e.contains("unknown setup `fastest`") && e.contains("lowlatency_net_runtime"), "{e}");
}
