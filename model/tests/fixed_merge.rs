//! Fixed-joint merging: the arm with the EE disk welded by a fixed joint has the same dynamics
//! as the arm whose link 7 inertia has the disk's inertia added by hand (parallel-axis theorem,
//! computed here independently of the crate), and the merged link stays a frame.

mod common;

use common::{Rng, models_dir, panda_with_disk};
use nalgebra::{Matrix3, Vector3};
use palmflow_model::{Data, Model, aba, crba, forward_kinematics, nonlinear_effects, rnea};

/// `I_about_new_point = I_com + m (|d|^2 E - d d^T)`, d = com - new point.
fn shift(i_com: &Matrix3<f64>, m: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    i_com + (Matrix3::identity() * d.dot(d) - d * d.transpose()) * m
}

/// `panda_arm.urdf` with link 7's inertial replaced by link 7 + disk, merged by hand.
fn hand_merged_urdf() -> String {
    let arm = std::fs::read_to_string(models_dir().join("panda_arm.urdf")).unwrap();
    let (m7, c7) = (0.735522, Vector3::new(1.0517e-02, -4.252e-03, 6.1597e-02));
    let i7 =
        Matrix3::new(0.012516, -0.000428, -0.001196, -0.000428, 0.010027, -0.000741, -0.001196, -0.000741, 0.004815);
    let (md, cd, r, h) = (0.37, Vector3::new(0.0, 0.0, 0.107), 0.0725, 0.01);
    let id = Matrix3::from_diagonal(&Vector3::new(
        md * (3.0 * r * r + h * h) / 12.0,
        md * (3.0 * r * r + h * h) / 12.0,
        md * r * r / 2.0,
    ));
    let m = m7 + md;
    let c = (c7 * m7 + cd * md) / m;
    let i = shift(&i7, m7, &(c7 - c)) + shift(&id, md, &(cd - c));
    let old = r#"<origin rpy="0 0 0" xyz="1.0517e-02 -4.252e-03 6.1597e-02"/>
            <mass value="0.735522"/>
            <inertia ixx="0.012516" ixy="-0.000428" ixz="-0.001196" iyy="0.010027" iyz="-0.000741" izz="0.004815"/>"#;
    let new = format!(
        r#"<origin rpy="0 0 0" xyz="{} {} {}"/>
            <mass value="{m}"/>
            <inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/>"#,
        c.x,
        c.y,
        c.z,
        i[(0, 0)],
        i[(0, 1)],
        i[(0, 2)],
        i[(1, 1)],
        i[(1, 2)],
        i[(2, 2)]
    );
    assert!(arm.contains(old), "panda_arm.urdf link 7 inertial not found verbatim");
    arm.replace(old, &new)
}

fn close(what: &str, a: &[f64], b: &[f64]) {
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{what}[{i}]: welded {x} vs hand-merged {y}");
    }
}

#[test]
fn welded_disk_equals_hand_merged_inertia() {
    let welded = panda_with_disk();
    let merged = Model::from_urdf_str(&hand_merged_urdf()).unwrap();
    let plain = common::panda();
    assert_eq!(welded.nv(), merged.nv());
    assert!((welded.total_mass() - merged.total_mass()).abs() < 1e-14);
    let (mut dw, mut dm, mut dp) = (Data::new(&welded), Data::new(&merged), Data::new(&plain));
    let mut rng = Rng::new(11);
    let disk = welded.frame("ee_disk").unwrap();
    let link7 = merged.frame("panda_link7").unwrap();
    for _ in 0..10 {
        let q = rng.configuration(&welded);
        let v = rng.vector(7, -2.0, 2.0);
        let a = rng.vector(7, -10.0, 10.0);
        let mw = crba(&welded, &mut dw, &q).unwrap().clone();
        let mm = crba(&merged, &mut dm, &q).unwrap().clone();
        close("M", mw.as_slice(), mm.as_slice());
        // The disk matters: the plain arm differs.
        let mp = crba(&plain, &mut dp, &q).unwrap();
        assert!((&mw - mp).amax() > 1e-3);
        close(
            "nle",
            nonlinear_effects(&welded, &mut dw, &q, &v).unwrap().as_slice(),
            nonlinear_effects(&merged, &mut dm, &q, &v).unwrap().as_slice(),
        );
        close(
            "rnea",
            rnea(&welded, &mut dw, &q, &v, &a).unwrap().as_slice(),
            rnea(&merged, &mut dm, &q, &v, &a).unwrap().as_slice(),
        );
        close(
            "aba",
            aba(&welded, &mut dw, &q, &v, &a).unwrap().as_slice(),
            aba(&merged, &mut dm, &q, &v, &a).unwrap().as_slice(),
        );
        // The merged link is still a frame: at link 7's point [0, 0, 0.107].
        let pw = forward_kinematics(&welded, &mut dw, &q, &v).unwrap().frame_position(disk);
        let pm =
            forward_kinematics(&merged, &mut dm, &q, &v).unwrap().point_position(link7, &Vector3::new(0.0, 0.0, 0.107));
        assert!((pw - pm).norm() < 1e-15);
    }
}
