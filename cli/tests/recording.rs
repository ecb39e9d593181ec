//! A realtime run records while it runs: the MCAP file is streamed by the recorder thread, holds
//! every sample of every stream the process produced, in order, and the run summary says so.

mod common;
use common::*;

#[test]
fn realtime_recording_holds_every_sample() {
    let dir = tmpdir("recording");
    let rec = dir.join("run.mcap");
    let summary_path = dir.join("summary.json");
    let sink = dir.join("sink.txt");
    let o = finish(spawn(&[
        "launch",
        graph("pipeline.yaml").to_str().unwrap(),
        "--no-zenoh",
        "--set",
        "src.count=3000",
        "--set",
        &format!("sink.out={}", sink.display()),
        "--record",
        rec.to_str().unwrap(),
        "--summary-json",
        summary_path.to_str().unwrap(),
    ]));
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&rec).unwrap();
    let mut per_topic: std::collections::BTreeMap<String, Vec<(u64, u64, serde_json::Value)>> = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        assert_eq!(m.channel.message_encoding, "json");
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        per_topic.entry(m.channel.topic.clone()).or_default().push((m.sequence as u64, m.log_time, v));
    }
    assert_eq!(per_topic.keys().collect::<Vec<_>>(), ["pipe/gain/out", "pipe/src/out"], "the streams produced");
    for (topic, msgs) in &per_topic {
        assert_eq!(msgs.len(), 3000, "{topic}: every sample recorded");
        for (i, (seq, _, _)) in msgs.iter().enumerate() {
            assert_eq!(*seq, i as u64 + 1, "{topic}: in order, none lost (numbered from 1)");
        }
        assert!(msgs.windows(2).all(|w| w[0].1 <= w[1].1), "{topic}: log times do not go back");
    }
    // the recorded values are the published ones: gain 3 on the source's q[0] = seq
    for (i, (_, _, v)) in per_topic["pipe/gain/out"].iter().enumerate() {
        assert_eq!(v["q"][0].as_f64().unwrap(), 3.0 * i as f64);
    }
    let s: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary_path).unwrap()).unwrap();
    assert_eq!(s["recording"]["samples"], 6000, "{s}");
    assert_eq!(s["recording"]["dropped"], serde_json::json!({}), "{s}");
    assert_eq!(s["recording"]["file"], rec.display().to_string());
}
