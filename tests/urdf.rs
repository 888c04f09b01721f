//! URDF loader: error cases, folding of fixed and locked links, the dynamics of general chains
//! (prismatic joints, unaligned axes) against independent checks, the shipped UR10e URDF
//! against the hand-coded DH model, and golden values computed by Pinocchio.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Rotation3, SMatrix, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sensitivity_tubes::rbd::dh;
use sensitivity_tubes::rbd::urdf::{self, Description, UrdfError};
use sensitivity_tubes::rbd::{self, Data, Inertia, JointKind, Model};
use sensitivity_tubes::robots::ur;
use serde_json::Value;

// ---------------------------------------------------------------------------------------------
// Small URDF builder.

fn robot(parts: &[String]) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"test\">\n{}\n</robot>\n",
        parts.join("\n")
    )
}

fn empty_link(name: &str) -> String {
    format!("<link name=\"{name}\"/>")
}

/// A link with an inertial (`inertia` = `[ixx, ixy, ixz, iyy, iyz, izz]`).
fn link(name: &str, mass: f64, xyz: [f64; 3], rpy: [f64; 3], inertia: [f64; 6]) -> String {
    let [xx, xy, xz, yy, yz, zz] = inertia;
    format!(
        "<link name=\"{name}\"><inertial><origin xyz=\"{} {} {}\" rpy=\"{} {} {}\"/>\
         <mass value=\"{mass}\"/><inertia ixx=\"{xx}\" ixy=\"{xy}\" ixz=\"{xz}\" iyy=\"{yy}\" \
         iyz=\"{yz}\" izz=\"{zz}\"/></inertial></link>",
        xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]
    )
}

/// A simple massive link.
fn body(name: &str) -> String {
    link(
        name,
        1.0,
        [0.1, 0.0, 0.05],
        [0.0; 3],
        [0.01, 0.0, 0.0, 0.02, 0.0, 0.03],
    )
}

/// A joint; `extra` is inner XML (axis, limit, dynamics, mimic).
fn joint(name: &str, kind: &str, parent: &str, child: &str, origin: &str, extra: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/>\
         <child link=\"{child}\"/><origin {origin}/>{extra}</joint>"
    )
}

const LIMIT: &str = "<limit lower=\"-3\" upper=\"3\" effort=\"50\" velocity=\"2\"/>";

fn rev(name: &str, parent: &str, child: &str) -> String {
    joint(
        name,
        "revolute",
        parent,
        child,
        "xyz=\"0 0 0.2\" rpy=\"0 0 0\"",
        &format!("<axis xyz=\"0 0 1\"/>{LIMIT}"),
    )
}

/// The parts of base –j1→ l1 –j2→ l2 (revolute about z), to edit by index:
/// `[base, l1, l2, j1, j2]`.
fn two_joints() -> Vec<String> {
    vec![
        empty_link("base"),
        body("l1"),
        body("l2"),
        rev("j1", "base", "l1"),
        rev("j2", "l1", "l2"),
    ]
}

fn parse_err(xml: &str, root: Option<&str>, tip: Option<&str>) -> UrdfError {
    match urdf::parse_chain(xml, root, tip) {
        Ok(m) => panic!("expected an error, got a model of {} joints", m.dof()),
        Err(e) => e,
    }
}

// ---------------------------------------------------------------------------------------------
// 1. Errors.

#[test]
fn a_valid_two_joint_chain_loads() {
    let xml = robot(&two_joints());
    let m = urdf::parse_chain(&xml, None, None).expect("valid chain");
    assert_eq!(m.dof(), 2);
    assert_eq!(m.name(), "test");
    assert_eq!(m.root(), "base");
    assert_eq!(m.tip(), "l2");
    assert_eq!(m.links(), ["l1", "l2"]);
    assert_eq!(urdf::leaves(&xml).unwrap(), ["l2"]);
    let d = Description::parse(&xml).unwrap();
    assert_eq!(d.root_link(), "base");
    assert_eq!(d.leaves(Some("l1")).unwrap(), ["l2"]);
    // a chain from a moving link: the links above it are welded to the ground
    let m = d.chain(Some("l1"), None).unwrap();
    assert_eq!(m.dof(), 1);
    assert_eq!(m.joints()[0].name, "j2");
}

#[test]
fn mimic_joint_in_the_chain_is_refused() {
    let mut p = two_joints();
    p[4] = joint(
        "j2",
        "revolute",
        "l1",
        "l2",
        "xyz=\"0 0 0.2\"",
        &format!("<axis xyz=\"0 0 1\"/>{LIMIT}<mimic joint=\"j1\" multiplier=\"2\"/>"),
    );
    let e = parse_err(&robot(&p), None, None);
    assert_eq!(e, UrdfError::MimicInChain { joint: "j2".into() });
    assert!(e.to_string().contains("'j2'"), "{e}");
}

#[test]
fn mimic_joint_off_the_chain_is_locked() {
    let mut p = two_joints();
    p.push(body("side"));
    p.push(joint(
        "js",
        "prismatic",
        "l1",
        "side",
        "xyz=\"0 0.1 0\"",
        &format!("<axis xyz=\"0 1 0\"/>{LIMIT}<mimic joint=\"j1\"/>"),
    ));
    let xml = robot(&p);
    let e = parse_err(&xml, None, None);
    assert_eq!(
        e,
        UrdfError::AmbiguousTip {
            leaves: vec!["l2".into(), "side".into()]
        }
    );
    let m = urdf::parse_chain(&xml, None, Some("l2")).expect("locked mimic joint");
    assert_eq!(m.dof(), 2);
    // the side link (1 kg) is folded into l1's body
    assert!((m.bodies()[0].mass - 2.0).abs() < 1e-15);
}

#[test]
fn floating_and_planar_joints_are_refused_anywhere() {
    for kind in ["floating", "planar"] {
        let mut p = two_joints();
        p.push(body("side"));
        // off the chain, on a branch that is not even needed
        p.push(joint("odd", kind, "l1", "side", "xyz=\"0 0 0\"", ""));
        let e = parse_err(&robot(&p), None, Some("l2"));
        assert_eq!(
            e,
            UrdfError::UnsupportedJoint {
                joint: "odd".into(),
                kind: kind.into()
            }
        );
        let msg = e.to_string();
        assert!(msg.contains("'odd'") && msg.contains(kind), "{msg}");
    }
}

#[test]
fn a_moving_link_without_inertia_is_refused() {
    let mut p = two_joints();
    p[2] = empty_link("l2");
    let e = parse_err(&robot(&p), None, None);
    assert_eq!(e, UrdfError::MissingInertia { link: "l2".into() });
    assert!(e.to_string().contains("'l2'"), "{e}");
    // a massless link that carries a fixed massive one is fine
    p.push(body("l2_mass"));
    p.push(joint("fx", "fixed", "l2", "l2_mass", "xyz=\"0 0 0.1\"", ""));
    let m = urdf::parse_chain(&robot(&p), None, None).expect("mass folded in");
    assert_eq!(m.tip(), "l2_mass");
    assert!((m.bodies()[1].mass - 1.0).abs() < 1e-15);
    assert!((m.bodies()[1].com[2] - 0.15).abs() < 1e-15);
}

#[test]
fn non_finite_numbers_are_refused_with_their_element() {
    let mut p = two_joints();
    p[4] = joint(
        "j2",
        "revolute",
        "l1",
        "l2",
        "xyz=\"0 NaN 0.2\" rpy=\"0 0 0\"",
        &format!("<axis xyz=\"0 0 1\"/>{LIMIT}"),
    );
    let e = parse_err(&robot(&p), None, None);
    match &e {
        UrdfError::NonFinite { element, what } => {
            assert!(element.contains("joint 'j2'") && element.contains("origin"));
            assert_eq!(*what, "xyz");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    assert!(e.to_string().contains("'j2'"), "{e}");

    let mut p = two_joints();
    p[1] = link(
        "l1",
        1.0,
        [0.0; 3],
        [0.0, f64::INFINITY, 0.0],
        [0.01, 0.0, 0.0, 0.01, 0.0, 0.01],
    );
    match parse_err(&robot(&p), None, None) {
        UrdfError::NonFinite { element, what } => {
            assert!(element.contains("link 'l1'"), "{element}");
            assert_eq!(what, "rpy");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    let mut p = two_joints();
    p[2] = link(
        "l2",
        f64::NAN,
        [0.0; 3],
        [0.0; 3],
        [0.01, 0.0, 0.0, 0.01, 0.0, 0.01],
    );
    match parse_err(&robot(&p), None, None) {
        UrdfError::NonFinite { element, what } => {
            assert!(element.contains("link 'l2'"), "{element}");
            assert_eq!(what, "mass");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    let mut p = two_joints();
    p[3] = joint(
        "j1",
        "revolute",
        "base",
        "l1",
        "xyz=\"0 0 0\"",
        &format!("<axis xyz=\"0 0 1\"/>{LIMIT}<dynamics damping=\"nan\" friction=\"0\"/>"),
    );
    match parse_err(&robot(&p), None, None) {
        UrdfError::NonFinite { element, what } => {
            assert!(element.contains("joint 'j1'"), "{element}");
            assert_eq!(what, "damping");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

#[test]
fn unknown_root_or_tip_is_refused() {
    let xml = robot(&two_joints());
    let e = parse_err(&xml, None, Some("nowhere"));
    assert_eq!(
        e,
        UrdfError::UnknownLink {
            name: "nowhere".into()
        }
    );
    assert!(e.to_string().contains("'nowhere'"), "{e}");
    let e = parse_err(&xml, Some("ground"), None);
    assert_eq!(
        e,
        UrdfError::UnknownLink {
            name: "ground".into()
        }
    );
}

#[test]
fn a_root_that_is_not_above_the_tip_is_refused() {
    let mut p = two_joints();
    p.push(body("side"));
    p.push(rev("js", "l1", "side"));
    let xml = robot(&p);
    for (root, tip) in [("l2", "l1"), ("side", "l2")] {
        let e = parse_err(&xml, Some(root), Some(tip));
        assert_eq!(
            e,
            UrdfError::NotBelowRoot {
                root: root.into(),
                tip: tip.into()
            }
        );
        let msg = e.to_string();
        assert!(msg.contains(root) && msg.contains(tip), "{msg}");
    }
}

#[test]
fn a_branching_tree_without_tip_names_both_leaves() {
    let mut p = two_joints();
    p.push(body("left"));
    p.push(body("right"));
    p.push(rev("jl", "l2", "left"));
    p.push(rev("jr", "l2", "right"));
    let xml = robot(&p);
    let e = parse_err(&xml, None, None);
    assert_eq!(
        e,
        UrdfError::AmbiguousTip {
            leaves: vec!["left".into(), "right".into()]
        }
    );
    let msg = e.to_string();
    assert!(msg.contains("'left'") && msg.contains("'right'"), "{msg}");
    assert_eq!(urdf::leaves(&xml).unwrap(), ["left", "right"]);
    let m = urdf::parse_chain(&xml, None, Some("right")).unwrap();
    assert_eq!(m.dof(), 3);
    assert_eq!(m.joints()[2].name, "jr");
    // the other branch (a revolute joint) is locked and folded into l2's body
    assert!((m.bodies()[1].mass - 2.0).abs() < 1e-15);
}

#[test]
fn a_zero_axis_is_refused() {
    let mut p = two_joints();
    p[4] = joint(
        "j2",
        "revolute",
        "l1",
        "l2",
        "xyz=\"0 0 0.2\"",
        &format!("<axis xyz=\"0 0 0\"/>{LIMIT}"),
    );
    let e = parse_err(&robot(&p), None, None);
    assert_eq!(e, UrdfError::ZeroAxis { joint: "j2".into() });
    assert!(e.to_string().contains("'j2'"), "{e}");
}

#[test]
fn malformed_trees_and_files_are_refused() {
    // not XML
    assert!(matches!(
        parse_err("<robot name=\"x\"><link", None, None),
        UrdfError::Parse { .. }
    ));
    assert!(matches!(parse_err("", None, None), UrdfError::Parse { .. }));
    // no link
    assert!(matches!(
        parse_err("<robot name=\"x\"></robot>", None, None),
        UrdfError::Parse { .. }
    ));
    // a joint to a missing link
    let mut p = two_joints();
    p.push(rev("j3", "l2", "ghost"));
    assert_eq!(
        parse_err(&robot(&p), None, None),
        UrdfError::DanglingJoint {
            joint: "j3".into(),
            link: "ghost".into()
        }
    );
    // two parents
    let mut p = two_joints();
    p.push(rev("j3", "base", "l2"));
    assert_eq!(
        parse_err(&robot(&p), None, None),
        UrdfError::MultipleParents {
            link: "l2".into(),
            joints: vec!["j2".into(), "j3".into()]
        }
    );
    // two roots
    let mut p = two_joints();
    p.push(body("loose"));
    assert_eq!(
        parse_err(&robot(&p), None, None),
        UrdfError::MultipleRoots {
            roots: vec!["base".into(), "loose".into()]
        }
    );
    // a loop beside the tree
    let mut p = two_joints();
    p.push(body("a"));
    p.push(body("b"));
    p.push(rev("ab", "a", "b"));
    p.push(rev("ba", "b", "a"));
    assert!(matches!(
        parse_err(&robot(&p), None, None),
        UrdfError::Cycle { .. }
    ));
    // duplicate names
    let mut p = two_joints();
    p.push(body("l1"));
    assert_eq!(
        parse_err(&robot(&p), None, None),
        UrdfError::DuplicateName {
            what: "link",
            name: "l1".into()
        }
    );
    // only fixed joints between root and tip
    let mut p = two_joints();
    p.push(body("tool"));
    p.push(joint("fx", "fixed", "l2", "tool", "xyz=\"0 0 0\"", ""));
    assert_eq!(
        parse_err(&robot(&p), Some("l2"), Some("tool")),
        UrdfError::NoMovingJoint {
            root: "l2".into(),
            tip: "tool".into()
        }
    );
    // what Model::new refuses: a negative mass
    let mut p = two_joints();
    p[2] = link(
        "l2",
        -1.0,
        [0.0; 3],
        [0.0; 3],
        [0.01, 0.0, 0.0, 0.01, 0.0, 0.01],
    );
    let e = parse_err(&robot(&p), None, None);
    assert!(matches!(e, UrdfError::Model(_)), "{e:?}");
    assert!(std::error::Error::source(&e).is_some());
    // a missing file
    let e = urdf::load_chain("/nonexistent/robot.urdf", None, None).unwrap_err();
    assert!(matches!(e, UrdfError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("/nonexistent/robot.urdf"), "{e}");
}

#[test]
fn limits_and_dynamics_are_read() {
    let mut p = two_joints();
    p[3] = joint(
        "j1",
        "continuous",
        "base",
        "l1",
        "xyz=\"0 0 0\"",
        "<axis xyz=\"0 0 2\"/><limit effort=\"0\" velocity=\"3\"/>\
         <dynamics damping=\"0.7\" friction=\"0.3\"/>",
    );
    p[4] = joint(
        "j2",
        "prismatic",
        "l1",
        "l2",
        "xyz=\"0 0 0.2\"",
        "<axis xyz=\"0 -3 4\"/><limit lower=\"-0.25\" upper=\"0.5\" effort=\"80\" velocity=\"0\"/>",
    );
    let m = urdf::parse_chain(&robot(&p), None, None).unwrap();
    let (j1, j2) = (&m.joints()[0], &m.joints()[1]);
    assert_eq!(j1.kind, JointKind::Revolute);
    assert_eq!(j1.axis, [0.0, 0.0, 1.0]);
    assert_eq!(j1.limits.lower, f64::NEG_INFINITY);
    assert_eq!(j1.limits.upper, f64::INFINITY);
    assert_eq!(j1.limits.effort, f64::INFINITY);
    assert_eq!(j1.limits.velocity, 3.0);
    assert_eq!((j1.damping, j1.friction, j1.armature), (0.7, 0.3, 0.0));
    assert_eq!(j2.kind, JointKind::Prismatic);
    assert!((j2.axis[1] + 0.6).abs() < 1e-16 && (j2.axis[2] - 0.8).abs() < 1e-16);
    assert_eq!((j2.limits.lower, j2.limits.upper), (-0.25, 0.5));
    assert_eq!(
        (j2.limits.effort, j2.limits.velocity),
        (80.0, f64::INFINITY)
    );
    assert_eq!((j2.damping, j2.friction), (0.0, 0.0));
    assert_eq!(m.effort_limits(), [f64::INFINITY, 80.0]);
    assert_eq!(m.gravity, [0.0, 0.0, -9.81]);
}

#[test]
fn no_input_panics() {
    let text = std::fs::read_to_string(repo("data/panda.urdf")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut tried = 0;
    // every prefix at a stride, and random single-byte edits
    let mut inputs: Vec<String> = (0..text.len())
        .step_by(97)
        .filter(|&i| text.is_char_boundary(i))
        .map(|i| text[..i].to_string())
        .collect();
    let pool = b"<>/\"= 0.1-eNnaIif";
    for _ in 0..150 {
        let mut bytes = text.clone().into_bytes();
        for _ in 0..3 {
            let i = rng.random_range(0..bytes.len());
            bytes[i] = pool[rng.random_range(0..pool.len())];
        }
        if let Ok(s) = String::from_utf8(bytes) {
            inputs.push(s);
        }
    }
    // deeply nested XML (the parser's recursion would overflow the stack)
    for n in [250, 100_000] {
        inputs.push(format!(
            "<robot name=\"x\"><link name=\"l\">{}{}</link></robot>",
            "<visual>".repeat(n),
            "</visual>".repeat(n)
        ));
    }
    for s in &inputs {
        let _ = urdf::parse_chain(s, None, None);
        let _ = urdf::parse_chain(s, Some("panda_link3"), Some("panda_link8"));
        tried += 1;
    }
    assert!(tried > 100);
    let deep = inputs.last().unwrap();
    match urdf::parse_chain(deep, None, None) {
        Err(UrdfError::Parse { message }) => assert!(message.contains("nested"), "{message}"),
        other => panic!("expected Parse, got {other:?}"),
    }
    // a description with comments, CDATA and quoted '>' is not mistaken for a deep one
    let mut p = two_joints();
    p.push("<!-- <a><b><c> --><![CDATA[<x><y>]]><gazebo reference=\"a>b\"/>".to_string());
    urdf::parse_chain(&robot(&p), None, None).expect("comments and CDATA");
}

// ---------------------------------------------------------------------------------------------
// 2. Folding, and the dynamics of a general chain.

/// A body: mass, centre of mass and tensor (about the centre of mass) in the inertial frame.
#[derive(Clone, Copy)]
struct Body {
    mass: f64,
    xyz: [f64; 3],
    rpy: [f64; 3],
    inertia: [f64; 6],
}

impl Body {
    fn xml(&self, name: &str) -> String {
        link(name, self.mass, self.xyz, self.rpy, self.inertia)
    }
}

fn iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])),
    )
}

fn origin_of(x: &Isometry3<f64>) -> String {
    let (r, p, y) = x.rotation.euler_angles();
    let t = x.translation.vector;
    format!("xyz=\"{} {} {}\" rpy=\"{r} {p} {y}\"", t[0], t[1], t[2])
}

/// The bodies `(b, x)` (each at placement `x` in a common frame) combined by the parallel
/// axis theorem, as a URDF inertial with `rpy = 0` in that frame.
fn combine(parts: &[(Body, Isometry3<f64>)]) -> Body {
    let mut mass = 0.0;
    let mut first = Vector3::zeros();
    for (b, x) in parts {
        let c = x * nalgebra::Point3::from(Vector3::from(b.xyz));
        mass += b.mass;
        first += b.mass * c.coords;
    }
    let c = first / mass;
    let mut inertia = Matrix3::zeros();
    for (b, x) in parts {
        let [xx, xy, xz, yy, yz, zz] = b.inertia;
        let ic = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        let r = x.rotation.to_rotation_matrix().into_inner()
            * Rotation3::from_euler_angles(b.rpy[0], b.rpy[1], b.rpy[2]).into_inner();
        let d = (x * nalgebra::Point3::from(Vector3::from(b.xyz))).coords - c;
        inertia +=
            r * ic * r.transpose() + b.mass * (d.dot(&d) * Matrix3::identity() - d * d.transpose());
    }
    Body {
        mass,
        xyz: [c[0], c[1], c[2]],
        rpy: [0.0; 3],
        inertia: [
            inertia[(0, 0)],
            inertia[(0, 1)],
            inertia[(0, 2)],
            inertia[(1, 1)],
            inertia[(1, 2)],
            inertia[(2, 2)],
        ],
    }
}

const B1: Body = Body {
    mass: 3.0,
    xyz: [0.01, 0.02, 0.1],
    rpy: [0.1, 0.2, 0.3],
    inertia: [0.05, 0.001, -0.002, 0.06, 0.003, 0.02],
};
const B2: Body = Body {
    mass: 2.0,
    xyz: [0.05, -0.03, 0.08],
    rpy: [-0.4, 0.1, 0.9],
    inertia: [0.02, -0.001, 0.0005, 0.025, 0.002, 0.015],
};
const B2B: Body = Body {
    mass: 1.5,
    xyz: [0.02, 0.04, -0.01],
    rpy: [0.7, -0.3, 0.2],
    inertia: [0.01, 0.0002, 0.0, 0.012, -0.001, 0.008],
};
const B3: Body = Body {
    mass: 1.0,
    xyz: [0.0, 0.03, 0.06],
    rpy: [0.0, 0.5, 0.0],
    inertia: [0.004, 0.0, 0.0001, 0.005, 0.0, 0.003],
};
const FINGER: Body = Body {
    mass: 0.2,
    xyz: [0.0, 0.01, 0.02],
    rpy: [0.3, 0.0, 0.0],
    inertia: [1e-4, 0.0, 0.0, 2e-4, 0.0, 1.5e-4],
};
const B4: Body = Body {
    mass: 0.8,
    xyz: [0.01, 0.0, 0.03],
    rpy: [0.0, 0.0, 0.4],
    inertia: [0.002, 0.0, 0.0, 0.003, 0.0001, 0.001],
};
const JP: ([f64; 3], [f64; 3]) = ([0.03, 0.0, 0.12], [0.0, 0.0, 0.0]);
const J1: ([f64; 3], [f64; 3]) = ([0.0, 0.0, 0.3], [0.0, 0.0, 0.2]);
const J2: ([f64; 3], [f64; 3]) = ([0.1, 0.0, 0.2], [0.3, -0.2, 0.1]);
const JF: ([f64; 3], [f64; 3]) = ([0.05, 0.1, 0.02], [0.4, 0.5, -0.6]);
const J3: ([f64; 3], [f64; 3]) = ([0.0, 0.2, 0.1], [-0.3, 0.0, 0.7]);
const JT: ([f64; 3], [f64; 3]) = ([0.0, 0.0, 0.15], [0.0, std::f64::consts::FRAC_PI_2, 0.0]);
const JFINGER: ([f64; 3], [f64; 3]) = ([0.02, 0.0, 0.1], [0.0, 0.0, 0.5]);

fn origin(o: ([f64; 3], [f64; 3])) -> String {
    let ([x, y, z], [r, p, w]) = o;
    format!("xyz=\"{x} {y} {z}\" rpy=\"{r} {p} {w}\"")
}

const J1_EXTRA: &str = "<axis xyz=\"0 0 -1\"/><limit lower=\"-3\" upper=\"3\" effort=\"50\" \
                        velocity=\"2\"/><dynamics damping=\"0.5\" friction=\"0.2\"/>";
const J2_EXTRA: &str = "<axis xyz=\"0.6 0 0.8\"/><limit lower=\"-0.5\" upper=\"0.5\" \
                        effort=\"100\" velocity=\"1\"/><dynamics damping=\"1.5\"/>";
const JP_EXTRA: &str = "<axis xyz=\"0 -1 0\"/><limit lower=\"-0.1\" upper=\"0.1\" \
                        effort=\"30\" velocity=\"0.5\"/><dynamics damping=\"2\" friction=\"1\"/>";
const J3_EXTRA: &str = "<axis xyz=\"0 1 1\"/><limit effort=\"20\" velocity=\"3\"/>\
                        <dynamics damping=\"0.1\" friction=\"0.4\"/>";

/// The tree: base –j1(rev z)→ l1 –j2(prismatic 0.6 0 0.8)→ l2 –jf(fixed)→ l2b (massive)
/// –j3(continuous 0 1 1)→ l3 –jp(prismatic 0 −1 0)→ l4 –jt(fixed)→ tool, and
/// l3 –jfinger(prismatic, mimic)→ finger. j1 turns about −z.
fn general_tree() -> String {
    robot(&[
        empty_link("base"),
        B1.xml("l1"),
        B2.xml("l2"),
        B2B.xml("l2b"),
        B3.xml("l3"),
        B4.xml("l4"),
        empty_link("tool"),
        FINGER.xml("finger"),
        joint("j1", "revolute", "base", "l1", &origin(J1), J1_EXTRA),
        joint("j2", "prismatic", "l1", "l2", &origin(J2), J2_EXTRA),
        joint("jf", "fixed", "l2", "l2b", &origin(JF), ""),
        joint("j3", "continuous", "l2b", "l3", &origin(J3), J3_EXTRA),
        joint("jp", "prismatic", "l3", "l4", &origin(JP), JP_EXTRA),
        joint("jt", "fixed", "l4", "tool", &origin(JT), ""),
        joint(
            "jfinger",
            "prismatic",
            "l3",
            "finger",
            &origin(JFINGER),
            "<axis xyz=\"0 1 0\"/><limit lower=\"0\" upper=\"0.04\" effort=\"10\" \
             velocity=\"0.1\"/><mimic joint=\"j2\"/>",
        ),
    ])
}

/// The same chain written by hand without the fixed link and the finger: their masses
/// combined into l2 and l3 by the parallel-axis theorem, `jf ∘ j3` composed into j3's origin.
fn flat_chain() -> String {
    let id = Isometry3::identity();
    let l2 = combine(&[(B2, id), (B2B, iso(JF.0, JF.1))]);
    let l3 = combine(&[(B3, id), (FINGER, iso(JFINGER.0, JFINGER.1))]);
    let j3 = iso(JF.0, JF.1) * iso(J3.0, J3.1);
    robot(&[
        empty_link("base"),
        B1.xml("l1"),
        l2.xml("l2"),
        l3.xml("l3"),
        B4.xml("l4"),
        empty_link("tool"),
        joint("j1", "revolute", "base", "l1", &origin(J1), J1_EXTRA),
        joint("j2", "prismatic", "l1", "l2", &origin(J2), J2_EXTRA),
        joint("j3", "continuous", "l2", "l3", &origin_of(&j3), J3_EXTRA),
        joint("jp", "prismatic", "l3", "l4", &origin(JP), JP_EXTRA),
        joint("jt", "fixed", "l4", "tool", &origin(JT), ""),
    ])
}

/// Moving joints of the general tree.
const NJ: usize = 4;

fn general_model() -> Model {
    urdf::parse_chain(&general_tree(), None, Some("tool")).expect("general tree")
}

fn random_state<const N: usize>(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> [f64; N] {
    std::array::from_fn(|_| rng.random_range(lo..hi))
}

/// Largest `|got − want| / max(1, |want|)`.
fn dev(got: &[f64], want: &[f64]) -> f64 {
    assert_eq!(got.len(), want.len());
    got.iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs() / w.abs().max(1.0))
        .fold(0.0, f64::max)
}

fn flat<const N: usize>(m: &[[f64; N]; N]) -> Vec<f64> {
    m.iter().flatten().copied().collect()
}

fn pose(f: &dh::Frame<f64>) -> Vec<f64> {
    let mut v = f.translation.to_vec();
    v.extend(f.rotation.iter().flatten());
    v
}

#[test]
fn fixed_and_locked_links_fold_like_precombined_inertials() {
    let tree = general_model();
    let flat_model = urdf::parse_chain(&flat_chain(), None, None).expect("flat chain");
    assert_eq!(tree.dof(), NJ);
    assert_eq!(tree.links(), ["l1", "l2", "l3", "l4"]);
    assert_eq!(tree.tip(), "tool");
    assert_eq!(flat_model.tip(), "tool");
    let j = tree.joints();
    assert_eq!(j[1].kind, JointKind::Prismatic);
    assert_eq!(j[1].axis, [0.6, 0.0, 0.8]);
    let s = 0.5f64.sqrt();
    assert!((j[2].axis[1] - s).abs() < 1e-15 && (j[2].axis[2] - s).abs() < 1e-15);
    assert_eq!(j[2].limits.lower, f64::NEG_INFINITY);
    assert_eq!(j[0].axis, [0.0, 0.0, -1.0]);
    assert_eq!(
        (j[3].kind, j[3].axis),
        (JointKind::Prismatic, [0.0, -1.0, 0.0])
    );
    assert_eq!((j[0].damping, j[0].friction), (0.5, 0.2));
    // the default tip is ambiguous: the finger is a leaf too
    assert_eq!(
        urdf::parse_chain(&general_tree(), None, None).unwrap_err(),
        UrdfError::AmbiguousTip {
            leaves: vec!["tool".into(), "finger".into()]
        }
    );

    let pt = tree.parameters::<NJ>().unwrap();
    let pf = flat_model.parameters::<NJ>().unwrap();
    let mut worst_params = 0.0f64;
    for k in 0..NJ {
        worst_params = worst_params.max(dev(&pt.bodies[k], &pf.bodies[k]));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (mut dt, mut wm, mut wr, mut wp) = (Data::<f64, NJ>::new(), 0.0f64, 0.0f64, 0.0f64);
    let mut df = Data::<f64, NJ>::new();
    for _ in 0..8 {
        let q = random_state::<NJ>(&mut rng, -0.5, 0.5);
        let qd = random_state::<NJ>(&mut rng, -1.0, 1.0);
        let qdd = random_state::<NJ>(&mut rng, -2.0, 2.0);
        let mt = rbd::crba(&tree, &mut dt, &pt, &q);
        let mf = rbd::crba(&flat_model, &mut df, &pf, &q);
        wm = wm.max(dev(&flat(&mt), &flat(&mf)));
        let rt = rbd::rnea(&tree, &mut dt, &pt, &q, &qd, &qdd);
        let rf = rbd::rnea(&flat_model, &mut df, &pf, &q, &qd, &qdd);
        wr = wr.max(dev(&rt, &rf));
        let tt = rbd::tip_pose(&tree, &q);
        let tf = rbd::tip_pose(&flat_model, &q);
        wp = wp.max(dev(&pose(&tt), &pose(&tf)));
    }
    eprintln!("folding: params {worst_params:.1e} M {wm:.1e} rnea {wr:.1e} tip {wp:.1e}");
    assert!(worst_params < 1e-12, "parameters {worst_params:e}");
    assert!(
        wm < 1e-12 && wr < 1e-12 && wp < 1e-12,
        "M {wm:e} rnea {wr:e} tip {wp:e}"
    );
}

/// Kinetic and potential energy of the chain from forward kinematics alone (velocities by
/// central differences along `qd`).
fn energies<const N: usize>(model: &Model, q: &[f64; N], qd: &[f64; N]) -> (f64, f64) {
    let h = 1e-6;
    let at = |s: f64| -> Vec<dh::Frame<f64>> {
        let qs: [f64; N] = std::array::from_fn(|i| q[i] + s * qd[i]);
        rbd::forward_kinematics(model, &qs)
    };
    let (f0, fp, fm) = (at(0.0), at(h), at(-h));
    let m3 = |r: &[[f64; 3]; 3]| Matrix3::from_fn(|a, b| r[a][b]);
    let (mut t, mut v) = (0.0, 0.0);
    let g = Vector3::from(model.gravity);
    for (k, b) in model.bodies().iter().enumerate() {
        let r0 = m3(&f0[k].rotation);
        let com = |f: &dh::Frame<f64>| {
            m3(&f.rotation) * Vector3::from(b.com) + Vector3::from(f.translation)
        };
        let vel = (com(&fp[k]) - com(&fm[k])) / (2.0 * h);
        let rdot = (m3(&fp[k].rotation) - m3(&fm[k].rotation)) / (2.0 * h);
        let w_skew = r0.transpose() * rdot; // body-frame angular velocity, skew
        let w = Vector3::new(w_skew[(2, 1)], w_skew[(0, 2)], w_skew[(1, 0)]);
        let ic = m3(&b.inertia_matrix());
        t += 0.5 * b.mass * vel.dot(&vel) + 0.5 * w.dot(&(ic * w));
        v -= b.mass * g.dot(&com(&f0[k]));
    }
    (t, v)
}

#[test]
fn general_chain_dynamics_pass_independent_checks() {
    let model = general_model();
    let p = model.parameters::<NJ>().unwrap();
    let mut rigid = p;
    rigid.viscous = [0.0; NJ];
    rigid.coulomb = [0.0; NJ];
    let mut data = Data::<f64, NJ>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let mut worst = [0.0f64; 7];
    for _ in 0..6 {
        let q = random_state::<NJ>(&mut rng, -0.5, 0.5);
        let qd = random_state::<NJ>(&mut rng, -1.0, 1.0);
        let qdd = random_state::<NJ>(&mut rng, -2.0, 2.0);
        let tau = random_state::<NJ>(&mut rng, -20.0, 20.0);
        let m = rbd::crba(&model, &mut data, &p, &q);
        // symmetric positive definite
        let mm = SMatrix::<f64, NJ, NJ>::from_fn(|i, j| m[i][j]);
        worst[0] = worst[0].max((mm - mm.transpose()).abs().max());
        assert!(mm.cholesky().is_some(), "M not positive definite");
        // columns of M = rnea(q, 0, e_j) − rnea(q, 0, 0)
        let z = [0.0; NJ];
        let g = rbd::rnea(&model, &mut data, &p, &q, &z, &z);
        for jj in 0..NJ {
            let mut e = [0.0; NJ];
            e[jj] = 1.0;
            let col = rbd::rnea(&model, &mut data, &p, &q, &z, &e);
            let col: Vec<f64> = (0..NJ).map(|i| col[i] - g[i]).collect();
            let want: Vec<f64> = (0..NJ).map(|i| m[i][jj]).collect();
            worst[1] = worst[1].max(dev(&col, &want));
        }
        // regressor · π == rnea (rigid part)
        let y = rbd::joint_torque_regressor(&model, &q, &qd, &qdd);
        let tau_rigid = rbd::rnea(&model, &mut data, &rigid, &q, &qd, &qdd);
        let from_y: Vec<f64> = (0..NJ)
            .map(|i| {
                (0..NJ)
                    .map(|k| (0..10).map(|e| y[i][k][e] * p.bodies[k][e]).sum::<f64>())
                    .sum()
            })
            .collect();
        worst[2] = worst[2].max(dev(&from_y, &tau_rigid));
        // friction on top of the rigid part
        let full = rbd::rnea(&model, &mut data, &p, &q, &qd, &qdd);
        let fric: Vec<f64> = (0..NJ)
            .map(|i| {
                tau_rigid[i]
                    + p.viscous[i] * qd[i]
                    + p.coulomb[i] * (qd[i] / model.coulomb_velocity).tanh()
            })
            .collect();
        worst[2] = worst[2].max(dev(&full, &fric));
        // forward dynamics inverts rnea
        let a = rbd::forward_dynamics(&model, &mut data, &p, &q, &qd, &tau);
        let back = rbd::rnea(&model, &mut data, &p, &q, &qd, &a);
        worst[3] = worst[3].max(dev(&back, &tau));
        // kinetic energy from the kinematics alone: ½ q̇ᵀ M q̇
        let (t, _) = energies(&model, &q, &qd);
        let qv = SMatrix::<f64, NJ, 1>::from(qd);
        let t_m = 0.5 * (qv.transpose() * mm * qv)[0];
        worst[4] = worst[4].max((t - t_m).abs() / t_m.abs().max(1.0));
        // gravity = ∇V, by central differences of the potential
        let h = 1e-6;
        for jj in 0..NJ {
            let (mut qp, mut qm) = (q, q);
            qp[jj] += h;
            qm[jj] -= h;
            let dv = (energies(&model, &qp, &z).1 - energies(&model, &qm, &z).1) / (2.0 * h);
            worst[5] = worst[5].max((dv - g[jj]).abs() / g[jj].abs().max(1.0));
        }
        // C(q, q̇) q̇ = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q, from M alone
        let cqd = rbd::coriolis_times_qdot(&model, &mut data, &p, &q, &qd);
        let h = 1e-5;
        let mat = |qq: [f64; NJ], data: &mut Data<f64, NJ>| {
            let m = rbd::crba(&model, data, &p, &qq);
            SMatrix::<f64, NJ, NJ>::from_fn(|i, j| m[i][j])
        };
        let qp: [f64; NJ] = std::array::from_fn(|i| q[i] + h * qd[i]);
        let qm: [f64; NJ] = std::array::from_fn(|i| q[i] - h * qd[i]);
        let mdot = (mat(qp, &mut data) - mat(qm, &mut data)) / (2.0 * h);
        let mut want = mdot * qv;
        for jj in 0..NJ {
            let (mut qp, mut qm) = (q, q);
            qp[jj] += h;
            qm[jj] -= h;
            let kp = (qv.transpose() * mat(qp, &mut data) * qv)[0];
            let km = (qv.transpose() * mat(qm, &mut data) * qv)[0];
            want[jj] -= 0.5 * (kp - km) / (2.0 * h);
        }
        worst[6] = worst[6].max(dev(&cqd, want.as_slice()));
        // and C q̇ + g + friction = rnea(q, q̇, 0)
        let nle = rbd::nonlinear_effects(&model, &mut data, &p, &q, &qd);
        let sum: Vec<f64> = (0..NJ)
            .map(|i| {
                cqd[i]
                    + g[i]
                    + p.viscous[i] * qd[i]
                    + p.coulomb[i] * (qd[i] / model.coulomb_velocity).tanh()
            })
            .collect();
        worst[3] = worst[3].max(dev(&nle, &sum));
    }
    let names = [
        "M asymmetry",
        "M vs rnea columns",
        "regressor/friction",
        "fd∘rnea, nle",
        "kinetic energy",
        "g vs ∇V",
        "Cq̇ vs M",
    ];
    eprintln!(
        "general chain: {:?}",
        names.iter().zip(worst).collect::<Vec<_>>()
    );
    for (name, (w, tol)) in names.iter().zip(
        worst
            .iter()
            .zip([1e-15, 1e-12, 1e-12, 1e-12, 1e-8, 1e-7, 1e-7]),
    ) {
        assert!(*w < tol, "{name}: {w:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 3. The shipped UR10e URDF against the hand-coded DH model.

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

#[test]
fn ur10e_urdf_matches_the_hand_coded_model() {
    let model = urdf::load_chain(repo("data/ur10e.urdf"), None, None).expect("data/ur10e.urdf");
    assert_eq!(model.root(), "base_link");
    assert_eq!(model.tip(), "tool0");
    assert_eq!(model.dof(), 6);
    assert_eq!(model.effort_limits(), ur::UR10E_EFFORT);
    let p = model.parameters::<6>().unwrap();
    let dh = ur::ur10e();
    let masses = dh.masses::<6>().unwrap();
    let mut cd = dh::ChainData::<f64, 6>::new();
    let mut ad = Data::<f64, 6>::new();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut worst = [0.0f64; 6];
    for _ in 0..8 {
        let q = random_state::<6>(&mut rng, -3.2, 3.2);
        let qd = random_state::<6>(&mut rng, -1.0, 1.0);
        let qdd = random_state::<6>(&mut rng, -2.0, 2.0);
        let tau = random_state::<6>(&mut rng, -20.0, 20.0);
        let m_a = rbd::crba(&model, &mut ad, &p, &q);
        let m_c = dh::crba(&dh, &mut cd, &q, &masses);
        worst[0] = worst[0].max(dev(&flat(&m_a), &flat(&m_c)));
        let g_a = rbd::gravity(&model, &mut ad, &p, &q);
        let g_c = dh::gravity(&dh, &mut cd, &q, &masses);
        worst[1] = worst[1].max(dev(&g_a, &g_c));
        let c_a = rbd::coriolis_times_qdot(&model, &mut ad, &p, &q, &qd);
        let c_c = dh::coriolis_times_qdot(&dh, &mut cd, &q, &qd, &masses);
        worst[2] = worst[2].max(dev(&c_a, &c_c));
        let f_a = rbd::forward_dynamics(&model, &mut ad, &p, &q, &qd, &tau);
        let f_c = dh::forward_dynamics(&dh, &mut cd, &q, &qd, &tau, &masses);
        worst[3] = worst[3].max(dev(&f_a, &f_c));
        let r_a = rbd::rnea(&model, &mut ad, &p, &q, &qd, &qdd);
        let r_c = dh::rnea(&dh, &mut cd, &q, &qd, &qdd, &masses);
        worst[4] = worst[4].max(dev(&r_a, &r_c));
        let t_a = rbd::tip_pose(&model, &q);
        let t_c = dh::forward_kinematics(&dh, &q)[5];
        worst[5] = worst[5].max(dev(&pose(&t_a), &pose(&t_c)));
    }
    let names = ["M", "g", "Cqd", "forward dynamics", "rnea", "tool0 pose"];
    eprintln!(
        "ur10e URDF vs DH: {:?}",
        names.iter().zip(worst).collect::<Vec<_>>()
    );
    for (name, w) in names.iter().zip(worst) {
        assert!(w < 1e-12, "{name}: {w:e}");
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Pinocchio golden values.

const GOLDEN_TOL: f64 = 1e-9;

fn nums(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(nums).collect(),
        Value::Number(n) => vec![n.as_f64().expect("number")],
        other => panic!("expected numbers, got {other}"),
    }
}

fn arr<const N: usize>(v: &Value) -> [f64; N] {
    let x = nums(v);
    assert_eq!(x.len(), N);
    std::array::from_fn(|i| x[i])
}

fn load_json(rel: &str) -> Value {
    let path = repo(rel);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).expect("valid JSON")
}

/// Worst deviation per quantity, by name.
#[derive(Default)]
struct Worst(Vec<(String, f64)>);

impl Worst {
    fn add(&mut self, what: &str, got: &[f64], want: &[f64]) {
        let d = dev(got, want);
        match self.0.iter_mut().find(|(n, _)| n == what) {
            Some((_, w)) => *w = w.max(d),
            None => self.0.push((what.to_string(), d)),
        }
    }
}

/// The regressor as `N × 10N` rows.
fn regressor_rows<const N: usize>(y: &[[[f64; 10]; N]; N]) -> Vec<f64> {
    y.iter()
        .flat_map(|row| row.iter().flatten().copied())
        .collect()
}

/// All quantities of one case of one model: `prefix` names the variant.
fn compare_case<const N: usize>(
    model: &Model,
    c: &Value,
    want: &Value,
    prefix: &str,
    keys: &[&str],
    worst: &mut Worst,
) {
    // Pinocchio's rnea and aba leave out the URDF's <dynamics damping friction> (kept in
    // model.damping / model.friction, used by none of these algorithms): compare the rigid
    // body dynamics (with armature) only
    let mut p = model.parameters::<N>().unwrap();
    p.viscous = [0.0; N];
    p.coulomb = [0.0; N];
    let mut d = Data::<f64, N>::new();
    let (q, qd, qdd, tau) = (
        arr::<N>(&c["q"]),
        arr::<N>(&c["qd"]),
        arr::<N>(&c["qdd"]),
        arr::<N>(&c["tau_in"]),
    );
    for &key in keys {
        let got: Vec<f64> = match key {
            "rnea" => rbd::rnea(model, &mut d, &p, &q, &qd, &qdd).to_vec(),
            "M" => flat(&rbd::crba(model, &mut d, &p, &q)),
            "g" => rbd::gravity(model, &mut d, &p, &q).to_vec(),
            "Cqd" => rbd::coriolis_times_qdot(model, &mut d, &p, &q, &qd).to_vec(),
            "aba" => rbd::forward_dynamics(model, &mut d, &p, &q, &qd, &tau).to_vec(),
            "regressor" => regressor_rows(&rbd::joint_torque_regressor(model, &q, &qd, &qdd)),
            other => panic!("unknown key {other}"),
        };
        worst.add(&format!("{prefix}{key}"), &got, &nums(&want[key]));
    }
}

fn check_model<const N: usize>(entry: &Value, worst: &mut Worst) {
    let rel = entry["urdf"].as_str().expect("urdf");
    let path = repo(rel);
    assert!(
        path.exists(),
        "{} is missing (the golden file needs it)",
        path.display()
    );
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(
        sha256_hex(&bytes),
        entry["sha256"].as_str().expect("sha256"),
        "{rel} changed since the golden values were computed: regenerate them"
    );
    let (root, tip) = (
        entry["root"].as_str().expect("root"),
        entry["tip"].as_str().expect("tip"),
    );
    let model = urdf::load_chain(&path, Some(root), Some(tip))
        .unwrap_or_else(|e| panic!("{rel} {root}→{tip}: {e}"));
    assert_eq!(model.dof(), N);
    let names: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
    let want_names: Vec<&str> = entry["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(names, want_names, "{rel}: joint order");
    let lower: Vec<f64> = model.joints().iter().map(|j| j.limits.lower).collect();
    let upper: Vec<f64> = model.joints().iter().map(|j| j.limits.upper).collect();
    worst.add("limits", &lower, &nums(&entry["lower_limit"]));
    worst.add("limits", &upper, &nums(&entry["upper_limit"]));
    let p = model.parameters::<N>().unwrap();
    let params: Vec<f64> = p.bodies.iter().flatten().copied().collect();
    worst.add(
        "dynamic_parameters",
        &params,
        &nums(&entry["dynamic_parameters"]),
    );
    let mut d = Data::<f64, N>::new();
    worst.add(
        "g_at_zero",
        &rbd::gravity(&model, &mut d, &p, &[0.0; N]),
        &nums(&entry["g_at_zero"]),
    );

    // the payload at the tip
    let payload = Inertia::solid_cylinder(5.0, [0.0, 0.0, 0.05], 0.05, 0.10);
    let last = model.bodies()[N - 1];
    let with_payload = model
        .clone()
        .with_body(N - 1, last.add(&payload.transformed(model.tip_placement())))
        .unwrap();
    let pp = with_payload.parameters::<N>().unwrap();
    let params: Vec<f64> = pp.bodies.iter().flatten().copied().collect();
    worst.add(
        "payload dynamic_parameters",
        &params,
        &nums(&entry["payload_dynamic_parameters"]),
    );
    let with_armature = model.clone().with_armature(&[0.1; N]).unwrap();

    let all = ["rnea", "M", "g", "Cqd", "aba", "regressor"];
    for c in entry["cases"].as_array().expect("cases") {
        compare_case::<N>(&model, c, c, "", &all, worst);
        compare_case::<N>(&with_payload, c, &c["payload"], "payload ", &all, worst);
        assert_eq!(c["armature"]["value"].as_f64(), Some(0.1));
        compare_case::<N>(
            &with_armature,
            c,
            &c["armature"],
            "armature ",
            &["rnea", "M", "aba"],
            worst,
        );
        let q = arr::<N>(&c["q"]);
        let tp = rbd::tip_pose(&model, &q);
        let mut want = nums(&c["tip_pose"]["translation"]);
        want.extend(nums(&c["tip_pose"]["rotation"]));
        worst.add("tip_pose", &pose(&tp), &want);
    }
}

fn check_golden(rel: &str) {
    let doc = load_json(rel);
    let mut worst = Worst::default();
    let models = doc["models"].as_array().expect("models");
    assert!(!models.is_empty());
    for entry in models {
        let mut w = Worst::default();
        match entry["nq"].as_u64().expect("nq") {
            6 => check_model::<6>(entry, &mut w),
            7 => check_model::<7>(entry, &mut w),
            n => panic!("no test instance for {n} joints"),
        }
        eprintln!(
            "{} {}→{}:",
            entry["urdf"].as_str().unwrap(),
            entry["root"].as_str().unwrap(),
            entry["tip"].as_str().unwrap()
        );
        for (name, d) in &w.0 {
            eprintln!("  {name:28} {d:.2e}");
            worst.add(name, &[*d], &[0.0]);
        }
    }
    let bad: Vec<_> = worst
        .0
        .iter()
        .filter(|(_, d)| d.is_nan() || *d >= GOLDEN_TOL)
        .collect();
    assert!(
        bad.is_empty(),
        "{rel}: deviations from Pinocchio above {GOLDEN_TOL:e}: {bad:?}"
    );
}

#[test]
fn shipped_urdfs_match_pinocchio() {
    check_golden("tests/data/urdf_golden.json");
}

#[test]
#[ignore = "needs ../shared"]
fn third_party_urdfs_match_pinocchio() {
    let shared = repo("../shared/data/urdf");
    assert!(
        shared.is_dir(),
        "{} is missing: this test needs the shared third-party URDFs",
        shared.display()
    );
    check_golden("tests/data/urdf_golden_shared.json");
}

#[test]
#[ignore = "needs ../shared"]
fn third_party_panda_needs_a_tip() {
    let path = repo("../shared/data/urdf/panda.urdf");
    let d = Description::load(&path).expect("shared panda.urdf");
    match d.chain(None, None) {
        Err(UrdfError::AmbiguousTip { leaves }) => {
            for l in ["panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"] {
                assert!(leaves.iter().any(|x| x == l), "{leaves:?}");
            }
        }
        other => panic!("expected AmbiguousTip, got {other:?}"),
    }
    let m8 = d.chain(None, Some("panda_link8")).unwrap();
    let tcp = d.chain(None, Some("panda_hand_tcp")).unwrap();
    // the fingers (one a <mimic> joint) are locked: same bodies, different tips
    assert_eq!(m8.bodies(), tcp.bodies());
    assert_ne!(m8.tip_placement(), tcp.tip_placement());
    // the URDF damping is read (Pinocchio's golden values leave it out)
    assert!(
        m8.joints()
            .iter()
            .all(|j| j.damping == 0.003 && j.friction == 0.0)
    );
    // the UR description's root is `world`, with several leaves
    let path = repo("../shared/data/urdf/ur10e.urdf");
    match urdf::load_chain(&path, None, None) {
        Err(UrdfError::AmbiguousTip { leaves }) => {
            assert!(leaves.iter().any(|l| l == "tool0"), "{leaves:?}")
        }
        other => panic!("expected AmbiguousTip, got {other:?}"),
    }
    let ur = urdf::load_chain(&path, None, Some("tool0")).unwrap();
    assert_eq!(ur.root(), "world");
    assert_eq!(ur.tip(), "tool0");
}

// ---------------------------------------------------------------------------------------------
// SHA-256 (FIPS 180-4), to tie the golden values to the exact URDF bytes.

fn sha256_hex(data: &[u8]) -> String {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
        0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
        0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
        0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
        0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
        0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
        0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
        0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2,
    ];
    let mut h: [u32; 8] = [
        0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab,
        0x5be0cd19,
    ];
    let mut msg = data.to_vec();
    msg.push(0x80);
    while msg.len() % 64 != 56 {
        msg.push(0);
    }
    msg.extend_from_slice(&((data.len() as u64) * 8).to_be_bytes());
    for block in msg.chunks(64) {
        let mut w = [0u32; 64];
        for i in 0..16 {
            w[i] = u32::from_be_bytes([
                block[4 * i],
                block[4 * i + 1],
                block[4 * i + 2],
                block[4 * i + 3],
            ]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16]
                .wrapping_add(s0)
                .wrapping_add(w[i - 7])
                .wrapping_add(s1);
        }
        let mut v = h;
        for i in 0..64 {
            let s1 = v[4].rotate_right(6) ^ v[4].rotate_right(11) ^ v[4].rotate_right(25);
            let ch = (v[4] & v[5]) ^ (!v[4] & v[6]);
            let t1 = v[7]
                .wrapping_add(s1)
                .wrapping_add(ch)
                .wrapping_add(K[i])
                .wrapping_add(w[i]);
            let s0 = v[0].rotate_right(2) ^ v[0].rotate_right(13) ^ v[0].rotate_right(22);
            let maj = (v[0] & v[1]) ^ (v[0] & v[2]) ^ (v[1] & v[2]);
            let t2 = s0.wrapping_add(maj);
            v = [
                t1.wrapping_add(t2),
                v[0],
                v[1],
                v[2],
                v[3].wrapping_add(t1),
                v[4],
                v[5],
                v[6],
            ];
        }
        for (a, b) in h.iter_mut().zip(v) {
            *a = a.wrapping_add(b);
        }
    }
    h.iter().map(|x| format!("{x:08x}")).collect()
}

#[test]
fn sha256_known_answers() {
    assert_eq!(
        sha256_hex(b""),
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
    );
    assert_eq!(
        sha256_hex(b"abc"),
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
    );
}
