//! The closed loop's 1 kHz tick allocates nothing after warm-up (sim step, Franka limiter, FK,
//! tray filter, sequencer, C3 step with C3+ and the Riccati backend, trajectory, OSC, recording
//! into the preallocated time series): a counting global allocator over the retrieval, the
//! phase switch and the lift (the loop runs on the test thread; allocations are counted per thread).

use palmflow_alloc_count::{Counting, allocations};

use palmflow_task::closed_loop::{ClosedLoop, ClosedLoopConfig, PoseNoise};

#[global_allocator]
static A: Counting = Counting;

#[test]
fn closed_loop_tick_allocates_nothing_after_warm_up() {
    let before = allocations();
    let v = vec![1u8; 8];
    assert!(allocations() > before, "the counter sees allocations");
    drop(v);

    let mut cfg = ClosedLoopConfig::paper().unwrap();
    cfg.record_every = 10;
    cfg.pose_noise = PoseNoise { pos_std_m: 0.001, rot_std_rad: 0.01, seed: 3 };
    let mut cl = ClosedLoop::new(&cfg).unwrap();
    for _ in 0..200 {
        cl.tick(); // first poses, first plans, first trajectories
    }
    let start = allocations();
    for _ in 0..2300 {
        cl.tick(); // the drag, the first target's idle, the switch to the lift and the lift
    }
    let n = allocations() - start;
    assert!(cl.time_s() > 2.0);
    assert_eq!(n, 0, "{n} allocations in 2300 ticks");
}
