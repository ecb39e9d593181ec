//! One 1 ms step of the full tray scene in contact (arm + disk + tray + supports).
//! Prints p50 / p99 / max from a sample loop besides criterion's statistics.

use std::path::Path;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use palmflow_sim::Sim;

const IN_CONTACT: &str = "
robot: { urdf: ../panda_with_disk.urdf, initial: { ee_position: [0.55, 0.0, 0.469] } }
tray: { urdf: ../tray.urdf, position: [0.7, 0.0, 0.485] }
supports: { urdf: ../supports.urdf }
floor: { height: 0.0 }
friction: { tray_ee: 0.5, tray_supports: 0.18 }
";

fn setup() -> (Sim, Vec<[f64; 7]>) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenes");
    let mut sim = Sim::from_scene_str(IN_CONTACT, &dir, "bench.yaml").unwrap();
    let model = sim.model().unwrap().clone();
    let mut data = palmflow_model::Data::new(&model);
    let ee = model.frame("ee_disk").unwrap();
    let mut j = nalgebra::Matrix6xX::zeros(7);
    let q0 = sim.q();
    // Seeded command sequence: PD hold plus a 3 N push up into the tray, precomputed along a
    // warm-up run so the bench measures the simulator only.
    let mut cmds = Vec::new();
    for k in 0..2000 {
        let (q, v) = (sim.q(), sim.v());
        let g = palmflow_model::gravity(&model, &mut data, &q).unwrap().clone_owned();
        let mut kin = palmflow_model::forward_kinematics(&model, &mut data, &q, &v).unwrap();
        kin.frame_jacobian(ee, palmflow_model::ReferenceFrame::LocalWorldAligned, &mut j);
        let f_up = 3.0 + (k as f64 * 0.01).sin();
        let tau: [f64; 7] = std::array::from_fn(|i| g[i] + 100.0 * (q0[i] - q[i]) - 5.0 * v[i] + j[(2, i)] * f_up);
        cmds.push(tau);
        if k < 200 {
            sim.step(&tau);
        }
    }
    (sim, cmds)
}

fn bench(c: &mut Criterion) {
    let (mut sim, cmds) = setup();
    assert!(sim.pair("tray/ee_disk").unwrap().active_points > 0);
    // Sample loop for percentiles.
    let mut samples = Vec::with_capacity(cmds.len());
    for tau in &cmds {
        let t0 = Instant::now();
        sim.step(tau);
        samples.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    samples.sort_by(|a, b| a.total_cmp(b));
    let pct = |p: f64| samples[((samples.len() - 1) as f64 * p) as usize];
    println!(
        "sim step (1 ms, full tray scene in contact, {} constraints): p50 {:.1} us, p99 {:.1} us, max {:.1} us",
        sim.stats().solve.constraints,
        pct(0.5),
        pct(0.99),
        pct(1.0)
    );
    let (mut sim, cmds) = setup();
    let mut k = 0;
    c.bench_function("sim_step_tray_scene_in_contact", |b| {
        b.iter(|| {
            sim.step(&cmds[k % cmds.len()]);
            k += 1;
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
