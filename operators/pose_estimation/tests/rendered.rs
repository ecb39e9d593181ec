//! Pose estimation on images rendered by the simulator's camera at known tray poses.
//!
//! The renderer (`sim/src/camera`) is compiled into this test directly, so these tests do not
//! depend on the rest of the simulator. Oracle: the poses the images were rendered at.

#[path = "../../../sim/src/camera/mod.rs"]
#[allow(dead_code, unused_imports)]
mod camera;

use camera::{Camera, CameraParams, MonoImage, SceneParams};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use palmflow_pose_estimation::{
    CameraModel, MocapPose, MonoImageView, PoseEstimator, PoseEstimatorParams, PoseSource, PoseStatus, TAG_CORNERS,
    TagOnTray, TrayPoseEstimate,
};

fn estimator_params(cam: &CameraParams, scene: &SceneParams) -> PoseEstimatorParams {
    PoseEstimatorParams {
        camera: CameraModel {
            width_px: cam.width_px,
            height_px: cam.height_px,
            fx_px: cam.fx_px,
            fy_px: cam.fy_px,
            cx_px: cam.cx_px,
            cy_px: cam.cy_px,
            position_m: cam.position_m,
            look_at_m: cam.look_at_m,
        },
        tags: scene
            .tags
            .iter()
            .map(|t| TagOnTray { id: t.id, center_m: t.center_m, yaw_rad: t.yaw_rad, size_m: t.size_m })
            .collect(),
        z_plate_top_m: scene.z_plate_top(),
        ..Default::default()
    }
}

#[test]
fn the_renderer_and_the_estimator_share_one_camera_and_tag_layout() {
    // Both defaults come from models/camera.yaml; its plate top is the rendered tray's.
    assert_eq!(estimator_params(&CameraParams::default(), &SceneParams::default()), PoseEstimatorParams::default());
    assert_eq!(camera::rig_z_plate_top(), SceneParams::default().z_plate_top());
    assert_eq!(PoseEstimatorParams::default().tags.len(), 8);
}

fn tray_pose(p: [f64; 3], rpy_deg: [f64; 3]) -> Isometry3<f64> {
    let [r, pi, y] = rpy_deg.map(f64::to_radians);
    Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::from_euler_angles(r, pi, y))
}

fn view(img: &MonoImage) -> MonoImageView<'_> {
    MonoImageView { width: img.width, height: img.height, data: &img.data }
}

/// Position error (m), tilt error (angle between tray normals, rad), full rotation error (rad).
fn errors(e: &TrayPoseEstimate, truth: &Isometry3<f64>) -> (f64, f64, f64) {
    let dp = (Vector3::from(e.p) - truth.translation.vector).norm();
    let [w, x, y, z] = e.q_wxyz;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    let tilt = (q * Vector3::z()).angle(&(truth.rotation * Vector3::z()));
    (dp, tilt, q.angle_to(&truth.rotation))
}

/// The EE disk placed on the line of sight from the camera to a tray-frame point, a fraction
/// `s` of the way towards the camera, flat: it hides that point from the camera.
fn ee_occluding(cam: &Camera, x_w_tray: &Isometry3<f64>, p_tray: Point3<f64>, s: f64) -> Isometry3<f64> {
    let target = x_w_tray * p_tray;
    let c = cam.x_w_camera().translation.vector;
    Isometry3::from_parts(Translation3::from(target.coords + s * (c - target.coords)), UnitQuaternion::identity())
}

/// The EE disk where the paper has it: under the tray (hidden by it).
fn ee_below(x_w_tray: &Isometry3<f64>) -> Isometry3<f64> {
    *x_w_tray * Isometry3::translation(-0.1, 0.0, -0.016)
}

struct Case {
    name: &'static str,
    x_w_tray: Isometry3<f64>,
    /// Tags the EE hides: (tray-frame point to hide, fraction of the way to the camera).
    occlude: Option<(Point3<f64>, f64)>,
}

fn cases() -> Vec<Case> {
    let tags = camera::default_tag_layout();
    let between = |a: usize, b: usize| {
        Point3::new(
            0.5 * (tags[a].center_m[0] + tags[b].center_m[0]),
            0.5 * (tags[a].center_m[1] + tags[b].center_m[1]),
            -0.007,
        )
    };
    let on = |a: usize| Point3::new(tags[a].center_m[0], tags[a].center_m[1], -0.007);
    vec![
        Case { name: "Table I initial", x_w_tray: tray_pose([0.7, 0.0, 0.485], [0.0, 0.0, 0.0]), occlude: None },
        Case { name: "Table I first target", x_w_tray: tray_pose([0.45, 0.0, 0.485], [0.0, 0.0, 0.0]), occlude: None },
        Case {
            name: "lifted, tilted, yawed",
            x_w_tray: tray_pose([0.45, 0.0, 0.60], [5.0, -3.0, 20.0]),
            occlude: None,
        },
        Case {
            name: "sliding, tilted 10 deg",
            x_w_tray: tray_pose([0.55, 0.05, 0.52], [2.0, 10.0, -35.0]),
            occlude: None,
        },
        Case {
            name: "EE hides tag 0",
            x_w_tray: tray_pose([0.62, 0.0, 0.5], [0.0, 0.0, 0.0]),
            occlude: Some((on(0), 0.15)),
        },
        Case {
            name: "EE hides tags 1 and 2",
            x_w_tray: tray_pose([0.6, -0.03, 0.55], [-4.0, 6.0, 10.0]),
            occlude: Some((between(1, 2), 0.12)),
        },
        Case {
            name: "EE hides tags 6 and 7",
            x_w_tray: tray_pose([0.5, 0.02, 0.58], [3.0, 3.0, -60.0]),
            occlude: Some((between(6, 7), 0.1)),
        },
    ]
}

/// Position within 5 mm and tilt within 1 degree on rendered images with noise, some with the
/// EE hiding tags.
#[test]
fn pose_from_rendered_images_within_5mm_and_1deg() {
    let cam_params = CameraParams::default(); // noise 2 gray levels
    let scene = SceneParams::default();
    let mut cam = Camera::new(cam_params.clone(), scene.clone()).unwrap();
    let mut img = cam.new_image();
    for (k, case) in cases().iter().enumerate() {
        // A fresh estimator per case: no prior, no jump gating across unrelated poses.
        let mut est = PoseEstimator::new(estimator_params(&cam_params, &scene)).unwrap();
        let x_w_ee = match case.occlude {
            Some((p, s)) => ee_occluding(&cam, &case.x_w_tray, p, s),
            None => ee_below(&case.x_w_tray),
        };
        cam.render(&case.x_w_tray, &x_w_ee, k as u64, &mut img).unwrap();
        let e = est.estimate(&view(&img), 1_000 + k as u64).unwrap();
        let (dp, tilt, rot) = errors(&e, &case.x_w_tray);
        println!(
            "{:24} n_tags {} rms {:.3} px  |dp| {:.2} mm  tilt {:.3} deg  rot {:.3} deg",
            case.name,
            e.n_tags,
            e.reprojection_rms_px,
            dp * 1e3,
            tilt.to_degrees(),
            rot.to_degrees()
        );
        assert_eq!(e.status, PoseStatus::Ok, "{}", case.name);
        assert_eq!(e.stamp_ns, 1_000 + k as u64);
        assert_eq!(e.source, PoseSource::Camera);
        assert!(dp <= 5e-3, "{}: position error {dp} m", case.name);
        assert!(tilt <= 1f64.to_radians(), "{}: tilt error {} deg", case.name, tilt.to_degrees());
        assert!(rot <= 1f64.to_radians(), "{}: rotation error {} deg", case.name, rot.to_degrees());
        if case.occlude.is_some() {
            assert!(
                e.n_tags < 8 && e.n_tags >= 3,
                "{}: the EE should hide some but not all tags, n_tags {}",
                case.name,
                e.n_tags
            );
        } else {
            assert_eq!(e.n_tags, 8, "{}: all tags visible", case.name);
        }
    }
}

/// The tags the EE covers are exactly the ones not detected: detection sees what the
/// renderer shows, ids and all.
#[test]
fn detected_ids_are_the_unoccluded_tags() {
    let cam_params = CameraParams::default();
    let scene = SceneParams::default();
    let mut cam = Camera::new(cam_params.clone(), scene.clone()).unwrap();
    let mut img = cam.new_image();
    let tags = camera::default_tag_layout();
    let x_w_tray = tray_pose([0.62, 0.0, 0.5], [0.0, 0.0, 0.0]);
    let hidden = 3usize;
    let x_w_ee =
        ee_occluding(&cam, &x_w_tray, Point3::new(tags[hidden].center_m[0], tags[hidden].center_m[1], -0.007), 0.15);
    cam.render(&x_w_tray, &x_w_ee, 0, &mut img).unwrap();
    let mut est = PoseEstimator::new(estimator_params(&cam_params, &scene)).unwrap();
    est.estimate(&view(&img), 0).unwrap();
    let mut ids: Vec<u32> = est.observations().iter().map(|o| o.id).collect();
    ids.sort();
    assert_eq!(ids, vec![0, 1, 2, 4, 5, 6, 7]);
}

/// The detected corners sit on the true projections of the tag corners (sub-pixel), which also
/// checks the pixel-centre convention shared by renderer and detector wrapper.
#[test]
fn detected_corners_match_true_projections() {
    let cam_params = CameraParams { noise_std: 0.0, ..Default::default() };
    let scene = SceneParams::default();
    let mut cam = Camera::new(cam_params.clone(), scene.clone()).unwrap();
    let mut img = cam.new_image();
    let x_w_tray = tray_pose([0.6, 0.0, 0.5], [0.0, 0.0, 15.0]);
    cam.render(&x_w_tray, &ee_below(&x_w_tray), 0, &mut img).unwrap();
    let mut est = PoseEstimator::new(estimator_params(&cam_params, &scene)).unwrap();
    est.estimate(&view(&img), 0).unwrap();
    let (mut sum, mut sum2, mut n) = (Vector3::zeros(), 0.0, 0);
    assert_eq!(est.observations().len(), 8);
    for o in est.observations() {
        let tag = scene.tags.iter().find(|t| t.id == o.id).unwrap();
        for (k, [a, b]) in TAG_CORNERS.iter().enumerate() {
            let truth = cam.project(&(x_w_tray * tag.point(*a, *b, scene.z_plate_top()))).unwrap();
            let d = Vector3::new(o.corners_px[k].x - truth[0], o.corners_px[k].y - truth[1], 0.0);
            sum += d;
            sum2 += d.norm_squared();
            n += 1;
        }
    }
    let bias = sum / n as f64;
    let rms = (sum2 / n as f64).sqrt();
    println!("corner bias {:.3} {:.3} px, rms {rms:.3} px", bias.x, bias.y);
    assert!(bias.norm() < 0.1, "corner bias {bias}");
    assert!(rms < 0.35, "corner rms {rms}");
}

/// A frame without tags (the tray out of view) is `NoDetection`, holding the last pose; a
/// missing frame is `MissingFrame`; nothing is NaN.
#[test]
fn no_tags_and_missing_frames_are_flagged() {
    let cam_params = CameraParams::default();
    let scene = SceneParams::default();
    let mut cam = Camera::new(cam_params.clone(), scene.clone()).unwrap();
    let mut img = cam.new_image();
    let mut est = PoseEstimator::new(estimator_params(&cam_params, &scene)).unwrap();

    // Before any detection: an empty scene (the tray far away behind the camera).
    let away = tray_pose([5.0, 3.0, -2.0], [0.0, 0.0, 0.0]);
    cam.render(&away, &away, 0, &mut img).unwrap();
    let e = est.estimate(&view(&img), 10).unwrap();
    assert_eq!(e.status, PoseStatus::NoDetection);
    assert_eq!((e.n_tags, e.stamp_ns), (0, 10));
    assert!(e.p.iter().chain(&e.q_wxyz).all(|v| v.is_finite()));

    // A good frame, then a frame with no tags: the held pose is the last accepted one.
    let x = tray_pose([0.7, 0.0, 0.485], [0.0, 0.0, 0.0]);
    cam.render(&x, &ee_below(&x), 1, &mut img).unwrap();
    let good = est.estimate(&view(&img), 20).unwrap();
    assert_eq!(good.status, PoseStatus::Ok);
    // The tray is there, but a tray without tags shows nothing to detect.
    let mut bare = Camera::new(cam_params.clone(), SceneParams { tags: vec![], ..scene.clone() }).unwrap();
    bare.render(&x, &ee_below(&x), 2, &mut img).unwrap();
    let e = est.estimate(&view(&img), 30).unwrap();
    assert_eq!(e.status, PoseStatus::NoDetection);
    assert_eq!((e.p, e.q_wxyz, e.stamp_ns), (good.p, good.q_wxyz, 30));

    let e = est.missing_frame(40);
    assert_eq!(e.status, PoseStatus::MissingFrame);
    assert_eq!((e.p, e.q_wxyz, e.n_tags), (good.p, good.q_wxyz, 0));

    // A black frame (lens cap) and a uniform white one: no detection, no NaN.
    for v in [0u8, 255] {
        img.data.fill(v);
        let e = est.estimate(&view(&img), 50).unwrap();
        assert_eq!(e.status, PoseStatus::NoDetection);
    }
    // A wrongly sized image is an error, not a panic.
    let short = MonoImageView { width: 640, height: 480, data: &img.data[..1000] };
    assert!(est.estimate(&short, 60).is_err());
}

/// A jump beyond `max_jump_m` is flagged until enough consistent frames confirm it.
#[test]
fn pose_jumps_are_flagged_then_confirmed() {
    let cam_params = CameraParams::default();
    let scene = SceneParams::default();
    let mut cam = Camera::new(cam_params.clone(), scene.clone()).unwrap();
    let mut img = cam.new_image();
    let params =
        PoseEstimatorParams { max_jump_m: 0.05, jump_confirm_frames: 3, ..estimator_params(&cam_params, &scene) };
    let mut est = PoseEstimator::new(params).unwrap();
    let a = tray_pose([0.7, 0.0, 0.485], [0.0, 0.0, 0.0]);
    let b = tray_pose([0.55, 0.0, 0.485], [0.0, 0.0, 0.0]); // 15 cm away
    let mut statuses = Vec::new();
    for (k, x) in [a, a, b, b, b, b].iter().enumerate() {
        cam.render(x, &ee_below(x), k as u64, &mut img).unwrap();
        let e = est.estimate(&view(&img), k as u64).unwrap();
        statuses.push(e.status);
        let (dp, _, _) = errors(&e, x);
        assert!(dp < 5e-3, "the reported pose is the measurement even when flagged");
    }
    use PoseStatus::*;
    assert_eq!(statuses, vec![Ok, Ok, PoseJump, PoseJump, Ok, Ok]);
    assert!((est.last_accepted().unwrap().translation.vector - b.translation.vector).norm() < 5e-3);
}

/// Mocap poses go through the same gate and output type.
#[test]
fn mocap_path() {
    let mut est = PoseEstimator::new(PoseEstimatorParams { max_jump_m: 0.05, ..Default::default() }).unwrap();
    let q = UnitQuaternion::from_euler_angles(0.02, -0.01, 0.3);
    let m = MocapPose { stamp_ns: 5, p: [0.7, 0.0, 0.485], q_wxyz: [q.w, q.i, q.j, q.k] };
    let e = est.accept_mocap(&m).unwrap();
    assert_eq!((e.status, e.source, e.stamp_ns, e.n_tags), (PoseStatus::Ok, PoseSource::Mocap, 5, 0));
    assert_eq!(e.p, m.p);
    assert!(e.q_wxyz.iter().zip(&m.q_wxyz).all(|(a, b)| (a - b).abs() < 1e-12));
    // The same rotation with the opposite quaternion sign keeps the output sign continuous.
    let flipped = MocapPose { stamp_ns: 6, q_wxyz: m.q_wxyz.map(|v| -v), ..m };
    assert_eq!(est.accept_mocap(&flipped).unwrap().q_wxyz, e.q_wxyz);
    let jump = MocapPose { stamp_ns: 7, p: [0.6, 0.0, 0.485], ..m };
    assert_eq!(est.accept_mocap(&jump).unwrap().status, PoseStatus::PoseJump);
    assert!(est.accept_mocap(&MocapPose { p: [f64::NAN, 0.0, 0.0], ..m }).is_err());
    assert!(est.accept_mocap(&MocapPose { q_wxyz: [2.0, 0.0, 0.0, 0.0], ..m }).is_err());
}

/// The renderer's tag36h11 table and bit layout are the detector library's (both copied from
/// the official AprilTag sources), and the default layouts of renderer and estimator agree.
#[test]
fn tag_tables_and_layouts_agree() {
    let fam = kornia_apriltag::family::TagFamily::tag36_h11().unwrap();
    for (i, code) in camera::tag36h11::CODES.iter().enumerate() {
        assert_eq!(*code as usize, fam.code_data[i], "code {i}");
    }
    assert_eq!(fam.bit_x.iter().map(|&v| v as u8).collect::<Vec<_>>(), camera::tag36h11::BIT_X);
    assert_eq!(fam.bit_y.iter().map(|&v| v as u8).collect::<Vec<_>>(), camera::tag36h11::BIT_Y);
    assert_eq!((fam.width_at_border, fam.total_width), (8, 10));
    let est = PoseEstimatorParams::default();
    let scene = SceneParams::default();
    assert_eq!(est.z_plate_top_m, scene.z_plate_top());
    assert_eq!(est.tags.len(), scene.tags.len());
    for (a, b) in est.tags.iter().zip(&scene.tags) {
        assert_eq!((a.id, a.center_m, a.yaw_rad, a.size_m), (b.id, b.center_m, b.yaw_rad, b.size_m));
        for [u, v] in TAG_CORNERS {
            assert!((a.point(u, v, -0.007) - b.point(u, v, -0.007)).norm() < 1e-15);
        }
    }
    let c = CameraParams::default();
    let m = CameraModel::default();
    assert_eq!(
        (c.width_px, c.height_px, c.fx_px, c.fy_px, c.cx_px, c.cy_px),
        (m.width_px, m.height_px, m.fx_px, m.fy_px, m.cx_px, m.cy_px)
    );
    assert_eq!((c.position_m, c.look_at_m), (m.position_m, m.look_at_m));
    let (xa, xb) = (c.x_w_camera(), m.x_w_camera());
    assert!((xa.to_homogeneous() - xb.to_homogeneous()).norm() < 1e-15);
}

/// With one or two tags left (the others covered by something, here simply not printed), the
/// same fit over their corners still gives the pose; fewer corners, larger error.
#[test]
fn few_visible_tags() {
    let cam_params = CameraParams::default();
    let full = SceneParams::default();
    for ids in [vec![0u32], vec![2], vec![1, 5], vec![3, 4]] {
        let scene =
            SceneParams { tags: full.tags.iter().filter(|t| ids.contains(&t.id)).cloned().collect(), ..full.clone() };
        let mut cam = Camera::new(cam_params.clone(), scene).unwrap();
        let mut img = cam.new_image();
        let mut worst = (0.0f64, 0.0f64);
        for (k, x) in [tray_pose([0.7, 0.0, 0.485], [0.0, 0.0, 0.0]), tray_pose([0.5, 0.03, 0.56], [4.0, -6.0, 25.0])]
            .iter()
            .enumerate()
        {
            let mut est = PoseEstimator::new(estimator_params(&cam_params, &full)).unwrap();
            cam.render(x, &ee_below(x), k as u64, &mut img).unwrap();
            let e = est.estimate(&view(&img), 0).unwrap();
            assert_eq!(e.n_tags as usize, ids.len());
            let (dp, tilt, _) = errors(&e, x);
            worst = (worst.0.max(dp), worst.1.max(tilt));
        }
        println!("tags {ids:?}: worst |dp| {:.2} mm, tilt {:.3} deg", worst.0 * 1e3, worst.1.to_degrees());
        // One 6 cm tag at ~1 m constrains depth and tilt less than eight spread over the tray.
        let (max_dp, max_tilt_deg): (f64, f64) = if ids.len() == 1 { (10e-3, 2.0) } else { (5e-3, 1.0) };
        assert!(worst.0 <= max_dp && worst.1 <= max_tilt_deg.to_radians(), "tags {ids:?}: {worst:?}");
    }
}

/// Heavier pixel noise and dimmer light: still all tags, still within 5 mm and 1 degree.
#[test]
fn robust_to_noise_and_dim_light() {
    let cam_params = CameraParams { noise_std: 6.0, seed: 99, ..Default::default() };
    let scene = SceneParams { ambient: 0.2, diffuse: 0.4, ..Default::default() };
    let mut cam = Camera::new(cam_params.clone(), scene.clone()).unwrap();
    let mut img = cam.new_image();
    for (k, x) in [tray_pose([0.7, 0.0, 0.485], [0.0, 0.0, 0.0]), tray_pose([0.45, 0.02, 0.6], [-3.0, 4.0, 70.0])]
        .iter()
        .enumerate()
    {
        let mut est = PoseEstimator::new(estimator_params(&cam_params, &scene)).unwrap();
        cam.render(x, &ee_below(x), k as u64, &mut img).unwrap();
        let e = est.estimate(&view(&img), 0).unwrap();
        let (dp, tilt, _) = errors(&e, x);
        println!(
            "noisy: n_tags {} rms {:.3} px |dp| {:.2} mm tilt {:.3} deg",
            e.n_tags,
            e.reprojection_rms_px,
            dp * 1e3,
            tilt.to_degrees()
        );
        assert_eq!((e.status, e.n_tags), (PoseStatus::Ok, 8));
        assert!(dp <= 5e-3 && tilt <= 1f64.to_radians());
    }
}
