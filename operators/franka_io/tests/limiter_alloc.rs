//! The limiter allocates nothing.

use palmflow_alloc_count::{Counting, allocations};

use palmflow_franka_io::{FrankaLimits, Limiter, NJ};

#[global_allocator]
static A: Counting = Counting;

#[test]
fn limiter_apply_allocates_nothing() {
    let mut l = Limiter::new(FrankaLimits::default(), &[0.0; NJ]).unwrap();
    let v = [3.0; NJ];
    let before = allocations();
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
    let after = allocations();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "limiter allocated");
}
