//! A warm C3 step with the exact MIQP projection (LCS build, ADMM with the Riccati QP, 10 branch
//! and bounds) allocates nothing: counted by a global allocator, on states along the task.
#![allow(clippy::needless_range_loop)]

mod common;
mod support;

use palmflow_alloc_count::{Counting, allocations};
use palmflow_c3::params::{ProjectionKind, QpBackend};
use palmflow_c3::projection::MiqpProjection;
use palmflow_c3::{C3Controller, Scene};

#[global_allocator]
static A: Counting = Counting;

#[test]
fn warm_miqp_step_allocates_nothing() {
    let mut p = support::params();
    p.projection = ProjectionKind::Miqp;
    p.qp_backend = QpBackend::Riccati;
    let mut c = C3Controller::new(p, Scene::tray_supports()).unwrap();
    let states = support::states();
    for (i, (x, xd)) in states.iter().enumerate() {
        c.step(x, xd, 0.01 * i as f64, 0.002).unwrap();
    }
    let mut nodes = 0;
    for round in 0..2 {
        for (i, (x, xd)) in states.iter().enumerate() {
            let before = allocations();
            let plan = c.step(x, xd, 1.0 + 0.01 * (round * states.len() + i) as f64, 0.002).unwrap();
            let after = allocations();
            assert!(plan.status.has_plan(), "state {i}: {:?}", plan.status);
            nodes += plan.miqp_nodes;
            assert_eq!(after - before, 0, "state {i}: {} allocations in a warm MIQP step", after - before);
        }
    }
    assert!(nodes > 2 * 10 * states.len(), "the steps should branch ({nodes} nodes)");
}

#[test]
fn projection_allocates_nothing_after_construction() {
    let tk = support::tray_knots();
    let o = &tk.opts.miqp;
    let mut mq = MiqpProjection::new(tk.n, tk.m, tk.p, o.big_m, o.box_bound, o.max_nodes);
    let mut out = vec![0.0; tk.n + tk.m + tk.p];
    let mut mode = vec![0u8; tk.m];
    let before = allocations();
    mq.set_weights(&tk.weights);
    for (i, kn) in tk.knots.iter().enumerate() {
        mq.set_lcs(&tk.lcs[kn.lcs]);
        mq.project(&kn.target, &mut out, &mut mode, i % 2 == 1);
    }
    assert_eq!(allocations() - before, 0);
}
