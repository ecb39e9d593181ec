//! Helpers for the end-to-end tests: the toy binary, free ports, process output.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

pub fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_palmflow-toy")
}

pub fn graph(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/graphs").join(name)
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

pub fn tmpdir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("runtime-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

pub fn spawn(args: &[&str]) -> Child {
    spawn_env(args, &[])
}

pub fn spawn_env(args: &[&str], env: &[(&str, &str)]) -> Child {
    let mut cmd = Command::new(bin());
    cmd.args(args).stdout(Stdio::piped()).stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.spawn().unwrap()
}

pub fn finish(child: Child) -> Output {
    child.wait_with_output().unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The JSON summary a launch prints at the end.
pub fn summary(o: &Output) -> serde_json::Value {
    let err = stderr(o);
    let line = err
        .lines()
        .find_map(|l| l.strip_prefix("palmflow: summary "))
        .unwrap_or_else(|| panic!("no summary in output:\n{err}"));
    serde_json::from_str(line).unwrap()
}

/// `(seq, q0, q1)` lines written by a toy_sink.
pub fn sink_lines(path: &Path) -> Vec<(u64, f64, f64)> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| {
            let mut it = l.split_whitespace();
            (
                it.next().unwrap().parse().unwrap(),
                it.next().unwrap().parse().unwrap(),
                it.next().unwrap().parse().unwrap(),
            )
        })
        .collect()
}

/// Runs the pipeline graph as two processes (machine a listening, b connecting).
pub fn run_pipeline(extra_a: &[&str], extra_b: &[&str], sink: &Path, count: u64) -> (Output, Output) {
    run_pipeline_env(extra_a, extra_b, sink, count, &[])
}

/// [`run_pipeline`] with environment variables for both processes.
pub fn run_pipeline_env(
    extra_a: &[&str],
    extra_b: &[&str],
    sink: &Path,
    count: u64,
    env: &[(&str, &str)],
) -> (Output, Output) {
    let port = free_port();
    let g = graph("pipeline.yaml");
    let g = g.to_str().unwrap();
    let listen = format!("tcp/127.0.0.1:{port}");
    let count = format!("src.count={count}");
    let sink_set = format!("sink.out={}", sink.display());
    let mut a: Vec<&str> =
        vec!["launch", g, "--machine", "a", "--listen", &listen, "--set", &count, "--set", &sink_set];
    a.extend_from_slice(extra_a);
    let mut b: Vec<&str> =
        vec!["launch", g, "--machine", "b", "--connect", &listen, "--set", &count, "--set", &sink_set];
    b.extend_from_slice(extra_b);
    let pa = spawn_env(&a, env);
    let pb = spawn_env(&b, env);
    (finish(pa), finish(pb))
}

pub fn check_pipeline_output(lines: &[(u64, f64, f64)], count: u64, gain: f64) {
    assert_eq!(lines.len() as u64, count, "every sample arrives");
    for (i, (seq, q0, _)) in lines.iter().enumerate() {
        assert_eq!(*seq, i as u64 + 1, "in order, none lost or duplicated (the runtime numbers samples 1, 2, ...)");
        assert_eq!(*q0, gain * i as f64, "transformed");
    }
}
