//! Faults in real time, between real processes (graphs/two_machines.yaml, `--clock realtime`):
//! plans from a rogue publisher, MPC killed and restarted, link cuts, network delay, a slow
//! subscriber, a camera that goes dark. Each test asserts the outcome (ground truth where the task should complete), the
//! 1 kHz loop's deadline and longest cycle, and the counters in the robot's summary. Where the
//! task should complete, a run that fails (by ground truth, or a check during a host stall) is
//! run once more and the second must pass everything ([`support::twice_if_the_run_fails`]); the
//! task's own success rate in real time is measured by runs, not by these tests. Tests that cut a kernel
//! link run in network namespaces (root; they say SKIPPED otherwise); the others run on
//! loopback. One run at a time: the loop runs against the wall clock.

mod support;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use support::rogue::{Rogue, plan, wall_ns, wire};
use support::{
    GRAPH, Watched, check_loop, check_timing, free_port, holds, launch_split, namespaces, stream, summary_of, tmp,
    twice_if_the_run_fails, verdict,
};
use zenoh::Wait;

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

const START: &str = "running graph";
/// Longest loop cycle a test accepts, ms. On this VM (a Firecracker guest with 2 vCPUs, no
/// real-time kernel) single cycles of 2-7 ms come about once per 10^4 cycles even with the loop at
/// SCHED_FIFO and the memory locked, and a single one of 18-25 ms about once in 30 runs (one came
/// at 0.36 s of a run, before its fault was injected); they coincide with hypervisor steal time
/// (the guest's /proc/stat counts 10-20 ms stolen in a 13 s run). A loop that waited on the
/// network or on a reader would take 50 ms (the slow subscriber) to seconds (a link cut).
const MAX_CYCLE_MS: f64 = 30.0;
/// The trajectory's `max_plan_age_s` in the shipped graphs.
const MAX_PLAN_AGE_S: f64 = 0.15;

fn plan_key() -> String {
    format!("{GRAPH}/c3/plan")
}

/// A robot with no MPC, and a rogue peer that stands in for the mpc machine (it declares the
/// machine ready but runs no operator): no process runs C3, so its plans are taken, and every
/// one is checked at the trajectory's door. Plans stamped 1 s ahead, with a NaN, with a force of
/// 1e6 N, or with the EE 1.3 m out: each rejected and counted by reason, none reaches the OSC.
#[test]
fn plans_from_a_rogue_publisher_are_rejected_at_the_door() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp("rogue-door");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let rf = dir.join("robot.json");
    let robot = Watched::new(launch_split(None, "robot", &rf, &["--listen", &endpoint, "--duration", "4s"]));
    let rogue = Rogue::connect(&endpoint, GRAPH);
    let _ready = rogue.session.liveliness().declare_token(format!("{GRAPH}/@pf/ready/mpc")).wait().unwrap();
    let x = rogue.wait_state(Duration::from_secs(60)).expect("the robot's state");
    const K: u64 = 5;
    let mut seq = 0;
    for _ in 0..K {
        let bad: [fn(&mut palmflow_messages::C3Plan); 4] = [
            |p| {
                p.t0_ns += 1_000_000_000;
                p.stamp_ns = p.t0_ns;
            },
            |p| p.x[2][0] = f64::NAN,
            |p| p.u[1][2] = -1e6,
            |p| p.x[3][0] = 1.3,
        ];
        for f in bad {
            seq += 1;
            let mut p = plan(x, wall_ns(), seq);
            f(&mut p);
            rogue.put(&plan_key(), wire(&p), None);
            std::thread::sleep(Duration::from_millis(30));
        }
    }
    let (status, log) = robot.finish(Duration::from_secs(60));
    let s = summary_of(&rf, &log);
    let t = &s["operators"]["trajectory"];
    println!("robot, rogue plans at the door: {t}; loop {}", support::control(&s));
    // A run cut short by --duration ends normally; the verdict is in the report.
    assert!(status.success(), "{log}");
    assert_eq!(s["operators"]["report"]["success"], false, "no plan, no task");
    let r = &t["plans_rejected"];
    for reason in ["from_the_future", "not_finite", "force_limit", "outside_ee_box"] {
        assert_eq!(r[reason], K, "{K} plans rejected as {reason}: {t}");
    }
    assert_eq!(t["plans_accepted"], 0, "no rogue plan reached the OSC: {t}");
    let st = stream(&s, "c3/plan");
    assert_eq!((st["received"].as_u64(), st["foreign"].as_u64()), (Some(4 * K), Some(0)), "{st}");
    check_loop(&s, 0.005, MAX_CYCLE_MS);
}

/// A rogue peer beside the real MPC: its plans (fresh, inside every bound, so the door would take
/// them) come from a process that does not run C3, with no attachment or a made-up source id,
/// and are dropped as foreign; the task completes by ground truth.
#[test]
fn a_rogue_publisher_beside_the_mpc_is_refused() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp("rogue-beside");
    twice_if_the_run_fails("rogue beside the mpc", |k| {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let (rf, mf) = (dir.join(format!("robot-{k}.json")), dir.join(format!("mpc-{k}.json")));
        let robot = Watched::new(launch_split(None, "robot", &rf, &["--listen", &endpoint]));
        let mpc = Watched::new(launch_split(None, "mpc", &mf, &["--connect", &endpoint]));
        let rogue = Arc::new(Rogue::connect(&endpoint, GRAPH));
        let x = rogue.wait_state(Duration::from_secs(60)).expect("the robot's state");
        let stop = Arc::new(AtomicBool::new(false));
        let spam = |attachment: Option<[u8; 8]>, seq0: u64| {
            let (r, stop) = (rogue.clone(), stop.clone());
            std::thread::spawn(move || {
                let mut n = 0;
                while !stop.load(Ordering::Acquire) {
                    n += 1;
                    r.put(&plan_key(), wire(&plan(x, wall_ns(), seq0 + n)), attachment);
                    std::thread::sleep(Duration::from_millis(10));
                }
                n
            })
        };
        let spammers = [spam(None, 0), spam(Some(*b"notmpc!!"), 1 << 40)];
        let (status, log) = robot.finish(Duration::from_secs(90));
        stop.store(true, Ordering::Release);
        let sent: u64 = spammers.into_iter().map(|h| h.join().unwrap()).sum();
        let _ = mpc.finish(Duration::from_secs(30));
        let s = summary_of(&rf, &log);
        let st = stream(&s, "c3/plan");
        println!("robot beside a rogue ({sent} plans sent): plan stream {st}; {}", s["operators"]["trajectory"]);
        let foreign = st["foreign"].as_u64().unwrap();
        assert!(foreign > sent / 2, "the rogue's plans were dropped as foreign: {foreign} of {sent}: {st}");
        assert!(log.contains("which does not run operator `c3`"), "the drop is logged: {log}");
        check_timing(&s, 0.005);
        check_loop(&s, 0.005, MAX_CYCLE_MS);
        verdict(status.success(), &log, &s)
    });
}

/// The camera goes dark at 1 s of a real-time run (`sim.sensors_stop_s`: no more images, so
/// no tray pose): the robot's task stops the run with `TrayNotSeen` once no pose has been
/// accepted for its `max_tray_age_s` (0.5 s), instead of acting for the rest of the run on an
/// extrapolated tray; the launch fails naming the outcome, and the 1 kHz loop kept its deadline
/// to the end.
#[test]
fn a_camera_that_goes_dark_stops_the_task_in_real_time() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp("camera-dark");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let (rf, mf) = (dir.join("robot.json"), dir.join("mpc.json"));
    let dark = ["--set", "sim.sensors_stop_s=1.0"];
    let robot = Watched::new(launch_split(None, "robot", &rf, &[&["--listen", endpoint.as_str()][..], &dark].concat()));
    let mpc = Watched::new(launch_split(None, "mpc", &mf, &["--connect", &endpoint]));
    let (status, log) = robot.finish(Duration::from_secs(90));
    let _ = mpc.finish(Duration::from_secs(30));
    let s = summary_of(&rf, &log);
    let r = &s["operators"]["report"];
    println!("camera dark at 1.0 s: {log}");
    assert!(!status.success(), "a run stopped by the fault fails: {log}");
    assert_eq!(r["outcome"], "TrayNotSeen", "{r}");
    let t = r["sim_time_s"].as_f64().unwrap();
    // The last frame captured at most 1/30 s before 1.0 s (of the process's run, which starts
    // some ms before the report's clock) reaches the estimator 50 ms later; 0.5 s after that
    // capture the task stops, and the run ends within a few ms.
    assert!(t > 1.35 && t < 1.7, "stopped at {t:.3} s: {r}");
    check_loop(&s, 0.005, MAX_CYCLE_MS);
}

/// MPC killed (SIGKILL) early in the run and started again after the lease: the loop holds
/// within the plan-age limit of the last plan, resumes when the new MPC's plans come, and the
/// task goes on by ground truth: the new MPC's plans drag the tray truly to T1. Whether the
/// rest of the task then succeeds is the task's own reliability, not the fault path's (one CI
/// run in the test build lost the tray in the 3 s hold at T2 after a clean resume), so it is
/// printed, not asserted here; the fault-free real-time tests assert it.
#[test]
fn mpc_killed_and_restarted_in_real_time() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(ns) = namespaces(2) else { return };
    let dir = tmp("kill");
    let (rf, mf, mf2) = (dir.join("robot.json"), dir.join("mpc.json"), dir.join("mpc2.json"));
    let connect = ["--connect", "tcp/10.78.2.1:7447"];
    let mut robot = Watched::new(launch_split(Some(&ns.0[0]), "robot", &rf, &["--listen", "tcp/10.78.2.1:7447"]));
    let mpc = Watched::new(launch_split(Some(&ns.0[1]), "mpc", &mf, &connect));
    let t0 = robot.wait_for(START, Duration::from_secs(90));
    std::thread::sleep(Duration::from_millis(400));
    mpc.signal("-KILL");
    let killed_s = t0.elapsed().as_secs_f64();
    let _ = mpc.finish(Duration::from_secs(5));
    // After the lease (2 s), so the dead process's token is gone and the new one may start.
    std::thread::sleep(Duration::from_millis(2600));
    let mut mpc2 = Watched::new(launch_split(Some(&ns.0[1]), "mpc", &mf2, &connect));
    let restarted_s = (mpc2.wait_for(START, Duration::from_secs(60)) - t0).as_secs_f64();
    let (status, log) = robot.finish(Duration::from_secs(90));
    let _ = mpc2.finish(Duration::from_secs(30));
    let s = summary_of(&rf, &log);
    let h = holds(&s);
    println!(
        "mpc killed at {killed_s:.2} s, restarted at {restarted_s:.2} s; holds {h:?}; {}",
        s["operators"]["trajectory"]
    );
    let hold = h.iter().find(|[a, _]| *a > killed_s - 0.05).unwrap_or_else(|| panic!("no hold after the kill: {h:?}"));
    assert!(hold[0] < killed_s + MAX_PLAN_AGE_S + 0.2, "held {:.2} s after the kill", hold[0] - killed_s);
    assert!(hold[1] > restarted_s, "the hold lasted until the new MPC ran: {hold:?}");
    assert!(hold[1] < restarted_s + 2.0, "resumed {:.2} s after the restart", hold[1] - restarted_s);
    println!(
        "detect (hold) {:.3} s after the kill, resume {:.3} s after the restart",
        hold[0] - killed_s,
        hold[1] - restarted_s
    );
    let r = &s["operators"]["report"];
    let t1 = r["ground_truth"]["targets"][0]["truly_reached_s"].as_f64();
    println!("after the restart: T1 truly reached at {t1:?} s; success by ground truth {}", r["success"]);
    assert!(t1.is_some_and(|t| t > restarted_s), "the new MPC's plans took the tray to T1 after the restart: {r}");
    assert!(status.success() || log.contains("the task failed"), "the run ended by the task's verdict: {log}");
    check_loop(&s, 0.005, MAX_CYCLE_MS);
}

/// The link between robot and mpc cut (veth down) early in the run for `cut`, then restored: the
/// loop holds, keeps its deadline, resumes, and the task completes.
fn link_cut(net: u8, cut: Duration) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let Some(ns) = namespaces(net) else { return };
    let dir = tmp(&format!("cut{net}"));
    twice_if_the_run_fails(&format!("link cut {cut:?}"), |k| {
        let (rf, mf) = (dir.join(format!("robot-{k}.json")), dir.join(format!("mpc-{k}.json")));
        let addr = format!("tcp/10.78.{net}.1:7447");
        let mut robot = Watched::new(launch_split(Some(&ns.0[0]), "robot", &rf, &["--listen", &addr]));
        let mpc = Watched::new(launch_split(Some(&ns.0[1]), "mpc", &mf, &["--connect", &addr]));
        let t0 = robot.wait_for(START, Duration::from_secs(90));
        std::thread::sleep(Duration::from_millis(400));
        ns.link(false);
        let cut_s = t0.elapsed().as_secs_f64();
        std::thread::sleep(cut);
        ns.link(true);
        let back_s = t0.elapsed().as_secs_f64();
        let (status, log) = robot.finish(Duration::from_secs(90));
        let (_, mlog) = mpc.finish(Duration::from_secs(30));
        let s = summary_of(&rf, &log);
        let h = holds(&s);
        println!(
            "link cut {cut_s:.2}-{back_s:.2} s: holds {h:?}; {}; mpc: {}",
            s["operators"]["trajectory"],
            mlog.lines().count()
        );
        let hold = h.iter().find(|[a, _]| *a > cut_s - 0.05).unwrap_or_else(|| panic!("no hold after the cut: {h:?}"));
        assert!(hold[0] < cut_s + MAX_PLAN_AGE_S + 0.2, "held {:.2} s after the cut", hold[0] - cut_s);
        assert!(hold[1] > back_s - 0.05, "no plan came while the link was down: {hold:?}");
        println!(
            "hold {:.3} s after the cut, resume {:.3} s after the link came back",
            hold[0] - cut_s,
            hold[1] - back_s
        );
        assert!(hold[1] < back_s + 6.0, "resumed {:.2} s after the link came back", hold[1] - back_s);
        // The simulator stands where the robot's own clock would: it runs at the loop's
        // SCHED_FIFO priority (where the process may), so nothing else slows the 1 kHz down.
        let sim = s["units"].as_array().unwrap().iter().find(|u| u["name"] == "sim").expect("the sim unit").clone();
        assert_eq!(sim["rt_priority"], support::control(&s)["rt_priority"], "{sim}");
        check_timing(&s, 0.005);
        check_loop(&s, 0.005, MAX_CYCLE_MS);
        verdict(status.success(), &log, &s)
    });
}

#[test]
fn a_half_second_link_cut_holds_and_resumes() {
    link_cut(3, Duration::from_millis(500));
}

#[test]
fn a_five_second_link_cut_holds_and_resumes() {
    link_cut(4, Duration::from_secs(5));
}

/// The split on loopback with mpc reaching the robot through a delay proxy (`delay` each way,
/// so a plan comes back about 2 x delay after the state it was solved from), with `extra`
/// arguments for the robot. mpc does not listen, so the robot cannot reach it around the proxy.
fn delayed_run(name: &str, delay: Duration, extra: &[&str]) -> (std::process::ExitStatus, String, serde_json::Value) {
    let dir = tmp(name);
    let (rf, mf) = (dir.join("robot.json"), dir.join("mpc.json"));
    let port = free_port();
    let listen = format!("tcp/127.0.0.1:{port}");
    let robot = Watched::new(launch_split(None, "robot", &rf, &[&["--listen", &listen], extra].concat()));
    let proxy = support::proxy::DelayProxy::start(([127, 0, 0, 1], port).into(), delay);
    let via = format!("tcp/127.0.0.1:{}", proxy.port);
    let mpc = Watched::new(launch_split(None, "mpc", &mf, &["--connect", &via, "--zenoh-cfg", "listen/endpoints:[]"]));
    let (status, log) = robot.finish(Duration::from_secs(120));
    // The robot's end ends mpc's run too, whatever the outcome.
    let (mpc_status, mlog) = mpc.finish(Duration::from_secs(30));
    assert!(mpc_status.success() && mlog.contains("ended the run"), "mpc: {mlog}");
    let s = summary_of(&rf, &log);
    (status, log, s)
}

fn plan_age_p50_ms(s: &serde_json::Value) -> f64 {
    s["operators"]["trajectory"]["plan_age_ms"]["p50"].as_f64().unwrap()
}

/// 20 ms each way: the plan age at the loop shows the round trip (about 43 ms) and the plans
/// are followed (C3 compensates its own solve time, not the network's delay; the task's outcome
/// is printed, not asserted). 100 ms each way: the plans come about 203 ms after their state,
/// past the 0.15 s limit: each is rejected as too old and counted, the arm holds, and the age
/// still shows in the summary. The loop keeps its deadline in both.
#[test]
fn network_delay_shows_in_the_plan_age_and_past_the_limit_the_loop_holds() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let (status, log, s) = delayed_run("delay20", Duration::from_millis(20), &[]);
    let (age, t) = (plan_age_p50_ms(&s), &s["operators"]["trajectory"]);
    let r = &s["operators"]["report"];
    println!("20 ms each way: {t}; success {}; {r}", r["success"]);
    assert!((40.0..80.0).contains(&age), "plan age p50 {age} ms with a 40 ms round trip");
    // Followed while the run lasts (with 20 ms each way some runs lose the tray within 1 s).
    assert!(t["plans_accepted"].as_u64().unwrap() > 100 && t["plans_rejected"]["too_old"] == 0, "{t}");
    assert!(status.success() || log.contains("the task failed"), "{log}");
    check_loop(&s, 0.005, MAX_CYCLE_MS);

    let (_, log, s) = delayed_run("delay100", Duration::from_millis(100), &["--duration", "4s"]);
    let (age, t) = (plan_age_p50_ms(&s), &s["operators"]["trajectory"]);
    println!("100 ms each way: {t}");
    assert!((200.0..260.0).contains(&age), "plan age p50 {age} ms with a 200 ms round trip");
    assert_eq!(t["plans_accepted"], 0, "{t}: {log}");
    assert!(t["plans_rejected"]["too_old"].as_u64().unwrap() > 50, "{t}");
    assert_eq!(s["operators"]["report"]["success"], false);
    check_loop(&s, 0.005, MAX_CYCLE_MS);
}

/// A subscriber that takes 50 ms per sample of `state/lcs_state` (a Zenoh callback that
/// sleeps), with `palmflow echo`, `hz`, `record` and `list` attached to the robot: the loop keeps
/// its deadline and the task completes.
#[test]
fn a_slow_subscriber_and_monitors_do_not_stall_the_loop() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tmp("slow");
    twice_if_the_run_fails("slow subscriber and monitors", |k| {
        let endpoint = format!("tcp/127.0.0.1:{}", free_port());
        let (rf, mf) = (dir.join(format!("robot-{k}.json")), dir.join(format!("mpc-{k}.json")));
        let mut robot = Watched::new(launch_split(None, "robot", &rf, &["--listen", &endpoint]));
        let mpc = Watched::new(launch_split(None, "mpc", &mf, &["--connect", &endpoint]));
        let slow = Rogue::connect(&endpoint, GRAPH);
        let seen = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let s2 = seen.clone();
        let _sub = slow
            .session
            .declare_subscriber(format!("{GRAPH}/state/lcs_state"))
            .callback(move |_| {
                s2.fetch_add(1, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(50));
            })
            .wait()
            .unwrap();
        let _ = robot.wait_for(START, Duration::from_secs(90));
        let key = format!("{GRAPH}/state/lcs_state");
        let rec = dir.join(format!("monitor-{k}.mcap"));
        let bin = env!("CARGO_BIN_EXE_palmflow");
        let quiet = |args: &[&str]| {
            std::process::Command::new(bin)
                .args(args)
                .args(["--connect", &endpoint])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn()
                .unwrap()
        };
        let mut monitors = vec![
            quiet(&["echo", &key, "--duration", "4s"]),
            quiet(&["hz", &key, "--duration", "4s"]),
            quiet(&["record", "-o", rec.to_str().unwrap(), "--duration", "4s"]),
        ];
        let list = std::process::Command::new(bin).args(["list", "--connect", &endpoint, "--json"]).output().unwrap();
        assert!(String::from_utf8_lossy(&list.stdout).contains("\"c3\""), "list sees the graph");
        let (status, log) = robot.finish(Duration::from_secs(120));
        let _ = mpc.finish(Duration::from_secs(30));
        for m in &mut monitors {
            let _ = m.wait();
        }
        let s = summary_of(&rf, &log);
        let rec_bytes = std::fs::metadata(&rec).map(|m| m.len()).unwrap_or(0);
        println!(
            "slow subscriber took {} samples; loop {}; recording {rec_bytes} bytes",
            seen.load(Ordering::Relaxed),
            support::control(&s)
        );
        let _ = std::fs::remove_file(&rec);
        assert!(seen.load(Ordering::Relaxed) > 10, "the slow subscriber got samples");
        assert!(rec_bytes > 10_000, "the recording has the streams");
        // The simulator stands where the robot's own clock would: it runs at the loop's
        // SCHED_FIFO priority (where the process may), so the monitors cannot slow the 1 kHz down.
        let sim = s["units"].as_array().unwrap().iter().find(|u| u["name"] == "sim").expect("the sim unit").clone();
        assert_eq!(sim["rt_priority"], support::control(&s)["rt_priority"], "{sim}");
        check_timing(&s, 0.005);
        check_loop(&s, 0.005, MAX_CYCLE_MS);
        verdict(status.success(), &log, &s)
    });
}
