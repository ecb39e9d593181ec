//! Faults end loudly: in a lockstep run split over two processes (graphs/two_machines.yaml, on
//! loopback), killing the mpc process (SIGKILL) or stopping it early (SIGTERM) ends the robot
//! process with an error that names the machine and the operator, within the graph's lease
//! (2 s), instead of waiting forever or running on without plans.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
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

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn mpc_lost_ends_the_robot(signal: &str) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut robot = launch(&["--machine", "robot", "--listen", &endpoint]);
    let mut mpc = launch(&["--machine", "mpc", "--connect", &endpoint]);
    // Let the run get going (the first targets take about 1 s of sim time).
    std::thread::sleep(Duration::from_millis(2500));
    assert!(robot.try_wait().unwrap().is_none(), "the robot ended before the fault");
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
