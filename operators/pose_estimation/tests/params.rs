//! Parameter validation names the field, and the serde form rejects unknown fields.

use palmflow_pose_estimation::{PoseError, PoseEstimator, PoseEstimatorParams, TagOnTray};

fn field_of(params: PoseEstimatorParams) -> &'static str {
    match PoseEstimator::new(params) {
        Err(PoseError::Param(e)) => e.field,
        other => panic!("expected a parameter error, got {other:?}"),
    }
}

#[test]
fn invalid_parameters_name_their_field() {
    let d = PoseEstimatorParams::default;
    let mut p = d();
    p.camera.fx_px = f64::NAN;
    assert_eq!(field_of(p), "camera.fx_px");
    let mut p = d();
    p.camera.look_at_m = [p.camera.position_m[0], p.camera.position_m[1], 0.0];
    assert_eq!(field_of(p), "camera.look_at_m");
    assert_eq!(field_of(PoseEstimatorParams { tags: vec![], ..d() }), "tags");
    let mut p = d();
    p.tags.push(TagOnTray { id: 3, center_m: [0.0, 0.0], yaw_rad: 0.0, size_m: 0.05 });
    assert_eq!(field_of(p), "tags.id");
    let mut p = d();
    p.tags[0].id = 587;
    assert_eq!(field_of(p), "tags.id");
    assert_eq!(field_of(PoseEstimatorParams { max_jump_m: -1.0, ..d() }), "max_jump_m");
    assert_eq!(field_of(PoseEstimatorParams { decimation: 0, ..d() }), "decimation");
    assert_eq!(field_of(PoseEstimatorParams { z_plate_top_m: f64::INFINITY, ..d() }), "z_plate_top_m");
    let msg = PoseEstimator::new(PoseEstimatorParams { max_jump_m: -1.0, ..d() }).unwrap_err().to_string();
    assert!(msg.contains("max_jump_m") && msg.contains("> 0") && msg.contains("-1.0"), "{msg}");
    assert!(PoseEstimator::new(d()).is_ok());
}

#[test]
fn serde_form_round_trips_and_rejects_unknown_fields() {
    let p = PoseEstimatorParams::default();
    let json = serde_json::to_string(&p).unwrap();
    let mut back: PoseEstimatorParams = serde_json::from_str(&json).unwrap();
    // serde_json's default float parsing may differ in the last bit.
    for (a, b) in back.tags.iter().zip(&p.tags) {
        assert!((a.center_m[0] - b.center_m[0]).abs() < 1e-15 && (a.center_m[1] - b.center_m[1]).abs() < 1e-15);
        assert!((a.yaw_rad - b.yaw_rad).abs() < 1e-15 && a.id == b.id && a.size_m == b.size_m);
    }
    back.tags = p.tags.clone();
    assert_eq!(back, p);
    // Partial input takes defaults for the rest.
    let partial: PoseEstimatorParams =
        serde_json::from_str(r#"{ "max_jump_m": 0.2, "camera": { "fx_px": 700.0 } }"#).unwrap();
    assert_eq!((partial.max_jump_m, partial.camera.fx_px, partial.camera.fy_px), (0.2, 700.0, 600.0));
    assert!(serde_json::from_str::<PoseEstimatorParams>(r#"{ "max_jump": 0.2 }"#).is_err());
    assert!(serde_json::from_str::<PoseEstimatorParams>(r#"{ "camera": { "focal": 1.0 } }"#).is_err());
}
