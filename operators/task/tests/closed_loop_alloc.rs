//! The closed loop's 1 kHz tick allocates nothing after warm-up (sim step, Franka limiter, FK,
//! tray filter, sequencer, C3 step with C3+ and the Riccati backend, trajectory, OSC, recording
//! into the preallocated time series): a counting global allocator over the retrieval, the
//! phase switch and the lift. One test function, so no other test thread allocates meanwhile.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use palmflow_task::closed_loop::{ClosedLoop, ClosedLoopConfig, PoseNoise};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn closed_loop_tick_allocates_nothing_after_warm_up() {
    let before = ALLOCS.load(Ordering::SeqCst);
    let v = vec![1u8; 8];
    assert!(ALLOCS.load(Ordering::SeqCst) > before, "the counter sees allocations");
    drop(v);

    let mut cfg = ClosedLoopConfig::paper().unwrap();
    cfg.record_every = 10;
    cfg.pose_noise = PoseNoise { pos_std_m: 0.001, rot_std_rad: 0.01, seed: 3 };
    let mut cl = ClosedLoop::new(&cfg).unwrap();
    for _ in 0..200 {
        cl.tick(); // first poses, first plans, first trajectories
    }
    let start = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..2300 {
        cl.tick(); // the drag, the first target's idle, the switch to the lift and the lift
    }
    let n = ALLOCS.load(Ordering::SeqCst) - start;
    assert!(cl.time_s() > 2.0);
    assert_eq!(n, 0, "{n} allocations in 2300 ticks");
}
