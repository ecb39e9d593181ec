//! One C3 call on the tray problem (N = 5, 7 contacts = 28 pairs, 2 ADMM iterations) from seeded
//! synthetic states along the task, per projection and QP backend, side by side in one run:
//! C3+ (closed form), the exact MIQP (branch and bound, `projection.rs`) and a clarabel-based
//! branch and bound as reference (same ADMM, each projection a best-first B&B over clarabel QPs);
//! scaling with N and with the number of contacts. Besides criterion's estimates, prints
//! p50/p99/max from a plain sample loop.
#![allow(clippy::needless_range_loop)]

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "../tests/support/mod.rs"]
mod support;

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DVector, Vector3};
use palmflow_c3::admm::C3Solver;
use palmflow_c3::controller::admm_options;
use palmflow_c3::params::{ProjectionKind, QpBackend};
use palmflow_c3::scene::{CONTACT_SPHERE_RADIUS, ContactBody, ContactShape, ContactSpec, SUPPORT_TOP_Z};
use palmflow_c3::{C3Controller, LcsFactory, Scene};
use support::clarabel_bb::{Instance, clarabel_branch_and_bound};

use support::{params, states};

fn percentiles(label: &str, f: impl FnMut(usize)) {
    percentiles_n(label, 200, f)
}

fn percentiles_n(label: &str, samples: usize, mut f: impl FnMut(usize)) {
    let mut t = vec![];
    for i in 0..samples {
        let s = Instant::now();
        f(i);
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    let [p50, p99, max] = palmflow_api::stats::p50_p99_max(&mut t);
    println!("{label:<40} p50 {p50:8.3} ms  p99 {p99:8.3} ms  max {max:8.3} ms");
}

fn controller(projection: ProjectionKind, backend: QpBackend, n: usize) -> C3Controller {
    let mut p = params();
    p.projection = projection;
    p.qp_backend = backend;
    p.N = n;
    C3Controller::new(p, Scene::tray_supports()).unwrap()
}

fn bench_step(c: &mut Criterion) {
    let st = states();
    let mut g = c.benchmark_group("c3_step_tray_N5");
    for (name, proj, backend) in [
        ("c3plus_riccati", ProjectionKind::C3Plus, QpBackend::Riccati),
        ("c3plus_clarabel", ProjectionKind::C3Plus, QpBackend::Clarabel),
        ("miqp_riccati", ProjectionKind::Miqp, QpBackend::Riccati),
    ] {
        let mut ctl = controller(proj, backend, 5);
        let mut i = 0usize;
        percentiles(&format!("c3_step_tray_N5/{name}"), |k| {
            let (x, xd) = &st[k % st.len()];
            ctl.step(x, xd, 0.0, 0.01).unwrap();
        });
        g.bench_function(name, |b| {
            b.iter(|| {
                let (x, xd) = &st[i % st.len()];
                i += 1;
                ctl.step(x, xd, 0.0, 0.01).unwrap().status
            })
        });
    }
    // Side by side, interleaved call by call on the same states (load hits both alike).
    {
        let mut plus = controller(ProjectionKind::C3Plus, QpBackend::Riccati, 5);
        let mut miqp = controller(ProjectionKind::Miqp, QpBackend::Riccati, 5);
        let (mut tp, mut tm, mut nodes) = (vec![], vec![], 0usize);
        for k in 0..400 {
            let (x, xd) = &st[k % st.len()];
            let s = Instant::now();
            plus.step(x, xd, 0.0, 0.01).unwrap();
            tp.push(s.elapsed().as_secs_f64() * 1e3);
            let s = Instant::now();
            nodes += miqp.step(x, xd, 0.0, 0.01).unwrap().miqp_nodes;
            tm.push(s.elapsed().as_secs_f64() * 1e3);
        }
        let stats = |t: &mut Vec<f64>| {
            t.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let q = |p: f64| t[((t.len() - 1) as f64 * p).round() as usize];
            (q(0.5), q(0.99), t[t.len() - 1])
        };
        let (p, m) = (stats(&mut tp), stats(&mut tm));
        println!("side by side (400 interleaved calls, Riccati QP):");
        println!("  c3plus   p50 {:8.3} ms  p99 {:8.3} ms  max {:8.3} ms", p.0, p.1, p.2);
        println!(
            "  miqp     p50 {:8.3} ms  p99 {:8.3} ms  max {:8.3} ms  ({:.1} nodes per call)",
            m.0,
            m.1,
            m.2,
            nodes as f64 / 400.0
        );
        println!("  miqp / c3plus: p50 {:.2}x  p99 {:.2}x", m.0 / p.0, m.1 / p.1);
    }
    // The clarabel branch-and-bound reference: the same ADMM (Riccati QP), every projection a
    // best-first B&B over clarabel relaxations. One pass over the states (it is slow).
    let (ctl, calls) = support::call_inputs();
    let opts = ctl.solver().options().clone();
    let (n, m, p) = (19, ctl.lcs().m(), 3);
    let w = support::projection_weights(&opts);
    let mut replay = support::Replay::new(&opts, n, m, p);
    let mut nodes = 0usize;
    let mut run = |i: usize, nodes: &mut usize| {
        let inp = &calls[i % calls.len()];
        replay.call(inp, |_, _, t, d| {
            let inst = Instance::from_lcs(&inp.lcs, &w, t, opts.miqp.big_m, opts.miqp.box_bound);
            let r = clarabel_branch_and_bound(&inst, f64::INFINITY, 1e-9, opts.miqp.max_nodes);
            *nodes += r.nodes;
            d.copy_from_slice(r.y.expect("a feasible projection").as_slice());
        })
    };
    percentiles_n("c3_step_tray_N5/miqp_clarabel_bb", calls.len(), |k| {
        run(k, &mut nodes);
    });
    println!("  clarabel B&B: {:.0} nodes per C3 call (10 projections)", nodes as f64 / calls.len() as f64);
    let mut i = 0usize;
    g.sample_size(10);
    g.bench_function("miqp_clarabel_bb", |b| {
        b.iter(|| {
            i += 1;
            run(i, &mut nodes)
        })
    });
    g.finish();

    let mut g = c.benchmark_group("c3plus_riccati_horizon");
    for n in [5usize, 10, 20] {
        let mut ctl = controller(ProjectionKind::C3Plus, QpBackend::Riccati, n);
        percentiles(&format!("c3plus_riccati_horizon/N{n}"), |k| {
            let (x, xd) = &st[k % st.len()];
            ctl.step(x, xd, 0.0, 0.01).unwrap();
        });
        let mut i = 0usize;
        g.bench_function(format!("N{n}"), |b| {
            b.iter(|| {
                let (x, xd) = &st[i % st.len()];
                i += 1;
                ctl.step(x, xd, 0.0, 0.01).unwrap().status
            })
        });
    }
    g.finish();

    // Contacts: EE rim (3) + k support points (k = 1, 4, 8, 12) along the two support lines.
    let mut g = c.benchmark_group("c3plus_riccati_contacts");
    for k in [1usize, 4, 8, 12] {
        let mut scene = Scene::tray_supports();
        scene.contacts.truncate(3);
        for s in 0..k {
            let y = if s % 2 == 0 { 0.15 } else { -0.15 };
            let x = 0.6 + 0.4 * ((s / 2) as f64) / 6.0;
            scene.contacts.push(ContactSpec {
                body: ContactBody::World,
                shape: ContactShape::Sphere {
                    center: Vector3::new(x, y, SUPPORT_TOP_Z - CONTACT_SPHERE_RADIUS),
                    radius: CONTACT_SPHERE_RADIUS,
                },
                name: "support",
            });
        }
        let nc = scene.num_contacts();
        let mut p = params();
        p.projection = ProjectionKind::C3Plus;
        let mut mu = vec![0.6; 3];
        mu.extend(std::iter::repeat_n(0.1, k));
        let mut fac = LcsFactory::new(&scene, &mu, p.dt).unwrap();
        let mut lcs = fac.empty_lcs();
        let m = fac.m();
        let mut solver = C3Solver::new(admm_options(&p, m), 19, m, 3);
        let mut run = |j: usize| {
            let (x, xd) = &st[j % st.len()];
            fac.build(x, &mut lcs).unwrap();
            solver.solve(&lcs, &DVector::from_column_slice(x), &DVector::from_column_slice(xd))
        };
        percentiles(&format!("c3plus_riccati_contacts/{nc}"), |j| {
            run(j);
        });
        let mut i = 0usize;
        g.bench_function(format!("{nc}_contacts"), |b| {
            b.iter(|| {
                i += 1;
                run(i)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
