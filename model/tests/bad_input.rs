//! Bad input is a clear error naming the element, never a panic: URDF structure, inertials,
//! limits, joint types, frame lookups, vector lengths, armature, mismatched workspaces.

mod common;

use common::panda;
use nalgebra::{Matrix6xX, Vector3};
use palmflow_model::{
    Data, Model, ModelError, ReferenceFrame, aba, crba, forward_kinematics, gravity, nonlinear_effects, rnea,
};

const INERTIAL: &str = r#"<inertial><mass value="1"/>
  <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn link(name: &str) -> String {
    format!(r#"<link name="{name}">{INERTIAL}</link>"#)
}

fn revolute(name: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
           <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>"#
    )
}

fn robot(body: &str) -> String {
    format!(r#"<?xml version="1.0"?><robot name="t">{body}</robot>"#)
}

fn load_err(xml: &str) -> ModelError {
    match Model::from_urdf_str(xml) {
        Ok(m) => panic!("accepted bad URDF (nv = {}):\n{xml}", m.nv()),
        Err(e) => {
            println!("{e}");
            e
        }
    }
}

#[test]
fn a_good_two_link_urdf_loads() {
    let m = Model::from_urdf_str(&robot(&format!("{}{}{}", link("a"), link("b"), revolute("j", "a", "b")))).unwrap();
    assert_eq!(m.nv(), 1);
    assert_eq!(m.joint_names(), ["j"]);
}

#[test]
fn not_xml() {
    let e = load_err("this is not a URDF <<<");
    assert!(matches!(e, ModelError::Xml { .. }), "{e}");
    let e = load_err("");
    assert!(matches!(e, ModelError::Xml { .. }), "{e}");
    let e = load_err("<robot><link name=\"a\"></robot>");
    assert!(matches!(e, ModelError::Xml { .. }), "{e}");
    let e = load_err("<sdf><model/></sdf>");
    assert!(matches!(e, ModelError::NotRobot { ref found } if found == "sdf"), "{e}");
}

#[test]
fn joint_with_a_missing_parent_or_child_link() {
    let e = load_err(&robot(&format!("{}{}", link("b"), revolute("j1", "nope", "b"))));
    let msg = e.to_string();
    assert!(
        matches!(e, ModelError::UnknownLink { ref joint, role: "parent", ref link, .. } if joint == "j1" && link == "nope"),
        "{msg}"
    );
    assert!(msg.contains("\"b\""), "lists the known links: {msg}");
    let e = load_err(&robot(&format!("{}{}", link("a"), revolute("j2", "a", "ghost"))));
    assert!(matches!(e, ModelError::UnknownLink { role: "child", .. }), "{e}");
}

#[test]
fn cycles_and_closed_chains() {
    // a -> b -> a: no root at all.
    let e = load_err(&robot(&format!(
        "{}{}{}{}",
        link("a"),
        link("b"),
        revolute("ab", "a", "b"),
        revolute("ba", "b", "a")
    )));
    assert!(matches!(e, ModelError::Cycle { .. }), "{e}");
    // A root plus a detached cycle b -> c -> b.
    let e = load_err(&robot(&format!(
        "{}{}{}{}{}",
        link("r"),
        link("b"),
        link("c"),
        revolute("bc", "b", "c"),
        revolute("cb", "c", "b")
    )));
    assert!(matches!(e, ModelError::Cycle { ref links } if links == &["b", "c"]), "{e}");
    // A link with two parents (a closed chain).
    let e = load_err(&robot(&format!(
        "{}{}{}{}{}",
        link("a"),
        link("b"),
        link("c"),
        revolute("ab", "a", "b"),
        revolute("cb", "c", "b")
    )));
    assert!(matches!(e, ModelError::MultipleParents { ref link, .. } if link == "b"), "{e}");
}

#[test]
fn two_roots() {
    let e = load_err(&robot(&format!("{}{}", link("a"), link("b"))));
    assert!(matches!(e, ModelError::MultipleRoots { ref roots } if roots == &["a", "b"]), "{e}");
    let e = load_err(&robot(""));
    assert!(matches!(e, ModelError::NoLinks), "{e}");
}

#[test]
fn duplicate_names() {
    let e = load_err(&robot(&format!("{}{}", link("a"), link("a"))));
    assert!(matches!(e, ModelError::DuplicateName { element: "link", .. }), "{e}");
    let e = load_err(&robot(&format!(
        "{}{}{}{}{}",
        link("a"),
        link("b"),
        link("c"),
        revolute("j", "a", "b"),
        revolute("j", "b", "c")
    )));
    assert!(matches!(e, ModelError::DuplicateName { element: "joint", .. }), "{e}");
}

#[test]
fn missing_inertial_on_a_moving_link() {
    let e = load_err(&robot(&format!(r#"{}<link name="b"/>{}"#, link("a"), revolute("j", "a", "b"))));
    assert!(matches!(e, ModelError::MissingInertial { ref link, ref joint } if link == "b" && joint == "j"), "{e}");
    // <inertial> without <inertia>: named, whether or not the link moves.
    let e = load_err(&robot(&format!(
        r#"{}<link name="b"><inertial><mass value="1"/></inertial></link>{}"#,
        link("a"),
        revolute("j", "a", "b")
    )));
    assert!(matches!(e, ModelError::BadInertia { ref link, .. } if link == "b"), "{e}");
    assert!(e.to_string().contains("<inertia>"), "{e}");
    // A fixed child or the root may lack an inertial.
    let ok = robot(&format!(
        r#"<link name="a"/>{}<link name="tip"/>{}<joint name="w" type="fixed"><parent link="b"/><child link="tip"/></joint>"#,
        link("b"),
        revolute("j", "a", "b")
    ));
    assert_eq!(Model::from_urdf_str(&ok).unwrap().frames().len(), 3);
}

fn with_inertia(mass: &str, diag: [&str; 3], ixy: &str) -> String {
    robot(&format!(
        r#"{}<link name="b"><inertial><mass value="{mass}"/>
           <inertia ixx="{}" ixy="{ixy}" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link>{}"#,
        link("a"),
        diag[0],
        diag[1],
        diag[2],
        revolute("j", "a", "b")
    ))
}

#[test]
fn non_positive_definite_inertia_on_a_moving_link() {
    for (mass, diag, ixy) in [
        ("0", ["0.01", "0.01", "0.01"], "0"),    // zero mass
        ("-1", ["0.01", "0.01", "0.01"], "0"),   // negative mass
        ("1", ["0.01", "0.01", "0"], "0"),       // singular
        ("1", ["0.01", "-0.01", "0.01"], "0"),   // negative moment
        ("1", ["0.01", "0.01", "0.01"], "0.02"), // indefinite through the product term
        ("1", ["0.01", "0.01", "0.05"], "0"),    // violates the triangle inequality
        ("nan", ["0.01", "0.01", "0.01"], "0"),  // not finite
    ] {
        let e = load_err(&with_inertia(mass, diag, ixy));
        let msg = e.to_string();
        assert!(
            matches!(e, ModelError::BadInertia { ref link, .. } if link == "b")
                || matches!(e, ModelError::Invalid { ref name, .. } if name == "b"),
            "{mass} {diag:?} {ixy}: {msg}"
        );
    }
}

#[test]
fn unknown_and_unsupported_joint_types() {
    for t in ["banana", "floating", "planar", "spherical"] {
        let e = load_err(&robot(&format!(
            r#"{}{}<joint name="jt" type="{t}"><parent link="a"/><child link="b"/></joint>"#,
            link("a"),
            link("b")
        )));
        assert!(
            matches!(e, ModelError::UnsupportedJointType { ref joint, ref found } if joint == "jt" && found == t),
            "{e}"
        );
    }
    let e = load_err(&robot(&format!(
        r#"{}{}<joint name="jt"><parent link="a"/><child link="b"/></joint>"#,
        link("a"),
        link("b")
    )));
    assert!(matches!(e, ModelError::Invalid { element: "joint", .. }), "{e}");
}

#[test]
fn missing_limits() {
    let e = load_err(&robot(&format!(
        r#"{}{}<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>"#,
        link("a"),
        link("b")
    )));
    assert!(matches!(e, ModelError::MissingLimit { ref joint, attribute: "<limit>", .. } if joint == "j"), "{e}");
    let e = load_err(&robot(&format!(
        r#"{}{}<joint name="p" type="prismatic"><parent link="a"/><child link="b"/>
           <limit lower="0" upper="1" velocity="1"/></joint>"#,
        link("a"),
        link("b")
    )));
    assert!(matches!(e, ModelError::MissingLimit { attribute: "effort", .. }), "{e}");
    // Bad values.
    let e = load_err(&robot(&format!(
        r#"{}{}<joint name="j" type="revolute"><parent link="a"/><child link="b"/>
           <limit lower="1" upper="-1" effort="1" velocity="1"/></joint>"#,
        link("a"),
        link("b")
    )));
    assert!(matches!(e, ModelError::Invalid { element: "joint", .. }), "{e}");
    // Continuous joints need no limit: unbounded.
    let m = Model::from_urdf_str(&robot(&format!(
        r#"{}{}<joint name="c" type="continuous"><parent link="a"/><child link="b"/></joint>"#,
        link("a"),
        link("b")
    )))
    .unwrap();
    assert_eq!(m.limits().upper[0], f64::INFINITY);
    assert_eq!(m.limits().effort[0], f64::INFINITY);
}

#[test]
fn bad_axis_and_origin() {
    let e = load_err(&robot(&format!(
        r#"{}{}<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/>
           <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
        link("a"),
        link("b")
    )));
    assert!(matches!(e, ModelError::Invalid { ref name, .. } if name == "j"), "{e}");
    let e = load_err(&robot(&format!(
        r#"{}{}<joint name="j" type="fixed"><origin xyz="0 nan 0"/><parent link="a"/><child link="b"/></joint>"#,
        link("a"),
        link("b")
    )));
    assert!(matches!(e, ModelError::Invalid { ref name, .. } if name == "j"), "{e}");
}

#[test]
fn package_mesh_paths_do_not_panic() {
    // panda_arm.urdf is full of package:// meshes; they are kept as names only.
    let m = panda();
    assert!(
        m.collisions().iter().any(
            |c| matches!(&c.shape, palmflow_model::Shape::Mesh { filename } if filename.starts_with("package://"))
        )
    );
}

#[test]
fn unknown_frame_lists_known_frames() {
    let m = panda();
    let e = m.frame("panda_hand").unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("panda_hand") && msg.contains("panda_link8") && msg.contains("panda_link0"), "{msg}");
    let e = m.link_inertial("nope").unwrap_err();
    assert!(matches!(e, ModelError::UnknownFrame { .. }));
    let e = Model::from_urdf_file(std::path::Path::new("/nonexistent.urdf")).unwrap_err();
    assert!(matches!(e, ModelError::Io { .. }), "{e}");
}

fn is_dim(r: Result<(), ModelError>, what: &str, expected: usize, found: usize) {
    match r {
        Err(ModelError::Dimension { what: w, expected: e, found: f }) => {
            assert!(w.starts_with(what) && e == expected && f == found, "{w} {e} {f}")
        }
        other => panic!("expected a dimension error for {what}, got {other:?}"),
    }
}

#[test]
fn wrong_vector_lengths_are_errors() {
    let m = panda();
    let mut d = Data::new(&m);
    let (q, v, a) = ([0.0; 7], [0.0; 7], [0.0; 7]);
    let short = [0.0; 6];
    is_dim(rnea(&m, &mut d, &short, &v, &a).map(|_| ()), "q", 7, 6);
    is_dim(rnea(&m, &mut d, &q, &short, &a).map(|_| ()), "v", 7, 6);
    is_dim(rnea(&m, &mut d, &q, &v, &[0.0; 8]).map(|_| ()), "a", 7, 8);
    is_dim(nonlinear_effects(&m, &mut d, &q, &short).map(|_| ()), "v", 7, 6);
    is_dim(gravity(&m, &mut d, &short).map(|_| ()), "q", 7, 6);
    is_dim(crba(&m, &mut d, &[]).map(|_| ()), "q", 7, 0);
    is_dim(aba(&m, &mut d, &q, &v, &short).map(|_| ()), "tau", 7, 6);
    is_dim(forward_kinematics(&m, &mut d, &q, &short).map(|_| ()), "v", 7, 6);
    is_dim(panda().with_armature(&short).map(|_| ()), "armature", 7, 6);
    let e = panda().with_armature(&[0.1, 0.1, -0.1, 0.1, 0.1, 0.1, 0.1]).unwrap_err();
    assert!(matches!(e, ModelError::BadArmature { ref joint, .. } if joint == "panda_joint3"), "{e}");
    // A workspace of another model.
    let other = common::branched();
    let mut d_other = Data::new(&other);
    let e = rnea(&m, &mut d_other, &q, &v, &a).unwrap_err();
    assert!(matches!(e, ModelError::DataMismatch { .. }), "{e}");
    // A mis-sized Jacobian buffer is resized, not an error.
    let mut j = Matrix6xX::zeros(3);
    let f = m.frame("panda_link8").unwrap();
    forward_kinematics(&m, &mut d, &q, &v).unwrap().point_jacobian(f, &Vector3::zeros(), ReferenceFrame::World, &mut j);
    assert_eq!(j.ncols(), 7);
}
