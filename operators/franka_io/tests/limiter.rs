//! Limiter rules against hand-computed sequences.

use palmflow_franka_io::{FrankaLimits, Limiter, NJ};

const Z: [f64; NJ] = [0.0; NJ];

#[test]
fn torque_rate_is_clamped_to_exactly_1_nm_per_cycle() {
    let mut l = Limiter::new(FrankaLimits::default(), &Z).unwrap();
    let cmd = [3.0, -3.0, 0.5, 1.0, 2.5, -0.25, 1.0000001];
    let expect = [
        [1.0, -1.0, 0.5, 1.0, 1.0, -0.25, 1.0],
        [2.0, -2.0, 0.5, 1.0, 2.0, -0.25, 1.0000001],
        [3.0, -3.0, 0.5, 1.0, 2.5, -0.25, 1.0000001],
    ];
    for (k, e) in expect.iter().enumerate() {
        let (tau, rep) = l.apply(Some(&cmd), &Z);
        assert_eq!(&tau, e, "cycle {k}");
        assert_eq!(rep.rate_clamped, k < 2);
    }
    let c = l.counters();
    assert_eq!(c.rate_clamped, 2);
    assert_eq!(c.rate_clamped_joint, [2, 2, 0, 0, 2, 0, 1]);
    // Exactly 1 N m is allowed, not clamped.
    let mut l = Limiter::new(FrankaLimits::default(), &Z).unwrap();
    let (tau, rep) = l.apply(Some(&[1.0; NJ]), &Z);
    assert_eq!(tau, [1.0; NJ]);
    assert!(!rep.rate_clamped);
}

#[test]
fn torque_limits_87_and_12_nm() {
    let lim = FrankaLimits { dtau_max: 1e9, ..FrankaLimits::default() };
    let mut l = Limiter::new(lim, &Z).unwrap();
    let (tau, rep) = l.apply(Some(&[100.0, -90.0, 87.0, 10.0, 12.5, -13.0, 11.0]), &Z);
    assert_eq!(tau, [87.0, -87.0, 87.0, 10.0, 12.0, -12.0, 11.0]);
    assert!(rep.torque_clamped);
    assert_eq!(l.counters().torque_clamped_joint, [1, 1, 0, 0, 1, 1, 0]);
}

#[test]
fn missing_command_repeats_last_and_nan_is_rejected() {
    let mut l = Limiter::new(FrankaLimits::default(), &[5.0; NJ]).unwrap();
    let (tau, _) = l.apply(Some(&[5.5; NJ]), &Z);
    assert_eq!(tau, [5.5; NJ]);
    let (tau, rep) = l.apply(None, &Z);
    assert!(rep.missed);
    assert_eq!(tau, [5.5; NJ]);
    let mut bad = [6.0; NJ];
    bad[3] = f64::NAN;
    let (tau, rep) = l.apply(Some(&bad), &Z);
    assert!(rep.rejected_nan && !rep.missed);
    assert_eq!(tau, [5.5; NJ]);
    bad[3] = f64::INFINITY;
    let (tau, _) = l.apply(Some(&bad), &Z);
    assert_eq!(tau, [5.5; NJ]);
    let c = l.counters();
    assert_eq!((c.cycles, c.missed, c.rejected_nan), (4, 1, 2));
}

#[test]
fn velocity_above_limit_is_braked_and_counted() {
    let lim = FrankaLimits { dtau_max: 1e9, ..FrankaLimits::default() };
    let mut l = Limiter::new(lim, &Z).unwrap();
    let mut v = Z;
    v[0] = 2.175; // at the limit: untouched
    v[1] = 2.275; // 0.1 above
    v[5] = -2.71; // 0.1 below -limit
    let (tau, rep) = l.apply(Some(&[1.0; NJ]), &v);
    assert!(rep.velocity_braked);
    assert_eq!(tau[0], 1.0);
    assert!((tau[1] - (1.0 - 20.0 * 0.1)).abs() < 1e-12);
    assert!((tau[5] - (1.0 + 2.0 * 0.1)).abs() < 1e-12);
    assert_eq!(l.counters().velocity_braked_joint, [0, 1, 0, 0, 0, 1, 0]);
}

#[test]
fn invalid_limits_are_rejected() {
    let lim = FrankaLimits { dtau_max: f64::NAN, ..FrankaLimits::default() };
    let e = Limiter::new(lim, &Z).unwrap_err();
    assert!(e.to_string().contains("dtau_max"), "{e}");
}
