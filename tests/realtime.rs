//! The task in real time (`--clock realtime`: the simulator steps at 1 kHz of wall time, C3 runs
//! as fast as it can on its own thread, its measured delays are the real ones), judged by ground
//! truth: in one process with the camera and with motion capture, and split over two network
//! namespaces (robot and mpc) where the test runs as root. A run whose task fails by ground
//! truth is run once more, and a second failure fails the test
//! ([`support::twice_if_the_run_fails`]: the success rate itself is measured by runs). Its own
//! test binary, and its tests one at a time, so no other test competes for the CPU while the
//! loop runs against the wall clock.

mod support;

use std::process::Command;

use support::{check_real_time_run, launch_split, namespaces, root, summary, text, tmp, twice_if_the_run_fails};

/// Held by each test: one real-time run at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn the_task_completes_in_real_time_in_one_process() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp("one");
    for (name, graph) in [("camera", "graph.yaml"), ("mocap", "graphs/mocap.yaml")] {
        twice_if_the_run_fails(name, |k| {
            let f = dir.join(format!("{name}-{k}.json"));
            let o = Command::new(env!("CARGO_BIN_EXE_palmflow"))
                .args(["launch", graph, "--clock", "realtime", "--no-run-dir", "--summary-json", f.to_str().unwrap()])
                .current_dir(root())
                .output()
                .unwrap();
            let s = summary(&f, &o);
            println!("{name}: {}", s["operators"]["report"]);
            check_real_time_run(&o, &s, 0.005)
        });
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_palmflow"))
        .args(["launch", "graph.yaml", "--no-zenoh", "--clock", "sometimes"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!bad.status.success() && text(&bad).contains("expected `lockstep` or `realtime`"), "{}", text(&bad));
}

/// graphs/two_machines.yaml in real time: the robot (simulator, camera pipeline, 1 kHz loop)
/// in one namespace, C3 in the other, joined by a veth pair; plans cross the link, and the task
/// completes by ground truth.
#[test]
fn the_task_completes_in_real_time_split_over_two_network_namespaces() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(ns) = namespaces(1) else { return };
    let dir = tmp("split");
    twice_if_the_run_fails("split", |k| {
        let (rf, mf) = (dir.join(format!("robot-{k}.json")), dir.join(format!("mpc-{k}.json")));
        let robot = launch_split(Some(&ns.0[0]), "robot", &rf, &["--listen", "tcp/10.78.1.1:7447"]);
        let mpc = launch_split(Some(&ns.0[1]), "mpc", &mf, &["--connect", "tcp/10.78.1.1:7447"]);
        let (r, m) = (robot.wait_with_output().unwrap(), mpc.wait_with_output().unwrap());
        assert!(m.status.success(), "mpc: {}", text(&m));
        let s = summary(&rf, &r);
        println!("robot: {}", s["operators"]["report"]);
        // The plans came over the link: C3 is not on this machine.
        assert!(!s["units"].as_array().unwrap().iter().any(|u| u["name"] == "c3"), "{s}");
        let mpc_streams = summary(&mf, &m)["streams"].clone();
        assert!(
            mpc_streams.as_array().unwrap().iter().any(|st| st["key"].as_str().unwrap().ends_with("state/lcs_state")
                && st["received"].as_u64().unwrap() > 1000),
            "the mpc machine received the robot's states: {mpc_streams}"
        );
        check_real_time_run(&r, &s, 0.005)
    });
}
