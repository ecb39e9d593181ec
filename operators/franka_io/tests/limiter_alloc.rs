//! The limiter allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use palmflow_franka_io::{FrankaLimits, Limiter, NJ};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}
#[global_allocator]
static A: Counting = Counting;

#[test]
fn limiter_apply_allocates_nothing() {
    let mut l = Limiter::new(FrankaLimits::default(), &[0.0; NJ]).unwrap();
    let v = [3.0; NJ];
    let before = ALLOCS.load(Ordering::SeqCst);
    let mut acc = 0.0;
    for k in 0..1000 {
        let cmd = [k as f64 * 0.3; NJ];
        let c = match k % 3 {
            0 => None,
            1 => Some(&cmd),
            _ => Some(&[f64::NAN; NJ]),
        };
        acc += l.apply(c, &v).0[0];
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "limiter allocated");
}
