//! Zero allocations per tick after warm-up (dense backend): a counting global allocator around
//! tracking, a hold, a refused reference, ticks without one, binding torque limits and the
//! failure fallbacks (allocations are counted on the test thread only).

mod common;

use palmflow_alloc_count::{Counting, allocations};

use common::{AbaPlant, DT_S, Q_INIT, at, panda_with_disk};
use nalgebra::Vector3;
use palmflow_osc::{DenseSolver, EeReference, Osc, OscParams, OscStatus, QpSolution, ReferenceMode};
use palmflow_trajectory::EeTrajectory;

#[global_allocator]
static A: Counting = Counting;

#[test]
fn osc_tick_allocates_nothing_after_warm_up() {
    // The counter sees allocations.
    let b = allocations();
    std::hint::black_box(Vec::<u8>::with_capacity(8));
    assert!(allocations() > b);

    let params = OscParams {
        // Tight enough that the wrist limits bind during the move below.
        torque_limit_nm: [60.0, 60.0, 40.0, 40.0, 6.0, 6.0, 4.0],
        ..OscParams::default()
    };
    let mut osc = Osc::new(panda_with_disk(), params).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let near = EeTrajectory::constant([0.55, 0.0, 0.45], [0.0, 0.0, 9.81], 0.0, 0.5).unwrap();
    let far = EeTrajectory::constant([0.45, 0.15, 0.55], [0.0; 3], 0.5, 1.5).unwrap();
    let mut bad = at(&far, 0.6);
    bad.v[0] = f64::NAN;
    let hold = EeReference { hold: true, ..at(&far, 1.5) };

    // Warm-up: every path once.
    for k in 0..20 {
        let out = *osc.tick(&plant.state, Some(&at(&near, k as f64 * DT_S)));
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }

    let before = allocations();
    let mut saw_active = false;
    let (mut saw_hold, mut saw_damp) = (false, false);
    for k in 20..2000 {
        let t = k as f64 * DT_S;
        let reference = match k {
            ..500 => Some(at(&near, t)),
            600 => Some(bad),
            500..1500 => Some(at(&far, t)),
            1500..1800 => Some(hold),
            _ => None,
        };
        let mut state = plant.state;
        if k == 700 {
            state.v[3] = 1e200; // QP data not finite: fallback
        }
        if k == 701 {
            state.q[0] = f64::NAN; // bad state: fallback
        }
        let out = *osc.tick(&state, reference.as_ref());
        saw_active |= out.diagnostics.active_limits.iter().any(|b| *b != palmflow_osc::BoundState::Free);
        saw_hold |= out.diagnostics.mode == ReferenceMode::Hold;
        saw_damp |= out.diagnostics.mode == ReferenceMode::Damp;
        if k == 700 {
            assert_eq!(out.status, OscStatus::QpFailed);
        }
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    let during = allocations() - before;
    assert!(saw_active, "the torque limits should have bound");
    assert!(saw_hold && saw_damp, "a hold and ticks without a reference");
    assert_eq!(osc.output().diagnostics.bad_references, 1);

    // The dense solver on its own.
    let qp = osc.qp().clone();
    let mut solver = DenseSolver::new(50);
    let mut sol = QpSolution::default();
    solver.solve(&qp, &mut sol);
    let before_solve = allocations();
    for _ in 0..100 {
        solver.reset_warm_start();
        solver.solve(&qp, &mut sol);
    }
    let during_solve = allocations() - before_solve;
    assert_eq!(during, 0, "allocations in 1980 ticks (plant included)");
    assert_eq!(during_solve, 0, "allocations in 100 dense solves");
}
