//! The paper's mass problem against the golden numbers of `data/mass_paper_reference.json`
//! (recomputed independently with CasADi/Ipopt; provenance in `data/README.md`).

use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass::{self, RES_BOX, RES_SQ};
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::Value;

fn golden() -> Value {
    serde_json::from_str(include_str!("../data/mass_paper_reference.json")).unwrap()
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

const SQ50: TubeShape = TubeShape::Superquadric { k: 50.0 };
const SHAPES: [TubeShape; 3] = [TubeShape::Hyperbox, SQ50, TubeShape::Ellipsoid];

#[test]
fn published_coefficients_are_the_ones_in_the_data_file() {
    let g = golden();
    for (key, c) in [("res_sq", &RES_SQ), ("res_box", &RES_BOX)] {
        let v: Vec<f64> = g["coefficients"][key]
            .as_array()
            .unwrap()
            .iter()
            .map(num)
            .collect();
        let flat: Vec<f64> = c.iter().flatten().copied().collect();
        // serde_json's default float parser may differ from Rust's in the last ulp
        for (a, b) in v.iter().zip(&flat) {
            assert!((a - b).abs() <= 1e-15 * b.abs(), "{key}: {a} vs {b}");
        }
        assert_eq!(v.len(), 27);
    }
}

#[test]
fn cost_at_the_min_norm_guess() {
    let g = golden();
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let ev = pb.evaluate(&r, &SHAPES).unwrap();
    let want = num(&g["golden"]["cost_at_initial_guess"]);
    assert!(
        (ev.cost - want).abs() <= 1e-6 * want,
        "{} vs {want}",
        ev.cost
    );
    let box_peak = num(&g["golden"]["max_abs_u_plus_alpha_at_initial_guess"]["hyperbox"]);
    let sq_peak = num(&g["golden"]["max_abs_u_plus_alpha_at_initial_guess"]["superquadric_k50"]);
    assert!((16.0 - ev.margin_of(TubeShape::Hyperbox).unwrap() - box_peak).abs() < 1e-3);
    assert!((16.0 - ev.margin_of(SQ50).unwrap() - sq_peak).abs() < 1e-3);
}

#[test]
fn the_authors_solutions() {
    let g = golden();
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let sq = pb
        .evaluate(&mass::paper_solution(&RES_SQ).unwrap(), &SHAPES)
        .unwrap();
    let bx = pb
        .evaluate(&mass::paper_solution(&RES_BOX).unwrap(), &SHAPES)
        .unwrap();
    let gs = &g["golden"]["res_sq"];
    let want = num(&gs["cost"]);
    assert!(
        (sq.cost - want).abs() <= 1e-4 * want,
        "res_sq {} vs {want}",
        sq.cost
    );
    let want = num(&g["golden"]["res_box"]["cost"]);
    assert!(
        (bx.cost - want).abs() <= 1e-4 * want,
        "res_box {} vs {want}",
        bx.cost
    );
    for (shape, key) in [
        (TubeShape::Hyperbox, "hyperbox"),
        (SQ50, "superquadric_k50"),
        (TubeShape::Ellipsoid, "ellipsoid"),
    ] {
        let m = sq.margin_of(shape).unwrap();
        let want = num(&gs["margin_to_16N"][key]);
        assert!(
            (m - want).abs() <= 1e-3,
            "res_sq margin {key}: {m} vs {want}"
        );
        let m = bx.margin_of(shape).unwrap();
        let want = num(&g["golden"]["res_box"]["margin_to_16N"][key]);
        assert!(
            (m - want).abs() <= 1e-3,
            "res_box margin {key}: {m} vs {want}"
        );
        let r = sq.max_radius_of(shape).unwrap();
        for (axis, w) in gs["max_radius_per_axis"][key]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            assert!((r[axis] - num(w)).abs() <= 1e-3, "radius {key} axis {axis}");
        }
    }
}

#[test]
fn monte_carlo_is_deterministic_for_any_thread_count_and_the_box_holds_for_small_boxes() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let r = mass::paper_solution(&RES_SQ).unwrap();
    let ev = pb.evaluate(&r, &SHAPES).unwrap();
    let cfg = MonteCarlo {
        samples: 40,
        seed: 11,
        tube_skip: pb.tube_skip(),
        keep: 2,
        ..MonteCarlo::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                montecarlo::validate(
                    pb.system(),
                    &r,
                    pb.grid(),
                    &ev.trajectory,
                    pb.uncertainty(),
                    pb.symmetric_input_limits().unwrap(),
                    &cfg,
                )
                .unwrap()
            })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a, b);
    assert_eq!(a.draws, 44);
    assert_eq!(a.kept.len(), 2);
    // the superquadric solution keeps every perturbed input below 16 N (paper Fig. 3)
    assert_eq!(a.limit_violations, 0);
    assert!(a.max_abs_u < 16.0);
    // ellipsoid under-estimates: more draws leave it than leave the box
    assert!(a.shapes[2].outside_2pct > a.shapes[0].outside_2pct);

    // With a ±1 % box the linearisation error is ~25× smaller: nothing leaves the hyperbox
    // tube by 2 %, while the ellipsoid is still left by many draws.
    let small = pb
        .to_builder()
        .uncertainty(
            sensitivity_tubes::Uncertainty::relative(*pb.uncertainty().nominal(), 0.01).unwrap(),
        )
        .build()
        .unwrap();
    let ev = small.evaluate(&r, &SHAPES).unwrap();
    let rep = montecarlo::validate(
        small.system(),
        &r,
        small.grid(),
        &ev.trajectory,
        small.uncertainty(),
        small.symmetric_input_limits().unwrap(),
        &cfg,
    )
    .unwrap();
    assert_eq!(rep.shapes[0].outside_2pct, 0.0, "{:?}", rep.shapes[0]);
    assert!(rep.shapes[0].worst_excess_pct < 1.0);
    assert!(rep.shapes[2].outside_2pct > 0.2);
}
