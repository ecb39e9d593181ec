//! Dynamics benchmarks for the 7-DOF Panda (with the EE disk and reflected inertia, as the sim and
//! OSC use it): FK + one frame Jacobian, RNEA, CRBA, ABA. Seeded inputs.
//!
//! Targets (median): FK + Jacobian <= 2 us, RNEA <= 2 us, CRBA <= 3 us, ABA <= 4 us.
//! Besides criterion's report, prints p50 / p99 / max from a loop timing single calls.
//!
//! `cargo bench -p palmflow-model --bench dynamics -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{Criterion, criterion_group};
use nalgebra::{Matrix6xX, Vector3};
use palmflow_model::{
    Data, FrameId, Model, PANDA_REFLECTED_INERTIA, ReferenceFrame, aba, crba, forward_kinematics, rnea,
};

struct Inputs {
    model: Model,
    ee: FrameId,
    q: Vec<[f64; 7]>,
    v: Vec<[f64; 7]>,
    a: Vec<[f64; 7]>,
}

fn inputs() -> Inputs {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/panda_with_disk.urdf");
    let model = Model::from_urdf_file(&path).unwrap().with_armature(&PANDA_REFLECTED_INERTIA).unwrap();
    let ee = model.frame("ee_disk").unwrap();
    // SplitMix64, seed 42.
    let mut state: u64 = 42;
    let mut uniform = |lo: f64, hi: f64| {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    };
    let lim = model.limits().clone();
    let n = 64;
    let mut q = Vec::with_capacity(n);
    let mut v = Vec::with_capacity(n);
    let mut a = Vec::with_capacity(n);
    for _ in 0..n {
        q.push(std::array::from_fn(|i| uniform(lim.lower[i], lim.upper[i])));
        v.push(std::array::from_fn(|i| uniform(-lim.velocity[i], lim.velocity[i])));
        a.push(std::array::from_fn(|_| uniform(-10.0, 10.0)));
    }
    Inputs { model, ee, q, v, a }
}

/// One call of each benchmarked operation on input `i`.
fn fk_jacobian(inp: &Inputs, data: &mut Data, jac: &mut Matrix6xX<f64>, i: usize) -> f64 {
    let mut kin = forward_kinematics(&inp.model, data, &inp.q[i], &inp.v[i]).unwrap();
    kin.point_jacobian(inp.ee, &Vector3::zeros(), ReferenceFrame::LocalWorldAligned, jac);
    jac[(0, 0)] + kin.frame_position(inp.ee).x
}

fn run_rnea(inp: &Inputs, data: &mut Data, i: usize) -> f64 {
    rnea(&inp.model, data, &inp.q[i], &inp.v[i], &inp.a[i]).unwrap()[0]
}

fn run_crba(inp: &Inputs, data: &mut Data, i: usize) -> f64 {
    crba(&inp.model, data, &inp.q[i]).unwrap()[(0, 0)]
}

fn run_aba(inp: &Inputs, data: &mut Data, i: usize) -> f64 {
    aba(&inp.model, data, &inp.q[i], &inp.v[i], &inp.a[i]).unwrap()[0]
}

fn bench(c: &mut Criterion) {
    let inp = inputs();
    let mut data = Data::new(&inp.model);
    let mut jac = Matrix6xX::zeros(inp.model.nv());
    let n = inp.q.len();
    let mut i = 0;
    c.bench_function("panda fk + frame jacobian", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            black_box(fk_jacobian(&inp, &mut data, &mut jac, i))
        })
    });
    c.bench_function("panda rnea", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            black_box(run_rnea(&inp, &mut data, i))
        })
    });
    c.bench_function("panda crba", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            black_box(run_crba(&inp, &mut data, i))
        })
    });
    c.bench_function("panda aba", |b| {
        b.iter(|| {
            i = (i + 1) % n;
            black_box(run_aba(&inp, &mut data, i))
        })
    });
}

/// p50 / p99 / max of single timed calls (includes ~20-40 ns of timer overhead).
fn percentiles() {
    let inp = inputs();
    let mut data = Data::new(&inp.model);
    let mut jac = Matrix6xX::zeros(inp.model.nv());
    let samples = 20_000;
    let n = inp.q.len();
    let report = |name: &str, f: &mut dyn FnMut(usize) -> f64| {
        for i in 0..1000 {
            black_box(f(i % n));
        }
        let mut t: Vec<u64> = (0..samples)
            .map(|i| {
                let start = Instant::now();
                black_box(f(i % n));
                start.elapsed().as_nanos() as u64
            })
            .collect();
        t.sort_unstable();
        let q = |p: f64| palmflow_api::stats::percentile_u64(&t, p);
        println!(
            "{name:<28} p50 {:>6} ns   p99 {:>6} ns   max {:>7} ns   ({samples} single calls)",
            q(0.5),
            q(0.99),
            q(1.0)
        );
    };
    println!("\nsingle-call latency, Panda + disk + armature:");
    report("fk + frame jacobian", &mut |i| fk_jacobian(&inp, &mut data, &mut jac, i));
    let mut d2 = Data::new(&inp.model);
    report("rnea", &mut |i| run_rnea(&inp, &mut d2, i));
    report("crba", &mut |i| run_crba(&inp, &mut d2, i));
    report("aba", &mut |i| run_aba(&inp, &mut d2, i));
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    // `cargo test --benches` runs this with --bench absent: skip the timing loop there.
    if std::env::args().any(|a| a == "--bench") {
        percentiles();
    }
}
