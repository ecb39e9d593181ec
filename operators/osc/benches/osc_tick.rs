//! OSC tick (kinematics + dynamics + QP) and QP-only timings, dense and clarabel backends.
//!
//! Inputs are recorded from seeded closed-loop runs on the ABA plant: a circle tracked with the
//! default limits (limits inactive) and a 20 cm step with tight limits (limits binding, so the
//! active-set loop iterates). Criterion reports mean/median; afterwards a sample loop prints
//! p50/p99/max per tick (each sample one tick, timed with `Instant`, for reporting only).

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use common::{AbaPlant, DT_S, Q_INIT, at, panda_with_disk};
use criterion::Criterion;
use nalgebra::Vector3;
use palmflow_osc::{
    ClarabelAccuracy, ClarabelSolver, DenseSolver, EeReference, JointState, Osc, OscParams, OscQp, QpSolution,
    SolverKind,
};
use palmflow_trajectory::EeTrajectory;

/// One recorded tick: state and the reference of the tick.
#[derive(Clone, Copy)]
struct Rec {
    state: JointState,
    reference: EeReference,
}

fn circle_window(t: f64) -> EeTrajectory {
    let (c, r, w) = ([0.55, 0.0, 0.45], 0.05, std::f64::consts::PI);
    let mut tr = EeTrajectory::default();
    for k in 0..13 {
        let tk = t + 0.025 * k as f64;
        let th = w * tk;
        let p = [c[0] + r * th.cos(), c[1], c[2] + r * th.sin()];
        let v = [-r * w * th.sin(), 0.0, r * w * th.cos()];
        tr.push(tk, p, v, [0.0, 0.0, 9.81]).unwrap();
    }
    tr
}

/// Name, recorded ticks, parameters.
type Scenario = (&'static str, &'static [Rec], fn() -> OscParams);

fn tight() -> OscParams {
    OscParams { torque_limit_nm: [60.0, 60.0, 40.0, 40.0, 6.0, 6.0, 4.0], ..OscParams::default() }
}

/// Records `n` closed-loop ticks and the QPs the controller built.
fn record(params: OscParams, n: usize, scenario: &str) -> (Vec<Rec>, Vec<OscQp>) {
    let mut osc = Osc::new(panda_with_disk(), params).unwrap();
    let mut plant = AbaPlant::new(Q_INIT);
    let step = EeTrajectory::constant([0.45, 0.15, 0.55], [0.0; 3], 0.0, 1e3).unwrap();
    let (mut recs, mut qps) = (Vec::new(), Vec::new());
    let mut window = circle_window(0.0);
    for k in 0..n {
        let t = k as f64 * DT_S;
        let reference = match scenario {
            "circle" => {
                if k % 10 == 0 {
                    window = circle_window(t);
                }
                at(&window, t)
            }
            _ => at(&step, t),
        };
        let out = *osc.tick(&plant.state, Some(&reference));
        recs.push(Rec { state: plant.state, reference });
        qps.push(osc.qp().clone());
        plant.step(&out.tau, Vector3::zeros(), DT_S);
    }
    (recs, qps)
}

fn replay_tick(osc: &mut Osc, recs: &[Rec], i: &mut usize) {
    let r = &recs[*i % recs.len()];
    if i.is_multiple_of(recs.len()) {
        osc.reset();
    }
    black_box(osc.tick(&r.state, Some(&r.reference)));
    *i += 1;
}

fn percentiles(name: &str, mut f: impl FnMut(), n: usize) {
    for _ in 0..n / 10 {
        f();
    }
    let mut ns: Vec<u64> = (0..n)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_nanos() as u64
        })
        .collect();
    ns.sort_unstable();
    let q = |p: f64| palmflow_api::stats::percentile_u64(&ns, p) as f64 / 1e3;
    println!("{name:<34} p50 {:8.2} us   p99 {:8.2} us   max {:8.2} us   (n = {n})", q(0.5), q(0.99), q(1.0));
}

fn main() {
    let mut c = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .configure_from_args();
    let (circle, circle_qps) = record(OscParams::default(), 2000, "circle");
    let (stepping, step_qps) = record(tight(), 2000, "step");
    // Leaked once so that the sample-loop closures below can own their replay state.
    let (circle, stepping): (&'static [Rec], &'static [Rec]) = (circle.leak(), stepping.leak());
    let (circle_qps, step_qps): (&'static [OscQp], &'static [OscQp]) = (circle_qps.leak(), step_qps.leak());
    let active = step_qps
        .iter()
        .filter(|qp| {
            let mut s = QpSolution::default();
            DenseSolver::new(50).solve(qp, &mut s);
            s.active_count() > 0
        })
        .count();
    println!("recorded: circle 2000 ticks, step 2000 ticks ({active} with active torque limits)");

    let scenarios: [Scenario; 2] = [("circle", circle, OscParams::default), ("step_tight_limits", stepping, tight)];
    let mut report: Vec<(String, Box<dyn FnMut()>)> = Vec::new();
    for (name, recs, params) in scenarios {
        for (kind, solver) in [("dense", SolverKind::Dense), ("clarabel", SolverKind::Clarabel)] {
            let mut osc = Osc::new(panda_with_disk(), OscParams { solver, ..params() }).unwrap();
            let mut i = 0;
            c.bench_function(&format!("osc_tick/{kind}/{name}"), |b| b.iter(|| replay_tick(&mut osc, recs, &mut i)));
            let mut osc = Osc::new(panda_with_disk(), OscParams { solver, ..params() }).unwrap();
            let mut i = 0;
            report.push((format!("osc_tick/{kind}/{name}"), Box::new(move || replay_tick(&mut osc, recs, &mut i))));
        }
    }
    for (name, qps) in [("circle", circle_qps), ("step_tight_limits", step_qps)] {
        let mut dense = DenseSolver::new(50);
        let mut sol = QpSolution::default();
        let mut i = 0;
        c.bench_function(&format!("qp/dense/{name}"), |b| {
            b.iter(|| {
                dense.solve(&qps[i % qps.len()], &mut sol);
                i += 1;
                black_box(&sol);
            })
        });
        let mut clarabel = ClarabelSolver::new(ClarabelAccuracy::Default);
        let mut i = 0;
        c.bench_function(&format!("qp/clarabel/{name}"), |b| {
            b.iter(|| {
                clarabel.solve(&qps[i % qps.len()], &mut sol);
                i += 1;
                black_box(&sol);
            })
        });
        let (mut dense, mut sol_d, mut i_d) = (DenseSolver::new(50), QpSolution::default(), 0);
        report.push((
            format!("qp/dense/{name}"),
            Box::new(move || {
                dense.solve(&qps[i_d % qps.len()], &mut sol_d);
                i_d += 1;
            }),
        ));
        let (mut cl, mut sol_c, mut i_c) = (ClarabelSolver::new(ClarabelAccuracy::Default), QpSolution::default(), 0);
        report.push((
            format!("qp/clarabel/{name}"),
            Box::new(move || {
                cl.solve(&qps[i_c % qps.len()], &mut sol_c);
                i_c += 1;
            }),
        ));
    }
    c.final_summary();
    println!("\nper-call latency (sample loop):");
    for (name, mut f) in report {
        let n = if name.contains("clarabel") { 4000 } else { 20000 };
        percentiles(&name, &mut f, n);
    }
}
