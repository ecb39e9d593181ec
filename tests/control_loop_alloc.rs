//! The real graph's 1 kHz control loop (Franka I/O, state estimation with the tray filter, the
//! task sequencer, trajectory and OSC, with in-process edges) allocates nothing after warm-up:
//! `graph.yaml` driven by hand on this thread in lockstep order (simulator, camera pipeline, C3
//! and report activated between loop ticks, uncounted), through the drag, the first target's
//! idle, the switch of the OSC's gain schedule and the lift (or the palm gate's retry). Allocations are counted per thread.

use palmflow_alloc_count::{Counting, allocations};
use palmflow_runtime::launch::Harness;

#[global_allocator]
static A: Counting = Counting;

const MS: u64 = 1_000_000;

#[test]
fn the_control_loop_of_graph_yaml_allocates_nothing_after_warm_up() {
    let before = allocations();
    let v = vec![1u8; 8];
    assert!(allocations() > before, "the counter sees allocations");
    drop(v);

    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let reg = palmflow::registry();
    let graph = palmflow_runtime::load_file(&root.join("graph.yaml"), &reg, &Default::default()).unwrap();
    let mut h = Harness::new(graph, &reg).unwrap();
    let (warm_up_ms, measured_ms) = (600, 2400);
    let mut in_loop = 0;
    for k in 0..warm_up_ms + measured_ms {
        let t = k * MS;
        h.activate("sim", t).unwrap();
        h.activate("pose", t).unwrap();
        if k % 2 == 0 {
            h.activate("c3", t).unwrap(); // every 2 ms: graph.yaml models C3's delay as 2 ms
        }
        let n = allocations();
        h.activate("control", t).unwrap();
        if k >= warm_up_ms {
            in_loop += allocations() - n;
        }
        h.activate("report", t).unwrap();
    }
    assert_eq!(in_loop, 0, "{in_loop} allocations in {measured_ms} control loop ticks");
    // The window saw the task's work: T1 declared during it, then the lift or a retry of the drag.
    let r = h.report("report").expect("the report operator reports");
    let t1 = r["reached_s"][0].as_f64().expect("T1 declared");
    assert!((0.6..1.5).contains(&t1), "T1 at {t1} s: {r}");
    let switched = r["reached_s"].as_array().unwrap().len() >= 2 || r["retries"].as_u64().unwrap() >= 1;
    assert!(switched, "the lift target was given, or the palm gate started a retry: {r}");
    assert!(r["c3_solves"].as_u64().unwrap() >= 90, "C3 planned all along: {r}");
}
