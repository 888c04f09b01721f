//! The front door (`dynamic::AnyProblem`) plans every shipped robot exactly as the typed API
//! does: the same plan bit for bit, the same evaluation, the same Monte Carlo, and the robot
//! drawn in the log; a wrong pairing is a typed error.

use sensitivity_tubes::dynamic::AnyProblem;
use sensitivity_tubes::eval::montecarlo::MonteCarlo;
use sensitivity_tubes::paper::{mass, ur};
use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
use sensitivity_tubes::record::Recorder;
use sensitivity_tubes::robots::spring_chain;
use sensitivity_tubes::{Error, Integrator, Problem, TubeShape};

fn cfg() -> PlannerConfig {
    PlannerConfig {
        samples: 16,
        max_iterations: 3,
        seed: 7,
        ..PlannerConfig::default()
    }
}

/// Plan, evaluate and validate on the typed problem and through the door: bit for bit equal.
fn same_through_the_door<Sys, const NP: usize>(typed: Problem<Sys, NP>, limits: &[f64])
where
    Sys: sensitivity_tubes::dynamic::Robot<NP>,
{
    let door = AnyProblem::new(typed.clone());
    assert_eq!(door.width(), NP);
    assert_eq!(door.dims(), typed.system().dims());
    assert_eq!(door.nominal(), typed.uncertainty().nominal().to_vec());
    let a = Planner::new(&typed, cfg())
        .unwrap()
        .optimise(&mut NoObserver)
        .unwrap();
    let b = door
        .planner(cfg())
        .unwrap()
        .optimise(&mut NoObserver)
        .unwrap();
    assert_eq!(a.free, b.free, "the same plan");
    assert_eq!(a.score, b.score);
    let shapes = [TubeShape::Hyperbox];
    let ea = typed.evaluate(&a.reference, &shapes).unwrap();
    let eb = door.evaluate(&b.reference, &shapes).unwrap();
    assert_eq!(ea.cost, eb.cost());
    assert_eq!(ea.violation, eb.violation());
    assert_eq!(ea.trajectory.u, eb.u());
    assert_eq!(
        eb.downcast::<NP>().unwrap().trajectory.theta,
        ea.trajectory.theta
    );
    let mc = MonteCarlo {
        samples: 4,
        vertices: false,
        ..MonteCarlo::default()
    };
    let ra = sensitivity_tubes::eval::montecarlo::validate(
        typed.system(),
        &a.reference,
        typed.grid(),
        &ea.trajectory,
        typed.uncertainty(),
        limits,
        &mc,
    )
    .unwrap();
    let rb = door.validate(&b.reference, &eb, limits, &mc).unwrap();
    assert_eq!(ra, rb);
}

#[test]
fn the_mass_plans_through_the_door_as_typed() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    same_through_the_door(pb, &[16.0; 3]);
}

#[test]
fn the_ur_arm_plans_through_the_door_as_typed() {
    let pb = ur::ur10e_problem(Integrator::Euler).unwrap();
    let limits = pb.symmetric_input_limits().unwrap().to_vec();
    same_through_the_door(pb, &limits);
}

#[test]
fn the_spring_chain_plans_through_the_door_as_typed() {
    let pb = spring_chain::problem::<3>(Integrator::Euler, 0.01, 1.0).unwrap();
    same_through_the_door(pb, &[50.0; 3]);
}

/// The door records the plan and draws the robot: the mass's position tube, the arm's tip
/// tube and links.
#[test]
fn the_door_draws_each_robot() {
    let dir = std::env::temp_dir().join(format!("door-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let robots = [
        (
            "mass",
            AnyProblem::new(mass::paper_problem(Integrator::Euler, 9).unwrap()),
            false,
        ),
        (
            "ur10e",
            AnyProblem::new(ur::ur10e_problem(Integrator::Euler).unwrap()),
            true,
        ),
    ];
    for (name, pb, links) in robots {
        let path = dir.join(format!("{name}.mcap"));
        let mut rec = Recorder::create(&path).unwrap();
        let ev = pb
            .evaluate(&pb.min_norm_guess().unwrap(), &[TubeShape::Hyperbox])
            .unwrap();
        pb.record_plan(&mut rec, &ev, 10.0).unwrap();
        let counts = rec.finish().unwrap().counts;
        assert!(counts.contains_key("/plan/inputs"), "{name}: {counts:?}");
        assert!(
            counts.keys().any(|k| k.starts_with("/scene")),
            "{name}: {counts:?}"
        );
        assert_eq!(
            counts.contains_key("/scene/arm"),
            links,
            "{name}: {counts:?}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Pairings across problems and robots are typed errors, never a panic.
#[test]
fn wrong_pairings_are_typed_errors() {
    let mass = AnyProblem::new(mass::paper_problem(Integrator::Euler, 9).unwrap());
    let chain = AnyProblem::new(spring_chain::problem::<4>(Integrator::Euler, 0.01, 1.0).unwrap());
    assert!(matches!(mass.arm(), Err(Error::Unsupported { .. })));
    let ev = chain
        .evaluate(&chain.min_norm_guess().unwrap(), &[TubeShape::Hyperbox])
        .unwrap();
    let r = mass.min_norm_guess().unwrap();
    assert!(matches!(
        mass.validate(&r, &ev, &[16.0; 3], &MonteCarlo::default()),
        Err(Error::DimensionMismatch { .. })
    ));
    let mut rec = Recorder::create(std::env::temp_dir().join("door-pairing.mcap")).unwrap();
    assert!(matches!(
        mass.record_plan(&mut rec, &ev, 10.0),
        Err(Error::DimensionMismatch { .. })
    ));
    drop(rec);
    assert!(matches!(
        mass.planner_with_warmup(&chain, 1, cfg()),
        Err(Error::DimensionMismatch { .. })
    ));
}

/// The paper authors' UR5e (point-mass links, link 6 with `I_zz` only: not consistent at the
/// nominal parameters already) is accepted at run-time sizes, as the `ur10e --model
/// ur5e-paper` example builds it; a box that makes a mass negative is still refused.
#[test]
fn the_authors_ur5e_model_passes_the_vertex_check() {
    use sensitivity_tubes::rbd::Model as ArmModel;
    use sensitivity_tubes::robots::serial_arm::link_masses;
    let model = ArmModel::from_dh(&sensitivity_tubes::robots::ur::ur5e_paper()).unwrap();
    let motion = ur::paper_motion(Integrator::Euler);
    let limits = [23.0; 6];
    let masses = link_masses(&model, ur::UR_MASS_UNCERTAINTY);
    assert!(
        AnyProblem::arm_point_to_point(model.clone(), None, &masses, &motion, Some(&limits))
            .is_ok()
    );
    let too_wide = link_masses(&model, 1.5);
    assert!(matches!(
        AnyProblem::arm_point_to_point(model, None, &too_wide, &motion, Some(&limits)),
        Err(Error::OutOfRange { .. })
    ));
}
