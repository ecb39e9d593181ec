//! Lockstep determinism: two runs (with a slow planner whose real compute time is random) give
//! byte-identical recordings; the planner on another process gives the same plant trajectory.

mod common;
use common::*;

fn messages(path: &std::path::Path, topic: &str) -> Vec<(u64, serde_json::Value)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.topic == topic)
        .map(|m| (m.log_time, serde_json::from_slice(&m.data).unwrap()))
        .collect()
}

#[test]
fn lockstep_runs_are_identical_in_one_and_two_processes() {
    let dir = tmpdir("lockstep");
    let g = graph("lockstep.yaml");
    // each run writes its run folder: recording.mcap and summary.json
    let run = |name: &str, extra: &[&str]| {
        let d = dir.join(name);
        let mut args =
            vec!["launch", g.to_str().unwrap(), "--duration", "1s", "--no-zenoh", "--run-dir", d.to_str().unwrap()];
        args.extend_from_slice(extra);
        let o = finish(spawn(&args));
        assert!(o.status.success(), "{}", stderr(&o));
        d.join("recording.mcap")
    };
    let a = run("a", &[]);
    let b = run("b", &[]);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "recordings differ");
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("a/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["graph"], "toy");
    assert_eq!(summary["error"], serde_json::Value::Null);
    let units = summary["units"].as_array().unwrap();
    assert!(units.iter().any(|u| u["cycles"].as_u64().is_some_and(|c| c >= 999)), "a loop ran ~1000 cycles: {summary}");
    let c = run("c", &["--set", "planner.latency_s=0.003"]);
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&c).unwrap(), "the latency must matter");

    let states = messages(&a, "toy/plant/joint_state");
    assert_eq!(states.len(), 1000);
    // The boundary's two phases: the torque sent to the plant at t is the one the loop computed
    // at t from the joint state the boundary forwarded at t (no cycle of delay in the loop).
    let (ctrl, sent) = (messages(&a, "toy/ctrl/torque"), messages(&a, "toy/franka/torque_cmd"));
    assert_eq!(ctrl.len(), 1000);
    assert_eq!(sent.len(), ctrl.len());
    for ((tc, c), (ts, s)) in ctrl.iter().zip(&sent) {
        assert_eq!((tc, &c["tau"]), (ts, &s["tau"]), "sent in the same cycle");
    }
    assert_eq!(
        messages(&a, "toy/franka/joint_state").iter().map(|m| m.0).collect::<Vec<_>>(),
        states.iter().map(|m| m.0).collect::<Vec<_>>()
    );
    let plans = messages(&a, "toy/planner/plan");
    // a plan solved from the state at t is visible at t + 7 ms, and the planner is busy until then
    assert!(!plans.is_empty());
    for w in plans.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 7_000_000, "one plan every latency");
    }
    for (t, p) in &plans {
        assert_eq!(*t, p["t0_ns"].as_u64().unwrap() + 7_000_000);
    }

    // planner on machine `mpc`, the rest on `robot`: same plant trajectory
    let split = graph("lockstep_split.yaml");
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let rec = dir.join("robot.mcap");
    let robot = spawn(&[
        "launch",
        split.to_str().unwrap(),
        "--machine",
        "robot",
        "--listen",
        &ep,
        "--duration",
        "1s",
        "--no-run-dir",
        "--record",
        rec.to_str().unwrap(),
    ]);
    let mpc = spawn(&[
        "launch",
        split.to_str().unwrap(),
        "--machine",
        "mpc",
        "--connect",
        &ep,
        "--duration",
        "1s",
        "--no-run-dir",
    ]);
    let (ro, mo) = (finish(robot), finish(mpc));
    assert!(ro.status.success(), "{}", stderr(&ro));
    assert!(mo.status.success(), "{}", stderr(&mo));
    let split_states = messages(&rec, "toy/plant/joint_state");
    assert_eq!(split_states.len(), states.len());
    assert_eq!(split_states, states, "distributed lockstep differs from one process");
}
