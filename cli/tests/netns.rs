//! The two-machine pipeline with each machine in its own network namespace, joined by a veth
//! pair (10.77.0.1/24 <-> 10.77.0.2/24): every message arrives, in order, 10 s at 1 kHz.

mod common;
use common::*;
use std::process::Command;

struct Netns {
    a: String,
    b: String,
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = Command::new("ip").args(["netns", "del", &self.a]).status();
        let _ = Command::new("ip").args(["netns", "del", &self.b]).status();
    }
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip").args(args).status().map(|s| s.success()).unwrap_or(false)
}

#[test]
fn two_machines_in_network_namespaces() {
    let id = std::process::id() % 100_000;
    let ns = Netns { a: format!("pfa{id}"), b: format!("pfb{id}") };
    if !ip(&["netns", "add", &ns.a]) || !ip(&["netns", "add", &ns.b]) {
        println!("SKIPPED: the kernel refuses network namespaces (ip netns add failed)");
        return;
    }
    let (va, vb) = (format!("pfva{id}"), format!("pfvb{id}"));
    assert!(ip(&["link", "add", &va, "netns", &ns.a, "type", "veth", "peer", "name", &vb, "netns", &ns.b]));
    for (n, v, addr) in [(&ns.a, &va, "10.77.0.1/24"), (&ns.b, &vb, "10.77.0.2/24")] {
        assert!(ip(&["-n", n, "addr", "add", addr, "dev", v]));
        assert!(ip(&["-n", n, "link", "set", v, "up"]));
        assert!(ip(&["-n", n, "link", "set", "lo", "up"]));
    }
    let dir = tmpdir("netns");
    let sink = dir.join("sink.txt");
    let g = graph("pipeline.yaml");
    let sink_set = format!("sink.out={}", sink.display());
    let common = ["--set", "src.count=10000"];
    let run = |netns: &str, extra: &[&str]| {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", netns, bin(), "launch", g.to_str().unwrap()])
            .args(common)
            .args(["--set", &sink_set])
            .args(extra);
        c.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        c.spawn().unwrap()
    };
    let a = run(&ns.a, &["--machine", "a", "--listen", "tcp/10.77.0.1:7447"]);
    let b = run(&ns.b, &["--machine", "b", "--connect", "tcp/10.77.0.1:7447"]);
    let (ao, bo) = (finish(a), finish(b));
    assert!(ao.status.success(), "a: {}", stderr(&ao));
    assert!(bo.status.success(), "b: {}", stderr(&bo));
    check_pipeline_output(&sink_lines(&sink), 10_000, 3.0);
    let s = summary(&bo);
    assert_eq!(s["streams"][0]["received"], 10_000);
    assert_eq!(s["streams"][0]["gaps"], 0);
}
