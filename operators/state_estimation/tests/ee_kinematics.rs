//! EE state from joint state: velocity against finite differences of the FK position.

use palmflow_model::Model;
use palmflow_state_estimation::EeKinematics;
use std::path::Path;

#[test]
fn ee_velocity_is_the_derivative_of_ee_position() {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/panda_with_disk.urdf");
    let mut ee = EeKinematics::new(Model::from_urdf_file(&urdf).unwrap(), "ee_disk").unwrap();
    let q = [-1.3, 1.6, 1.6, -2.1, 1.57, 1.62, -0.81];
    let v = [0.3, -0.2, 0.1, 0.4, -0.5, 0.2, 0.7];
    let h = 1e-6;
    let qp: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q + h * v).collect();
    let qm: Vec<f64> = q.iter().zip(&v).map(|(q, v)| q - h * v).collect();
    let s = ee.compute(&q, &v).unwrap();
    let (pp, pm) = (ee.compute(&qp, &v).unwrap().p, ee.compute(&qm, &v).unwrap().p);
    for a in 0..3 {
        let fd = (pp[a] - pm[a]) / (2.0 * h);
        assert!((fd - s.v[a]).abs() < 1e-7, "axis {a}: fd {fd} vs {}", s.v[a]);
    }
    // The disk frame sits 0.107 m past link7 on its z axis.
    assert!(ee.compute(&q[..6], &v).is_err(), "a 6-joint state is an error, not a panic");
    let err = EeKinematics::new(Model::from_urdf_file(&urdf).unwrap(), "no_such_frame").unwrap_err();
    assert!(err.to_string().contains("ee_disk"), "the error lists existing frames: {err}");
}
