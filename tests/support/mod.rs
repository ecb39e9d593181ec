//! Helpers of the real-time tests: launching processes, network namespaces, the ground-truth
//! check of a run, and a rogue Zenoh peer (a publisher that is no palmflow process).

#![allow(dead_code)] // each test binary uses its share

pub mod proxy;
pub mod rogue;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The graph of the split tests and its name (the key prefix of its streams).
pub const SPLIT: &str = "graphs/two_machines.yaml";
pub const GRAPH: &str = "tray-retrieval";

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("rt-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn text(o: &Output) -> String {
    format!("stdout:\n{}\nstderr:\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

pub fn summary(f: &Path, o: &Output) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(f).unwrap_or_default())
        .unwrap_or_else(|e| panic!("no summary ({e}): {}", text(o)))
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The control loop's unit in a summary.
pub fn control(s: &serde_json::Value) -> &serde_json::Value {
    s["units"].as_array().unwrap().iter().find(|u| u["name"] == "control").expect("the control loop")
}

/// A received stream's counters in a summary, by the end of its key.
pub fn stream<'a>(s: &'a serde_json::Value, key_end: &str) -> &'a serde_json::Value {
    s["streams"]
        .as_array()
        .unwrap()
        .iter()
        .find(|st| st["key"].as_str().unwrap().ends_with(key_end))
        .unwrap_or_else(|| panic!("no stream {key_end} in {}", s["streams"]))
}

/// Asserts the loop kept its deadline: misses at most `max_miss_share` of its cycles, no cycle
/// longer than `max_cycle_ms`. Returns (cycles, misses, max cycle ms).
pub fn check_loop(s: &serde_json::Value, max_miss_share: f64, max_cycle_ms: f64) -> (u64, u64, f64) {
    let c = control(s);
    let (cycles, misses) = (c["cycles"].as_u64().unwrap(), c["deadline_misses"].as_u64().unwrap());
    let max_ms = c["max_cycle_ns"].as_u64().unwrap() as f64 * 1e-6;
    assert!(misses as f64 <= max_miss_share * cycles as f64, "{misses} deadline misses in {cycles} cycles: {c}");
    assert!(max_ms <= max_cycle_ms, "a loop cycle took {max_ms:.2} ms: {c}");
    (cycles, misses, max_ms)
}

/// The timing of one real-time run, asserted whatever the task's outcome: run time within the
/// wall time, C3's rate, the loop at 1 kHz of wall time, its deadline misses at most
/// `max_miss_share` of its cycles.
pub fn check_timing(s: &serde_json::Value, max_miss_share: f64) {
    let r = &s["operators"]["report"];
    // Run time, not the epoch: within the process's wall time (which also holds the wait for
    // the other machines); the cycle count below ties it to the wall clock.
    let (t, wall) = (r["sim_time_s"].as_f64().unwrap(), r["wall_time_s"].as_f64().unwrap());
    assert!(t > 0.5 && t < 30.0 && t <= wall + 0.05, "run time {t} s in {wall} s wall: {r}");
    for d in r["reached_s"].as_array().unwrap().iter().filter_map(|v| v.as_f64()) {
        assert!(d <= t, "a target declared at {d} s, after the run's {t} s");
    }
    let hz = r["c3_rate_hz"].as_f64().unwrap();
    assert!(hz > 30.0, "C3 at {hz} Hz in real time: {r}");
    let c = control(s);
    let (cycles, misses) = (c["cycles"].as_u64().unwrap(), c["deadline_misses"].as_u64().unwrap());
    // The loop runs at 1 kHz of wall time (the simulator triggers it).
    assert!(cycles as f64 > 0.9 * 1000.0 * t, "{cycles} cycles in {t} s: {c}");
    assert!(misses as f64 <= max_miss_share * cycles as f64, "{misses} deadline misses in {cycles} cycles: {c}");
}

/// The ground-truth verdict of a run that exited with `ok` and printed `log`: Ok if the task
/// truly completed (the report's success, the place completed), else what failed.
pub fn verdict(ok: bool, log: &str, s: &serde_json::Value) -> Result<(), String> {
    let r = &s["operators"]["report"];
    if ok && r["success"] == true && r["ground_truth"]["place"]["completed"] == true {
        return Ok(());
    }
    let line = log.lines().find(|l| l.contains("palmflow: task")).unwrap_or("the run failed");
    Err(format!("{line} (exit ok {ok}; report {r})"))
}

/// [`check_timing`] of a real-time run, then its [`verdict`].
pub fn check_real_time_run(o: &Output, s: &serde_json::Value, max_miss_share: f64) -> Result<(), String> {
    check_timing(s, max_miss_share);
    verdict(o.status.success(), &text(o), s)
}

/// Runs a real-time scenario, and once more if its first run failed.
///
/// `run(k)` runs the scenario's k-th time (1 or 2), asserts (panics on) everything the
/// scenario is about in every run (the loop's deadline, holds, counters, the door), and returns
/// the task's [`verdict`] last. The task itself does not succeed every time in real time on
/// this 2-core VM (README, Real time: about 1 run in 10 loses the tray or places it short, more
/// with monitors beside it in the test build), and that rate is measured by the experiments,
/// not by these tests. The VM's host also stalls the processes now and then: one CI run of the
/// half-second link cut had a 5.1 ms cycle, 23 deadline misses and 235 dropped triggers in 1843
/// cycles, then lost the tray, and the same test passed on the rerun. So a first run that fails
/// an assertion is run once more too; the second run must pass everything, and a scenario that
/// fails twice in a row fails the test.
pub fn twice_if_the_run_fails(what: &str, mut run: impl FnMut(u32) -> Result<(), String>) {
    let first = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run(1))) {
        Ok(Ok(())) => return,
        Ok(Err(verdict)) => format!("failed by ground truth: {verdict}"),
        Err(panic) => {
            let msg =
                panic.downcast_ref::<String>().cloned().or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()));
            format!("failed a check: {}", msg.unwrap_or_default())
        }
    };
    println!("{what}: run 1 {first}; once more");
    if let Err(second) = run(2) {
        panic!("{what}: failed in both runs:\n1: run 1 {first}\n2: {second}");
    }
    println!("{what}: run 2 passed");
}

/// `palmflow launch graphs/two_machines.yaml --machine <machine> --clock realtime`, summary to
/// `f`, then `extra` arguments; in network namespace `netns` if given.
pub fn launch_split(netns: Option<&str>, machine: &str, f: &Path, extra: &[&str]) -> std::process::Child {
    let bin = env!("CARGO_BIN_EXE_palmflow");
    let mut c = match netns {
        Some(n) => {
            let mut c = Command::new("ip");
            c.args(["netns", "exec", n, bin]);
            c
        }
        None => Command::new(bin),
    };
    c.args(["launch", SPLIT, "--machine", machine, "--clock", "realtime", "--no-run-dir"])
        .args(["--summary-json", f.to_str().unwrap()])
        .args(extra)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

pub struct Netns(pub Vec<String>, pub String);

impl Netns {
    /// Takes the robot's end of the link down (`false`) or up again.
    pub fn link(&self, up: bool) {
        assert!(ip(&["-n", &self.0[0], "link", "set", &self.1, if up { "up" } else { "down" }]));
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        for n in &self.0 {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
    }
}

pub fn ip(args: &[&str]) -> bool {
    Command::new("ip").args(args).stderr(Stdio::null()).status().map(|s| s.success()).unwrap_or(false)
}

/// Two network namespaces joined by a veth pair, `robot` at 10.78.<net>.1 and `mpc` at .2;
/// None (the test skips, and says so) where the kernel or the user may not make them.
pub fn namespaces(net: u8) -> Option<Netns> {
    let id = std::process::id() % 100_000;
    let (va, vb) = (format!("pf{net}va{id}"), format!("pf{net}vb{id}"));
    let ns = Netns(vec![format!("pfr{net}r{id}"), format!("pfr{net}m{id}")], va.clone());
    if !ns.0.iter().all(|n| ip(&["netns", "add", n])) {
        println!("SKIPPED: network namespaces need root (ip netns add failed)");
        return None;
    }
    assert!(ip(&["link", "add", &va, "netns", &ns.0[0], "type", "veth", "peer", "name", &vb, "netns", &ns.0[1]]));
    for (n, v, host) in [(&ns.0[0], &va, 1), (&ns.0[1], &vb, 2)] {
        assert!(ip(&["-n", n, "addr", "add", &format!("10.78.{net}.{host}/24"), "dev", v]));
        assert!(ip(&["-n", n, "link", "set", v, "up"]));
        assert!(ip(&["-n", n, "link", "set", "lo", "up"]));
    }
    Some(ns)
}

/// A launched process whose stderr is read as it comes: the instant of its first line that
/// contains a marker (the runtime logs `running graph` when the run starts), and all of it.
/// A process's stderr so far: the text, and each line with when it came.
type StderrLog = std::sync::Arc<std::sync::Mutex<(String, Vec<(String, std::time::Instant)>)>>;

pub struct Watched {
    pub child: std::process::Child,
    err: StderrLog,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Watched {
    pub fn new(mut child: std::process::Child) -> Watched {
        let stderr = child.stderr.take().expect("stderr piped");
        let err: StderrLog = Default::default();
        let e2 = err.clone();
        let reader = std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
                let mut e = e2.lock().unwrap();
                e.0.push_str(&line);
                e.0.push('\n');
                e.1.push((line, std::time::Instant::now()));
            }
        });
        Watched { child, err, reader: Some(reader) }
    }

    /// When a line with `marker` came, waiting up to `timeout` for it.
    pub fn wait_for(&mut self, marker: &str, timeout: std::time::Duration) -> std::time::Instant {
        let t = std::time::Instant::now();
        loop {
            if let Some((_, at)) = self.err.lock().unwrap().1.iter().find(|(l, _)| l.contains(marker)) {
                return *at;
            }
            if t.elapsed() > timeout || self.child.try_wait().unwrap().is_some() {
                let _ = self.child.kill();
                panic!("no `{marker}` within {timeout:?}: {}", self.stderr());
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }

    pub fn stderr(&self) -> String {
        self.err.lock().unwrap().0.clone()
    }

    /// Waits for the end, at most `timeout` (then kills it and panics).
    pub fn finish(mut self, timeout: std::time::Duration) -> (std::process::ExitStatus, String) {
        let t = std::time::Instant::now();
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if t.elapsed() > timeout {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("still running after {timeout:?}: {}", self.stderr());
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        };
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        (status, self.stderr())
    }

    /// Kills it with `signal` (e.g. `-KILL`).
    pub fn signal(&self, signal: &str) {
        assert!(Command::new("kill").args([signal, &self.child.id().to_string()]).status().unwrap().success());
    }
}

impl Drop for Watched {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The summary file of a finished run (panics with `stderr` if there is none).
pub fn summary_of(f: &Path, stderr: &str) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(f).unwrap_or_default())
        .unwrap_or_else(|e| panic!("no summary in {} ({e}): {stderr}", f.display()))
}

/// The trajectory's holds on an expired plan, `[start, end]` run seconds.
pub fn holds(s: &serde_json::Value) -> Vec<[f64; 2]> {
    s["operators"]["trajectory"]["expired_hold_spans_s"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()])
        .collect()
}
