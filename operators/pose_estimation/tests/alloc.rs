//! The per-frame paths allocate nothing after warm-up: the renderer, the fusion solver, the
//! LM refinement, the mocap and missing-frame paths. (Tag detection itself is the
//! `kornia-apriltag` library, which returns a fresh `Vec` per image; not asserted here.)

#[path = "../../../sim/src/camera/mod.rs"]
#[allow(dead_code, unused_imports)]
mod camera;

use palmflow_alloc_count::{Counting, count};

use nalgebra::{Isometry3, UnitQuaternion};
use palmflow_pose_estimation::{
    MocapPose, MonoImageView, PoseEstimator, PoseEstimatorParams, TrayPoseSolver, refine_pose,
};

#[global_allocator]
static A: Counting = Counting;

#[test]
fn per_frame_paths_do_not_allocate() {
    let mut cam = camera::Camera::new(camera::CameraParams::default(), camera::SceneParams::default()).unwrap();
    let mut img = cam.new_image();
    let x_w_tray = Isometry3::from_parts(
        nalgebra::Translation3::new(0.6, 0.02, 0.5),
        UnitQuaternion::from_euler_angles(0.03, -0.05, 0.4),
    );
    let x_w_ee = Isometry3::translation(0.55, 0.0, 0.47);
    cam.render(&x_w_tray, &x_w_ee, 0, &mut img).unwrap();
    let (r, n) = count(|| cam.render(&x_w_tray, &x_w_ee, 1, &mut img));
    r.unwrap();
    assert_eq!(n, 0, "render allocated {n} times");

    // Observations from the real detector on the rendered image.
    let params = PoseEstimatorParams::default();
    let mut est = PoseEstimator::new(params.clone()).unwrap();
    let e = est.estimate(&MonoImageView { width: img.width, height: img.height, data: &img.data }, 0).unwrap();
    assert_eq!(e.n_tags, 8);
    let obs = est.observations().to_vec();

    let mut solver = TrayPoseSolver::new(params.camera.intrinsics(), &params.tags, params.z_plate_top_m, 3.0, 30);
    let prior = params.camera.x_w_camera().inverse() * x_w_tray;
    solver.solve(&obs, Some(&prior)).unwrap();
    let (r, n) = count(|| solver.solve(&obs, Some(&prior)));
    assert_eq!(r.unwrap().n_tags, 8);
    assert_eq!(n, 0, "solve allocated {n} times");
    // Few tags (the single-tag path with its mirror twin).
    let (r, n) = count(|| solver.solve(&obs[..1], None));
    r.unwrap();
    assert_eq!(n, 0, "single-tag solve allocated {n} times");

    let k = params.camera.intrinsics();
    let pts: Vec<_> = params.tags[0..2]
        .iter()
        .flat_map(|t| palmflow_pose_estimation::TAG_CORNERS.map(|[a, b]| t.point(a, b, -0.007)))
        .collect();
    let px: Vec<_> = pts.iter().map(|p| k.project(&(prior * p))).collect();
    let (_, n) = count(|| refine_pose(&k, &pts, &px, &(Isometry3::translation(0.01, 0.0, 0.0) * prior), 30));
    assert_eq!(n, 0, "refine_pose allocated {n} times");

    let m = MocapPose { stamp_ns: 1, p: [0.6, 0.02, 0.5], q_wxyz: [1.0, 0.0, 0.0, 0.0] };
    let (_, n) = count(|| {
        est.accept_mocap(&m).unwrap();
        est.missing_frame(2)
    });
    assert_eq!(n, 0, "mocap / missing-frame paths allocated {n} times");
}
