//! A loop tick (four operators, in-process edges) allocates nothing after warm-up, also while it
//! records its streams.

use palmflow_alloc_count::{Counting, allocations};

#[global_allocator]
static A: Counting = Counting;

fn four_op_loop(clock: &str, opts: &palmflow_runtime::launch::LaunchOptions) -> palmflow_runtime::launch::Harness {
    let mut reg = palmflow_runtime::Registry::new();
    palmflow_toy::register(&mut reg);
    let yaml = palmflow_toy::FOUR_OP_LOOP.replace("clock: lockstep", &format!("clock: {clock}"));
    let g =
        palmflow_runtime::graph::load(std::path::Path::new("bench.yaml"), &yaml, &reg, &Default::default()).unwrap();
    palmflow_runtime::launch::Harness::with_options(g, &reg, opts).unwrap()
}

fn allocations_in(h: &mut palmflow_runtime::launch::Harness, warm_up: u64, measured: u64) -> u64 {
    let mut step = |k: u64| {
        h.activate("plant", k * 1_000_000).unwrap();
        h.activate("control", k * 1_000_000).unwrap();
    };
    for k in 0..warm_up {
        step(k);
    }
    let before = allocations();
    for k in warm_up..warm_up + measured {
        step(k);
    }
    allocations() - before
}

/// Recording a realtime graph: every output port copies its samples into a recorder queue of
/// preallocated, recycled slots. Nothing drains the queues here, so past 4096 samples they drop
/// their oldest (the writer fell behind): that path allocates nothing either.
#[test]
fn loop_tick_with_recording_allocates_nothing() {
    let opts = palmflow_runtime::launch::LaunchOptions {
        record: Some(std::env::temp_dir().join("palmflow-zero-alloc-never-written.mcap")),
        ..Default::default()
    };
    let mut h = four_op_loop("realtime", &opts);
    let n = allocations_in(&mut h, 100, 6000);
    assert_eq!(n, 0, "{n} allocations in 6000 plant steps + loop ticks with recording");
}

#[test]
fn loop_tick_allocates_nothing() {
    let mut h = four_op_loop("lockstep", &Default::default());
    let n = allocations_in(&mut h, 100, 2000);
    assert_eq!(n, 0, "{n} allocations in 2000 plant steps + loop ticks");
}
