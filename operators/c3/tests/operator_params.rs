//! The `c3` operator's parameters: the object model's scene file and tray inertia option, their
//! defaults, and that the default scene (resolved from the main graph's folder, the repository
//! root) is the paper's model.
#![cfg(feature = "operator")]

use palmflow_c3::operator::C3OpParams;
use palmflow_c3::{PlantModel, TrayInertia};

#[test]
fn object_scene_defaults_to_the_retrieval_scene_and_parses() {
    let d = C3OpParams::default();
    assert_eq!(d.object_scene, "models/scenes/tray_supports.yaml");
    assert_eq!(d.tray_inertia, TrayInertia::UniformCylinder);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let model = PlantModel::from_scene_file(&root.join(&d.object_scene), d.tray_inertia).unwrap();
    assert_eq!(model, PlantModel::default());
    let p: C3OpParams =
        serde_saphyr::from_str("{ object_scene: ../models/scenes/tray_wall.yaml, tray_inertia: urdf }").unwrap();
    assert_eq!((p.object_scene.as_str(), p.tray_inertia), ("../models/scenes/tray_wall.yaml", TrayInertia::Urdf));
    assert_eq!(p.file, "params/c3_tray.yaml");
    assert!(serde_saphyr::from_str::<C3OpParams>("{ tray_inertia: hollow }").is_err());
}
