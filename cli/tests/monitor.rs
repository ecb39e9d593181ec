//! list, echo, hz and record from separate processes against a running graph; garbage on a
//! stream's key is counted and dropped while the graph keeps running.

mod common;
use common::*;
use std::time::Duration;

#[test]
fn list_echo_hz_record_from_other_processes() {
    let dir = tmpdir("monitor");
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let g = graph("pipeline.yaml");
    let graph_proc = spawn(&["launch", g.to_str().unwrap(), "--listen", &ep, "--set", "src.count=4000"]);
    std::thread::sleep(Duration::from_millis(800));

    let list = spawn(&["list", "--connect", &ep, "--json"]);
    let echo = spawn(&["echo", "pipe/gain/out", "--connect", &ep, "--count", "5"]);
    let hz = spawn(&["hz", "pipe/src/out", "--connect", &ep, "--duration", "1500ms"]);
    let mcap_path = dir.join("rec.mcap");
    let rec = spawn(&[
        "record",
        "-o",
        mcap_path.to_str().unwrap(),
        "pipe/src/out",
        "pipe/gain/out",
        "--connect",
        &ep,
        "--duration",
        "1500ms",
    ]);

    let list = finish(list);
    assert!(list.status.success(), "{}", stderr(&list));
    let l: serde_json::Value = serde_json::from_slice(&list.stdout).unwrap();
    let ops: Vec<(String, String)> = l["operators"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| (o[2].as_str().unwrap().to_string(), o[1].as_str().unwrap().to_string()))
        .collect();
    for (op, m) in [("src", "a"), ("gain", "b"), ("sink", "b")] {
        assert!(ops.contains(&(op.to_string(), m.to_string())), "{op} on {m} not listed: {l}");
    }
    let streams = l["streams"].as_array().unwrap();
    assert!(streams.iter().any(|s| s[0] == "pipe/src/out" && s[1] == "palmflow/JointState/1"), "{l}");

    let echo = finish(echo);
    assert!(echo.status.success(), "{}", stderr(&echo));
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&echo.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 5);
    for w in lines.windows(2) {
        assert!(w[1]["seq"].as_u64().unwrap() > w[0]["seq"].as_u64().unwrap());
    }
    for x in &lines {
        assert_eq!(x["type"], "palmflow/JointState/1");
        assert_eq!(x["value"]["q"][0].as_f64().unwrap(), 3.0 * (x["value"]["seq"].as_f64().unwrap() - 1.0));
    }

    let hz = finish(hz);
    assert!(hz.status.success(), "{}", stderr(&hz));
    let last: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&hz.stdout).lines().last().unwrap()).unwrap();
    let rate = last["hz"].as_f64().unwrap();
    assert!((700.0..1300.0).contains(&rate), "rate {rate} Hz: {last}");
    assert!(last["min_s"].as_f64().unwrap() <= last["max_s"].as_f64().unwrap());

    let rec = finish(rec);
    assert!(rec.status.success(), "{}", stderr(&rec));
    let bytes = std::fs::read(&mcap_path).unwrap();
    let mut n_src = 0;
    let mut n_gain = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, "palmflow/JointState/1");
        assert_eq!(schema.encoding, "jsonschema");
        let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert!(s["properties"]["q"].is_object(), "{s}");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        match m.channel.topic.as_str() {
            "pipe/src/out" => n_src += 1,
            "pipe/gain/out" => {
                n_gain += 1;
                assert_eq!(v["q"][0].as_f64().unwrap(), 3.0 * (v["seq"].as_f64().unwrap() - 1.0));
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    assert!(n_src > 500 && n_gain > 500, "{n_src} {n_gain}");
    let o = finish(graph_proc);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Garbage on a stream: from the process that runs its producer (its source id in the sample's
/// attachment, as a mis-built or corrupted producer would send it) it is decoded, counted as
/// malformed and dropped; from any other publisher it is refused unread and counted as foreign.
/// The pipeline's own samples all arrive.
#[test]
fn garbage_on_a_stream_is_counted_and_dropped() {
    use zenoh::Wait;
    let dir = tmpdir("garbage");
    let sink = dir.join("sink.txt");
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let g = graph("pipeline.yaml");
    let sink_set = format!("sink.out={}", sink.display());
    let a = spawn(&[
        "launch",
        g.to_str().unwrap(),
        "--machine",
        "a",
        "--listen",
        &ep,
        "--set",
        "src.count=3000",
        "--set",
        &sink_set,
    ]);
    let ep_b = format!("tcp/127.0.0.1:{}", free_port());
    let b = spawn(&[
        "launch",
        g.to_str().unwrap(),
        "--machine",
        "b",
        "--connect",
        &ep,
        "--listen",
        &ep_b,
        "--set",
        "src.count=3000",
        "--set",
        &sink_set,
    ]);
    std::thread::sleep(Duration::from_millis(300));
    let session = palmflow_runtime::transport::open_session(&palmflow_runtime::transport::SessionConfig {
        connect: vec![ep.clone(), ep_b.clone()],
        ..Default::default()
    })
    .unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    // The producer's process, from its operator token.
    let tokens = palmflow_runtime::transport::live_tokens(&session, "pipe/@pf/op/**", Duration::from_secs(2));
    let process = tokens
        .iter()
        .filter_map(|k| palmflow_runtime::transport::OpToken::parse(k))
        .find(|t| t.op == "src")
        .map(|t| t.process.to_string())
        .unwrap_or_else(|| panic!("no token of `src` in {tokens:?}"));
    let source = palmflow_runtime::transport::source_id(&process).to_le_bytes();
    let publisher = session.declare_publisher("pipe/src/out").wait().unwrap();
    let mut valid = Vec::new();
    palmflow_messages::encode(&palmflow_messages::JointTorque::default(), Default::default(), &mut valid).unwrap();
    let mut sent = 0;
    let mut x: u64 = 12345;
    for i in 0..300 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let payload: Vec<u8> = match i % 3 {
            0 => (0..(x % 64)).map(|k| (x >> (k % 8)) as u8).collect(), // random bytes
            1 => valid[..valid.len() / 2].to_vec(),                     // truncated
            _ => valid.clone(),                                         // wrong type
        };
        publisher.put(payload).attachment(source.to_vec()).wait().unwrap();
        sent += 1;
        std::thread::sleep(Duration::from_millis(3));
    }
    // The same bytes from a publisher that does not run `src` (no source id): never decoded.
    for _ in 0..100 {
        publisher.put(valid.clone()).wait().unwrap();
        std::thread::sleep(Duration::from_millis(3));
    }
    let (ao, bo) = (finish(a), finish(b));
    let _ = session.close().wait();
    assert!(ao.status.success(), "{}", stderr(&ao));
    assert!(bo.status.success(), "{}", stderr(&bo));
    let s = summary(&bo);
    let st = &s["streams"][0];
    assert_eq!(st["malformed"].as_u64().unwrap(), sent, "{s}");
    assert_eq!(st["foreign"].as_u64().unwrap(), 100, "{s}");
    assert_eq!(st["received"], 3000);
    check_pipeline_output(&sink_lines(&sink), 3000, 3.0);
    let logs = stderr(&bo).matches("dropped malformed sample").count();
    assert!((1..=6).contains(&logs), "rate-limited log: {logs} lines");
}
