//! The library pieces the examples are built from: the summaries (`to_json`), the campaign and
//! radius-ratio computations, the arm's parameter choice and default motion, and the mass
//! paper's published cases.

use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::arm::{PANDA_READY, default_start, quarter_turn};
use sensitivity_tubes::paper::{mass, ur};
use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
use sensitivity_tubes::rbd::Model;
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary};
use sensitivity_tubes::robots::serial_arm::{Parameter, UncertainChoice, link_masses};
use sensitivity_tubes::tube::{RadiusRatios, radius_ratios};
use sensitivity_tubes::{Integrator, TubeShape, Uncertainty};

#[test]
fn the_default_arm_motion_is_the_papers_on_six_joints_and_the_pandas_on_seven() {
    assert_eq!(quarter_turn(&ur::UR_Q0), ur::UR_QF.to_vec());
    assert_eq!(default_start(6), ur::UR_Q0.to_vec());
    assert_eq!(default_start(3), ur::UR_Q0[..3].to_vec());
    assert_eq!(default_start(7), PANDA_READY.to_vec());
    assert!(quarter_turn(&[]).is_empty());
}

#[test]
fn uncertain_choice_lists_the_parameters_in_column_order() {
    let model = Model::from_dh(&sensitivity_tubes::robots::ur::ur5e_paper()).expect("model");
    let masses = link_masses(&model, 0.2);
    assert_eq!(masses.len(), model.dof());
    for (i, (p, d)) in masses.iter().enumerate() {
        assert_eq!(*p, Parameter::LinkMass(i));
        assert_eq!(*d, 0.2 * model.bodies()[i].mass);
    }
    let choice = UncertainChoice {
        link_masses: 0.0,
        payload_mass: 1.0,
        payload_com: [0.0, 0.05, 0.0],
        viscous: 0.1,
        coulomb: 0.2,
        friction_per_joint: false,
    };
    assert_eq!(
        choice.parameters(&model, true),
        vec![
            (Parameter::PayloadMass, 1.0),
            (Parameter::PayloadCom(1), 0.05),
            (Parameter::ViscousAll, 0.1),
            (Parameter::CoulombAll, 0.2),
        ]
    );
    // without a payload its parameters are left out; per joint, one column each
    let per_joint = UncertainChoice {
        friction_per_joint: true,
        coulomb: 0.0,
        ..choice
    };
    let p = per_joint.parameters(&model, false);
    assert_eq!(p.len(), model.dof());
    assert!(
        p.iter()
            .enumerate()
            .all(|(j, c)| *c == (Parameter::Viscous(j), 0.1))
    );
}

#[test]
fn radius_ratios_skip_negligible_rows_and_start_at_one_for_the_hyperbox() {
    let unc = Uncertainty::relative([1.0, 2.0], 0.5).expect("box");
    let theta = [[0.0, 0.0], [1.0, 0.0], [1.0, -1.0]];
    let shapes = [TubeShape::Hyperbox, TubeShape::Ellipsoid];
    let RadiusRatios {
        ratios,
        skipped,
        nonmonotone,
    } = radius_ratios(&unc, [&theta[..]], &shapes, 1e-12);
    assert_eq!(skipped, 1);
    assert_eq!(ratios[0], vec![1.0, 1.0]);
    // a = (0.5, 0) and (0.5, -1): ‖a‖₂/‖a‖₁
    assert_eq!(ratios[1][0], 1.0);
    assert!((ratios[1][1] - 1.25f64.sqrt() / 1.5).abs() < 1e-15);
    // the ellipsoid's ratio falls below the hyperbox's: not monotone in this order
    assert_eq!(nonmonotone, 1);
}

#[test]
fn the_summaries_of_a_plan_and_its_monte_carlo_have_the_examples_keys() {
    let pb = mass::paper_problem(Integrator::Euler, 9).expect("problem");
    let cases = mass::published_cases(&pb).expect("cases");
    let keys: Vec<&str> = cases.iter().map(|c| c.key).collect();
    assert_eq!(keys, ["initial_guess", "res_sq", "res_box"]);
    assert_eq!(cases[1].paper_cost, Some(mass::PAPER_COST_SUPERQUADRIC));

    let cfg = PlannerConfig {
        samples: 8,
        max_iterations: 2,
        ..PlannerConfig::default()
    };
    let plan = Planner::new(&pb, cfg)
        .expect("planner")
        .optimise(&mut NoObserver)
        .expect("plan");
    let shapes = [TubeShape::Hyperbox, TubeShape::Ellipsoid];
    let ev = pb.evaluate(&plan.reference, &shapes).expect("evaluation");
    let run = PlanRun {
        shape: TubeShape::Hyperbox,
        threads: 1,
        integrator: Integrator::Euler,
        seed: 0,
    };
    let v = PlanSummary::of(&plan, &ev, &shapes, run).to_json();
    assert_eq!(v["cost"], serde_json::json!(ev.cost));
    assert_eq!(
        v["hyperbox_margin"],
        serde_json::json!(ev.margin_of(TubeShape::Hyperbox))
    );
    assert_eq!(
        v["margin"]["ellipsoid"],
        serde_json::json!(ev.margin_of(TubeShape::Ellipsoid))
    );
    assert_eq!(v["tube"], "hyperbox");
    assert!(v["k"].is_null() && v.get("z").is_none());
    assert_eq!(
        v["convergence"].as_array().map(Vec::len),
        Some(plan.history.len())
    );

    let mc = MonteCarlo {
        samples: 4,
        shapes: shapes.to_vec(),
        ..MonteCarlo::default()
    };
    let rep = montecarlo::validate_plan(&pb, &plan.reference, &ev, &mc).expect("report");
    let m = rep.to_json(7, true);
    assert_eq!(m["samples"], serde_json::json!(rep.draws));
    assert_eq!(
        (m["seed"].as_u64(), m["saturated"].as_bool()),
        (Some(7), Some(true))
    );
    assert_eq!(
        m["hyperbox"]["margin"],
        serde_json::json!(rep.shapes[0].margin)
    );
    assert!(m["ellipsoid"].get("paper_invalid").is_some());
    assert!(m.get("gaussian").is_none() && m.get("second_order_tube").is_none());
    let table = rep.table("Monte Carlo", "N");
    assert!(table.starts_with("Monte Carlo: ") && table.ends_with('\n'));
    assert_eq!(table.lines().count(), 2 + shapes.len());
}
