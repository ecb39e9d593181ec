//! Two `launch --machine` processes on loopback: no loss, in order; moving an operator with
//! `--place` gives the same output; a lockstep graph split over two processes gives the same
//! result as in one process.

mod common;
use common::*;

#[test]
fn two_machines_loopback_1khz_10s_no_loss() {
    let dir = tmpdir("loopback");
    let sink = dir.join("sink.txt");
    let (a, b) = run_pipeline(&[], &[], &sink, 10_000);
    assert!(a.status.success(), "a: {}", stderr(&a));
    assert!(b.status.success(), "b: {}", stderr(&b));
    check_pipeline_output(&sink_lines(&sink), 10_000, 3.0);
    let s = summary(&b);
    let st = &s["streams"][0];
    assert_eq!(st["key"], "pipe/src/out");
    assert_eq!(st["received"], 10_000);
    assert_eq!(st["gaps"], 0);
    assert_eq!(st["reordered"], 0);
}

/// The low-latency recipe of the README: Zenoh's low-latency transport on both processes
/// (`--zenoh-cfg`) and the `net` runtime layout (`ZENOH_RUNTIME`); still no loss, in order.
#[test]
fn lowlatency_transport_and_net_runtime_no_loss() {
    let dir = tmpdir("lowlatency");
    let sink = dir.join("sink.txt");
    let cfg =
        ["--zenoh-cfg", "transport/unicast/lowlatency:true", "--zenoh-cfg", "transport/unicast/qos/enabled:false"];
    let env = [("ZENOH_RUNTIME", palmflow_cli::bench::hop::NET_RUNTIME)];
    let (a, b) = run_pipeline_env(&cfg, &cfg, &sink, 3000, &env);
    assert!(a.status.success(), "a: {}", stderr(&a));
    assert!(b.status.success(), "b: {}", stderr(&b));
    check_pipeline_output(&sink_lines(&sink), 3000, 3.0);
    let st = &summary(&b)["streams"][0];
    assert_eq!(st["received"], 3000);
    assert_eq!(st["gaps"], 0);
}

#[test]
fn moving_an_operator_gives_identical_output() {
    let dir = tmpdir("place");
    let s1 = dir.join("default.txt");
    let s2 = dir.join("moved.txt");
    let s3 = dir.join("single.txt");
    let (a, b) = run_pipeline(&[], &[], &s1, 1000);
    assert!(a.status.success() && b.status.success(), "{}\n{}", stderr(&a), stderr(&b));
    let (a, b) = run_pipeline(&["--place", "gain=a"], &["--place", "gain=a"], &s2, 1000);
    assert!(a.status.success() && b.status.success(), "{}\n{}", stderr(&a), stderr(&b));
    // the gain now runs on a: b receives gain/out instead of src/out
    assert_eq!(summary(&b)["streams"][0]["key"], "pipe/gain/out");
    let out = std::process::Command::new(bin())
        .args(["launch", graph("pipeline.yaml").to_str().unwrap(), "--no-zenoh", "--set", "src.count=1000"])
        .arg("--set")
        .arg(format!("sink.out={}", s3.display()))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let l1 = sink_lines(&s1);
    check_pipeline_output(&l1, 1000, 3.0);
    assert_eq!(l1, sink_lines(&s2));
    assert_eq!(l1, sink_lines(&s3));
}
