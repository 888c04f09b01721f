//! Serial chains read from URDF robot descriptions (parsing by the `urdf-rs` crate), as
//! [`rbd::Model`]s.
//!
//! ```no_run
//! use sensitivity_tubes::rbd::{self, urdf};
//! let model = urdf::load_chain("data/ur10e.urdf", None, None)?; // base_link → tool0
//! let params = model.parameters::<6>()?;
//! let mut data = rbd::Data::<f64, 6>::new();
//! let g = rbd::gravity(&model, &mut data, &params, &[0.0; 6]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Semantics (those of Pinocchio's `buildModelFromUrdf` + `buildReducedModel`)
//!
//! * **Root and tip.** The chain runs from the link `root` (default: the URDF's root link) to
//!   the link `tip` (default: the only leaf of `root`'s subtree; [`UrdfError::AmbiguousTip`],
//!   naming the leaves, when the subtree branches). The tip must lie below the root.
//! * **Joints.** The chain's joints are the moving joints on the path root → tip, in that
//!   order: `revolute`, `continuous` (a revolute joint without position limits) and
//!   `prismatic`. A fixed joint on the path is composed into the placement of the next moving
//!   joint, or into the tip placement after the last one. A `<mimic>` joint on the path is
//!   refused ([`UrdfError::MimicInChain`]); `floating`, `planar` (and `spherical`) joints are
//!   refused anywhere in the tree ([`UrdfError::UnsupportedJoint`]).
//! * **Locked joints.** Every joint off the path, whatever its type (a `<mimic>` one
//!   included, e.g. the Panda's fingers), is locked at `q = 0`: its subtree is rigidly
//!   attached to the link it hangs from, at the joint's `origin`.
//! * **Bodies.** Body `i` of the model, in link frame `i` (the frame of moving joint `i`'s
//!   child link), is that link's `<inertial>` plus every link rigidly attached to it: its
//!   fixed descendants and the subtrees of locked joints, each `<inertial>` (mass, centre of
//!   mass at the inertial `origin`'s `xyz`, tensor about the centre of mass in the axes of
//!   the inertial frame, rotated by its `rpy`) carried into link frame `i` by
//!   [`rbd::Inertia::transformed`] and summed by [`rbd::Inertia::add`]. A body with neither
//!   mass nor inertia is refused ([`UrdfError::MissingInertia`]). Links fixed to the root
//!   (before the first moving joint) and links above the root are welded to the ground and
//!   take no part in the dynamics.
//! * **Numbers.** `origin` = translation `xyz`, then rotation `Rz(yaw)·Ry(pitch)·Rx(roll)` of
//!   `rpy` ([`rbd::Placement::from_xyz_rpy`]). The joint axis is normalised (zero:
//!   [`UrdfError::ZeroAxis`]; the URDF default is `1 0 0`). Limits: `effort` →
//!   [`rbd::JointLimits::effort`], `velocity` → [`rbd::JointLimits::velocity`] (0 or absent
//!   → infinite), `lower`/`upper` for revolute and prismatic joints (infinite for continuous
//!   ones, and for a joint without `<limit>`, which `urdf-rs` reads as all zeros);
//!   `<dynamics damping friction>` → [`rbd::Joint::damping`], [`rbd::Joint::friction`];
//!   armature 0 (set it with [`rbd::Model::with_armature`]). Pinocchio reads damping and
//!   friction too but leaves them out of its `rnea` and `aba`; [`rbd::rnea`] includes them
//!   (see [`rbd`]'s conventions). Any NaN or infinity in an `origin`, axis, `<inertial>` or
//!   `<dynamics>` that enters the model, and any NaN in a `<limit>` (an infinite limit is no
//!   limit), is refused ([`UrdfError::NonFinite`], naming the element). Gravity
//!   `(0, 0, −9.81)` m/s² in the root frame ([`rbd::GRAVITY`]).
//!
//! Joint and link names are kept in the model ([`rbd::Model::links`], [`rbd::Joint::name`]).
//! No input makes the loader panic or overflow the stack: every malformed description
//! (XML nested deeper than 200 levels included) is an [`UrdfError`].

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use super::{Inertia, JointKind, JointLimits, Placement};
use crate::rbd;

/// Why a URDF description could not be turned into a serial chain.
#[derive(Debug, Clone, PartialEq)]
pub enum UrdfError {
    /// The file could not be read.
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error kind.
        kind: std::io::ErrorKind,
    },
    /// The text is not a well-formed URDF (XML syntax, missing attribute, unparsable number).
    Parse {
        /// The parser's message.
        message: String,
    },
    /// Two links or two joints share a name.
    DuplicateName {
        /// `"link"` or `"joint"`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a parent or child link that the description does not have.
    DanglingJoint {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// A link is the child of several joints.
    MultipleParents {
        /// The link.
        link: String,
        /// The joints that have it as child.
        joints: Vec<String>,
    },
    /// Several links have no parent joint (the description is a forest, not a tree).
    MultipleRoots {
        /// The parentless links.
        roots: Vec<String>,
    },
    /// The joints form a loop through this link (or every link has a parent).
    Cycle {
        /// A link on or below the loop.
        link: String,
    },
    /// A root or tip link that the description does not have.
    UnknownLink {
        /// The name asked for.
        name: String,
    },
    /// The tip is not below the root.
    NotBelowRoot {
        /// The root link.
        root: String,
        /// The tip link.
        tip: String,
    },
    /// No tip was given and the root's subtree has several leaves.
    AmbiguousTip {
        /// The leaves (links without child joints) below the root.
        leaves: Vec<String>,
    },
    /// The path from the root to the tip has no moving joint.
    NoMovingJoint {
        /// The root link.
        root: String,
        /// The tip link.
        tip: String,
    },
    /// A joint type the chain cannot represent (`floating`, `planar`, `spherical`), anywhere
    /// in the tree.
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A `<mimic>` joint on the chain (its coordinate would not be independent).
    MimicInChain {
        /// The joint.
        joint: String,
    },
    /// A moving link whose body, with everything rigidly attached to it, has neither mass
    /// nor inertia.
    MissingInertia {
        /// The link moved by the joint.
        link: String,
    },
    /// A number that enters the model is NaN or infinite.
    NonFinite {
        /// The element, e.g. `joint 'elbow_joint' origin`.
        element: String,
        /// The attribute, e.g. `xyz`.
        what: &'static str,
    },
    /// A joint axis of zero length.
    ZeroAxis {
        /// The joint.
        joint: String,
    },
    /// The chain was built but [`rbd::Model::new`] refused it (e.g. a negative mass or
    /// damping, or `lower > upper`).
    Model(crate::error::Error),
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UrdfError::Io { path, kind } => {
                write!(f, "could not read URDF file {}: {kind}", path.display())
            }
            UrdfError::Parse { message } => write!(f, "invalid URDF: {message}"),
            UrdfError::DuplicateName { what, name } => {
                write!(f, "URDF has two {what}s named '{name}'")
            }
            UrdfError::DanglingJoint { joint, link } => {
                write!(
                    f,
                    "joint '{joint}' refers to link '{link}', which does not exist"
                )
            }
            UrdfError::MultipleParents { link, joints } => write!(
                f,
                "link '{link}' is the child of several joints ({})",
                quoted(joints)
            ),
            UrdfError::MultipleRoots { roots } => write!(
                f,
                "URDF is not a tree: several links have no parent ({})",
                quoted(roots)
            ),
            UrdfError::Cycle { link } => {
                write!(
                    f,
                    "URDF is not a tree: the joints form a loop at link '{link}'"
                )
            }
            UrdfError::UnknownLink { name } => write!(f, "URDF has no link named '{name}'"),
            UrdfError::NotBelowRoot { root, tip } => {
                write!(f, "tip link '{tip}' is not below root link '{root}'")
            }
            UrdfError::AmbiguousTip { leaves } => write!(
                f,
                "the tree branches: choose a tip among its leaves ({})",
                quoted(leaves)
            ),
            UrdfError::NoMovingJoint { root, tip } => write!(
                f,
                "no moving joint between root link '{root}' and tip link '{tip}'"
            ),
            UrdfError::UnsupportedJoint { joint, kind } => write!(
                f,
                "joint '{joint}' is {kind}: only revolute, continuous, prismatic and fixed \
                 joints are supported"
            ),
            UrdfError::MimicInChain { joint } => write!(
                f,
                "joint '{joint}' on the chain is a <mimic> joint (its coordinate is not \
                 independent)"
            ),
            UrdfError::MissingInertia { link } => write!(
                f,
                "link '{link}' is moved by a joint but has no mass and no inertia (with the \
                 links fixed to it)"
            ),
            UrdfError::NonFinite { element, what } => {
                write!(f, "{element}: {what} must be finite (got NaN or infinity)")
            }
            UrdfError::ZeroAxis { joint } => write!(f, "joint '{joint}' has a zero axis"),
            UrdfError::Model(e) => write!(f, "the chain is not a valid model: {e}"),
        }
    }
}

impl std::error::Error for UrdfError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            UrdfError::Model(e) => Some(e),
            _ => None,
        }
    }
}

impl From<crate::error::Error> for UrdfError {
    fn from(e: crate::error::Error) -> Self {
        UrdfError::Model(e)
    }
}

fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("'{n}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The serial chain from `root` to `tip` of the URDF file at `path` (see the module docs for
/// the semantics and the defaults of `None`).
pub fn load_chain(
    path: impl AsRef<Path>,
    root: Option<&str>,
    tip: Option<&str>,
) -> Result<rbd::Model, UrdfError> {
    Description::load(path)?.chain(root, tip)
}

/// The serial chain from `root` to `tip` of the URDF text `xml` (see the module docs).
pub fn parse_chain(
    xml: &str,
    root: Option<&str>,
    tip: Option<&str>,
) -> Result<rbd::Model, UrdfError> {
    Description::parse(xml)?.chain(root, tip)
}

/// The leaves (links without child joints) of the URDF text `xml`, in document order: the
/// possible tips of a chain from its root link.
pub fn leaves(xml: &str) -> Result<Vec<String>, UrdfError> {
    Description::parse(xml)?.leaves(None)
}

// ---------------------------------------------------------------------------------------------
// The parsed tree.

/// The URDF joint type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Revolute,
    Continuous,
    Prismatic,
    Fixed,
}

impl Kind {
    fn moving(self) -> Option<JointKind> {
        match self {
            Kind::Revolute | Kind::Continuous => Some(JointKind::Revolute),
            Kind::Prismatic => Some(JointKind::Prismatic),
            Kind::Fixed => None,
        }
    }
}

#[derive(Debug, Clone)]
struct Origin {
    xyz: [f64; 3],
    rpy: [f64; 3],
}

impl Origin {
    fn of(p: &urdf_rs::Pose) -> Self {
        Self {
            xyz: p.xyz.0,
            rpy: p.rpy.0,
        }
    }
    fn placement(&self, element: impl Fn() -> String) -> Result<Placement, UrdfError> {
        finite(&self.xyz, &element, "xyz")?;
        finite(&self.rpy, &element, "rpy")?;
        Ok(Placement::from_xyz_rpy(self.xyz, self.rpy))
    }
}

#[derive(Debug, Clone)]
struct LinkData {
    name: String,
    origin: Origin,
    mass: f64,
    /// `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` about the centre of mass, inertial-frame axes.
    inertia: [f64; 6],
}

#[derive(Debug, Clone)]
struct JointData {
    name: String,
    kind: Kind,
    parent: usize,
    child: usize,
    origin: Origin,
    axis: [f64; 3],
    lower: f64,
    upper: f64,
    effort: f64,
    velocity: f64,
    damping: f64,
    friction: f64,
    mimic: bool,
}

/// A parsed and checked URDF kinematic tree, from which any number of chains can be
/// extracted ([`Description::chain`]) without parsing again.
#[derive(Debug, Clone)]
pub struct Description {
    name: String,
    links: Vec<LinkData>,
    joints: Vec<JointData>,
    /// Index of each link by name.
    by_name: HashMap<String, usize>,
    /// The joint whose child each link is (`None` for the root).
    parent_joint: Vec<Option<usize>>,
    /// The joints whose parent each link is, in document order.
    child_joints: Vec<Vec<usize>>,
    root: usize,
}

impl Description {
    /// Reads and checks the URDF file at `path` (see [`Description::parse`]).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, UrdfError> {
        let path = path.as_ref();
        let xml = std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
            path: path.to_path_buf(),
            kind: e.kind(),
        })?;
        Self::parse(&xml)
    }

    /// Parses the URDF text `xml` and checks that its links and joints form one tree of
    /// supported joints ([`UrdfError::UnsupportedJoint`] for `floating`, `planar` and
    /// `spherical` joints). Numbers are checked when a chain is extracted.
    pub fn parse(xml: &str) -> Result<Self, UrdfError> {
        // The parser is a dependency: make sure that no input can crash through it. Its
        // recursion overflows the stack on deeply nested XML, so that is refused first.
        if nested_deeper_than(xml, MAX_NESTING) {
            return Err(UrdfError::Parse {
                message: format!("XML elements nested deeper than {MAX_NESTING} levels"),
            });
        }
        let parsed = std::panic::catch_unwind(|| urdf_rs::read_from_string(xml)).map_err(|_| {
            UrdfError::Parse {
                message: "the URDF parser failed on this input".into(),
            }
        })?;
        let robot = parsed.map_err(|e| UrdfError::Parse {
            message: e.to_string(),
        })?;
        Self::from_robot(&robot)
    }

    fn from_robot(robot: &urdf_rs::Robot) -> Result<Self, UrdfError> {
        if robot.links.is_empty() {
            return Err(UrdfError::Parse {
                message: "the robot has no <link>".into(),
            });
        }
        let mut by_name = HashMap::with_capacity(robot.links.len());
        let mut links = Vec::with_capacity(robot.links.len());
        for (i, l) in robot.links.iter().enumerate() {
            if by_name.insert(l.name.clone(), i).is_some() {
                return Err(UrdfError::DuplicateName {
                    what: "link",
                    name: l.name.clone(),
                });
            }
            let it = &l.inertial;
            let t = &it.inertia;
            links.push(LinkData {
                name: l.name.clone(),
                origin: Origin::of(&it.origin),
                mass: it.mass.value,
                inertia: [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz],
            });
        }
        let n = links.len();
        let mut joint_names = HashMap::with_capacity(robot.joints.len());
        let mut joints = Vec::with_capacity(robot.joints.len());
        let mut parent_joint: Vec<Option<usize>> = vec![None; n];
        let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, j) in robot.joints.iter().enumerate() {
            if joint_names.insert(j.name.clone(), k).is_some() {
                return Err(UrdfError::DuplicateName {
                    what: "joint",
                    name: j.name.clone(),
                });
            }
            use urdf_rs::JointType as T;
            let kind = match j.joint_type {
                T::Revolute => Kind::Revolute,
                T::Continuous => Kind::Continuous,
                T::Prismatic => Kind::Prismatic,
                T::Fixed => Kind::Fixed,
                T::Floating | T::Planar | T::Spherical => {
                    return Err(UrdfError::UnsupportedJoint {
                        joint: j.name.clone(),
                        kind: format!("{:?}", j.joint_type).to_lowercase(),
                    });
                }
            };
            let link = |name: &str| {
                by_name
                    .get(name)
                    .copied()
                    .ok_or_else(|| UrdfError::DanglingJoint {
                        joint: j.name.clone(),
                        link: name.to_string(),
                    })
            };
            let parent = link(&j.parent.link)?;
            let child = link(&j.child.link)?;
            if parent == child {
                return Err(UrdfError::Cycle {
                    link: j.child.link.clone(),
                });
            }
            if let Some(other) = parent_joint[child] {
                let other: &JointData = &joints[other];
                return Err(UrdfError::MultipleParents {
                    link: j.child.link.clone(),
                    joints: vec![other.name.clone(), j.name.clone()],
                });
            }
            parent_joint[child] = Some(k);
            child_joints[parent].push(k);
            let lim = &j.limit;
            let (damping, friction) = j
                .dynamics
                .as_ref()
                .map_or((0.0, 0.0), |d| (d.damping, d.friction));
            joints.push(JointData {
                name: j.name.clone(),
                kind,
                parent,
                child,
                origin: Origin::of(&j.origin),
                axis: j.axis.xyz.0,
                lower: lim.lower,
                upper: lim.upper,
                effort: lim.effort,
                velocity: lim.velocity,
                damping,
                friction,
                mimic: j.mimic.is_some(),
            });
        }
        let roots: Vec<usize> = (0..n).filter(|&i| parent_joint[i].is_none()).collect();
        let root = match roots.as_slice() {
            [] => {
                return Err(UrdfError::Cycle {
                    link: links[0].name.clone(),
                });
            }
            [r] => *r,
            _ => {
                return Err(UrdfError::MultipleRoots {
                    roots: roots.iter().map(|&i| links[i].name.clone()).collect(),
                });
            }
        };
        let desc = Self {
            name: robot.name.clone(),
            links,
            joints,
            by_name,
            parent_joint,
            child_joints,
            root,
        };
        // with one parent per link and one root, the links not reached from the root hang on
        // a loop
        let mut reached = vec![false; n];
        for i in desc.subtree(root, None) {
            reached[i] = true;
        }
        if let Some(i) = reached.iter().position(|r| !r) {
            return Err(UrdfError::Cycle {
                link: desc.links[i].name.clone(),
            });
        }
        Ok(desc)
    }

    /// The robot's name (`<robot name>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The URDF's root link (the default root of a chain).
    pub fn root_link(&self) -> &str {
        &self.links[self.root].name
    }

    /// The link names, in document order.
    pub fn link_names(&self) -> Vec<String> {
        self.links.iter().map(|l| l.name.clone()).collect()
    }

    /// The leaves (links without child joints) of the subtree of `root` (default: the URDF's
    /// root link), in document order: the possible tips of a chain from `root`.
    pub fn leaves(&self, root: Option<&str>) -> Result<Vec<String>, UrdfError> {
        let root = match root {
            Some(r) => self.link(r)?,
            None => self.root,
        };
        let mut leaves: Vec<usize> = self
            .subtree(root, None)
            .into_iter()
            .filter(|&i| self.child_joints[i].is_empty())
            .collect();
        leaves.sort_unstable();
        Ok(leaves.iter().map(|&i| self.links[i].name.clone()).collect())
    }

    fn link(&self, name: &str) -> Result<usize, UrdfError> {
        self.by_name
            .get(name)
            .copied()
            .ok_or_else(|| UrdfError::UnknownLink { name: name.into() })
    }

    /// The links of the subtree of `top` (itself included), not descending through the joint
    /// `skip` (iterative: no recursion on deep trees).
    fn subtree(&self, top: usize, skip: Option<usize>) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![top];
        while let Some(l) = stack.pop() {
            out.push(l);
            for &j in self.child_joints[l].iter().rev() {
                if Some(j) != skip {
                    stack.push(self.joints[j].child);
                }
            }
        }
        out
    }

    /// The serial chain from link `root` (default: the URDF's root link) to link `tip`
    /// (default: the only leaf below `root`), as a [`rbd::Model`] (see the module docs).
    pub fn chain(&self, root: Option<&str>, tip: Option<&str>) -> Result<rbd::Model, UrdfError> {
        let root = match root {
            Some(r) => self.link(r)?,
            None => self.root,
        };
        let tip = match tip {
            Some(t) => self.link(t)?,
            None => {
                let leaves = self.leaves(Some(&self.links[root].name))?;
                match leaves.as_slice() {
                    [one] => self.link(one)?,
                    _ => return Err(UrdfError::AmbiguousTip { leaves }),
                }
            }
        };
        let (root_name, tip_name) = (&self.links[root].name, &self.links[tip].name);
        // the joints from the root to the tip
        let mut path = Vec::new();
        let mut at = tip;
        while at != root {
            match self.parent_joint[at] {
                Some(j) => {
                    path.push(j);
                    at = self.joints[j].parent;
                }
                None => {
                    return Err(UrdfError::NotBelowRoot {
                        root: root_name.clone(),
                        tip: tip_name.clone(),
                    });
                }
            }
        }
        path.reverse();
        let moving: Vec<usize> = path
            .iter()
            .copied()
            .filter(|&j| self.joints[j].kind.moving().is_some())
            .collect();
        if moving.is_empty() {
            return Err(UrdfError::NoMovingJoint {
                root: root_name.clone(),
                tip: tip_name.clone(),
            });
        }
        for &j in &moving {
            if self.joints[j].mimic {
                return Err(UrdfError::MimicInChain {
                    joint: self.joints[j].name.clone(),
                });
            }
        }
        // placements: fixed joints composed into the next moving joint (or the tip)
        let mut pending = Placement::IDENTITY;
        let mut joints = Vec::with_capacity(moving.len());
        for &j in &path {
            let x = self.joint_placement(j)?;
            let jd = &self.joints[j];
            match jd.kind.moving() {
                None => pending = pending.then(&x),
                Some(kind) => {
                    joints.push(self.joint(j, kind, pending.then(&x))?);
                    pending = Placement::IDENTITY;
                }
            }
        }
        let tip_placement = pending;
        // bodies: each moving link with everything rigidly attached to it
        let mut bodies = Vec::with_capacity(moving.len());
        let mut links = Vec::with_capacity(moving.len());
        for (k, &j) in moving.iter().enumerate() {
            let link = self.joints[j].child;
            let body = self.rigid_body(link, moving.get(k + 1).copied())?;
            if body.mass == 0.0 && body.inertia.iter().all(|&v| v == 0.0) {
                return Err(UrdfError::MissingInertia {
                    link: self.links[link].name.clone(),
                });
            }
            bodies.push(body);
            links.push(self.links[link].name.clone());
        }
        Ok(rbd::Model::new(
            self.name.clone(),
            root_name.clone(),
            tip_name.clone(),
            links,
            joints,
            bodies,
            tip_placement,
        )?)
    }

    fn joint_placement(&self, j: usize) -> Result<Placement, UrdfError> {
        let name = &self.joints[j].name;
        self.joints[j]
            .origin
            .placement(|| format!("joint '{name}' origin"))
    }

    /// The chain joint of URDF joint `j` at `placement` (fixed joints above it composed in).
    fn joint(
        &self,
        j: usize,
        kind: JointKind,
        placement: Placement,
    ) -> Result<rbd::Joint, UrdfError> {
        let jd = &self.joints[j];
        let name = &jd.name;
        let element = |what: &'static str| move || format!("joint '{name}' {what}");
        finite(&jd.axis, &element("axis"), "xyz")?;
        let scale = jd.axis.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 {
            return Err(UrdfError::ZeroAxis {
                joint: name.clone(),
            });
        }
        let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        // scaled first only where the squares would under- or overflow
        let a = if (1e-100..1e100).contains(&norm(jd.axis)) {
            jd.axis
        } else {
            jd.axis.map(|v| v / scale)
        };
        let n = norm(a);
        let axis = a.map(|v| v / n);
        let lim = element("limit");
        for (v, what) in [
            (jd.lower, "lower"),
            (jd.upper, "upper"),
            (jd.effort, "effort"),
            (jd.velocity, "velocity"),
        ] {
            if v.is_nan() {
                return Err(UrdfError::NonFinite {
                    element: lim(),
                    what,
                });
            }
        }
        let dynamics = element("dynamics");
        finite(&[jd.damping], &dynamics, "damping")?;
        finite(&[jd.friction], &dynamics, "friction")?;
        // urdf-rs reads a missing <limit> as all zeros
        let no_limit = jd.lower == 0.0 && jd.upper == 0.0 && jd.effort == 0.0 && jd.velocity == 0.0;
        let positions = jd.kind != Kind::Continuous && !no_limit;
        let unbounded = |v: f64| if v == 0.0 { f64::INFINITY } else { v };
        let default = JointLimits::default();
        Ok(rbd::Joint {
            name: name.clone(),
            kind,
            placement,
            axis,
            limits: JointLimits {
                lower: if positions { jd.lower } else { default.lower },
                upper: if positions { jd.upper } else { default.upper },
                velocity: unbounded(jd.velocity),
                effort: unbounded(jd.effort),
            },
            damping: jd.damping,
            friction: jd.friction,
            armature: 0.0,
        })
    }

    /// The body of `link` in its own frame with every link rigidly attached to it: all its
    /// descendants except through the joint `next` (the next chain joint), other joints
    /// locked at `q = 0`.
    fn rigid_body(&self, link: usize, next: Option<usize>) -> Result<Inertia, UrdfError> {
        let mut body = Inertia::ZERO;
        let mut stack = vec![(link, Placement::IDENTITY)];
        while let Some((l, x)) = stack.pop() {
            body = body.add(&self.inertial(l)?.transformed(&x));
            for &j in self.child_joints[l].iter().rev() {
                if Some(j) != next {
                    stack.push((self.joints[j].child, x.then(&self.joint_placement(j)?)));
                }
            }
        }
        Ok(body)
    }

    /// Link `l`'s `<inertial>` in the link frame.
    fn inertial(&self, l: usize) -> Result<Inertia, UrdfError> {
        let ld = &self.links[l];
        let name = &ld.name;
        let x = ld
            .origin
            .placement(|| format!("link '{name}' inertial origin"))?;
        let element = || format!("link '{name}' inertial");
        finite(&[ld.mass], &element, "mass")?;
        finite(&ld.inertia, &element, "inertia")?;
        Ok(Inertia {
            mass: ld.mass,
            com: [0.0; 3],
            inertia: ld.inertia,
        }
        .transformed(&x))
    }
}

fn finite(v: &[f64], element: &impl Fn() -> String, what: &'static str) -> Result<(), UrdfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(UrdfError::NonFinite {
            element: element(),
            what,
        })
    }
}

/// The deepest element nesting accepted (a URDF needs about 6 levels).
const MAX_NESTING: usize = 200;

/// Whether the elements of `xml` nest deeper than `limit` levels: a conservative scan of the
/// tags (comments, CDATA sections, processing instructions and declarations skipped, quoted
/// attribute values honoured) that never counts fewer open elements than an XML parser.
fn nested_deeper_than(xml: &str, limit: usize) -> bool {
    let b = xml.as_bytes();
    let find = |from: usize, pat: &[u8]| -> usize {
        b[from..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map_or(b.len(), |k| from + k + pat.len())
    };
    let mut depth = 0usize;
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<!--") {
            i = find(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(i + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            i = find(i + 2, b">");
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = find(i + 2, b">");
        } else {
            // a start tag: up to its '>' outside quotes
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                let c = b[j];
                match quote {
                    Some(q) if c == q => quote = None,
                    Some(_) => {}
                    None if c == b'"' || c == b'\'' => quote = Some(c),
                    None if c == b'>' => break,
                    None => {}
                }
                j += 1;
            }
            if !(j < b.len() && b[j - 1] == b'/') {
                depth += 1;
                if depth > limit {
                    return true;
                }
            }
            i = j + 1;
        }
    }
    false
}
