//! URDF loading into the core's serial-chain model ([`toptrack_core::dynamics::Robot`]).
//!
//! The URDF root link is the fixed base. Links joined by `fixed` joints form one rigid body:
//! their inertias are combined in the frame of the body's first link and the origin of the next
//! moving joint is composed through the fixed transforms. The moving joints must then form a
//! single chain; fixed side branches (sensor frames, `tool0`, `flange`) are merged like any
//! other fixed link. Anything else the model cannot represent is an error naming the joint or
//! link: branching chains, mimic joints, floating/planar/spherical joints, moving links without
//! mass, missing limits. `continuous` joints are revolute joints without position limits.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use toptrack_core::dynamics::{
    DynamicsError, Inertia, JointKind, JointLimits, Mat3, Robot, Segment, Transform, Vec3,
};

/// A URDF reduced to a serial chain of moving joints, before the dof is fixed at compile time.
#[derive(Debug, Clone)]
pub struct UrdfChain {
    /// The `<robot name>`.
    pub robot_name: String,
    /// The root (base) link.
    pub base_link: String,
    /// Moving joints, base to tip (the order of q).
    pub joint_names: Vec<String>,
    /// The child link of each moving joint (the first link of the rigid body it moves).
    pub link_names: Vec<String>,
    /// The core segments, one per moving joint.
    pub segments: Vec<Segment>,
    /// Every link of the file with the rigid body it belongs to: a frame fixed to a link is
    /// a frame fixed to that body.
    pub frames: Vec<LinkFrame>,
}

/// Where a URDF link sits: on the body moved by joint `body` (`None`: the fixed base), its
/// frame placed by `placement` relative to that body's first link (a Plücker transform from
/// the body's frame to the link's; the identity for the body's first link).
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFrame {
    /// The link's name.
    pub name: String,
    /// The moving joint whose body carries it (`None`: the base).
    pub body: Option<usize>,
    /// From the body's frame to the link's.
    pub placement: Transform,
}

/// Why a URDF could not be turned into a serial-chain model.
#[derive(Debug, Clone, PartialEq)]
pub enum UrdfError {
    /// The file could not be read or parsed as URDF.
    Parse(String),
    /// A joint names a parent or child link that the file does not define.
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints (a closed loop).
    TwoParents {
        /// The link.
        link: String,
        /// Its parent joints.
        joints: [String; 2],
    },
    /// Every link is some joint's child (a cycle), so there is no base.
    NoRoot,
    /// More than one link has no parent joint: the tree is not connected.
    MultipleRoots {
        /// The parentless links.
        links: Vec<String>,
    },
    /// Two moving joints hang off the same rigid body: a tree, not a serial chain.
    Branch {
        /// The (first) link of the rigid body that branches.
        link: String,
        /// Two of its moving child joints.
        joints: [String; 2],
    },
    /// A `<mimic>` joint: its position is not an independent coordinate.
    Mimic {
        /// The joint.
        joint: String,
    },
    /// A joint type a fixed-base chain of 1-dof joints cannot represent.
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: &'static str,
    },
    /// A moving joint moves a body without mass (no `<inertial>` on the link or on anything fixed
    /// to it).
    MissingInertial {
        /// The moving joint.
        joint: String,
        /// Its child link.
        link: String,
    },
    /// A revolute or prismatic joint without a `<limit>` with positive effort and velocity.
    MissingLimits {
        /// The joint.
        joint: String,
    },
    /// The chain has no moving joint.
    NoMovingJoints,
    /// The core rejected a segment's data.
    Model {
        /// The joint of the offending segment.
        joint: String,
        /// What the core found.
        error: DynamicsError,
    },
    /// The document is too deep or too large to be a robot description (checked before it is
    /// parsed, so that parsing stays linear and never recurses without bound).
    TooComplex(String),
    /// The root element is not `<robot>` (an SDF file, a xacro template, …).
    NotUrdf {
        /// The root element's name.
        root: String,
    },
    /// Two links or two joints share a name.
    Duplicate {
        /// `"link"` or `"joint"`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A value out of its physical range, naming the element and the field.
    BadValue {
        /// `link 'l1'` or `joint 'j1'`.
        element: String,
        /// The field and what it must be (`mass -1 kg: must be finite and in [0, 1e5] kg`).
        message: String,
    },
    /// The chain's dof differs from the compile-time `DOF` asked for.
    DofMismatch {
        /// `DOF`.
        expected: usize,
        /// Moving joints in the URDF.
        found: usize,
    },
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UrdfError::Parse(msg) => write!(f, "cannot parse URDF: {msg}"),
            UrdfError::UnknownLink { joint, link } => {
                write!(f, "joint '{joint}' refers to undefined link '{link}'")
            }
            UrdfError::TwoParents {
                link,
                joints: [a, b],
            } => write!(
                f,
                "link '{link}' is the child of two joints ('{a}' and '{b}'): closed chains are \
                 not supported"
            ),
            UrdfError::NoRoot => write!(f, "no root link: the joints form a cycle"),
            UrdfError::MultipleRoots { links } => write!(
                f,
                "several links have no parent joint ({}): the model is not one connected tree",
                links.join(", ")
            ),
            UrdfError::Branch {
                link,
                joints: [a, b],
            } => write!(
                f,
                "the chain branches at link '{link}': moving joints '{a}' and '{b}' both hang \
                 off it (only serial chains are supported)"
            ),
            UrdfError::Mimic { joint } => write!(
                f,
                "joint '{joint}' is a mimic joint, which a serial chain of independent joints \
                 cannot represent"
            ),
            UrdfError::UnsupportedJoint { joint, kind } => write!(
                f,
                "joint '{joint}' has type '{kind}': only revolute, continuous, prismatic and \
                 fixed joints are supported (fixed base)"
            ),
            UrdfError::MissingInertial { joint, link } => write!(
                f,
                "link '{link}' (moved by joint '{joint}') has no mass: add an <inertial>"
            ),
            UrdfError::MissingLimits { joint } => write!(
                f,
                "joint '{joint}' needs a <limit> with positive effort and velocity"
            ),
            UrdfError::NoMovingJoints => write!(f, "the model has no moving joint"),
            UrdfError::Model { joint, error } => write!(f, "joint '{joint}': {error}"),
            UrdfError::TooComplex(msg) => write!(f, "not a robot description: {msg}"),
            UrdfError::NotUrdf { root } => write!(
                f,
                "the root element is <{root}>, not <robot>: this is not a URDF (SDF and xacro \
                 files must be converted to URDF first, e.g. with `gz sdf -p` / `xacro`)"
            ),
            UrdfError::Duplicate { what, name } => write!(
                f,
                "two {what}s are named '{name}': every {what} name must be unique"
            ),
            UrdfError::BadValue { element, message } => write!(f, "{element}: {message}"),
            UrdfError::DofMismatch { expected, found } => write!(
                f,
                "the URDF chain has {found} moving joints, the caller expects {expected}"
            ),
        }
    }
}

impl std::error::Error for UrdfError {}

/// The deepest element nesting accepted (a URDF needs 4: `robot > link > inertial > inertia`;
/// Gazebo and transmission extensions a few more).
pub const MAX_DEPTH: usize = 32;
/// The most XML elements accepted (the shipped URDFs have ≈ 100; a 1000-link model ≈ 10 000).
pub const MAX_ELEMENTS: usize = 200_000;
/// The largest |coordinate| of an origin \[m\].
pub const MAX_LENGTH_M: f64 = 1e3;
/// The largest link mass \[kg\].
pub const MAX_MASS_KG: f64 = 1e5;
/// The largest entry of a rotational inertia \[kg·m²\].
pub const MAX_INERTIA: f64 = 1e5;
/// The largest joint effort limit \[N·m or N\].
pub const MAX_EFFORT: f64 = 1e7;
/// The largest joint velocity limit \[rad/s or m/s\].
pub const MAX_VELOCITY: f64 = 1e6;
/// The largest |joint position limit| \[rad or m\].
pub const MAX_POSITION: f64 = 1e3;

/// Loads the serial chain of a URDF file (a regular file of at most
/// [`InputKind::Urdf`](crate::files::InputKind)'s size limit).
pub fn load_file(path: &Path) -> Result<UrdfChain, UrdfError> {
    let text = crate::files::read_text(path, crate::files::InputKind::Urdf)
        .map_err(|e| UrdfError::Parse(e.to_string()))?;
    parse_str(&text).map_err(|e| match e {
        UrdfError::Parse(msg) => UrdfError::Parse(format!("{}: {msg}", path.display())),
        other => other,
    })
}

/// Parses the serial chain of a URDF document: first a linear, non-recursive scan bounds its
/// depth ([`MAX_DEPTH`]) and size ([`MAX_ELEMENTS`]) and checks the root is `<robot>`, then
/// the URDF parser reads it and every value is checked against its physical range.
pub fn parse_str(text: &str) -> Result<UrdfChain, UrdfError> {
    prescan(text)?;
    let urdf = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    check_values(&urdf)?;
    chain_from_urdf(&urdf)
}

/// Depth, element count and root element, by a streaming pass that keeps only a counter.
fn prescan(text: &str) -> Result<(), UrdfError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let (mut depth, mut elements) = (0usize, 0usize);
    let mut root: Option<String> = None;
    loop {
        let event = reader.read_event().map_err(|e| {
            UrdfError::Parse(format!(
                "not well-formed XML at byte {}: {e}",
                reader.error_position()
            ))
        })?;
        let name = match &event {
            Event::Start(e) | Event::Empty(e) => {
                Some(String::from_utf8_lossy(e.local_name().as_ref()).into_owned())
            }
            _ => None,
        };
        if let Some(name) = name {
            elements += 1;
            if depth == 0 {
                match &root {
                    None => root = Some(name),
                    Some(_) => {
                        return Err(UrdfError::Parse(
                            "more than one root element (a URDF has one <robot>)".into(),
                        ));
                    }
                }
            }
        }
        match event {
            Event::Start(_) => {
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(UrdfError::TooComplex(format!(
                        "elements nested deeper than {MAX_DEPTH} levels (a URDF needs about 5)"
                    )));
                }
            }
            Event::End(_) => depth = depth.saturating_sub(1),
            Event::Eof => break,
            _ => {}
        }
        if elements > MAX_ELEMENTS {
            return Err(UrdfError::TooComplex(format!(
                "more than {MAX_ELEMENTS} elements"
            )));
        }
    }
    match root {
        Some(r) if r == "robot" => Ok(()),
        Some(root) => Err(UrdfError::NotUrdf { root }),
        None => Err(UrdfError::Parse("no XML element in the file".into())),
    }
}

/// The eigenvalues of a symmetric 3×3 matrix (closed form, Smith 1961), ascending.
fn symmetric_eigenvalues(m: [[f64; 3]; 3]) -> [f64; 3] {
    let p1 = m[0][1] * m[0][1] + m[0][2] * m[0][2] + m[1][2] * m[1][2];
    let q = (m[0][0] + m[1][1] + m[2][2]) / 3.0;
    if p1 == 0.0 {
        let mut d = [m[0][0], m[1][1], m[2][2]];
        d.sort_by(f64::total_cmp);
        return d;
    }
    let p2 = (m[0][0] - q).powi(2) + (m[1][1] - q).powi(2) + (m[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b = |i: usize, j: usize| (m[i][j] - if i == j { q } else { 0.0 }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1))
        - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    [lo, 3.0 * q - hi - lo, hi]
}

/// `|v| ≤ max` for a finite `v` (false for NaN).
fn within(v: f64, max: f64) -> bool {
    v.is_finite() && v.abs() <= max
}

/// Every number of the document in its physical range, and unique names.
fn check_values(urdf: &urdf_rs::Robot) -> Result<(), UrdfError> {
    let mut names = std::collections::HashSet::new();
    for l in &urdf.links {
        if !names.insert(l.name.as_str()) {
            return Err(UrdfError::Duplicate {
                what: "link",
                name: l.name.clone(),
            });
        }
    }
    names.clear();
    for j in &urdf.joints {
        if !names.insert(j.name.as_str()) {
            return Err(UrdfError::Duplicate {
                what: "joint",
                name: j.name.clone(),
            });
        }
    }
    let bad = |element: String, message: String| UrdfError::BadValue { element, message };
    let check_pose = |element: &dyn Fn() -> String, pose: &urdf_rs::Pose| {
        if let Some(v) = pose.xyz.0.iter().find(|v| !within(**v, MAX_LENGTH_M)) {
            return Err(bad(
                element(),
                format!(
                    "origin xyz {} m: must be finite and within ±{MAX_LENGTH_M:e} m",
                    crate::config::short_number(*v)
                ),
            ));
        }
        if let Some(v) = pose.rpy.0.iter().find(|v| !within(**v, 1e3)) {
            return Err(bad(
                element(),
                format!(
                    "origin rpy {} rad: must be finite and within ±1e3 rad",
                    crate::config::short_number(*v)
                ),
            ));
        }
        Ok(())
    };
    for l in &urdf.links {
        let element = || format!("link '{}'", l.name);
        let i = &l.inertial;
        let m = i.mass.value;
        if !(0.0..=MAX_MASS_KG).contains(&m) {
            return Err(bad(
                element(),
                format!(
                    "mass {} kg: must be finite and in [0, {MAX_MASS_KG:e}] kg",
                    crate::config::short_number(m)
                ),
            ));
        }
        check_pose(&|| format!("link '{}' <inertial>", l.name), &i.origin)?;
        let t = &i.inertia;
        let entries = [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
        if let Some(v) = entries.iter().find(|v| !within(**v, MAX_INERTIA)) {
            return Err(bad(
                element(),
                format!(
                    "inertia entry {} kg·m²: must be finite and within ±{MAX_INERTIA:e}",
                    crate::config::short_number(*v)
                ),
            ));
        }
        let e = symmetric_eigenvalues([
            [t.ixx, t.ixy, t.ixz],
            [t.ixy, t.iyy, t.iyz],
            [t.ixz, t.iyz, t.izz],
        ]);
        let tol = 1e-9 * (e[0].abs() + e[1].abs() + e[2].abs()) + 1e-300;
        if e[0] < -tol {
            return Err(bad(
                element(),
                format!(
                    "the inertia tensor has a negative principal moment {:.6e} kg·m²: it must be positive semi-definite",
                    e[0]
                ),
            ));
        }
        // Principal moments of a real body: each at most the sum of the other two.
        if e[2] > e[0] + e[1] + tol {
            return Err(bad(
                element(),
                format!(
                    "the principal moments {:.6e}, {:.6e}, {:.6e} kg·m² violate the triangle inequality (the largest exceeds the sum of the other two): no body has this inertia",
                    e[0], e[1], e[2]
                ),
            ));
        }
    }
    for j in &urdf.joints {
        let element = || format!("joint '{}'", j.name);
        check_pose(&element, &j.origin)?;
        if let Some(v) = j.axis.xyz.0.iter().find(|v| !v.is_finite()) {
            return Err(bad(element(), format!("axis entry {v}: must be finite")));
        }
        let lim = &j.limit;
        if !within(lim.effort, MAX_EFFORT) {
            return Err(bad(
                element(),
                format!(
                    "limit effort {}: must be finite and at most {MAX_EFFORT:e}",
                    crate::config::short_number(lim.effort)
                ),
            ));
        }
        if !within(lim.velocity, MAX_VELOCITY) {
            return Err(bad(
                element(),
                format!(
                    "limit velocity {}: must be finite and at most {MAX_VELOCITY:e}",
                    crate::config::short_number(lim.velocity)
                ),
            ));
        }
        if matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
        ) && !(lim.lower.abs() <= MAX_POSITION
            && lim.upper.abs() <= MAX_POSITION
            && lim.lower <= lim.upper)
        {
            return Err(bad(
                element(),
                format!(
                    "limit lower {} / upper {}: must be finite, within ±{MAX_POSITION:e} and lower ≤ upper",
                    crate::config::short_number(lim.lower),
                    crate::config::short_number(lim.upper)
                ),
            ));
        }
    }
    Ok(())
}

impl UrdfChain {
    /// Number of moving joints.
    pub fn dof(&self) -> usize {
        self.segments.len()
    }

    /// The core model with gravity `gravity` \[m/s²\] in the base frame; fails when the chain's
    /// dof is not `DOF` or the core rejects a segment.
    pub fn robot<const DOF: usize>(&self, gravity: [f64; 3]) -> Result<Robot<DOF>, UrdfError> {
        let segments: [Segment; DOF] =
            self.segments
                .as_slice()
                .try_into()
                .map_err(|_| UrdfError::DofMismatch {
                    expected: DOF,
                    found: self.dof(),
                })?;
        Robot::new(segments, gravity).map_err(|error| {
            let index = match error {
                DynamicsError::InvalidAxis { joint }
                | DynamicsError::InvalidOrigin { joint }
                | DynamicsError::InvalidLimits { joint }
                | DynamicsError::MassMatrixSingular { joint } => Some(joint),
                DynamicsError::InvalidInertia { link } | DynamicsError::BadFrame { link } => {
                    Some(link)
                }
                DynamicsError::InvalidGravity => None,
            };
            UrdfError::Model {
                joint: index
                    .and_then(|i| self.joint_names.get(i).cloned())
                    .unwrap_or_else(|| "(gravity)".into()),
                error,
            }
        })
    }
}

fn joint_kind_name(kind: &urdf_rs::JointType) -> &'static str {
    match kind {
        urdf_rs::JointType::Revolute => "revolute",
        urdf_rs::JointType::Continuous => "continuous",
        urdf_rs::JointType::Prismatic => "prismatic",
        urdf_rs::JointType::Fixed => "fixed",
        urdf_rs::JointType::Floating => "floating",
        urdf_rs::JointType::Planar => "planar",
        urdf_rs::JointType::Spherical => "spherical",
    }
}

fn origin_transform(pose: &urdf_rs::Pose) -> Transform {
    Transform::from_origin(pose.xyz.0, pose.rpy.0)
}

fn link_inertia(link: &urdf_rs::Link) -> Inertia {
    let inertial = &link.inertial;
    let t = &inertial.inertia;
    let tensor = Mat3([
        [t.ixx, t.ixy, t.ixz],
        [t.ixy, t.iyy, t.iyz],
        [t.ixz, t.iyz, t.izz],
    ]);
    Inertia::from_urdf(
        inertial.mass.value,
        inertial.origin.xyz.0,
        inertial.origin.rpy.0,
        tensor,
    )
}

fn joint_limits(joint: &urdf_rs::Joint) -> Result<JointLimits, UrdfError> {
    let limit = &joint.limit;
    let positive_or_inf = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    match joint.joint_type {
        urdf_rs::JointType::Continuous => Ok(JointLimits {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: positive_or_inf(limit.velocity),
            effort: positive_or_inf(limit.effort),
        }),
        _ if limit.effort > 0.0 && limit.velocity > 0.0 => Ok(JointLimits {
            lower: limit.lower,
            upper: limit.upper,
            velocity: limit.velocity,
            effort: limit.effort,
        }),
        _ => Err(UrdfError::MissingLimits {
            joint: joint.name.clone(),
        }),
    }
}

/// One rigid body of fixed-joined links: its inertia in the frame of its first link and the
/// moving joint (if any) that carries the next body, with that joint's origin composed through
/// the fixed transforms.
struct Body<'a> {
    inertia: Inertia,
    next: Option<(&'a urdf_rs::Joint, Transform)>,
    /// The body's links and their placements in the body's frame.
    links: Vec<(&'a str, Transform)>,
}

/// Collects the rigid body starting at `first` (depth-first over fixed joints).
fn collect_body<'a>(
    first: &'a str,
    links: &HashMap<&'a str, &'a urdf_rs::Link>,
    children: &HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
) -> Result<Body<'a>, UrdfError> {
    let mut inertia = Inertia::ZERO;
    let mut next: Option<(&urdf_rs::Joint, Transform)> = None;
    // (link, transform from the body's first link frame to this link's frame)
    let mut stack = vec![(first, Transform::IDENTITY)];
    let mut members = Vec::new();
    while let Some((name, x_link)) = stack.pop() {
        members.push((name, x_link));
        inertia += link_inertia(links[name]).to_parent(&x_link);
        for joint in children.get(name).map(Vec::as_slice).unwrap_or_default() {
            let x_child = origin_transform(&joint.origin).compose(&x_link);
            if joint.joint_type == urdf_rs::JointType::Fixed {
                stack.push((joint.child.link.as_str(), x_child));
            } else if let Some((other, _)) = next {
                return Err(UrdfError::Branch {
                    link: first.to_owned(),
                    joints: [other.name.clone(), joint.name.clone()],
                });
            } else {
                next = Some((joint, x_child));
            }
        }
    }
    Ok(Body {
        inertia,
        next,
        links: members,
    })
}

fn chain_from_urdf(urdf: &urdf_rs::Robot) -> Result<UrdfChain, UrdfError> {
    let links: HashMap<&str, &urdf_rs::Link> =
        urdf.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let mut parent_joint: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
    for joint in &urdf.joints {
        for link in [&joint.parent.link, &joint.child.link] {
            if !links.contains_key(link.as_str()) {
                return Err(UrdfError::UnknownLink {
                    joint: joint.name.clone(),
                    link: link.clone(),
                });
            }
        }
        match joint.joint_type {
            urdf_rs::JointType::Floating
            | urdf_rs::JointType::Planar
            | urdf_rs::JointType::Spherical => {
                return Err(UrdfError::UnsupportedJoint {
                    joint: joint.name.clone(),
                    kind: joint_kind_name(&joint.joint_type),
                });
            }
            _ => {}
        }
        if joint.mimic.is_some() {
            return Err(UrdfError::Mimic {
                joint: joint.name.clone(),
            });
        }
        if let Some(first) = parent_joint.insert(joint.child.link.as_str(), joint) {
            return Err(UrdfError::TwoParents {
                link: joint.child.link.clone(),
                joints: [first.name.clone(), joint.name.clone()],
            });
        }
        children
            .entry(joint.parent.link.as_str())
            .or_default()
            .push(joint);
    }
    let roots: Vec<&str> = urdf
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|name| !parent_joint.contains_key(name))
        .collect();
    let base_link = match roots.as_slice() {
        [] => return Err(UrdfError::NoRoot),
        [root] => *root,
        many => {
            return Err(UrdfError::MultipleRoots {
                links: many.iter().map(|s| (*s).to_owned()).collect(),
            });
        }
    };

    let mut joint_names = Vec::new();
    let mut link_names = Vec::new();
    let mut segments: Vec<Segment> = Vec::new();
    // The base body's inertia does not matter for a fixed base.
    let mut body = collect_body(base_link, &links, &children)?;
    let mut frames = Vec::new();
    let mut record = |body: &Body<'_>, index: Option<usize>| {
        frames.extend(body.links.iter().map(|(name, placement)| LinkFrame {
            name: (*name).to_owned(),
            body: index,
            placement: *placement,
        }));
    };
    record(&body, None);
    while let Some((joint, origin)) = body.next {
        let link = joint.child.link.as_str();
        body = collect_body(link, &links, &children)?;
        record(&body, Some(segments.len()));
        let has_mass = body.inertia.mass > 0.0;
        if !has_mass {
            return Err(UrdfError::MissingInertial {
                joint: joint.name.clone(),
                link: link.to_owned(),
            });
        }
        let kind = match joint.joint_type {
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            _ => JointKind::Revolute,
        };
        segments.push(Segment {
            kind,
            origin,
            axis: Vec3(joint.axis.xyz.0),
            inertia: body.inertia,
            limits: joint_limits(joint)?,
        });
        joint_names.push(joint.name.clone());
        link_names.push(link.to_owned());
    }
    if segments.is_empty() {
        return Err(UrdfError::NoMovingJoints);
    }
    Ok(UrdfChain {
        robot_name: urdf.name.clone(),
        base_link: base_link.to_owned(),
        joint_names,
        link_names,
        segments,
        frames,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINK: &str = r#"<inertial><mass value="1"/><origin xyz="0 0 0.1"/>
        <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

    fn two_link(extra: &str) -> String {
        format!(
            r#"<robot name="t">
              <link name="base"/>
              <link name="l1">{LINK}</link>
              <link name="l2">{LINK}</link>
              <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
                <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
              <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
                <origin xyz="0 0 0.5" rpy="0.1 0.2 0.3"/><axis xyz="0 1 0"/></joint>
              {extra}
            </robot>"#
        )
    }

    #[test]
    fn fixed_link_merges_into_its_parent_and_continuous_is_unlimited() {
        let tool = r#"<link name="tool">
              <inertial><mass value="2"/><origin xyz="0 0 0"/>
              <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
            <joint name="tool_joint" type="fixed"><parent link="l2"/><child link="tool"/>
              <origin xyz="0 0 0.3" rpy="0 1.5707963267948966 0"/></joint>"#;
        let chain = parse_str(&two_link(tool)).expect("valid URDF");
        assert_eq!(chain.joint_names, ["j1", "j2"]);
        let last = chain.segments[1];
        assert_eq!(last.inertia.mass, 3.0);
        // Combined centre of mass: (1 · 0.1 + 2 · 0.3) / 3 on z.
        assert!((last.inertia.com().0[2] - 0.7 / 3.0).abs() < 1e-15);
        assert_eq!(last.limits.upper, f64::INFINITY);
        assert_eq!(last.limits.effort, f64::INFINITY);
        assert!(chain.robot::<2>([0.0, 0.0, -9.81]).is_ok());
        assert_eq!(
            chain.robot::<3>([0.0, 0.0, -9.81]),
            Err(UrdfError::DofMismatch {
                expected: 3,
                found: 2
            })
        );
    }

    #[test]
    fn deep_large_and_foreign_documents_are_refused_before_parsing() {
        let deep = format!(
            "<robot name=\"d\">{}{}</robot>",
            "<a>".repeat(20_000),
            "</a>".repeat(20_000)
        );
        let t0 = std::time::Instant::now();
        let e = parse_str(&deep).unwrap_err();
        assert!(matches!(e, UrdfError::TooComplex(_)), "{e}");
        assert!(t0.elapsed().as_secs() < 1, "{:?}", t0.elapsed());
        let wide = format!(
            "<robot name=\"w\">{}</robot>",
            "<a/>".repeat(MAX_ELEMENTS + 1)
        );
        assert!(matches!(parse_str(&wide), Err(UrdfError::TooComplex(_))));
        let e = parse_str("<sdf version=\"1.6\"><model name=\"m\"/></sdf>").unwrap_err();
        assert_eq!(e, UrdfError::NotUrdf { root: "sdf".into() });
        assert!(matches!(parse_str("<robot"), Err(UrdfError::Parse(_))));
    }

    #[test]
    fn values_out_of_their_physical_range_name_the_element() {
        let ok = two_link("");
        for (from, to, words) in [
            ("<mass value=\"1\"", "<mass value=\"-1\"", "mass -1"),
            ("<mass value=\"1\"", "<mass value=\"NaN\"", "mass NaN"),
            ("ixx=\"0.01\"", "ixx=\"1\"", "triangle inequality"),
            ("ixx=\"0.01\"", "ixx=\"-0.01\"", "principal moment"),
            (
                "xyz=\"0 0 0.5\"",
                "xyz=\"1e308 0 0.5\"",
                "joint 'j2': origin xyz 1e308",
            ),
            ("effort=\"10\"", "effort=\"1e300\"", "limit effort 1e300"),
            (
                "<link name=\"l2\">",
                "<link name=\"l1\">",
                "two links are named 'l1'",
            ),
        ] {
            assert!(ok.contains(from), "{from}");
            let e = parse_str(&ok.replacen(from, to, 1))
                .unwrap_err()
                .to_string();
            assert!(e.contains(words), "{to}: {e}");
        }
        let e = parse_str(&ok.replacen("name=\"j2\"", "name=\"j1\"", 1)).unwrap_err();
        assert!(e.to_string().contains("two joints are named 'j1'"), "{e}");
    }

    #[test]
    fn eigenvalues_of_symmetric_matrices() {
        let e = symmetric_eigenvalues([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 5.0]]);
        for (got, want) in e.iter().zip([1.0, 3.0, 5.0]) {
            assert!((got - want).abs() < 1e-12, "{e:?}");
        }
        assert_eq!(
            symmetric_eigenvalues([[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]),
            [1.0, 2.0, 3.0]
        );
    }
}
