//! The elementary functions of [`Real`] on dual numbers: tangents against central finite
//! differences of the `f64` function, `Dual<N, Lanes>` against `Dual<N>` lane by lane bit for
//! bit, and small plants with friction written once over the scalar type.

use sensitivity_tubes::ad::{LANES, Lanes};
use sensitivity_tubes::{Dual, Real, Scalar};

/// One function of [`Real`], applied to `y` (and to `x` for `atan2`, the only binary one).
#[derive(Clone, Copy, Debug)]
enum Fun {
    Sin,
    Cos,
    /// The sine of `sin_cos`.
    SinCos0,
    /// The cosine of `sin_cos`.
    SinCos1,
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
    Powi(i32),
    Powf(f64),
    Abs,
    Sign,
}

impl Fun {
    fn eval<R: Real>(self, y: R, x: R) -> R {
        match self {
            Fun::Sin => y.sin(),
            Fun::Cos => y.cos(),
            Fun::SinCos0 => y.sin_cos().0,
            Fun::SinCos1 => y.sin_cos().1,
            Fun::Sqrt => y.sqrt(),
            Fun::Recip => y.recip(),
            Fun::Exp => y.exp(),
            Fun::Ln => y.ln(),
            Fun::Sinh => y.sinh(),
            Fun::Cosh => y.cosh(),
            Fun::Tanh => y.tanh(),
            Fun::Tan => y.tan(),
            Fun::Atan => y.atan(),
            Fun::Atan2 => y.atan2(x),
            Fun::Powi(n) => y.powi(n),
            Fun::Powf(e) => y.powf(e),
            Fun::Abs => y.abs(),
            Fun::Sign => y.sign(),
        }
    }

    /// Points `(y, x)` where the function is differentiable with a nonzero derivative (`x` is
    /// used by `atan2` only), negative arguments included wherever the function is defined.
    fn points(self) -> Vec<(f64, f64)> {
        let unary = |v: &[f64]| v.iter().map(|&y| (y, 1.0)).collect();
        match self {
            Fun::Sin | Fun::Cos | Fun::SinCos0 | Fun::SinCos1 => {
                unary(&[-2.3, -0.7, 0.4, 1.1, 2.9])
            }
            Fun::Sqrt => unary(&[0.05, 0.3, 1.7, 42.0]),
            Fun::Recip => unary(&[-3.1, -0.4, 0.25, 2.0]),
            Fun::Exp => unary(&[-4.0, -0.6, 0.0, 0.9, 5.5]),
            Fun::Ln => unary(&[0.05, 0.4, 1.0, 1.3, 17.0]),
            Fun::Sinh => unary(&[-3.0, -0.2, 0.0, 0.8, 4.0]),
            Fun::Cosh => unary(&[-3.0, -0.2, 0.8, 4.0]),
            Fun::Tanh => unary(&[-3.0, -0.5, 0.0, 0.3, 2.5]),
            Fun::Tan => unary(&[-1.2, -0.4, 0.0, 0.7, 1.4]),
            Fun::Atan => unary(&[-5.0, -0.6, 0.0, 0.3, 3.0]),
            // the four quadrants, the positive axes, and just above the branch cut
            Fun::Atan2 => vec![
                (0.7, 1.2),
                (0.9, -0.4),
                (-1.3, -0.8),
                (-0.5, 2.0),
                (1.0, 0.0),
                (0.0, 1.5),
                (-2.0, 0.0),
                (0.05, -1.0),
            ],
            Fun::Powi(_) => unary(&[-1.7, -0.6, 0.45, 1.3, 2.2]),
            Fun::Powf(e) if e == e.round() => unary(&[-1.4, -0.3, 0.2, 1.0, 3.3]),
            Fun::Powf(_) => unary(&[0.2, 1.0, 3.3]),
            Fun::Abs => unary(&[-2.5, -0.3, 0.4, 1.9]),
            Fun::Sign => unary(&[-2.5, -0.3, 0.4, 1.9]),
        }
    }

    /// Extra points for the bit-for-bit comparison: edges where the derivative is 0, infinite
    /// or NaN, which must agree as well.
    fn edges(self) -> Vec<(f64, f64)> {
        let unary = |v: &[f64]| v.iter().map(|&y| (y, 1.0)).collect();
        match self {
            Fun::Atan2 => vec![(0.0, -1.0), (-0.0, -1.0), (0.0, 0.0), (1e200, 3e199)],
            Fun::Sqrt | Fun::Ln | Fun::Recip | Fun::Powf(_) | Fun::Powi(_) => {
                unary(&[0.0, -0.0, -2.0, 1e-310, 1e300, f64::INFINITY])
            }
            _ => unary(&[0.0, -0.0, 710.0, -800.0, 1e-310, f64::INFINITY, f64::NAN]),
        }
    }
}

/// Every function, with integer powers of both signs and real exponents of several kinds.
fn all() -> Vec<Fun> {
    let mut v = vec![
        Fun::Sin,
        Fun::Cos,
        Fun::SinCos0,
        Fun::SinCos1,
        Fun::Sqrt,
        Fun::Recip,
        Fun::Exp,
        Fun::Ln,
        Fun::Sinh,
        Fun::Cosh,
        Fun::Tanh,
        Fun::Tan,
        Fun::Atan,
        Fun::Atan2,
        Fun::Abs,
        Fun::Sign,
    ];
    v.extend([-3, -1, 0, 1, 2, 3, 5].map(Fun::Powi));
    v.extend([-1.5, 0.0, 0.5, 1.0, 2.0, 2.7, 3.0].map(Fun::Powf));
    v
}

/// Fourth-order central difference `f'(p)`, step relative to `|p|` (at least 1e-4).
fn central(f: impl Fn(f64) -> f64, p: f64) -> f64 {
    let h = 1e-4 * p.abs().max(1.0);
    (f(p - 2.0 * h) - 8.0 * f(p - h) + 8.0 * f(p + h) - f(p + 2.0 * h)) / (12.0 * h)
}

/// Relative error of `ad` against `fd`, checked below 1e-7; returns it.
fn check_close(what: &str, ad: f64, fd: f64) -> f64 {
    let rel = (ad - fd).abs() / fd.abs();
    assert!(
        rel < 1e-7,
        "{what}: dual {ad:e}, finite differences {fd:e}, relative error {rel:e}"
    );
    rel
}

/// Zero tangents only: a constant result.
fn assert_zero_tangents<const N: usize>(what: &str, d: Dual<N>) {
    assert!(
        d.eps.iter().all(|&e| e == 0.0),
        "{what}: tangents {:?}",
        d.eps
    );
}

#[test]
fn derivatives_match_central_differences() {
    let mut worst: f64 = 0.0;
    for fun in all() {
        for (y0, x0) in fun.points() {
            let what = format!("{fun:?} at ({y0}, {x0})");
            let f64_value = fun.eval(y0, x0);
            if let Fun::Atan2 = fun {
                // ∂/∂y in tangent 0, ∂/∂x in tangent 1
                let d = fun.eval(Dual::<2>::variable(y0, 0), Dual::<2>::variable(x0, 1));
                assert_eq!(d.re.to_bits(), f64_value.to_bits(), "{what}: value");
                let dy = central(|y| fun.eval(y, x0), y0);
                let dx = central(|x| fun.eval(y0, x), x0);
                for (ad, fd) in [(d.eps[0], dy), (d.eps[1], dx)] {
                    if fd.abs() < 1e-12 {
                        assert!(ad.abs() < 1e-15, "{what}: dual {ad:e}, expected 0");
                    } else {
                        worst = worst.max(check_close(&what, ad, fd));
                    }
                }
                continue;
            }
            // two tangents seeded 1 and −0.5: the chain rule must scale both
            let d = fun.eval(Dual::<2>::new(y0, [1.0, -0.5]), Dual::cst(x0));
            assert_eq!(d.re.to_bits(), f64_value.to_bits(), "{what}: value");
            match fun {
                Fun::Sign | Fun::Powi(0) | Fun::Powf(0.0) => assert_zero_tangents(&what, d),
                _ => {
                    let fd = central(|y| fun.eval(y, x0), y0);
                    worst = worst.max(check_close(&what, d.eps[0], fd));
                    worst = worst.max(check_close(&what, d.eps[1], -0.5 * fd));
                }
            }
        }
    }
    println!("largest relative error against finite differences: {worst:.2e}");
}

#[test]
fn edge_derivatives() {
    let v = |x: f64| Dual::<1>::variable(x, 0);
    // abs: derivative sign(x), taken as 0 at ±0
    assert_eq!(v(-2.0).abs(), Dual::new(2.0, [-1.0]));
    assert_eq!(v(3.0).abs(), Dual::new(3.0, [1.0]));
    for z in [0.0, -0.0] {
        let a = v(z).abs();
        assert_eq!((a.re.to_bits(), a.eps), (0.0f64.to_bits(), [0.0]));
        assert_eq!(v(z).sign(), Dual::new(0.0, [0.0]));
    }
    assert_eq!(v(-0.3).sign(), Dual::new(-1.0, [0.0]));
    assert!(v(f64::NAN).sign().re.is_nan());
    // xⁿ with n = 0 and x⁰ with a real exponent: the constant 1 everywhere, even at 0 and NaN
    for x in [0.0, -2.0, 5.0, f64::NAN] {
        assert_eq!(v(x).powi(0), Dual::new(1.0, [0.0]));
        assert_eq!(v(x).powf(0.0), Dual::new(1.0, [0.0]));
    }
    // at 0: x¹ has slope 1, x² and x³ slope 0, x^1.5 slope 0, x^0.5 an infinite slope
    assert_eq!(v(0.0).powi(1), Dual::new(0.0, [1.0]));
    assert_eq!(v(0.0).powi(2), Dual::new(0.0, [0.0]));
    assert_eq!(v(0.0).powi(3), Dual::new(0.0, [0.0]));
    assert_eq!(v(0.0).powf(1.0), Dual::new(0.0, [1.0]));
    assert_eq!(v(0.0).powf(1.5), Dual::new(0.0, [0.0]));
    assert_eq!(v(0.0).powf(0.5).eps, [f64::INFINITY]);
    // n = i32::MIN, where n − 1 does not exist: (±1)ⁿ = 1, slope n·(±1)ⁿ⁻¹ = ±n
    let m = i32::MIN as f64;
    assert_eq!(v(1.0).powi(i32::MIN), Dual::new(1.0, [m]));
    assert_eq!(v(-1.0).powi(i32::MIN), Dual::new(1.0, [-m]));
    // atan2 keeps the quadrant of its value, and is not differentiable at the origin
    let (y, x) = (Dual::<2>::variable(-1.0, 0), Dual::<2>::variable(-1.0, 1));
    let a = y.atan2(x);
    assert_eq!(a.re, -3.0 * std::f64::consts::FRAC_PI_4);
    assert_eq!(a.eps, [-0.5, 0.5]);
    let o = Dual::<2>::variable(0.0, 0).atan2(Dual::<2>::variable(0.0, 1));
    assert_eq!(o.re, 0.0);
    assert!(!o.is_finite());
}

/// Lane `l` of a batched dual number, as a dual number over `f64`.
fn lane<const N: usize>(d: Dual<N, Lanes>, l: usize) -> Dual<N> {
    Dual::new(d.re.0[l], d.eps.map(|e| e.0[l]))
}

/// The same bits in the value and every tangent; any NaN matches any NaN (the compiler may
/// commute the operands of `+` and `*`, which decides whose NaN payload survives).
fn same_bits<const N: usize>(a: Dual<N>, b: Dual<N>) -> bool {
    let same = |u: f64, v: f64| u.to_bits() == v.to_bits() || (u.is_nan() && v.is_nan());
    same(a.re, b.re) && a.eps.iter().zip(&b.eps).all(|(&u, &v)| same(u, v))
}

#[test]
fn lanes_reproduce_f64_bit_for_bit() {
    let mut compared = 0;
    for fun in all() {
        let pts: Vec<(f64, f64)> = fun.points().into_iter().chain(fun.edges()).collect();
        // every point in every lane position, with different tangent seeds per lane
        for k in 0..pts.len() {
            let p = |l: usize| pts[(k + l) % pts.len()];
            let seed_y = |l: usize| [1.0 + 0.1 * l as f64, -0.5 - l as f64];
            let seed_x = |l: usize| [0.25 * l as f64, 1.0 - 0.3 * l as f64];
            let batch = |v: &dyn Fn(usize) -> f64| Lanes(std::array::from_fn(v));
            let y =
                Dual::<2, Lanes>::new(batch(&|l| p(l).0), [0, 1].map(|j| batch(&|l| seed_y(l)[j])));
            let x =
                Dual::<2, Lanes>::new(batch(&|l| p(l).1), [0, 1].map(|j| batch(&|l| seed_x(l)[j])));
            let out = fun.eval(y, x);
            let plain = fun.eval(y.re, x.re);
            for l in 0..LANES {
                let (y0, x0) = p(l);
                let one = fun.eval(Dual::new(y0, seed_y(l)), Dual::new(x0, seed_x(l)));
                assert!(
                    same_bits(lane(out, l), one),
                    "{fun:?} at ({y0}, {x0}), lane {l}: {:?} against {one:?}",
                    lane(out, l)
                );
                let single = fun.eval(y0, x0);
                assert!(
                    same_bits(Dual::<0>::cst(plain.0[l]), Dual::cst(single)),
                    "{fun:?} at ({y0}, {x0}) on Lanes: {} against {single}",
                    plain.0[l]
                );
                compared += 1;
            }
        }
    }
    println!("{compared} lane results identical to f64 ({LANES} lanes)");
}

/// `ẋ = u − c·tanh(x/ε) − b·x`: smooth Coulomb friction `c` and viscous friction `b` under a
/// zero-order-held sinusoidal input, 300 RK4 steps; returns the final state.
fn friction_plant<S: Scalar>(c: S, b: S) -> S {
    let (eps, dt) = (0.05, 0.01);
    let mut x = S::cst(0.3);
    for k in 0..300 {
        let u = S::cst(1.5 * (2.0 * k as f64 * dt).sin());
        let f = |x: S| u - c * (x / eps).tanh() - b * x;
        let k1 = f(x);
        let k2 = f(x + k1 * (0.5 * dt));
        let k3 = f(x + k2 * (0.5 * dt));
        let k4 = f(x + k3 * dt);
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    x
}

#[test]
fn friction_plant_sensitivity_matches_finite_differences() {
    let (c0, b0) = (0.8, 0.4);
    let d = friction_plant(Dual::<2>::variable(c0, 0), Dual::<2>::variable(b0, 1));
    assert_eq!(d.re.to_bits(), friction_plant(c0, b0).to_bits());
    let dc = central(|c| friction_plant(c, b0), c0);
    let db = central(|b| friction_plant(c0, b), b0);
    let rel = [
        check_close("∂x/∂c", d.eps[0], dc),
        check_close("∂x/∂b", d.eps[1], db),
    ];
    println!(
        "friction plant: x = {:.6}, ∂x/∂c = {:.6e} (rel. err. {:.1e}), ∂x/∂b = {:.6e} \
         (rel. err. {:.1e})",
        d.re, d.eps[0], rel[0], d.eps[1], rel[1]
    );
}

/// A pendulum with quadratic drag `k·ω·|ω|`, smooth Coulomb friction `d·tanh(ω/ε)` and a
/// stiffening spring `s·θ³`, written over any [`Real`] so it also runs on [`Lanes`]; returns
/// an output that goes through the other functions: the wrapped angle `atan2(sin θ, cos θ)`,
/// `ln(1 + ω²)`, `exp`, `cosh`, `atan` and a real power.
fn pendulum<R: Real>(a: R, k: R, d: R, s: R) -> R {
    let (eps, dt) = (0.02, 0.005);
    let (mut th, mut om) = (R::cst(2.5), R::cst(-0.4));
    let rhs = |th: R, om: R, tau: f64| {
        let acc = -(a * th.sin()) - k * om * om.abs() - d * (om / eps).tanh() - s * th.powi(3);
        (om, acc + tau)
    };
    for i in 0..400 {
        let tau = 0.7 * (i as f64 * dt * 3.0).cos();
        let (k1t, k1o) = rhs(th, om, tau);
        let (k2t, k2o) = rhs(th + k1t * (0.5 * dt), om + k1o * (0.5 * dt), tau);
        let (k3t, k3o) = rhs(th + k2t * (0.5 * dt), om + k2o * (0.5 * dt), tau);
        let (k4t, k4o) = rhs(th + k3t * dt, om + k3o * dt, tau);
        th += (k1t + k2t * 2.0 + k3t * 2.0 + k4t) * (dt / 6.0);
        om += (k1o + k2o * 2.0 + k3o * 2.0 + k4o) * (dt / 6.0);
    }
    let (sn, cs) = th.sin_cos();
    sn.atan2(cs)
        + (om * om + 1.0).ln()
        + (-(th * th)).exp() * (om * 0.3).cosh()
        + (th * 0.5).atan()
        + (om * om + 2.0).powf(0.75)
}

#[test]
fn pendulum_sensitivity_matches_finite_differences_and_lanes() {
    let p0 = [9.81, 0.15, 0.3, 0.2];
    let run = |p: [f64; 4]| pendulum(p[0], p[1], p[2], p[3]);
    let vars: [Dual<4>; 4] = std::array::from_fn(|j| Dual::variable(p0[j], j));
    let d = pendulum(vars[0], vars[1], vars[2], vars[3]);
    assert_eq!(d.re.to_bits(), run(p0).to_bits());
    for j in 0..4 {
        let fd = central(
            |v| {
                let mut p = p0;
                p[j] = v;
                run(p)
            },
            p0[j],
        );
        let rel = check_close(&format!("pendulum ∂y/∂p{j}"), d.eps[j], fd);
        println!("pendulum ∂y/∂p{j} = {:.6e} (rel. err. {rel:.1e})", d.eps[j]);
    }
    // LANES perturbed parameter sets at once, each lane identical to its own f64 dual run
    let lane_p = |l: usize| p0.map(|v| v * (1.0 + 0.05 * l as f64));
    let vars: [Dual<4, Lanes>; 4] =
        std::array::from_fn(|j| Dual::variable(Lanes(std::array::from_fn(|l| lane_p(l)[j])), j));
    let batch = pendulum(vars[0], vars[1], vars[2], vars[3]);
    for l in 0..LANES {
        let p = lane_p(l);
        let vars: [Dual<4>; 4] = std::array::from_fn(|j| Dual::variable(p[j], j));
        let one = pendulum(vars[0], vars[1], vars[2], vars[3]);
        assert!(
            same_bits(lane(batch, l), one),
            "lane {l}: {:?} against {one:?}",
            lane(batch, l)
        );
    }
}
