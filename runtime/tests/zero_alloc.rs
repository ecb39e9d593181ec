//! A loop tick (four operators, in-process edges) allocates nothing after warm-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn loop_tick_allocates_nothing() {
    let mut reg = palmflow_runtime::Registry::new();
    palmflow_runtime::toy::register(&mut reg);
    let g = palmflow_runtime::graph::load(
        std::path::Path::new("bench.yaml"),
        palmflow_runtime::bench::FOUR_OP_LOOP,
        &reg,
        &Default::default(),
    )
    .unwrap();
    let mut h = palmflow_runtime::launch::Harness::new(g, &reg).unwrap();
    let step = |h: &mut palmflow_runtime::launch::Harness, k: u64| {
        h.activate("plant", k * 1_000_000).unwrap();
        h.activate("control", k * 1_000_000).unwrap();
    };
    for k in 0..100 {
        step(&mut h, k);
    }
    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 100..2100 {
        step(&mut h, k);
    }
    let n = ALLOCS.load(Ordering::Relaxed) - before;
    assert_eq!(n, 0, "{n} allocations in 2000 plant steps + loop ticks");
}
