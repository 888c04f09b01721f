//! Every operation of `HyperDual` against `f64` (value), `Dual` (gradient, bit for bit),
//! central differences of the value (gradient) and central differences of the `Dual`
//! gradient (Hessian), with inner functions whose gradient and Hessian are both non-zero, so
//! that the `f'(a) H_a` and the `f''(a) ∇a ∇aᵀ` terms are both exercised.

use sensitivity_tubes::ad::HyperDual;
use sensitivity_tubes::{Dual, Real, Scalar};

const N: usize = 3;
const P0: [f64; N] = [0.7, -0.4, 1.3];

/// A non-trivial inner function: non-zero gradient and Hessian, value about 0.73 at `P0`.
fn inner<S: Scalar>(p: &[S; N]) -> S {
    p[0] * p[1] + p[2] * 0.3 - p[1] * p[1] * 0.5 + p[0]
}

/// A positive inner function (about 2.26 at `P0`), for sqrt, ln, recip, powf and division.
fn positive<S: Scalar>(p: &[S; N]) -> S {
    p[0] * p[1] * 0.3 + p[2] * p[2] * 0.5 + 1.5
}

#[derive(Debug, Clone, Copy)]
enum Op {
    Sin,
    Cos,
    SinCosSin,
    SinCosCos,
    Sqrt,
    Recip,
    Exp,
    Ln,
    Sinh,
    Cosh,
    Tanh,
    Tan,
    Atan,
    Atan2,
    Atan2Neg,
    Powi(i32),
    Powf(f64),
    Abs,
    AbsNeg,
    Sign,
    AddRe,
    SubRe,
    Add,
    Sub,
    Mul,
    Div,
    Neg,
    AddF,
    SubF,
    MulF,
    DivF,
    AddAssign,
    SubAssign,
    MulAssign,
    DivAssign,
    AddAssignF,
    SubAssignF,
    MulAssignF,
    /// A longer composition (the function of the `dual` unit test).
    Composite,
}

const OPS: &[Op] = &[
    Op::Sin,
    Op::Cos,
    Op::SinCosSin,
    Op::SinCosCos,
    Op::Sqrt,
    Op::Recip,
    Op::Exp,
    Op::Ln,
    Op::Sinh,
    Op::Cosh,
    Op::Tanh,
    Op::Tan,
    Op::Atan,
    Op::Atan2,
    Op::Atan2Neg,
    Op::Powi(0),
    Op::Powi(1),
    Op::Powi(2),
    Op::Powi(3),
    Op::Powi(-2),
    Op::Powf(0.0),
    Op::Powf(1.0),
    Op::Powf(2.5),
    Op::Powf(-1.5),
    Op::Abs,
    Op::AbsNeg,
    Op::Sign,
    Op::AddRe,
    Op::SubRe,
    Op::Add,
    Op::Sub,
    Op::Mul,
    Op::Div,
    Op::Neg,
    Op::AddF,
    Op::SubF,
    Op::MulF,
    Op::DivF,
    Op::AddAssign,
    Op::SubAssign,
    Op::MulAssign,
    Op::DivAssign,
    Op::AddAssignF,
    Op::SubAssignF,
    Op::MulAssignF,
    Op::Composite,
];

fn eval<S: Scalar>(op: Op, p: &[S; N]) -> S {
    let a = inner(p);
    let b = positive(p);
    match op {
        Op::Sin => a.sin(),
        Op::Cos => a.cos(),
        Op::SinCosSin => a.sin_cos().0,
        Op::SinCosCos => a.sin_cos().1,
        Op::Sqrt => b.sqrt(),
        Op::Recip => b.recip(),
        Op::Exp => a.exp(),
        Op::Ln => b.ln(),
        Op::Sinh => a.sinh(),
        Op::Cosh => a.cosh(),
        Op::Tanh => a.tanh(),
        Op::Tan => a.tan(),
        Op::Atan => a.atan(),
        Op::Atan2 => a.atan2(b),
        // second and third quadrant: the branch cut of atan2 is far, the formula the same
        Op::Atan2Neg => a.atan2(-b),
        Op::Powi(n) => a.powi(n),
        Op::Powf(e) => b.powf(e),
        Op::Abs => a.abs(),
        Op::AbsNeg => (-a).abs(),
        Op::Sign => a.sign(),
        Op::AddRe => a.add_re(0.37),
        Op::SubRe => a.sub_re(0.37),
        Op::Add => a + b,
        Op::Sub => a - b,
        Op::Mul => a * b,
        Op::Div => a / b,
        Op::Neg => -a,
        Op::AddF => a + 1.7,
        Op::SubF => a - 1.7,
        Op::MulF => a * 1.7,
        Op::DivF => a / 1.7,
        Op::AddAssign => {
            let mut c = a;
            c += b;
            c
        }
        Op::SubAssign => {
            let mut c = a;
            c -= b;
            c
        }
        Op::MulAssign => {
            let mut c = a;
            c *= b;
            c
        }
        Op::DivAssign => {
            let mut c = a;
            c /= b;
            c
        }
        Op::AddAssignF => {
            let mut c = a;
            c += 1.7;
            c
        }
        Op::SubAssignF => {
            let mut c = a;
            c -= 1.7;
            c
        }
        Op::MulAssignF => {
            let mut c = a;
            c *= 1.7;
            c
        }
        Op::Composite => {
            let (x, y) = (p[0], p[1]);
            (x * y + x.sin() * 3.0) / (y.cos() + 2.0) - b.sqrt() * y.recip()
                + (a * b).tanh() * x.atan2(y)
        }
    }
}

fn hyper(op: Op, p: [f64; N]) -> HyperDual<N> {
    eval(op, &std::array::from_fn(|j| HyperDual::variable(p[j], j)))
}

fn dual(op: Op, p: [f64; N]) -> Dual<N> {
    eval(op, &std::array::from_fn(|j| Dual::variable(p[j], j)))
}

fn plain(op: Op, p: [f64; N]) -> f64 {
    eval(op, &p)
}

fn shifted(p: [f64; N], i: usize, h: f64) -> [f64; N] {
    let mut q = p;
    q[i] += h;
    q
}

#[test]
fn every_operation_has_exact_first_and_second_derivatives() {
    for &op in OPS {
        let v = hyper(op, P0);
        let d = dual(op, P0);
        // value and gradient are the Dual ones, bit for bit; the value is the f64 one up to
        // round-off (`x / c` is `x · (1/c)` on duals, as on Dual)
        assert_eq!(v.to_dual(), d, "{op:?}: first-order part against Dual");
        let f = plain(op, P0);
        assert!(
            (v.re - f).abs() <= 4.0 * f64::EPSILON * f.abs(),
            "{op:?}: value"
        );
        assert!(v.is_finite(), "{op:?}: {v:?}");
        // the gradient against central differences of the value
        let h = 1e-6;
        for j in 0..N {
            let fd = (plain(op, shifted(P0, j, h)) - plain(op, shifted(P0, j, -h))) / (2.0 * h);
            assert!(
                (v.g[j] - fd).abs() <= 1e-8 * fd.abs().max(1.0),
                "{op:?}: g[{j}] = {} against {fd}",
                v.g[j]
            );
        }
        // the Hessian against central differences of the Dual gradient; symmetric exactly
        let h = 1e-5;
        let scale = v.h.iter().flatten().fold(1.0f64, |m, x| m.max(x.abs()));
        for i in 0..N {
            let (gp, gm) = (dual(op, shifted(P0, i, h)), dual(op, shifted(P0, i, -h)));
            for j in 0..N {
                let fd = (gp.eps[j] - gm.eps[j]) / (2.0 * h);
                assert!(
                    (v.h[i][j] - fd).abs() <= 1e-7 * scale,
                    "{op:?}: h[{i}][{j}] = {} against {fd}",
                    v.h[i][j]
                );
                assert_eq!(v.h[i][j].to_bits(), v.h[j][i].to_bits(), "{op:?}: symmetry");
            }
        }
    }
}

#[test]
fn every_non_constant_result_has_a_non_zero_hessian() {
    // so the test above would see a missing f'' term
    for &op in OPS {
        let constant = matches!(op, Op::Powi(0) | Op::Powf(0.0) | Op::Sign);
        let v = hyper(op, P0);
        let nonzero = v.h.iter().flatten().any(|x| *x != 0.0);
        if constant {
            assert!(!nonzero && v.g.iter().all(|x| *x == 0.0), "{op:?}: {v:?}");
        } else {
            assert!(nonzero, "{op:?}: zero Hessian");
        }
    }
}

#[test]
fn constants_variables_and_special_points() {
    let c = HyperDual::<2>::cst(3.0);
    assert_eq!(c, HyperDual::constant(3.0));
    assert_eq!(HyperDual::<2>::from_re(3.0), c);
    assert_eq!(c.real(), 3.0);
    assert_eq!(c.re(), 3.0);
    assert_eq!(HyperDual::<2>::zero().re, 0.0);
    assert_eq!(HyperDual::<2>::one().re, 1.0);
    assert_eq!(<HyperDual<2> as Scalar>::TANGENTS, 2);
    let x = HyperDual::<2>::variable(0.5, 1);
    assert_eq!(x.g, [0.0, 1.0]);
    assert_eq!(x.h, [[0.0; 2]; 2]);
    // x² has Hessian 2 e_1 e_1ᵀ, x·y the off-diagonal 1
    let y = HyperDual::<2>::variable(-2.0, 0);
    assert_eq!((x * x).h, [[0.0, 0.0], [0.0, 2.0]]);
    assert_eq!((x * y).h, [[0.0, 1.0], [1.0, 0.0]]);
    // x¹ and x^1.0 at 0 stay finite (no 0 · ∞ in the f'' term)
    let z = HyperDual::<1>::variable(0.0, 0);
    assert_eq!(z.powi(1), z);
    assert!(z.powi(1).is_finite());
    assert!(z.powf(1.0).is_finite());
    assert_eq!(z.powf(1.0).g, [1.0]);
    assert_eq!(z.powi(2).h, [[2.0]]);
    // |x| at 0: derivative 0 (as Dual), Hessian 0
    assert_eq!(z.abs(), HyperDual::constant(0.0));
    // i32::MIN does not overflow
    let w = HyperDual::<1>::variable(1.0, 0).powi(i32::MIN);
    assert_eq!(w.re, 1.0);
}

#[test]
fn finiteness_and_pivots_see_the_hessian() {
    let x = HyperDual::<2>::variable(2.0, 0);
    assert!(x.is_finite());
    assert_eq!(x.checked_pivot(), Some(x));
    assert_eq!((-x).checked_pivot(), None);
    let mut bad = x;
    bad.h[1][0] = f64::NAN;
    assert!(!bad.is_finite());
    assert_eq!(bad.checked_pivot(), None);
    let mut bad = x;
    bad.g[1] = f64::INFINITY;
    assert!(!bad.is_finite());
    assert_eq!(bad.checked_pivot(), None);
    assert!(!HyperDual::<1>::variable(0.0, 0).sqrt().is_finite());
}
