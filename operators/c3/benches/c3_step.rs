//! One C3 call on the tray problem (N = 5, 7 contacts, 2 ADMM iterations) from seeded synthetic
//! states along the task, per projection and QP backend; scaling with N and with the number of
//! contacts. Besides criterion's estimates, prints p50/p99/max from a plain sample loop.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DVector, Vector3};
use palmflow_c3::admm::C3Solver;
use palmflow_c3::controller::admm_options;
use palmflow_c3::params::{C3Params, ProjectionKind, QpBackend};
use palmflow_c3::scene::{CONTACT_SPHERE_RADIUS, ContactBody, ContactShape, ContactSpec, SUPPORT_TOP_Z};
use palmflow_c3::target::tray_target;
use palmflow_c3::{C3Controller, LcsFactory, Scene};

fn params() -> C3Params {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/c3_tray.yaml");
    C3Params::from_yaml_file(std::path::Path::new(path)).unwrap()
}

/// Seeded states along the task: retrieval (EE under the overhang), sliding, on the palm, lifted.
fn states() -> Vec<(Vec<f64>, [f64; 19])> {
    let mut seed = 0x1234_5678_9abc_def0u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut out = vec![];
    let phases: [([f64; 3], [f64; 3], [f64; 3]); 4] = [
        ([0.55, 0.0, 0.45], [0.7, 0.0, 0.485], [0.45, 0.0, 0.485]),
        ([0.56, 0.0, 0.468], [0.62, 0.0, 0.485], [0.45, 0.0, 0.485]),
        ([0.47, 0.0, 0.469], [0.47, 0.0, 0.485], [0.45, 0.0, 0.6]),
        ([0.45, 0.0, 0.55], [0.45, 0.0, 0.566], [0.7, 0.0, 0.485]),
    ];
    for (ee, tray, target) in phases {
        for _ in 0..4 {
            let mut x = vec![0.0; 19];
            for i in 0..3 {
                x[i] = ee[i] + 0.005 * rnd();
                x[7 + i] = tray[i] + 0.003 * rnd();
                x[10 + i] = 0.2 * rnd();
                x[16 + i] = 0.05 * rnd();
            }
            let (a, b) = (0.02 * rnd(), 0.02 * rnd());
            let n = (1.0 + a * a + b * b).sqrt();
            x[3] = 1.0 / n;
            x[4] = a / n;
            x[5] = b / n;
            let xd = tray_target(&target, &x, 0.6).unwrap();
            out.push((x, xd));
        }
    }
    out
}

fn percentiles(label: &str, mut f: impl FnMut(usize)) {
    let mut t = vec![];
    for i in 0..200 {
        let s = Instant::now();
        f(i);
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |p: f64| t[((t.len() - 1) as f64 * p).round() as usize];
    println!("{label:<40} p50 {:8.3} ms  p99 {:8.3} ms  max {:8.3} ms", q(0.5), q(0.99), t[t.len() - 1]);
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
