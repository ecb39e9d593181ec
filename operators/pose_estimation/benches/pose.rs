//! Per-frame costs: rendering a 640x480 frame, detection + pose, and the fusion solve alone.
//! Besides criterion's statistics, prints p50 / p99 / max over a fixed sample loop.
//!
//! `cargo bench -p palmflow-pose-estimation --bench pose -- --warm-up-time 1 --measurement-time 3`

#[path = "../../../sim/src/camera/mod.rs"]
#[allow(dead_code, unused_imports)]
mod camera;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use palmflow_pose_estimation::{MonoImageView, PoseEstimator, PoseEstimatorParams, TrayPoseSolver};

/// Seeded tray poses around the working area (a tiny LCG, so the inputs are reproducible).
fn poses(n: usize) -> Vec<Isometry3<f64>> {
    let mut s = 12345u64;
    let mut next = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    (0..n)
        .map(|_| {
            Isometry3::from_parts(
                Translation3::new(0.575 + 0.25 * next(), 0.1 * next(), 0.54 + 0.1 * next()),
                UnitQuaternion::from_euler_angles(0.1 * next(), 0.1 * next(), 1.0 * next()),
            )
        })
        .collect()
}

fn ee_under(x: &Isometry3<f64>) -> Isometry3<f64> {
    *x * Isometry3::translation(-0.1, 0.0, -0.016)
}

/// CPU time of the whole process (all threads, incl. the detector's rayon pool), from
/// /proc/self/stat (clock ticks of 10 ms; used over long loops only).
fn process_cpu() -> Duration {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    // After the command: state (field 3) ... utime (14), stime (15).
    let f: Vec<&str> = after.split_whitespace().collect();
    let field = |i: usize| f.get(i - 3).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
    let ticks = field(14) + field(15);
    Duration::from_millis(ticks * 10)
}

fn report(name: &str, mut samples: Vec<Duration>) {
    samples.sort();
    let q = |p: f64| samples[((samples.len() - 1) as f64 * p).round() as usize];
    println!(
        "{name}: n {} p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms",
        samples.len(),
        q(0.5).as_secs_f64() * 1e3,
        q(0.99).as_secs_f64() * 1e3,
        samples.last().unwrap().as_secs_f64() * 1e3
    );
}

fn bench(c: &mut Criterion) {
    let mut cam = camera::Camera::new(camera::CameraParams::default(), camera::SceneParams::default()).unwrap();
    let mut img = cam.new_image();
    let params = PoseEstimatorParams::default();
    let mut est = PoseEstimator::new(params.clone()).unwrap();
    let xs = poses(64);

    // Quantiles over a fixed loop.
    let mut render_t = Vec::new();
    let mut estimate_t = Vec::new();
    let mut solve_t = Vec::new();
    let mut solver = TrayPoseSolver::new(params.camera.intrinsics(), &params.tags, params.z_plate_top_m, 3.0, 30);
    let (mut render_cpu, mut estimate_cpu) = (Duration::ZERO, Duration::ZERO);
    let n = 200;
    for (k, x) in xs.iter().cycle().take(n).enumerate() {
        let (t, c) = (Instant::now(), process_cpu());
        cam.render(x, &ee_under(x), k as u64, &mut img).unwrap();
        render_t.push(t.elapsed());
        render_cpu += process_cpu() - c;
        let view = MonoImageView { width: img.width, height: img.height, data: &img.data };
        let (t, c) = (Instant::now(), process_cpu());
        black_box(est.estimate(&view, k as u64).unwrap());
        estimate_t.push(t.elapsed());
        estimate_cpu += process_cpu() - c;
        let obs = est.observations().to_vec();
        let t = Instant::now();
        let _ = black_box(solver.solve(&obs, None));
        solve_t.push(t.elapsed());
    }
    println!(
        "mean CPU time per frame (all threads): render {:.2} ms, detect + pose {:.2} ms",
        render_cpu.as_secs_f64() * 1e3 / n as f64,
        estimate_cpu.as_secs_f64() * 1e3 / n as f64
    );
    report("render 640x480", render_t);
    report("detect + pose (estimate)", estimate_t);
    report("fusion solve only", solve_t);

    let x = xs[0];
    c.bench_function("render_640x480", |b| {
        let mut k = 0;
        b.iter(|| {
            k += 1;
            cam.render(black_box(&x), &ee_under(&x), k, &mut img).unwrap();
        })
    });
    cam.render(&x, &ee_under(&x), 0, &mut img).unwrap();
    c.bench_function("detect_and_pose", |b| {
        let view = MonoImageView { width: img.width, height: img.height, data: &img.data };
        b.iter(|| black_box(est.estimate(black_box(&view), 0).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
