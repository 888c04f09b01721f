//! Bad input gets a typed error, never a panic or a silently wrong result.

use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::task::InputLimits;
use sensitivity_tubes::tube::{order_for_coverage, volume_ratio};
use sensitivity_tubes::{
    Boundary, CurveFamily, Error, Grid, Integrator, SplineBasis, SplineReference, TubeShape,
    Uncertainty,
};

#[test]
fn uncertainty_must_be_positive_and_finite() {
    assert_eq!(
        Uncertainty::<2>::boxed([1.0, 1.0], [0.1, -0.2]),
        Err(Error::NonPositiveUncertainty {
            index: 1,
            value: -0.2
        })
    );
    assert_eq!(
        Uncertainty::<2>::boxed([1.0, 1.0], [0.0, 0.2]),
        Err(Error::NonPositiveUncertainty {
            index: 0,
            value: 0.0
        })
    );
    assert!(matches!(
        Uncertainty::<2>::boxed([1.0, 1.0], [f64::NAN, 0.2]),
        Err(Error::NonPositiveUncertainty { index: 0, .. })
    ));
    assert_eq!(
        Uncertainty::<2>::boxed([f64::INFINITY, 1.0], [0.1, 0.2]),
        Err(Error::NonFinite {
            what: "nominal parameters"
        })
    );
    assert!(matches!(
        Uncertainty::<2>::relative([1.0, 2.0], -0.25),
        Err(Error::NonPositiveUncertainty { .. })
    ));
    assert!(matches!(
        Uncertainty::<2>::zonotope([1.0, 2.0], vec![[0.0, 0.0]]),
        Err(Error::NonPositiveUncertainty { .. })
    ));
}

#[test]
fn superquadric_order_below_one_is_rejected() {
    assert_eq!(
        TubeShape::superquadric(0.5),
        Err(Error::InvalidOrder { k: 0.5 })
    );
    assert!(TubeShape::superquadric(f64::NAN).is_err());
    assert_eq!(
        TubeShape::superquadric(f64::INFINITY),
        Ok(TubeShape::Hyperbox)
    );
    assert_eq!(volume_ratio(6, 0.9), Err(Error::InvalidOrder { k: 0.9 }));
    assert!(order_for_coverage(6, 1.0).is_err());
    assert!(order_for_coverage(6, 0.0).is_err());
    let unc = Uncertainty::<2>::boxed([1.0, 1.0], [0.1, 0.2]).unwrap();
    assert_eq!(
        unc.radius_along(TubeShape::Superquadric { k: 0.0 }, &[1.0], &[[1.0, 2.0]]),
        Err(Error::InvalidOrder { k: 0.0 })
    );
    let err = TubeShape::superquadric(0.5).unwrap_err().to_string();
    assert!(err.contains("k must be >= 1"), "{err}");
}

#[test]
fn wrong_dimensions_are_rejected() {
    let unc = Uncertainty::<2>::boxed([1.0, 1.0], [0.1, 0.2]).unwrap();
    assert!(matches!(
        unc.radius_along(TubeShape::Hyperbox, &[1.0, 0.0], &[[1.0, 2.0]]),
        Err(Error::DimensionMismatch {
            what: "direction",
            expected: 1,
            got: 2
        })
    ));
    let fam = CurveFamily::new(
        SplineBasis::new(8, 9).unwrap(),
        5.0,
        &Boundary::rest(&[0.0; 3]),
        &Boundary::rest(&[1.0; 3]),
    )
    .unwrap();
    assert!(matches!(
        fam.curve(&[0.0; 8]),
        Err(Error::DimensionMismatch {
            expected: 9,
            got: 8,
            ..
        })
    ));
    assert!(matches!(
        CurveFamily::new(
            SplineBasis::new(8, 9).unwrap(),
            5.0,
            &Boundary::rest(&[0.0; 3]),
            &Boundary::rest(&[1.0; 2]),
        ),
        Err(Error::DimensionMismatch { .. })
    ));
    // a reference with the wrong number of outputs for the system
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let r1 = SplineReference::from_monomials(&[vec![0.0; 9]], 5.0).unwrap();
    assert!(matches!(
        sensitivity_tubes::rollout(pb.system(), &r1, pb.grid()),
        Err(Error::DimensionMismatch {
            what: "reference outputs",
            ..
        })
    ));
    // input limits of the wrong size: refused when the problem is built
    assert!(matches!(
        pb.to_builder()
            .set(InputLimits::symmetric(vec![16.0; 2]).unwrap())
            .build(),
        Err(Error::DimensionMismatch {
            what: "input limits",
            ..
        })
    ));
}

#[test]
fn non_finite_values_are_rejected() {
    let fam = CurveFamily::new(
        SplineBasis::new(8, 9).unwrap(),
        5.0,
        &Boundary::rest(&[0.0]),
        &Boundary::rest(&[1.0]),
    )
    .unwrap();
    assert!(matches!(
        fam.curve(&[0.0, f64::NAN, 1.0]),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        SplineReference::from_monomials(&[vec![f64::INFINITY; 9]], 5.0),
        Err(Error::NonFinite { .. })
    ));
    assert!(matches!(
        CurveFamily::new(
            SplineBasis::new(8, 9).unwrap(),
            5.0,
            &Boundary::rest(&[f64::NAN]),
            &Boundary::rest(&[1.0]),
        ),
        Err(Error::NonFinite { .. })
    ));
}

#[test]
fn time_grid_errors() {
    assert_eq!(
        Grid::new(Integrator::Euler, 0.005, 0.0),
        Err(Error::NonPositiveHorizon { tf: 0.0 })
    );
    assert_eq!(
        Grid::new(Integrator::Euler, 0.005, -1.0),
        Err(Error::NonPositiveHorizon { tf: -1.0 })
    );
    assert_eq!(
        Grid::new(Integrator::Rk4, 0.0, 1.0),
        Err(Error::NonPositiveStep { ts: 0.0 })
    );
    assert_eq!(
        Grid::new(Integrator::Rk4, 0.3, 1.0),
        Err(Error::StepDoesNotDivideHorizon { tf: 1.0, ts: 0.3 })
    );
    assert!(Grid::new(Integrator::Rk4, 2.0, 1.0).is_err());
    assert!(Grid::new(Integrator::Rk4, f64::NAN, 1.0).is_err());
    assert!(matches!(
        SplineReference::from_monomials(&[vec![0.0; 9]], 0.0),
        Err(Error::NonPositiveHorizon { .. })
    ));
}

#[test]
fn zero_samples_and_impossible_limits() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let ev = pb.evaluate(&r, &[TubeShape::Hyperbox]).unwrap();
    let cfg = MonteCarlo {
        samples: 0,
        vertices: false,
        ..MonteCarlo::default()
    };
    assert_eq!(
        montecarlo::validate(
            pb.system(),
            &r,
            pb.grid(),
            &ev.trajectory,
            pb.uncertainty(),
            pb.symmetric_input_limits().unwrap(),
            &cfg
        ),
        Err(Error::Zero {
            what: "Monte Carlo draws"
        })
    );
    assert_eq!(
        montecarlo::validate(
            pb.system(),
            &r,
            pb.grid(),
            &ev.trajectory,
            pb.uncertainty(),
            &[16.0, -1.0, 16.0],
            &MonteCarlo::default()
        ),
        Err(Error::ImpossibleLimit {
            index: 1,
            value: -1.0
        })
    );
    assert!(SplineBasis::new(8, 5).is_err());
    assert!(SplineBasis::new(1, 9).is_err());
    assert!(matches!(
        CurveFamily::new(
            SplineBasis::new(8, 9).unwrap(),
            5.0,
            &Boundary::rest(&[]),
            &Boundary::rest(&[]),
        ),
        Err(Error::Zero { .. })
    ));
}

#[test]
fn user_numbers_are_checked_naming_the_setting() {
    use sensitivity_tubes::check;
    // a NaN payload mass used to plan without a payload: refused, naming the flag
    let e = check::non_negative("--payload-mass (kg)", f64::NAN).unwrap_err();
    assert!(matches!(
        e,
        Error::InvalidValue {
            what: "--payload-mass (kg)",
            requirement: "a finite number >= 0",
            value,
        } if value.is_nan()
    ));
    assert_eq!(
        e.to_string(),
        "--payload-mass (kg) must be a finite number >= 0, got NaN"
    );
    assert_eq!(check::non_negative("m", 0.0), Ok(0.0));
    for bad in [-1.0, f64::INFINITY, f64::NEG_INFINITY] {
        assert!(check::non_negative("m", bad).is_err(), "{bad}");
    }
    assert_eq!(check::positive("--ts (s)", 0.005), Ok(0.005));
    for bad in [0.0, -0.005, f64::NAN, f64::INFINITY] {
        let e = check::positive("--ts (s)", bad).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("--ts (s) must be a finite number > 0"),
            "{e}"
        );
    }
    assert_eq!(check::finite("--q0", -3.0), Ok(-3.0));
    assert!(check::finite("--q0", f64::NAN).is_err());
    assert_eq!(check::all_finite("--q0", &[0.0, -1.0]), Ok(()));
    assert!(matches!(
        check::all_finite("--q0", &[0.0, f64::INFINITY, f64::NAN]),
        Err(Error::InvalidValue { what: "--q0", value, .. }) if value == f64::INFINITY
    ));
    assert_eq!(check::open_unit_interval("--confidence", 0.95), Ok(0.95));
    for bad in [0.0, 1.0, 1.5, f64::NAN] {
        assert!(
            check::open_unit_interval("--confidence", bad).is_err(),
            "{bad}"
        );
    }
    // a link mass at ±100 % or more reaches zero or below at a vertex
    assert_eq!(check::relative_half_width("--link-masses", 0.2), Ok(0.2));
    assert_eq!(check::relative_half_width("--link-masses", 0.0), Ok(0.0));
    for bad in [1.0, 2.0, -0.1, f64::NAN] {
        let e = check::relative_half_width("--link-masses", bad).unwrap_err();
        assert!(e.to_string().contains("[0, 1)"), "{e}");
    }
    // a half-width beyond the nominal makes the mass negative at a vertex
    assert_eq!(
        check::half_width_within("--payload-mass-delta (kg)", 5.0, "--payload-mass (kg)", 5.0),
        Ok(5.0)
    );
    let e = check::half_width_within("--payload-mass-delta (kg)", 6.0, "--payload-mass (kg)", 5.0)
        .unwrap_err();
    assert_eq!(
        e,
        Error::DeltaExceedsNominal {
            what: "--payload-mass-delta (kg)",
            delta: 6.0,
            nominal_what: "--payload-mass (kg)",
            nominal: 5.0
        }
    );
    assert!(e.to_string().contains("negative at a vertex"), "{e}");
    assert!(matches!(
        check::half_width_within("d", f64::NAN, "m", 5.0),
        Err(Error::InvalidValue { what: "d", .. })
    ));
    assert!(matches!(
        check::half_width_within("d", 1.0, "m", f64::NAN),
        Err(Error::InvalidValue { what: "m", .. })
    ));
}

#[test]
fn a_basis_too_large_for_the_planner_is_refused_at_once() {
    use sensitivity_tubes::planner::{MAX_FREE_COORDINATES, Planner, PlannerConfig};
    // the mass has 3 (control points - 6) free coordinates
    let largest = MAX_FREE_COORDINATES / 3 + 6;
    let pb = mass::paper_problem(Integrator::Euler, largest + 1).unwrap();
    let n = pb.family().n_free();
    assert!(n > MAX_FREE_COORDINATES);
    let start = std::time::Instant::now();
    let e = Planner::new(&pb, PlannerConfig::default()).err().unwrap();
    assert_eq!(
        e,
        Error::TooManyFreeCoordinates {
            n,
            max: MAX_FREE_COORDINATES
        }
    );
    assert!(e.to_string().contains("O(n^3)"), "{e}");
    // refused before the scorer's n + 1 probe rollouts
    assert!(start.elapsed().as_secs_f64() < 5.0);
    let pb = mass::paper_problem(Integrator::Euler, largest).unwrap();
    assert!(pb.family().n_free() <= MAX_FREE_COORDINATES);
}
