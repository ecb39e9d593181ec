//! A warm C3 step (LCS build + ADMM with the C3+ projection and the Riccati QP backend)
//! allocates nothing: counted by a global allocator.
#![allow(clippy::needless_range_loop)]

use palmflow_alloc_count::{Counting, allocations};

use palmflow_c3::params::{C3Params, ProjectionKind, QpBackend};
#[path = "support/target.rs"]
#[allow(dead_code)]
mod target;
use palmflow_c3::{C3Controller, Scene};
use target::tray_target;

#[global_allocator]
static A: Counting = Counting;

#[test]
fn warm_c3plus_step_with_the_riccati_backend_allocates_nothing() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    let mut p = C3Params::from_yaml_file(std::path::Path::new(path)).unwrap();
    p.projection = ProjectionKind::C3Plus;
    p.qp_backend = QpBackend::Riccati;
    let mut c = C3Controller::new(p, Scene::tray_supports()).unwrap();
    // States along the task: initial, EE under the tray moving, tray on the palm.
    let mut states = vec![];
    for (ee, tray, v) in [
        ([0.55, 0.0, 0.45], [0.7, 0.0, 0.485], 0.0),
        ([0.52, 0.01, 0.468], [0.62, 0.0, 0.485], 0.3),
        ([0.45, 0.0, 0.584], [0.45, 0.0, 0.6], 0.05),
    ] {
        let mut x = vec![0.0; 19];
        x[0..3].copy_from_slice(&ee);
        x[3] = 1.0;
        x[7..10].copy_from_slice(&tray);
        x[10] = -v;
        x[12] = 0.5 * v;
        states.push(x);
    }
    let targets: Vec<_> = states.iter().map(|x| tray_target(&[0.45, 0.0, 0.485], x, 0.6)).collect();
    for (i, x) in states.iter().enumerate() {
        c.step(x, &targets[i], 0.01 * i as f64, 0.002).unwrap();
    }
    for round in 0..3 {
        for (i, x) in states.iter().enumerate() {
            let before = allocations();
            let plan = c.step(x, &targets[i], 0.1 + 0.01 * (round * 3 + i) as f64, 0.002).unwrap();
            let after = allocations();
            assert!(plan.status.has_plan());
            assert_eq!(after - before, 0, "state {i}: {} allocations in a warm step", after - before);
        }
    }
}
