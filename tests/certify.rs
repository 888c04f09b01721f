//! Certification (`certify`): the certified plan keeps the limits on its fresh validation set,
//! the tightening is what the rounds measured, and a budget that runs out is an error.

use sensitivity_tubes::eval::certify::{CertifyConfig, certify};
use sensitivity_tubes::eval::montecarlo::{MonteCarlo, validate};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
use sensitivity_tubes::seed::mix;
use sensitivity_tubes::task::InputLimits;
use sensitivity_tubes::{Error, Integrator, TubeShape};

fn cfg(iterations: usize, sigma0: f64) -> PlannerConfig {
    PlannerConfig {
        samples: 16,
        max_iterations: iterations,
        sigma0,
        ..PlannerConfig::default()
    }
}

#[test]
fn certified_plans_keep_the_limits_on_their_fresh_validation_set() {
    // the paper's mass problem on a 10x coarser grid (101 samples), a short first plan
    let pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .coarsened(10)
        .unwrap();
    let plan = Planner::new(&pb, cfg(150, 1.0))
        .unwrap()
        .optimise(&mut NoObserver)
        .unwrap();
    assert!(plan.feasible);
    // true limits at the plan's own first-order bound, so that the linearisation error shows
    let bound = pb
        .evaluate(&plan.reference, &[TubeShape::Hyperbox])
        .unwrap()
        .max_abs_u_plus_radius(TubeShape::Hyperbox);
    let limits = vec![bound; 3];
    let pb = pb
        .to_builder()
        .set(InputLimits::symmetric(limits.clone()).unwrap())
        .build()
        .unwrap();
    let c = CertifyConfig {
        draws: 200,
        validation_draws: 200,
        planner: cfg(120, 0.05),
        ..CertifyConfig::default()
    };
    let (certified, cert) = certify(&pb, &plan, &limits, TubeShape::Hyperbox, &c).unwrap();
    assert!(cert.certified);
    assert!(
        cert.rounds > 0,
        "the linearisation error at the bound needs a re-plan"
    );
    assert_eq!(cert.validation_violations, 0);
    assert!(cert.validation_worst_excess <= 0.0);
    assert_eq!(cert.validation_draws, 200);
    assert_eq!(cert.validation_vertices, 4);
    assert!(cert.tightening.iter().all(|&t| t >= 0.0));
    assert_eq!(cert.rounds > 0, cert.tightening.iter().any(|&t| t > 0.0));
    // the deciding set, drawn again with its own seed, agrees
    let ev = pb
        .evaluate(&certified.reference, &[TubeShape::Hyperbox])
        .unwrap();
    let rep = validate(
        pb.system(),
        &certified.reference,
        pb.grid(),
        &ev.trajectory,
        pb.uncertainty(),
        &limits,
        &MonteCarlo {
            samples: 200,
            vertices: true,
            seed: mix(!c.seed, (cert.validation_sets - 1) as u64),
            shapes: vec![TubeShape::Hyperbox],
            ..MonteCarlo::default()
        },
    )
    .unwrap();
    assert_eq!(rep.limit_violations, 0);
    assert_eq!(rep.worst_limit_excess, cert.validation_worst_excess);
    assert!((cert.cost_certified - ev.cost).abs() <= 1e-15 * ev.cost.abs());
}

#[test]
fn an_exhausted_budget_is_an_error_and_a_clean_plan_needs_no_round() {
    let pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .coarsened(10)
        .unwrap();
    let plan = Planner::new(&pb, cfg(150, 1.0))
        .unwrap()
        .optimise(&mut NoObserver)
        .unwrap();
    // limits so tight that every draw exceeds them, and no re-plan allowed
    let c = CertifyConfig {
        draws: 20,
        validation_draws: 20,
        max_rounds: 0,
        ..CertifyConfig::default()
    };
    let tight = vec![1.0; 3];
    assert!(matches!(
        certify(&pb, &plan, &tight, TubeShape::Hyperbox, &c),
        Err(Error::Exhausted { .. })
    ));
    // limits far above every draw: certified at once, no tightening
    let loose = vec![1e3; 3];
    let (_, cert) = certify(&pb, &plan, &loose, TubeShape::Hyperbox, &c).unwrap();
    assert!(cert.certified && cert.rounds == 0 && cert.tightening == vec![0.0; 3]);
    assert_eq!(cert.cost_first_order, cert.cost_certified);
}

#[test]
fn second_order_certification_makes_the_curvature_bound_hold() {
    use sensitivity_tubes::closed_loop::second_order::rollout_second_order;
    let pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .coarsened(10)
        .unwrap();
    let plan = Planner::new(&pb, cfg(150, 1.0))
        .unwrap()
        .optimise(&mut NoObserver)
        .unwrap();
    let limits = vec![16.0; 3];
    let c = CertifyConfig {
        draws: 50,
        validation_draws: 200,
        planner: cfg(120, 0.05),
        second_order: true,
        ..CertifyConfig::default()
    };
    let (certified, cert) = certify(&pb, &plan, &limits, TubeShape::Hyperbox, &c).unwrap();
    assert!(cert.certified);
    let so = rollout_second_order(pb.system(), &certified.reference, pb.grid()).unwrap();
    // after the tube skip (no tube there), |u| + α₁ + q stays within the limit everywhere
    let mut worst = f64::NEG_INFINITY;
    for i in pb.tube_skip()..so.len() {
        for (k, limit) in limits.iter().enumerate() {
            let r = so.input_radius(pb.uncertainty(), i, k);
            worst = worst.max(so.u_at(i)[k].abs() + r.linear + r.quadratic - limit);
        }
    }
    assert!(
        worst <= 1e-9,
        "second-order bound exceeds the limit by {worst}"
    );
    assert!(cert.rounds > 0 || worst <= 0.0);
    assert!(cert.cost_certified >= cert.cost_first_order * (1.0 - 1e-12) || cert.rounds == 0);
}
