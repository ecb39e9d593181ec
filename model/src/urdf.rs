//! URDF parsing: text -> [`Model`]. Kept apart from the dynamics core.
//!
//! Values come from urdf-rs 0.10. urdf-rs silently defaults what a URDF leaves out (a missing
//! `<inertial>` becomes zero mass, a missing `<limit>` zero limits, an unknown joint type an
//! anonymous serde error), so the XML element tree is first scanned here to detect those and
//! to name the offending element. `urdf_rs::utils::expand_package_path` is never called (it
//! panics on `package://` paths and no meshes are needed).
//!
//! The tree is built depth first from the single root link, children in URDF order. A fixed
//! joint merges its child link into the parent's body: the child's inertia is added to the
//! body (parallel-axis theorem) and the link stays available as a frame. Each revolute,
//! continuous or prismatic joint starts a new body whose frame is its child link's frame.

use std::collections::HashMap;

use nalgebra::{Matrix3, Matrix6, Vector3};

use crate::error::ModelError;
use crate::model::{CollisionGeometry, Frame, FrameId, JointLimits, JointMotion, JointType, Model, Shape};
use crate::spatial::{Inertia, Transform, rotation_from_rpy};

/// Standard gravity in the root link frame \[m/s^2\].
const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// What the raw XML says about a link that urdf-rs would hide.
#[derive(Default)]
struct RawLink {
    /// `<inertial>` with both `<mass>` and `<inertia>` children.
    has_inertial: bool,
}

/// What the raw XML says about a joint that urdf-rs would hide.
struct RawJoint {
    joint_type: RawJointType,
    /// Presence of the `<limit>` attributes lower, upper, effort, velocity.
    limit_attrs: [bool; 4],
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum RawJointType {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

const LIMIT_ATTRS: [&str; 4] = ["lower", "upper", "effort", "velocity"];

fn elements(e: &xml::Element) -> impl Iterator<Item = &xml::Element> {
    e.children.iter().filter_map(|c| match c {
        xml::Xml::ElementNode(child) => Some(child),
        _ => None,
    })
}

fn child<'a>(e: &'a xml::Element, name: &str) -> Option<&'a xml::Element> {
    elements(e).find(|c| c.name == name)
}

fn attr<'a>(e: &'a xml::Element, name: &str) -> Option<&'a str> {
    e.attributes.iter().find(|((k, _), _)| k == name).map(|(_, v)| v.as_str())
}

/// Scans the XML element tree for everything urdf-rs would silently default.
type RawTree = (HashMap<String, RawLink>, HashMap<String, RawJoint>);

fn scan(xml_text: &str) -> Result<RawTree, ModelError> {
    let root: xml::Element =
        xml_text.parse().map_err(|e: xml::BuilderError| ModelError::Xml { message: e.to_string() })?;
    if root.name != "robot" {
        return Err(ModelError::NotRobot { found: root.name });
    }
    let mut links = HashMap::new();
    let mut joints = HashMap::new();
    for e in elements(&root) {
        match e.name.as_str() {
            "link" => {
                let name = attr(e, "name").ok_or_else(|| ModelError::Invalid {
                    element: "link",
                    name: String::new(),
                    problem: "has no name attribute".into(),
                })?;
                let inertial = child(e, "inertial");
                if let Some(i) = inertial {
                    for part in ["mass", "inertia"] {
                        if child(i, part).is_none() {
                            return Err(ModelError::BadInertia {
                                link: name.to_string(),
                                problem: format!(
                                    "has no <{part}>; expected both <mass value=...> and <inertia ixx=... izz=...>"
                                ),
                            });
                        }
                    }
                }
                let has_inertial = inertial.is_some();
                if links.insert(name.to_string(), RawLink { has_inertial }).is_some() {
                    return Err(ModelError::DuplicateName { element: "link", name: name.to_string() });
                }
            }
            "joint" => {
                let name = attr(e, "name").ok_or_else(|| ModelError::Invalid {
                    element: "joint",
                    name: String::new(),
                    problem: "has no name attribute".into(),
                })?;
                let type_str = attr(e, "type").ok_or_else(|| ModelError::Invalid {
                    element: "joint",
                    name: name.to_string(),
                    problem: "has no type attribute; expected one of revolute, continuous, \
                              prismatic, fixed"
                        .into(),
                })?;
                let joint_type = match type_str.trim() {
                    "revolute" => RawJointType::Revolute,
                    "continuous" => RawJointType::Continuous,
                    "prismatic" => RawJointType::Prismatic,
                    "fixed" => RawJointType::Fixed,
                    other => {
                        return Err(ModelError::UnsupportedJointType {
                            joint: name.to_string(),
                            found: other.to_string(),
                        });
                    }
                };
                for role in ["parent", "child"] {
                    if child(e, role).and_then(|p| attr(p, "link")).is_none() {
                        return Err(ModelError::Invalid {
                            element: "joint",
                            name: name.to_string(),
                            problem: format!("has no <{role} link=\"...\"/>"),
                        });
                    }
                }
                let limit = child(e, "limit");
                let mut limit_attrs = [false; 4];
                if let Some(l) = limit {
                    for (present, a) in limit_attrs.iter_mut().zip(LIMIT_ATTRS) {
                        *present = attr(l, a).is_some();
                    }
                }
                if matches!(joint_type, RawJointType::Revolute | RawJointType::Prismatic) {
                    if limit.is_none() {
                        return Err(ModelError::MissingLimit {
                            joint: name.to_string(),
                            joint_type: type_str.to_string(),
                            attribute: "<limit>",
                        });
                    }
                    if let Some(i) = limit_attrs.iter().position(|p| !p) {
                        return Err(ModelError::MissingLimit {
                            joint: name.to_string(),
                            joint_type: type_str.to_string(),
                            attribute: LIMIT_ATTRS[i],
                        });
                    }
                }
                if joints.insert(name.to_string(), RawJoint { joint_type, limit_attrs }).is_some() {
                    return Err(ModelError::DuplicateName { element: "joint", name: name.to_string() });
                }
            }
            _ => {}
        }
    }
    if links.is_empty() {
        return Err(ModelError::NoLinks);
    }
    Ok((links, joints))
}

fn check_finite(element: &'static str, name: &str, what: &str, values: &[f64]) -> Result<(), ModelError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::Invalid {
            element,
            name: name.to_string(),
            problem: format!("{what} {values:?} is not finite; expected finite numbers"),
        })
    }
}

fn origin_transform(element: &'static str, name: &str, pose: &urdf_rs::Pose) -> Result<Transform, ModelError> {
    check_finite(element, name, "<origin xyz>", &pose.xyz.0)?;
    check_finite(element, name, "<origin rpy>", &pose.rpy.0)?;
    Ok(Transform::from_xyz_rpy(&pose.xyz.0, &pose.rpy.0))
}

/// The link's `<inertial>` in the link frame, validated. `moving`: the link starts a body
/// (mass and inertia must be positive definite); otherwise zero is allowed.
fn link_inertia(link: &urdf_rs::Link, moving: bool) -> Result<Inertia, ModelError> {
    let name = &link.name;
    let i = &link.inertial;
    let bad = |problem: String| ModelError::BadInertia { link: name.clone(), problem };
    let finite = |what: &str, values: &[f64]| {
        if values.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(bad(format!("{what} {values:?} is not finite; expected finite numbers")))
        }
    };
    finite("<origin xyz>", &i.origin.xyz.0)?;
    finite("<origin rpy>", &i.origin.rpy.0)?;
    let t = &i.inertia;
    let entries = [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    finite("<inertia>", &entries)?;
    finite("<mass>", &[i.mass.value])?;
    let mass = i.mass.value;
    if moving && mass <= 0.0 {
        return Err(bad(format!("mass is {mass} kg; a moving link needs a mass > 0")));
    }
    if mass < 0.0 {
        return Err(bad(format!("mass is {mass} kg; expected >= 0")));
    }
    let inertia_inertial = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let eig = inertia_inertial.symmetric_eigenvalues();
    let (min, max) = (eig.min(), eig.max());
    let tol = 1e-12 * max.abs().max(1e-300);
    if moving && min <= 0.0 {
        return Err(bad(format!(
            "rotational inertia (ixx ixy ixz iyy iyz izz = {entries:?}) is not positive definite \
             (smallest eigenvalue {min:e}); a moving link needs a positive definite inertia"
        )));
    }
    if min < -tol {
        return Err(bad(format!(
            "rotational inertia (ixx ixy ixz iyy iyz izz = {entries:?}) has a negative \
             eigenvalue {min:e}; expected positive semi-definite"
        )));
    }
    // Principal moments of a real body satisfy the triangle inequality.
    let mut e = [eig[0], eig[1], eig[2]];
    e.sort_by(f64::total_cmp);
    if e[0] + e[1] < e[2] * (1.0 - 1e-9) - tol {
        return Err(bad(format!(
            "principal moments {e:?} violate the triangle inequality (I1 + I2 >= I3) that every \
             rigid body satisfies"
        )));
    }
    let r = rotation_from_rpy(&i.origin.rpy.0);
    Ok(Inertia::new(mass, Vector3::from(i.origin.xyz.0), r * inertia_inertial * r.transpose()))
}

fn shape(link: &str, g: &urdf_rs::Geometry) -> Result<Shape, ModelError> {
    let positive = |what: &str, v: &[f64]| {
        if v.iter().all(|x| x.is_finite() && *x > 0.0) {
            Ok(())
        } else {
            Err(ModelError::Invalid {
                element: "collision",
                name: link.to_string(),
                problem: format!("geometry {what} {v:?} must be finite and > 0"),
            })
        }
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            positive("box size", &size.0)?;
            Shape::Box { size: Vector3::from(size.0) }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            positive("cylinder radius/length", &[*radius, *length])?;
            Shape::Cylinder { radius: *radius, length: *length }
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            positive("capsule radius/length", &[*radius, *length])?;
            Shape::Capsule { radius: *radius, length: *length }
        }
        urdf_rs::Geometry::Sphere { radius } => {
            positive("sphere radius", &[*radius])?;
            Shape::Sphere { radius: *radius }
        }
        urdf_rs::Geometry::Mesh { filename, .. } => Shape::Mesh { filename: filename.clone() },
    })
}

/// One link waiting to be visited: reached through `joint` (None for the root) from body
/// `parent_body`, with `parent_body_X_joint` = `origin`.
struct Pending {
    link: usize,
    joint: Option<usize>,
    parent_body: usize,
    origin: Transform,
}

pub(crate) fn build_model(xml_text: &str) -> Result<Model, ModelError> {
    let (raw_links, raw_joints) = scan(xml_text)?;
    let robot = urdf_rs::read_from_string(xml_text).map_err(|e| ModelError::Urdf { message: e.to_string() })?;

    let link_index: HashMap<&str, usize> = robot.links.iter().enumerate().map(|(i, l)| (l.name.as_str(), i)).collect();
    let known_links = || robot.links.iter().map(|l| l.name.clone()).collect::<Vec<_>>();

    // Parent joint of every link, children joints of every link.
    let mut parent_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (j, joint) in robot.joints.iter().enumerate() {
        let lookup = |role: &'static str, link: &str| {
            link_index.get(link).copied().ok_or_else(|| ModelError::UnknownLink {
                joint: joint.name.clone(),
                role,
                link: link.to_string(),
                known: known_links(),
            })
        };
        let p = lookup("parent", &joint.parent.link)?;
        let c = lookup("child", &joint.child.link)?;
        parent_joints[c].push(j);
        child_joints[p].push(j);
    }
    for (l, pj) in parent_joints.iter().enumerate() {
        if pj.len() > 1 {
            return Err(ModelError::MultipleParents {
                link: robot.links[l].name.clone(),
                joints: pj.iter().map(|&j| robot.joints[j].name.clone()).collect(),
            });
        }
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|&l| parent_joints[l].is_empty()).collect();
    if roots.is_empty() {
        return Err(ModelError::Cycle { links: known_links() });
    }
    if roots.len() > 1 {
        return Err(ModelError::MultipleRoots { roots: roots.iter().map(|&l| robot.links[l].name.clone()).collect() });
    }

    let n_links = robot.links.len();
    let mut parents = vec![0usize];
    let mut motions = vec![JointMotion::Revolute(Vector3::z())];
    let mut origins = vec![Transform::identity()];
    let mut inertias = vec![Inertia::zero()];
    let mut joint_names = Vec::new();
    let mut joint_types = Vec::new();
    let mut limits = JointLimits { lower: Vec::new(), upper: Vec::new(), velocity: Vec::new(), effort: Vec::new() };
    let mut frames: Vec<Frame> = Vec::with_capacity(n_links);
    let mut link_inertials: Vec<Option<Inertia>> = Vec::with_capacity(n_links);
    let mut collisions = Vec::new();
    let mut visited = vec![false; n_links];

    let mut stack = vec![Pending { link: roots[0], joint: None, parent_body: 0, origin: Transform::identity() }];
    while let Some(p) = stack.pop() {
        let link = &robot.links[p.link];
        visited[p.link] = true;
        // Which body the link belongs to, and its placement in that body.
        let (body, placement, moving) = match p.joint {
            None => (0, Transform::identity(), false),
            Some(j) => {
                let joint = &robot.joints[j];
                let raw = &raw_joints[&joint.name];
                match raw.joint_type {
                    RawJointType::Fixed => (p.parent_body, p.origin, false),
                    t => {
                        let axis = joint.axis.xyz.0;
                        check_finite("joint", &joint.name, "<axis xyz>", &axis)?;
                        let axis = Vector3::from(axis);
                        let norm = axis.norm();
                        if norm < 1e-9 {
                            return Err(ModelError::Invalid {
                                element: "joint",
                                name: joint.name.clone(),
                                problem: format!(
                                    "<axis xyz> {:?} has zero length; expected a direction",
                                    joint.axis.xyz.0
                                ),
                            });
                        }
                        let axis = axis / norm;
                        let l = &joint.limit;
                        let (lower, upper, velocity, effort, jt) = match t {
                            RawJointType::Continuous => (
                                f64::NEG_INFINITY,
                                f64::INFINITY,
                                if raw.limit_attrs[3] { l.velocity } else { f64::INFINITY },
                                if raw.limit_attrs[2] { l.effort } else { f64::INFINITY },
                                JointType::Continuous,
                            ),
                            RawJointType::Revolute => (l.lower, l.upper, l.velocity, l.effort, JointType::Revolute),
                            _ => (l.lower, l.upper, l.velocity, l.effort, JointType::Prismatic),
                        };
                        if lower.is_nan()
                            || upper.is_nan()
                            || lower > upper
                            || velocity.is_nan()
                            || velocity < 0.0
                            || effort.is_nan()
                            || effort < 0.0
                        {
                            return Err(ModelError::Invalid {
                                element: "joint",
                                name: joint.name.clone(),
                                problem: format!(
                                    "<limit> lower {lower} upper {upper} velocity {velocity} \
                                     effort {effort}: expected lower <= upper and velocity, \
                                     effort >= 0"
                                ),
                            });
                        }
                        let body = parents.len();
                        parents.push(p.parent_body);
                        motions.push(if jt == JointType::Prismatic {
                            JointMotion::Prismatic(axis)
                        } else {
                            JointMotion::Revolute(axis)
                        });
                        origins.push(p.origin);
                        inertias.push(Inertia::zero());
                        joint_names.push(joint.name.clone());
                        joint_types.push(jt);
                        limits.lower.push(lower);
                        limits.upper.push(upper);
                        limits.velocity.push(velocity);
                        limits.effort.push(effort);
                        (body, Transform::identity(), true)
                    }
                }
            }
        };
        // Inertia of the link, merged into its body.
        let has_inertial = raw_links.get(&link.name).is_some_and(|r| r.has_inertial);
        if moving && !has_inertial {
            return Err(ModelError::MissingInertial {
                link: link.name.clone(),
                joint: robot.joints[p.joint.unwrap_or_default()].name.clone(),
            });
        }
        let own = if has_inertial { Some(link_inertia(link, moving)?) } else { None };
        if let Some(i) = own {
            inertias[body] = inertias[body].combined(&i.transformed(&placement));
        }
        let frame = FrameId(frames.len());
        frames.push(Frame { name: link.name.clone(), body, placement });
        link_inertials.push(own);
        for c in &link.collision {
            collisions.push(CollisionGeometry {
                link: link.name.clone(),
                frame,
                origin: origin_transform("collision", &link.name, &c.origin)?,
                shape: shape(&link.name, &c.geometry)?,
            });
        }
        // Children, pushed in reverse so that they are visited in URDF order.
        for &j in child_joints[p.link].iter().rev() {
            let joint = &robot.joints[j];
            let origin = origin_transform("joint", &joint.name, &joint.origin)?;
            stack.push(Pending {
                link: link_index[joint.child.link.as_str()],
                joint: Some(j),
                parent_body: body,
                origin: placement.compose(&origin),
            });
        }
    }
    if visited.iter().any(|v| !v) {
        return Err(ModelError::Cycle {
            links: (0..n_links).filter(|&l| !visited[l]).map(|l| robot.links[l].name.clone()).collect(),
        });
    }

    let inertia_matrices: Vec<Matrix6<f64>> = inertias.iter().map(|i| i.to_matrix()).collect();
    let nv = joint_names.len();
    Ok(Model {
        name: robot.name.clone(),
        parents,
        motions,
        origins,
        inertias,
        inertia_matrices,
        joint_names,
        joint_types,
        limits,
        armature: vec![0.0; nv],
        gravity: Vector3::from(GRAVITY),
        frames,
        link_inertials,
        collisions,
    })
}
