//! Bad input gets a typed error, never a panic or a silently wrong result.

use sensitivity_tubes::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::problems::mass;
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
