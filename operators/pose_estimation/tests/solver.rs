//! The pose solvers against exact synthetic projections (oracle: the pinhole formula written
//! out here, applied to known poses).

use nalgebra::{Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use palmflow_pose_estimation::homography::{flipped_pose, homography_dlt, pose_from_homography};
use palmflow_pose_estimation::{
    Intrinsics, RefineStatus, TAG_CORNERS, TagObservation, TagOnTray, TrayPoseSolver, default_tags, refine_pose,
};

const K: Intrinsics = Intrinsics { fx: 560.0, fy: 565.0, cx: 319.5, cy: 239.5 };

/// Pinhole projection, written independently of the crate.
fn project(x_c_obj: &Isometry3<f64>, p: &Point3<f64>) -> Point2<f64> {
    let q = x_c_obj.rotation.to_rotation_matrix().matrix() * p.coords + x_c_obj.translation.vector;
    Point2::new(560.0 * q.x / q.z + 319.5, 565.0 * q.y / q.z + 239.5)
}

fn pose(t: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    ((a.translation.vector - b.translation.vector).norm(), a.rotation.angle_to(&b.rotation))
}

/// Tag corners of a 0.06 m tag in its own frame (z = 0 plane).
fn tag_corners(size: f64) -> [Point3<f64>; 4] {
    TAG_CORNERS.map(|[a, b]| Point3::new(0.5 * size * a, 0.5 * size * b, 0.0))
}

fn tag_poses() -> Vec<Isometry3<f64>> {
    vec![
        pose([0.0, 0.0, 0.8], [0.0, 0.0, 0.0]),
        pose([0.05, -0.03, 0.9], [0.4, -0.2, 0.3]),
        pose([-0.2, 0.1, 1.2], [-0.7, 0.3, 2.5]),
        pose([0.1, 0.15, 0.6], [0.2, 0.9, -1.2]),
        pose([0.0, -0.1, 1.5], [2.6, 0.1, 0.7]),
    ]
}

/// Homography of a single tag from 4 exact corners, decomposed, then refined: the pose to 1e-6.
#[test]
fn single_tag_pose_from_exact_projection_to_1e_6() {
    let obj = tag_corners(0.06);
    for truth in tag_poses() {
        let px = obj.map(|p| project(&truth, &p));
        let plane = obj.map(|p| Point2::new(p.x, p.y));
        let img_n = px.map(|u| K.normalise(&u));
        let h = homography_dlt(&plane, &img_n).expect("4 points in general position");
        let x0 = pose_from_homography(&h, 0.0).expect("non-degenerate");
        // With exact data the homography is exact, so the decomposition already is close.
        let (dp0, da0) = pose_error(&x0, &truth);
        assert!(dp0 < 1e-6 && da0 < 1e-6, "homography pose error {dp0} m {da0} rad");
        let r = refine_pose(&K, &obj, &px, &x0, 30);
        let (dp, da) = pose_error(&r.x_c_obj, &truth);
        assert!(dp < 1e-6 && da < 1e-6, "refined pose error {dp} m {da} rad for {truth}");
        assert!(r.rms_px < 1e-6);
    }
}

/// LM from a guess far off (5 cm, ~10 degrees) converges to the exact pose.
#[test]
fn refinement_converges_from_a_perturbed_guess() {
    let obj: Vec<Point3<f64>> =
        default_tags().iter().flat_map(|t| TAG_CORNERS.map(|[a, b]| t.point(a, b, -0.007))).collect();
    for truth in tag_poses() {
        let px: Vec<_> = obj.iter().map(|p| project(&truth, p)).collect();
        let guess = pose([0.03, -0.02, 0.04], [0.1, -0.08, 0.12]) * truth;
        let r = refine_pose(&K, &obj, &px, &guess, 50);
        let (dp, da) = pose_error(&r.x_c_obj, &truth);
        assert!(dp < 1e-9 && da < 1e-9, "error {dp} m {da} rad");
        assert_eq!(r.status, RefineStatus::Converged);
    }
}

/// The DLT recovers a known homography (up to scale) from many points.
#[test]
fn dlt_recovers_a_known_homography() {
    let h_true = Matrix3::new(1.2, 0.1, 30.0, -0.2, 0.9, 10.0, 1e-3, 2e-3, 1.0);
    let plane: Vec<Point2<f64>> =
        (0..20).map(|i| Point2::new((i % 5) as f64 * 13.0 - 20.0, (i / 5) as f64 * 9.0 - 10.0)).collect();
    let img: Vec<Point2<f64>> = plane
        .iter()
        .map(|p| {
            let q = h_true * Vector3::new(p.x, p.y, 1.0);
            Point2::new(q.x / q.z, q.y / q.z)
        })
        .collect();
    let h = homography_dlt(&plane, &img).unwrap();
    let scale = h[(2, 2)] / h_true[(2, 2)];
    assert!((h / scale - h_true).norm() < 1e-9 * h_true.norm());
    // Collinear points: no homography.
    let line: Vec<Point2<f64>> = (0..6).map(|i| Point2::new(i as f64, 2.0 * i as f64)).collect();
    assert!(homography_dlt(&line, &line).is_none());
}

/// The mirror twin of a slanted tag pose reprojects the tag almost identically (the planar
/// ambiguity), and flipping twice returns the pose.
#[test]
fn flipped_pose_is_the_planar_ambiguity() {
    let obj = tag_corners(0.06);
    let truth = pose([0.05, 0.02, 1.5], [0.35, 0.0, 0.2]);
    let twin = flipped_pose(&truth, &Point3::origin());
    let (_, da) = pose_error(&twin, &truth);
    assert!(da > 0.3, "the twin is a different orientation ({da} rad)");
    let max_dev = obj.iter().map(|p| (project(&twin, p) - project(&truth, p)).norm()).fold(0.0, f64::max);
    assert!(max_dev < 2.0, "twin reprojects within a few px at 1.5 m, found {max_dev}");
    let back = flipped_pose(&twin, &Point3::origin());
    let (dp, da) = pose_error(&back, &truth);
    assert!(dp < 1e-9 && da < 1e-9);
}

fn observations(layout: &[TagOnTray], x_c_tray: &Isometry3<f64>, ids: &[u32]) -> Vec<TagObservation> {
    layout
        .iter()
        .filter(|t| ids.contains(&t.id))
        .map(|t| TagObservation {
            id: t.id,
            corners_px: TAG_CORNERS.map(|[a, b]| project(x_c_tray, &t.point(a, b, -0.007))),
            hamming: 0,
            decision_margin: 100.0,
        })
        .collect()
}

/// Fusion over all visible tags from exact corners, any subset of tags: the pose to 1e-6,
/// without a prior; unknown ids are ignored.
#[test]
fn fused_tray_pose_from_exact_corners_to_1e_6() {
    let layout = default_tags();
    let mut solver = TrayPoseSolver::new(K, &layout, -0.007, 3.0, 30);
    let subsets: [&[u32]; 5] = [&[0, 1, 2, 3, 4, 5, 6, 7], &[0, 1, 2], &[3, 7], &[5], &[2, 6, 42]];
    for truth in [pose([0.05, 0.1, 0.95], [2.3, 0.1, 0.4]), pose([-0.1, 0.05, 1.1], [-2.4, 0.2, -1.0])] {
        for ids in subsets {
            let mut obs = observations(&layout, &truth, ids);
            obs.push(TagObservation { id: 42, ..obs[0] }); // not in the layout
            let f = solver.solve(&obs, None).expect("tags seen");
            let (dp, da) = pose_error(&f.x_c_tray, &truth);
            assert!(dp < 1e-6 && da < 1e-6, "ids {ids:?}: error {dp} m {da} rad");
            assert_eq!(f.n_tags as usize, ids.iter().filter(|&&i| i < 8).count());
        }
    }
}

/// A tag whose corners are wrong (e.g. a mis-decoded id) is dropped by the outlier test.
#[test]
fn an_outlier_tag_is_dropped() {
    let layout = default_tags();
    let mut solver = TrayPoseSolver::new(K, &layout, -0.007, 3.0, 30);
    let truth = pose([0.0, 0.05, 1.0], [2.4, 0.0, 0.3]);
    let mut obs = observations(&layout, &truth, &[0, 1, 2, 3, 4]);
    // Tag 2 reported 25 px away from where it is.
    for c in &mut obs[2].corners_px {
        c.x += 25.0;
    }
    let f = solver.solve(&obs, None).unwrap();
    assert_eq!(f.n_tags, 4);
    assert_eq!(f.n_tags_seen, 5);
    let (dp, da) = pose_error(&f.x_c_tray, &truth);
    assert!(dp < 1e-6 && da < 1e-6, "error {dp} m {da} rad");
}
