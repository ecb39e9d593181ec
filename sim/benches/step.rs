//! One 1 ms step of the full tray scene in contact (arm + disk + tray + supports).
//! A PD hold plus a varying push of the palm up into the tray keeps every contact pair active; the
//! controller runs between steps and is not timed. Prints p50 / p99 / max from a sample loop
//! besides criterion's statistics.

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use palmflow_model::{Data, FrameId, Model, ReferenceFrame, forward_kinematics, gravity};
use palmflow_sim::Sim;

const IN_CONTACT: &str = "
robot: { urdf: ../panda_with_disk.urdf, initial: { ee_position: [0.55, 0.0, 0.469] } }
tray: { urdf: ../tray.urdf, position: [0.7, 0.0, 0.485] }
supports: { urdf: ../supports.urdf }
floor: { height: 0.0 }
friction: { tray_ee: 0.5, tray_supports: 0.18 }
";

struct Driver {
    sim: Sim,
    model: Model,
    data: Data,
    ee: FrameId,
    j: nalgebra::Matrix6xX<f64>,
    q0: [f64; 7],
    k: u64,
}

impl Driver {
    fn new() -> Driver {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenes");
        let sim = Sim::from_scene_str(IN_CONTACT, &dir, "bench.yaml").unwrap();
        let model = sim.model().unwrap().clone();
        let data = Data::new(&model);
        let ee = model.frame("ee_disk").unwrap();
        let q0 = sim.q();
        let mut d = Driver { sim, model, data, ee, j: nalgebra::Matrix6xX::zeros(7), q0, k: 0 };
        for _ in 0..200 {
            let tau = d.command();
            d.sim.step(&tau);
        }
        assert!(d.sim.pair("tray/ee_disk").unwrap().active_points > 0);
        d
    }

    /// PD hold around q0 with gravity compensation and a 2..4 N push up at the palm (period 0.6 s).
    fn command(&mut self) -> [f64; 7] {
        let (q, v) = (self.sim.q(), self.sim.v());
        let g = gravity(&self.model, &mut self.data, &q).unwrap().clone_owned();
        let mut kin = forward_kinematics(&self.model, &mut self.data, &q, &v).unwrap();
        kin.frame_jacobian(self.ee, ReferenceFrame::LocalWorldAligned, &mut self.j);
        let f_up = 3.0 + (self.k as f64 * 0.01).sin();
        self.k += 1;
        std::array::from_fn(|i| g[i] + 100.0 * (self.q0[i] - q[i]) - 5.0 * v[i] + self.j[(2, i)] * f_up)
    }
}

fn bench(c: &mut Criterion) {
    let mut d = Driver::new();
    let mut samples = Vec::with_capacity(5000);
    let mut iters = Vec::with_capacity(5000);
    for _ in 0..5000 {
        let tau = d.command();
        let t0 = Instant::now();
        d.sim.step(&tau);
        samples.push(t0.elapsed().as_secs_f64() * 1e6);
        iters.push(d.sim.stats().solve.iterations);
    }
    samples.sort_by(|a, b| a.total_cmp(b));
    iters.sort();
    let pct = |p: f64| samples[((samples.len() - 1) as f64 * p) as usize];
    println!(
        "sim step (1 ms, tray scene in contact, {} constraints): p50 {:.1} us, p99 {:.1} us, max {:.1} us; PGS sweeps p50 {} p99 {}",
        d.sim.stats().solve.constraints,
        pct(0.5),
        pct(0.99),
        pct(1.0),
        iters[iters.len() / 2],
        iters[iters.len() * 99 / 100]
    );
    let mut d = Driver::new();
    c.bench_function("sim_step_tray_scene_in_contact", |b| {
        b.iter_custom(|n| {
            let mut total = Duration::ZERO;
            for _ in 0..n {
                let tau = d.command();
                let t0 = Instant::now();
                d.sim.step(&tau);
                total += t0.elapsed();
            }
            total
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
