//! The task in real time (`--clock realtime`: the simulator steps at 1 kHz of wall time, C3 runs
//! as fast as it can on its own thread, its measured delays are the real ones), judged by ground
//! truth: in one process with the camera and with motion capture, and split over two network
//! namespaces (robot and mpc) where the test runs as root. Its own test binary, and its tests
//! one at a time, so no other test competes for the CPU while the loop runs against the wall
//! clock.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Held by each test: one real-time run at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("palmflow-rt-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(o: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn summary(f: &Path, o: &Output) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(f).unwrap_or_default())
        .unwrap_or_else(|e| panic!("no summary ({e}): {}", text(o)))
}

/// The ground-truth verdict and the loop's timing of one real-time run; `max_miss_share` bounds
/// the loop's deadline misses as a share of its cycles.
fn check_real_time_success(o: &Output, s: &serde_json::Value, max_miss_share: f64) {
    let r = &s["operators"]["report"];
    assert!(o.status.success(), "the run failed: {}", text(o));
    assert_eq!(r["success"], true, "success by ground truth: {r}");
    assert_eq!(r["ground_truth"]["place"]["completed"], true, "{r}");
    // Run time, not the epoch: about the wall time the run took.
    let (t, wall) = (r["sim_time_s"].as_f64().unwrap(), r["wall_time_s"].as_f64().unwrap());
    assert!(t > 3.0 && t < 30.0 && t <= wall + 0.05 && t > 0.8 * wall - 0.5, "run time {t} s in {wall} s wall: {r}");
    for d in r["reached_s"].as_array().unwrap().iter().filter_map(|v| v.as_f64()) {
        assert!(d <= t, "a target declared at {d} s, after the run's {t} s");
    }
    let hz = r["c3_rate_hz"].as_f64().unwrap();
    assert!(hz > 30.0, "C3 at {hz} Hz in real time: {r}");
    let control = s["units"].as_array().unwrap().iter().find(|u| u["name"] == "control").expect("the control loop");
    let (cycles, misses) = (control["cycles"].as_u64().unwrap(), control["deadline_misses"].as_u64().unwrap());
    // The loop runs at 1 kHz of wall time (the simulator triggers it).
    assert!(cycles as f64 > 0.9 * 1000.0 * t, "{cycles} cycles in {t} s: {control}");
    assert!(misses as f64 <= max_miss_share * cycles as f64, "{misses} deadline misses in {cycles} cycles: {control}");
}

#[test]
fn the_task_completes_in_real_time_in_one_process() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp("one");
    for (name, graph) in [("camera", "graph.yaml"), ("mocap", "graphs/mocap.yaml")] {
        let f = dir.join(format!("{name}.json"));
        let o = Command::new(env!("CARGO_BIN_EXE_palmflow"))
            .args(["launch", graph, "--clock", "realtime", "--no-run-dir", "--summary-json", f.to_str().unwrap()])
            .current_dir(root())
            .output()
            .unwrap();
        let s = summary(&f, &o);
        println!("{name}: {}", s["operators"]["report"]);
        check_real_time_success(&o, &s, 0.001);
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_palmflow"))
        .args(["launch", "graph.yaml", "--no-zenoh", "--clock", "sometimes"])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!bad.status.success() && text(&bad).contains("expected `lockstep` or `realtime`"), "{}", text(&bad));
}

struct Netns(Vec<String>);

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.0 {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip").args(args).stderr(Stdio::null()).status().map(|s| s.success()).unwrap_or(false)
}

/// Two network namespaces joined by a veth pair, `robot` at 10.78.<net>.1 and `mpc` at .2;
/// None (the test skips) where the kernel or the user may not make them.
fn namespaces(net: u8) -> Option<Netns> {
    let id = std::process::id() % 100_000;
    let ns = Netns(vec![format!("pfr{net}r{id}"), format!("pfr{net}m{id}")]);
    if !ns.0.iter().all(|n| ip(&["netns", "add", n])) {
        println!("SKIPPED: network namespaces need root (ip netns add failed)");
        return None;
    }
    let (va, vb) = (format!("pf{net}va{id}"), format!("pf{net}vb{id}"));
    assert!(ip(&["link", "add", &va, "netns", &ns.0[0], "type", "veth", "peer", "name", &vb, "netns", &ns.0[1]]));
    for (n, v, host) in [(&ns.0[0], &va, 1), (&ns.0[1], &vb, 2)] {
        assert!(ip(&["-n", n, "addr", "add", &format!("10.78.{net}.{host}/24"), "dev", v]));
        assert!(ip(&["-n", n, "link", "set", v, "up"]));
        assert!(ip(&["-n", n, "link", "set", "lo", "up"]));
    }
    Some(ns)
}

/// `palmflow launch graphs/two_machines.yaml --machine <machine> --clock realtime` in a
/// namespace, summary to `f`, then `extra` arguments.
fn launch_in(netns: &str, machine: &str, f: &Path, extra: &[&str]) -> std::process::Child {
    Command::new("ip")
        .args(["netns", "exec", netns, env!("CARGO_BIN_EXE_palmflow"), "launch", "graphs/two_machines.yaml"])
        .args(["--machine", machine, "--clock", "realtime", "--no-run-dir", "--summary-json", f.to_str().unwrap()])
        .args(extra)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// graphs/two_machines.yaml in real time: the robot (simulator, camera pipeline, 1 kHz loop)
/// in one namespace, C3 in the other, joined by a veth pair; plans cross the link, and the task
/// completes by ground truth.
#[test]
fn the_task_completes_in_real_time_split_over_two_network_namespaces() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(ns) = namespaces(1) else { return };
    let dir = tmp("split");
    let (rf, mf) = (dir.join("robot.json"), dir.join("mpc.json"));
    let robot = launch_in(&ns.0[0], "robot", &rf, &["--listen", "tcp/10.78.1.1:7447"]);
    let mpc = launch_in(&ns.0[1], "mpc", &mf, &["--connect", "tcp/10.78.1.1:7447"]);
    let (r, m) = (robot.wait_with_output().unwrap(), mpc.wait_with_output().unwrap());
    assert!(m.status.success(), "mpc: {}", text(&m));
    let s = summary(&rf, &r);
    println!("robot: {}", s["operators"]["report"]);
    // The plans came over the link: C3 is not on this machine.
    assert!(!s["units"].as_array().unwrap().iter().any(|u| u["name"] == "c3"), "{s}");
    check_real_time_success(&r, &s, 0.005);
    let mpc_streams = summary(&mf, &m)["streams"].clone();
    assert!(
        mpc_streams
            .as_array()
            .unwrap()
            .iter()
            .any(|st| st["key"].as_str().unwrap().ends_with("state/lcs_state")
                && st["received"].as_u64().unwrap() > 3000),
        "the mpc machine received the robot's states: {mpc_streams}"
    );
}
