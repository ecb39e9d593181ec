//! A simulator step allocates nothing after warm-up (counting global allocator).

use palmflow_alloc_count::{Counting, allocations};
use std::path::Path;

use palmflow_sim::Sim;

#[global_allocator]
static A: Counting = Counting;

/// The full tray scene with the palm touching the tray's overhang: arm, disk, tray, supports,
/// all in contact.
pub const IN_CONTACT: &str = "
robot: { urdf: ../panda_with_disk.urdf, initial: { ee_position: [0.55, 0.0, 0.469] } }
tray: { urdf: ../tray.urdf, position: [0.7, 0.0, 0.485] }
supports: { urdf: ../supports.urdf }
floor: { height: 0.0 }
friction: { tray_ee: 0.5, tray_supports: 0.18 }
perturbations: [{ t_start_s: 0.25, duration_s: 0.05, force: [0.5, 0.3, 0.0], point: [0.1, 0.0, 0.0] }]
";

#[test]
fn sim_step_allocates_nothing_after_warm_up() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenes");
    let mut sim = Sim::from_scene_str(IN_CONTACT, &dir, "alloc.yaml").unwrap();
    let model = sim.model().unwrap().clone();
    let mut data = palmflow_model::Data::new(&model);
    let q0 = sim.q();
    let mut tau = [0.0; 7];
    let ee = model.frame("ee_disk").unwrap();
    let mut j = nalgebra::Matrix6xX::zeros(7);
    let mut g = nalgebra::DVector::zeros(7);
    let mut run = |sim: &mut Sim, n: usize, k0: usize| {
        for k in k0..k0 + n {
            let (q, v) = (sim.q(), sim.v());
            g.copy_from(palmflow_model::gravity(&model, &mut data, &q).unwrap());
            let mut kin = palmflow_model::forward_kinematics(&model, &mut data, &q, &v).unwrap();
            kin.frame_jacobian(ee, palmflow_model::ReferenceFrame::LocalWorldAligned, &mut j);
            // PD around q0 and a slowly varying push up into the tray (EE force 1..5 N).
            let f_up = 3.0 + 2.0 * (k as f64 * 0.01).sin();
            for i in 0..7 {
                tau[i] = g[i] + 100.0 * (q0[i] - q[i]) - 5.0 * v[i] + j[(2, i)] * f_up;
            }
            sim.step(&tau);
        }
    };
    run(&mut sim, 200, 0);
    let before = allocations();
    run(&mut sim, 800, 200);
    let after = allocations();
    let palm = sim.pair("tray/ee_disk").unwrap().active_points;
    let sup: usize =
        sim.contact_pairs().iter().filter(|p| p.name.starts_with("tray/support")).map(|p| p.active_points).sum();
    assert!(palm > 0 && sup > 0, "not in contact: palm {palm}, supports {sup}");
    assert_eq!(after - before, 0, "sim step allocated {} times", after - before);
}

#[test]
fn scheduling_a_reserved_wrench_and_stepping_allocate_nothing() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/scenes");
    let mut sim = Sim::from_scene_str(IN_CONTACT, &dir, "alloc.yaml").unwrap();
    let tau =
        palmflow_model::gravity(sim.model().unwrap(), &mut palmflow_model::Data::new(sim.model().unwrap()), &sim.q())
            .map(|g| std::array::from_fn::<f64, 7, _>(|i| g[i]))
            .unwrap();
    let push = palmflow_sim::Push { after_target: 1, delay_s: 0.0, force_n: [0.0, 2.0, 0.0], duration_s: 0.02 };
    sim.reserve_wrenches(3);
    for _ in 0..100 {
        sim.step(&tau);
    }
    let before = allocations();
    for k in 0..300 {
        if k % 100 == 0 {
            let w = push.wrench(0, sim.time() + 0.01, sim.time(), sim.substep_dt());
            sim.schedule_wrench(w);
        }
        sim.step(&tau);
    }
    let after = allocations();
    assert_eq!(sim.wrenches().len(), 4, "the scene's perturbation and three pushes");
    assert_eq!(after - before, 0, "scheduling or stepping allocated {} times", after - before);
}

#[test]
fn the_camera_rig_allocates_nothing_per_tick_with_frames_on_their_way() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    use palmflow_sim::camera::{CameraParams, CameraRig};
    // 30 Hz with a 50 ms delivery delay: two frames on their way at times, each rendered,
    // queued, delivered and its buffer returned to the pool.
    let params = CameraParams { rate_hz: 30.0, latency_s: 0.05, ..Default::default() };
    for threaded in [false, true] {
        let mut rig = CameraRig::new(&params, threaded).unwrap();
        let ee = Isometry3::from_parts(Translation3::new(0.55, 0.0, 0.45), UnitQuaternion::identity());
        let mut delivered = 0;
        let mut run = |rig: &mut CameraRig, ticks: std::ops::Range<u64>| {
            for k in ticks {
                let tray = Isometry3::from_parts(
                    Translation3::new(0.7 - k as f64 * 1e-5, 0.0, 0.485),
                    UnitQuaternion::identity(),
                );
                if rig.tick(k * 1_000_000, &tray, &ee).unwrap().is_some() {
                    delivered += 1;
                }
                if threaded {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
            }
        };
        run(&mut rig, 0..200);
        let before = allocations();
        run(&mut rig, 200..800);
        let after = allocations();
        // frames 0..=22 are captured by 734 ms and due by 784 ms (threaded: rendered in time, or
        // nearly all of them)
        assert!(delivered == 23 || threaded && delivered >= 20, "threaded {threaded}: {delivered} frames delivered");
        assert_eq!(rig.dropped(), 0, "threaded {threaded}");
        assert_eq!(after - before, 0, "threaded {threaded}: the rig allocated {} times", after - before);
    }
}
