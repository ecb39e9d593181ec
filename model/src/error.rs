//! Bad-input errors of the model crate (URDF content, lookups, vector lengths).

use std::path::PathBuf;

/// Everything that can be wrong with what a caller hands the model crate. Algorithm outcomes
/// are not errors (the dynamics algorithms have none); bugs panic.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },

    /// The text is not well-formed XML.
    #[error("URDF is not well-formed XML ({message}); expected a <robot> document")]
    Xml {
        /// The XML parser's message.
        message: String,
    },

    /// The document element is not `<robot>`.
    #[error("URDF document element is <{found}>, expected <robot>")]
    NotRobot {
        /// The element found.
        found: String,
    },

    /// urdf-rs rejected the document (malformed number, missing required attribute, ...).
    #[error("URDF rejected by urdf-rs: {message}; fix the element it names")]
    Urdf {
        /// urdf-rs's message.
        message: String,
    },

    /// An element is structurally wrong (missing name, non-finite number, bad axis, ...).
    #[error("<{element} name=\"{name}\">: {problem}")]
    Invalid {
        /// `link` or `joint` (or the sub-element).
        element: &'static str,
        /// Its `name` attribute.
        name: String,
        /// What is wrong and what was expected.
        problem: String,
    },

    /// A joint's type is not one of revolute, continuous, prismatic, fixed.
    #[error(
        "<joint name=\"{joint}\">: type \"{found}\" is not supported; expected one of revolute, \
         continuous, prismatic, fixed"
    )]
    UnsupportedJointType {
        /// The joint.
        joint: String,
        /// The `type` attribute found.
        found: String,
    },

    /// A joint names a parent or child link that does not exist.
    #[error("<joint name=\"{joint}\">: {role} link \"{link}\" does not exist; known links: {known:?}")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link name.
        link: String,
        /// The links that exist.
        known: Vec<String>,
    },

    /// Two links or two joints share a name.
    #[error("two <{element}> elements are named \"{name}\"; names must be unique")]
    DuplicateName {
        /// `link` or `joint`.
        element: &'static str,
        /// The name.
        name: String,
    },

    /// A link is the child of more than one joint (a closed chain: not a tree).
    #[error(
        "<link name=\"{link}\"> is the child of several joints {joints:?}; a URDF must be a tree \
         (each link has at most one parent joint)"
    )]
    MultipleParents {
        /// The link.
        link: String,
        /// The joints naming it as child.
        joints: Vec<String>,
    },

    /// The joints form a cycle, so some links are not reachable from a root.
    #[error("the joints form a cycle through links {links:?}; a URDF must be a tree")]
    Cycle {
        /// The links on or below the cycle.
        links: Vec<String>,
    },

    /// More than one link has no parent joint.
    #[error(
        "URDF has several root links {roots:?} (links that are no joint's child); expected \
         exactly one: connect them with joints"
    )]
    MultipleRoots {
        /// The parentless links.
        roots: Vec<String>,
    },

    /// The document has no `<link>`.
    #[error("URDF has no <link>; expected at least one")]
    NoLinks,

    /// A link that moves (the child of a moving joint) has no `<inertial>`.
    #[error(
        "<link name=\"{link}\"> moves (child of joint \"{joint}\") but has no <inertial> with \
         <mass> and <inertia>; add one (urdf-rs would silently use zero mass)"
    )]
    MissingInertial {
        /// The link.
        link: String,
        /// Its parent joint.
        joint: String,
    },

    /// A link's inertia is not physically valid.
    #[error("<link name=\"{link}\"> <inertial>: {problem}")]
    BadInertia {
        /// The link.
        link: String,
        /// What is wrong (with the values found).
        problem: String,
    },

    /// A revolute or prismatic joint has no `<limit>` or misses an attribute of it.
    #[error(
        "<joint name=\"{joint}\"> of type {joint_type} has {}; revolute and prismatic joints \
         need <limit lower=... upper=... effort=... velocity=...> (urdf-rs would silently use 0)",
        missing_limit(attribute)
    )]
    MissingLimit {
        /// The joint.
        joint: String,
        /// Its type.
        joint_type: String,
        /// The missing attribute (or `<limit>` itself).
        attribute: &'static str,
    },

    /// A frame looked up by name does not exist.
    #[error("no frame named \"{name}\"; known frames (URDF links): {known:?}")]
    UnknownFrame {
        /// The name asked for.
        name: String,
        /// The frames that exist.
        known: Vec<String>,
    },

    /// A vector handed to an algorithm has the wrong length.
    #[error("{what} has length {found}, expected {expected}")]
    Dimension {
        /// Which argument (`q`, `v`, `a`, `tau`, `armature`, ...), with its dimension name.
        what: &'static str,
        /// The model's dimension.
        expected: usize,
        /// The length passed.
        found: usize,
    },

    /// A `Data` made for another model was passed.
    #[error(
        "Data was made for a model with {found} bodies, this model has {expected}; make it with \
         Data::new(&model)"
    )]
    DataMismatch {
        /// Bodies of this model.
        expected: usize,
        /// Bodies the data was sized for.
        found: usize,
    },

    /// An armature value is negative or not finite.
    #[error("armature of joint \"{joint}\" is {value}; expected a finite value >= 0 [kg m^2 or kg]")]
    BadArmature {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
}

fn missing_limit(attribute: &str) -> String {
    if attribute == "<limit>" {
        "no <limit> element".to_string()
    } else {
        format!("a <limit> without its {attribute} attribute")
    }
}
