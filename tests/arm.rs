//! The general arm dynamics (`rbd`) and its closed loop (`robots::serial_arm`) against
//! independent references: the DH algorithms of `rbd::dh` on the UR10e (to 1e-12), the
//! UR closed loop of `robots::ur` (same rollout and sensitivity), the automatic-differentiation
//! path (the hand tangent for payload, inertial, friction and armature parameters) and finite
//! differences of the perturbed closed loop.

#![allow(clippy::needless_range_loop)]

use rand::{RngExt, SeedableRng};
use sensitivity_tubes::closed_loop::{Rollout, Workspace, simulate_perturbed};
use sensitivity_tubes::closed_loop::{Tangent, rollout_with};
use sensitivity_tubes::paper::arm::{PointToPoint, point_to_point};
use sensitivity_tubes::paper::ur::{UR_Q0, UR_QF};
use sensitivity_tubes::rbd::dh::{self, ChainData};
use sensitivity_tubes::rbd::{self, Model};
use sensitivity_tubes::robots::serial_arm::{ArmLoop, Parameter, Payload};
use sensitivity_tubes::robots::ur::{UrArm, ur10e};
use sensitivity_tubes::{ClosedLoop, Error, Integrator, Trajectory, TubeShape, Uncertainty};

fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn random_state(rng: &mut impl RngExt) -> ([f64; 6], [f64; 6], [f64; 6]) {
    let mut r = |s: f64| std::array::from_fn(|_| rng.random_range(-s..s));
    (r(3.0), r(1.0), r(2.0))
}

#[test]
fn dh_chain_as_a_general_model_agrees_with_the_dh_algorithms() {
    let dh = ur10e();
    let model = Model::from_dh(&dh).unwrap();
    let params = model.parameters::<6>().unwrap();
    let masses = dh.masses::<6>().unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..8 {
        let (q, qd, qdd) = random_state(&mut rng);
        let mut a = rbd::Data::<f64, 6>::new();
        let mut c = ChainData::<f64, 6>::new();
        let t1 = rbd::rnea(&model, &mut a, &params, &q, &qd, &qdd);
        let t2 = dh::rnea(&dh, &mut c, &q, &qd, &qdd, &masses);
        assert!(rel(&t1, &t2) < 1e-12, "rnea {}", rel(&t1, &t2));
        let m1 = rbd::crba(&model, &mut a, &params, &q);
        let m2 = dh::crba(&dh, &mut c, &q, &masses);
        assert!(rel(m1.as_flattened(), m2.as_flattened()) < 1e-12);
        let g1 = rbd::gravity(&model, &mut a, &params, &q);
        let g2 = dh::gravity(&dh, &mut c, &q, &masses);
        assert!(rel(&g1, &g2) < 1e-12);
        let c1 = rbd::coriolis_times_qdot(&model, &mut a, &params, &q, &qd);
        let c2 = dh::coriolis_times_qdot(&dh, &mut c, &q, &qd, &masses);
        assert!(rel(&c1, &c2) < 1e-12);
        let f1 = rbd::forward_dynamics(&model, &mut a, &params, &q, &qd, &t1);
        assert!(rel(&f1, &qdd) < 1e-10, "fd {}", rel(&f1, &qdd));
        let p1 = rbd::tip_pose(&model, &q);
        let p2 = dh::forward_kinematics(&dh, &q)[5];
        assert!(rel(&p1.translation, &p2.translation) < 1e-12);
        assert!(rel(p1.rotation.as_flattened(), p2.rotation.as_flattened()) < 1e-12);
        // the regressor reproduces the rigid-body torques
        let y = rbd::joint_torque_regressor(&model, &q, &qd, &qdd);
        for i in 0..6 {
            let t: f64 = (0..6)
                .map(|k| {
                    (0..10)
                        .map(|e| y[i][k][e] * params.bodies[k][e])
                        .sum::<f64>()
                })
                .sum();
            assert!((t - t1[i]).abs() < 1e-10 * t1[i].abs().max(1.0));
        }
    }
}

fn motion() -> PointToPoint {
    PointToPoint {
        q0: UR_Q0.to_vec(),
        qf: UR_QF.to_vec(),
        tf: 1.0,
        ts: 0.005,
        integrator: Integrator::Euler,
    }
}

fn guess_trajectory<Sys: ClosedLoop<NP>, const NP: usize>(
    sys: Sys,
    unc: Uncertainty<NP>,
    tangent: Tangent,
) -> Trajectory<NP> {
    let pb = point_to_point(sys, unc, &motion(), None).unwrap();
    let g = pb.family().min_norm_guess().unwrap();
    let r = pb.family().curve(&g).unwrap();
    rollout_with(pb.system(), &r, pb.grid(), tangent).unwrap()
}

fn flat<const NP: usize>(tr: &Trajectory<NP>) -> (Vec<f64>, Vec<f64>) {
    let mut u = Vec::new();
    let mut th = Vec::new();
    for i in 0..tr.len() {
        u.extend_from_slice(tr.u_at(i));
        for row in tr.theta_at(i) {
            th.extend_from_slice(row);
        }
    }
    (u, th)
}

#[test]
fn link_mass_loop_reproduces_the_ur_closed_loop() {
    let dh = ur10e();
    let ur = UrArm::new(dh.clone(), UR_Q0).unwrap();
    let masses: [Parameter; 6] = std::array::from_fn(Parameter::LinkMass);
    let arm = ArmLoop::<6>::new(Model::from_dh(&dh).unwrap(), None, &masses, &UR_Q0).unwrap();
    assert_eq!(arm.nominal(), ur.nominal());
    let unc = Uncertainty::relative(ur.nominal(), 0.2).unwrap();
    let a = guess_trajectory(ur, unc.clone(), Tangent::Automatic);
    for tangent in [Tangent::Automatic, Tangent::Hand] {
        let b = guess_trajectory(arm.clone(), unc.clone(), tangent);
        let (ua, ta) = flat(&a);
        let (ub, tb) = flat(&b);
        assert!(rel(&ub, &ua) < 1e-10, "{tangent:?} u {}", rel(&ub, &ua));
        assert!(rel(&tb, &ta) < 1e-9, "{tangent:?} theta {}", rel(&tb, &ta));
    }
}

/// A UR10e with a payload, friction and armature, uncertain in all of them.
fn rich_loop() -> ArmLoop<8> {
    let model = Model::from_dh(&ur10e())
        .unwrap()
        .with_armature(&[0.2, 0.2, 0.1, 0.05, 0.05, 0.05])
        .unwrap()
        .with_friction(
            &[3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            &[0.0, 4.0, 0.0, 0.0, 0.0, 0.0],
        )
        .unwrap();
    let payload = Payload::solid_cylinder(5.0, [0.01, -0.02, 0.05], 0.05, 0.1);
    let pars = [
        Parameter::PayloadMass,
        Parameter::PayloadCom(0),
        Parameter::PayloadCom(2),
        Parameter::LinkMass(1),
        Parameter::LinkInertial { link: 2, index: 9 },
        Parameter::Viscous(0),
        Parameter::Coulomb(1),
        Parameter::Armature(3),
    ];
    ArmLoop::new(model, Some(payload), &pars, &UR_Q0).unwrap()
}

fn rich_uncertainty(arm: &ArmLoop<8>) -> Uncertainty<8> {
    let n = arm.nominal();
    Uncertainty::boxed(
        n,
        [5.0, 0.05, 0.05, 0.2 * n[3], 0.004 * n[4], 2.0, 3.0, 0.05],
    )
    .unwrap()
}

/// The hand tangent's rollout `b` against automatic differentiation's `a`: the inputs to
/// 1e-12, the input sensitivity to 1e-9 (relative).
fn assert_hand_equals_ad<const NP: usize>(a: &Trajectory<NP>, b: &Trajectory<NP>) {
    let (ua, ta) = flat(a);
    let (ub, tb) = flat(b);
    assert!(rel(&ub, &ua) < 1e-12, "u {}", rel(&ub, &ua));
    assert!(rel(&tb, &ta) < 1e-9, "theta {}", rel(&tb, &ta));
}

#[test]
fn hand_tangent_equals_ad_for_payload_inertial_friction_and_armature() {
    let arm = rich_loop();
    let unc = rich_uncertainty(&arm);
    let a = guess_trajectory(arm.clone(), unc.clone(), Tangent::Automatic);
    let b = guess_trajectory(arm, unc, Tangent::Hand);
    assert_hand_equals_ad(&a, &b);
}

#[test]
fn sensitivity_matches_finite_differences_of_the_perturbed_loop() {
    let arm = rich_loop();
    let unc = rich_uncertainty(&arm);
    let pb = point_to_point(arm.clone(), unc, &motion(), None).unwrap();
    let g = pb.family().min_norm_guess().unwrap();
    let r = pb.family().curve(&g).unwrap();
    let tr = rollout_with(pb.system(), &r, pb.grid(), Tangent::Hand).unwrap();
    let n = arm.nominal();
    let last = tr.len() - 1;
    for j in 0..8 {
        let h = 1e-6 * n[j].abs().max(1e-2);
        let mut pp = n;
        pp[j] += h;
        let mut pm = n;
        pm[j] -= h;
        let dims = pb.system().dims();
        let mut ws = Workspace::<f64>::new(dims);
        let (mut plus, mut minus) = (Rollout::default(), Rollout::default());
        simulate_perturbed(pb.system(), &r, &pp, pb.grid(), None, &mut ws, &mut plus);
        simulate_perturbed(pb.system(), &r, &pm, pb.grid(), None, &mut ws, &mut minus);
        let (up, um) = (&plus.u[..], &minus.u[..]);
        for i in [last / 2, last] {
            for k in 0..6 {
                let fd = (up[i * 6 + k] - um[i * 6 + k]) / (2.0 * h);
                let th = tr.theta_at(i)[k][j];
                assert!(
                    (fd - th).abs() < 1e-4 * th.abs().max(1.0),
                    "param {j} sample {i} joint {k}: fd {fd} vs {th}"
                );
            }
        }
    }
}

#[test]
fn parameter_selection_errors_are_typed() {
    let model = Model::from_dh(&ur10e()).unwrap();
    let e = ArmLoop::<1>::new(model.clone(), None, &[Parameter::PayloadMass], &UR_Q0);
    assert!(e.is_err());
    let e = ArmLoop::<2>::new(
        model.clone(),
        None,
        &[
            Parameter::LinkMass(1),
            Parameter::LinkInertial { link: 1, index: 0 },
        ],
        &UR_Q0,
    );
    assert!(e.is_err());
    let e = ArmLoop::<1>::new(model.clone(), None, &[Parameter::LinkMass(6)], &UR_Q0);
    assert!(e.is_err());
    let e = ArmLoop::<1>::new(model, None, &[Parameter::LinkMass(0)], &[0.0; 7]);
    assert!(e.is_err());
}

#[test]
fn boxes_with_unphysical_vertices_are_refused_and_draws_inside_are_physical() {
    use sensitivity_tubes::rbd::is_physically_consistent;
    let model = Model::from_dh(&ur10e()).unwrap();
    // a link mass that can reach zero
    let arm = ArmLoop::<1>::new(model.clone(), None, &[Parameter::LinkMass(2)], &UR_Q0).unwrap();
    let m = arm.nominal()[0];
    assert!(
        arm.check_uncertainty(&Uncertainty::boxed([m], [1.2 * m]).unwrap())
            .is_err()
    );
    assert!(
        arm.check_uncertainty(&Uncertainty::boxed([m], [0.5 * m]).unwrap())
            .is_ok()
    );
    // I_zz about the origin of link 1 (index 9) so small that the triangle inequality fails
    let arm = ArmLoop::<1>::new(
        model.clone(),
        None,
        &[Parameter::LinkInertial { link: 1, index: 9 }],
        &UR_Q0,
    )
    .unwrap();
    let izz = arm.nominal()[0];
    assert!(
        arm.check_uncertainty(&Uncertainty::boxed([izz], [0.99 * izz]).unwrap())
            .is_err()
    );
    // payload mass, centre of mass and a link mass: every vertex, so every draw, is physical
    let arm = rich_loop();
    let unc = rich_uncertainty(&arm);
    arm.check_uncertainty(&unc).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..200 {
        let c: Vec<f64> = (0..8).map(|_| rng.random_range(-1.0..1.0)).collect();
        let p = unc.point(&c);
        let params = arm.parameters_at(&p);
        for b in &params.bodies {
            assert!(is_physically_consistent(b, 1e-12));
        }
    }
    // a payload mass that can become negative
    let pl = Payload::solid_cylinder(1.0, [0.0; 3], 0.05, 0.1);
    let arm = ArmLoop::<1>::new(model, Some(pl), &[Parameter::PayloadMass], &UR_Q0).unwrap();
    assert!(
        arm.check_uncertainty(&Uncertainty::boxed([1.0], [2.0]).unwrap())
            .is_err()
    );
}

/// A run-time parameter count padded to a wider sensitivity gives the same numbers, bit for
/// bit, as the exact width: the trajectory, every tube radius and the planner's best cost.
#[test]
fn padded_sensitivity_columns_reproduce_the_exact_width_bit_for_bit() {
    use sensitivity_tubes::planner::{Planner, PlannerConfig};
    use sensitivity_tubes::scoring::Path;
    let model = Model::from_dh(&ur10e()).unwrap();
    let masses: [Parameter; 6] = std::array::from_fn(Parameter::LinkMass);
    let exact = ArmLoop::<6>::new(model.clone(), None, &masses, &UR_Q0).unwrap();
    let padded = ArmLoop::<8>::new(model, None, &masses, &UR_Q0).unwrap();
    assert_eq!(padded.n_uncertain(), 6);
    let deltas: Vec<f64> = exact.nominal().iter().map(|m| 0.2 * m).collect();
    let ue = Uncertainty::boxed(exact.nominal(), std::array::from_fn(|j| deltas[j])).unwrap();
    let up = padded.uncertainty(&deltas).unwrap();
    assert_eq!(up.vertices().len(), 64);
    assert_eq!(up.n_uncertain(), 6);
    let limits = [47.84; 6];
    let pe = point_to_point(exact, ue, &motion(), Some(&limits)).unwrap();
    let pp = point_to_point(padded, up, &motion(), Some(&limits)).unwrap();
    for tangent in [Tangent::Automatic, Tangent::Hand] {
        let g = pe
            .family()
            .curve(&pe.family().min_norm_guess().unwrap())
            .unwrap();
        let a = rollout_with(pe.system(), &g, pe.grid(), tangent).unwrap();
        let b = rollout_with(pp.system(), &g, pp.grid(), tangent).unwrap();
        for i in 0..a.len() {
            assert_eq!(a.x_at(i), b.x_at(i));
            assert_eq!(a.u_at(i), b.u_at(i));
            for (ra, rb) in a.theta_at(i).iter().zip(b.theta_at(i)) {
                assert_eq!(ra[..], rb[..6]);
                assert!(rb[6..].iter().all(|&v| v == 0.0));
            }
        }
    }
    let shapes = [
        sensitivity_tubes::TubeShape::Hyperbox,
        sensitivity_tubes::TubeShape::Ellipsoid,
        sensitivity_tubes::TubeShape::Superquadric { k: 10.0 },
    ];
    let g = pe
        .family()
        .curve(&pe.family().min_norm_guess().unwrap())
        .unwrap();
    let (ea, eb) = (
        pe.evaluate(&g, &shapes).unwrap(),
        pp.evaluate(&g, &shapes).unwrap(),
    );
    assert_eq!(ea.cost.to_bits(), eb.cost.to_bits());
    assert_eq!(ea.margin, eb.margin);
    assert_eq!(ea.peak, eb.peak);
    for path in [Path::Hand, Path::Lanes] {
        let cfg = PlannerConfig {
            samples: 16,
            max_iterations: 6,
            seed: 3,
            path,
            ..PlannerConfig::default()
        };
        let ra = Planner::new(&pe, cfg.clone())
            .unwrap()
            .optimise(&mut sensitivity_tubes::planner::NoObserver)
            .unwrap();
        let rb = Planner::new(&pp, cfg)
            .unwrap()
            .optimise(&mut sensitivity_tubes::planner::NoObserver)
            .unwrap();
        assert_eq!(ra.score.cost.to_bits(), rb.score.cost.to_bits(), "{path:?}");
        assert_eq!(ra.free, rb.free, "{path:?}");
    }
}

/// The run-time front door: any joint count up to `MAX_DOF`, any parameter count up to 16,
/// at the smallest width that holds them, and typed errors beyond.
#[test]
fn the_door_takes_run_time_sizes() {
    use sensitivity_tubes::dynamic::AnyProblem;
    let motion = |n: usize| PointToPoint {
        q0: UR_Q0[..n].to_vec(),
        qf: UR_QF[..n].to_vec(),
        tf: 1.0,
        ts: 0.005,
        integrator: Integrator::Euler,
    };
    let sizes = |model: &Model, payload, uncertain: &[(Parameter, f64)]| {
        AnyProblem::arm_point_to_point(model.clone(), payload, uncertain, &motion(6), None)
            .map(|pb| (pb.width(), pb.dims().ny, pb.parameters()))
    };
    let model = Model::from_dh(&ur10e()).unwrap();
    let masses = |n: usize| -> Vec<(Parameter, f64)> {
        (0..n)
            .map(|i| (Parameter::LinkMass(i), 0.2 * model.bodies()[i].mass))
            .collect()
    };
    assert_eq!(sizes(&model, None, &masses(6)).unwrap(), (6, 6, 6));
    assert_eq!(sizes(&model, None, &masses(3)).unwrap(), (4, 6, 3));
    let payload = Some(Payload::solid_cylinder(5.0, [0.0, 0.0, 0.05], 0.05, 0.1));
    let mut rich = masses(6);
    rich.push((Parameter::PayloadMass, 5.0));
    assert_eq!(sizes(&model, payload, &rich).unwrap(), (8, 6, 7));
    let mut many = masses(6);
    for j in 0..6 {
        many.push((Parameter::Armature(j), 0.01));
    }
    let with_friction = model
        .clone()
        .with_friction(&[1.0; 6], &[2.0; 6])
        .unwrap()
        .with_armature(&[0.1; 6])
        .unwrap();
    many.extend((0..4).map(|j| (Parameter::Viscous(j), 0.5)));
    assert_eq!(sizes(&with_friction, None, &many).unwrap(), (16, 6, 16));
    // the nominal values and half-widths come back without the padding
    let pb =
        AnyProblem::arm_point_to_point(model.clone(), None, &masses(3), &motion(6), None).unwrap();
    assert_eq!(
        pb.nominal(),
        (0..3).map(|i| model.bodies()[i].mass).collect::<Vec<_>>()
    );
    assert_eq!(
        pb.half_widths(),
        masses(3).iter().map(|m| m.1).collect::<Vec<_>>()
    );
    many.push((Parameter::Viscous(4), 0.5));
    assert!(matches!(
        sizes(&with_friction, None, &many),
        Err(Error::OutOfRange { .. })
    ));
    assert!(matches!(sizes(&model, None, &[]), Err(Error::Zero { .. })));
    // a wrong q0 length, a parameter on a joint that is not there
    let short = AnyProblem::arm_point_to_point(model.clone(), None, &masses(6), &motion(5), None);
    assert!(short.is_err());
    assert!(sizes(&model, None, &[(Parameter::LinkMass(6), 1.0)]).is_err());
    // a link mass that becomes negative at a vertex
    let m2 = 1.2 * model.bodies()[2].mass;
    assert!(sizes(&model, None, &[(Parameter::LinkMass(2), m2)]).is_err());
    // an evaluation of one width is refused by a problem of another, with a typed error
    let six =
        AnyProblem::arm_point_to_point(model.clone(), None, &masses(6), &motion(6), None).unwrap();
    let ev = pb
        .evaluate(&pb.min_norm_guess().unwrap(), &[TubeShape::Hyperbox])
        .unwrap();
    assert!(matches!(
        six.sample(
            &pb.min_norm_guess().unwrap(),
            &ev,
            TubeShape::Hyperbox,
            None,
            sensitivity_tubes::record::export::ExportLabels::arm(["a", "b", "c", "d", "e", "f"])
        ),
        Err(Error::DimensionMismatch { .. })
    ));
}

/// A 5-joint chain (the UR10e cut at its fifth joint) plans from the same build, and its hand
/// tangent equals automatic differentiation.
#[test]
fn a_five_joint_chain_runs_on_the_same_build() {
    let dh = ur10e();
    let full = Model::from_dh(&dh).unwrap();
    let bodies = full.bodies()[..5].to_vec();
    let five = Model::new(
        "ur10e-5",
        full.root(),
        full.links()[4].clone(),
        full.links()[..5].to_vec(),
        full.joints()[..5].to_vec(),
        bodies,
        rbd::Placement::from_xyz_rpy([0.0; 3], [0.0; 3]),
    )
    .unwrap();
    assert_eq!(five.dof(), 5);
    let masses: Vec<Parameter> = (0..5).map(Parameter::LinkMass).collect();
    let arm = ArmLoop::<6>::new(five, None, &masses, &UR_Q0[..5]).unwrap();
    let deltas: Vec<f64> = arm.nominal()[..5].iter().map(|m| 0.2 * m).collect();
    let unc = arm.uncertainty(&deltas).unwrap();
    let motion = PointToPoint {
        q0: UR_Q0[..5].to_vec(),
        qf: UR_QF[..5].to_vec(),
        tf: 1.0,
        ts: 0.005,
        integrator: Integrator::Euler,
    };
    let pb = point_to_point(arm, unc, &motion, Some(&[60.0; 5])).unwrap();
    let g = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let a = rollout_with(pb.system(), &g, pb.grid(), Tangent::Automatic).unwrap();
    let b = rollout_with(pb.system(), &g, pb.grid(), Tangent::Hand).unwrap();
    assert_eq!(flat(&a).0.len(), a.len() * 5);
    assert_hand_equals_ad(&a, &b);
    // the tip reaches the goal's neighbourhood: the loop tracks the reference
    let last = a.x_at(a.len() - 1);
    for j in 0..5 {
        assert!((last[j] - UR_QF[j]).abs() < 0.05, "joint {j}: {}", last[j]);
    }
}

/// The friction offsets common to every joint: one column each, the hand tangent equal to
/// automatic differentiation, and a box that would make a friction negative refused.
#[test]
fn common_friction_offsets_have_exact_tangents() {
    let model = Model::from_dh(&ur10e())
        .unwrap()
        .with_friction(&[2.0; 6], &[3.0; 6])
        .unwrap();
    let pars = [Parameter::ViscousAll, Parameter::CoulombAll];
    let arm = ArmLoop::<2>::new(model, None, &pars, &UR_Q0).unwrap();
    assert_eq!(arm.nominal(), [0.0, 0.0]);
    let unc = arm.uncertainty(&[1.0, 1.5]).unwrap();
    arm.check_uncertainty(&unc).unwrap();
    assert!(
        arm.check_uncertainty(&arm.uncertainty(&[2.5, 1.5]).unwrap())
            .is_err()
    );
    let a = guess_trajectory(arm.clone(), unc.clone(), Tangent::Automatic);
    let b = guess_trajectory(arm, unc, Tangent::Hand);
    assert_hand_equals_ad(&a, &b);
    // the viscous offset moves the torque of every joint that moves
    let mid = a.len() / 2;
    assert!(a.theta_at(mid).iter().all(|row| row[0] != 0.0));
}
