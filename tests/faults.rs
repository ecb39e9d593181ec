//! Faults end loudly: in a lockstep run split over two processes (graphs/two_machines.yaml, on
//! loopback), killing the mpc process (SIGKILL) or stopping it early (SIGTERM) ends the robot
//! process with an error that names the machine and the operator, within the graph's lease
//! (2 s), instead of waiting forever or running on without plans.

mod support;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use support::{free_port, root};

/// The split pairs of these tests run one at a time: concurrent pairs on one host raced for
/// ports (a pair's mpc listens on an ephemeral port, which can be the one `free_port` just
/// handed another pair's robot), and the robot then ended at its start (seen once in CI).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Panics with `what` and the ended child's stderr if `child` has exited.
fn assert_running(child: &mut Child, what: &str) {
    if let Some(status) = child.try_wait().unwrap() {
        let mut err = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut err);
        }
        panic!("{what}: it exited ({status}): {err}");
    }
}

fn launch(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_palmflow"))
        .args(["launch", "graphs/two_machines.yaml", "--no-run-dir"])
        .args(args)
        .current_dir(root())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn mpc_lost_ends_the_robot(signal: &str) {
    let _serial = serial();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut robot = launch(&["--machine", "robot", "--listen", &endpoint]);
    let mut mpc = launch(&["--machine", "mpc", "--connect", &endpoint]);
    // Let the run get going (the first targets take about 1 s of sim time).
    std::thread::sleep(Duration::from_millis(2500));
    assert_running(&mut robot, "the robot ended before the fault");
    let ok = Command::new("kill").args([signal, &mpc.id().to_string()]).status().unwrap().success();
    assert!(ok, "kill {signal} failed");
    let t = Instant::now();
    let _ = mpc.wait();
    let status = loop {
        if let Some(s) = robot.try_wait().unwrap() {
            break s;
        }
        if t.elapsed() > Duration::from_secs(15) {
            let _ = robot.kill();
            panic!("the robot still waits {:?} after mpc got {signal}", t.elapsed());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let waited = t.elapsed();
    let out = robot.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!status.success(), "the robot exited 0 after losing mpc ({signal}): {err}");
    assert!(
        err.contains("machine `mpc` was lost") && err.contains("`c3`"),
        "{signal}: the error names the machine and operator: {err}"
    );
    // Within the lease (2 s), with 1 s to spare for a loaded machine.
    assert!(waited < Duration::from_secs(3), "{signal}: the robot ended {waited:?} after the fault");
    println!("{signal}: the robot ended with an error {waited:?} after the fault");
}

#[test]
fn sigkill_of_mpc_ends_the_lockstep_robot_with_an_error() {
    mpc_lost_ends_the_robot("-KILL");
}

#[test]
fn sigterm_of_mpc_ends_the_lockstep_robot_with_an_error() {
    mpc_lost_ends_the_robot("-TERM");
}

/// A monitor that connects to the robot sees the operators of both machines (the shipped Zenoh
/// configs: mpc listens, and the robot tells its peers where). One live producer per stream: a
/// second mpc process started against the running split is refused at its start with an error
/// that names the operator and the machine it runs on, and the first mpc logs the intruder; the
/// first pair runs on.
#[test]
fn a_second_mpc_is_refused() {
    let _serial = serial();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut robot = launch(&["--machine", "robot", "--listen", &endpoint]);
    let mut mpc = launch(&["--machine", "mpc", "--connect", &endpoint]);
    std::thread::sleep(Duration::from_millis(1500));
    let list =
        Command::new(env!("CARGO_BIN_EXE_palmflow")).args(["list", "--connect", &endpoint, "--json"]).output().unwrap();
    let listing = String::from_utf8_lossy(&list.stdout);
    assert!(
        listing.contains("\"c3\"") && listing.contains("\"mpc\""),
        "a monitor on the robot sees mpc's C3: {listing}"
    );
    assert!(listing.contains("\"sim\"") && listing.contains("\"robot\""), "and the robot's operators: {listing}");
    let t = Instant::now();
    let second = launch(&["--machine", "mpc", "--connect", &endpoint]).wait_with_output().unwrap();
    let refused_after = t.elapsed();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "the second mpc ran: {err}");
    assert!(
        err.contains("operator `c3`") && err.contains("already runs in another process (on machine `mpc`)"),
        "the refusal names the operator and machine: {err}"
    );
    assert!(refused_after < Duration::from_secs(10), "refused only after {refused_after:?}");
    assert_running(&mut robot, "the first pair runs on (robot)");
    assert_running(&mut mpc, "the first pair runs on (mpc)");
    let _ = robot.kill();
    let _ = mpc.kill();
    let _ = robot.wait();
    let first = mpc.wait_with_output().unwrap();
    let first_err = String::from_utf8_lossy(&first.stderr);
    assert!(
        first_err.contains("declares operator `c3`, which runs here"),
        "the first mpc logs the intruder: {first_err}"
    );
}
