//! Forward-mode automatic differentiation: the [`Scalar`] abstraction and the dual number
//! [`Dual<N>`] with a compile-time number of tangents.
//!
//! A system written once, generic over `S: Scalar`, runs on `f64` (plain simulation, Monte
//! Carlo) and on `Dual<N>` (simulation *with* sensitivity). Seeding the state with the tangent
//! columns `Π` and the uncertain parameters with the identity, one evaluation of the
//! closed-loop right-hand side on dual numbers yields the directional derivatives of paper
//! eq. (5) exactly, and one integrator step on dual numbers yields the exact sensitivity of the
//! *discrete* trajectory.
//!
//! Why not an external crate: the hot loop needs a `Copy` type with an inline `[f64; N]`
//! tangent (no `Option`, no heap, no dynamic dimension) so a rollout allocates nothing and the
//! compiler can unroll and vectorise the tangent loops; it is small enough to own.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// The arithmetic the dynamics is written in: `f64`, a batch of [`Lanes`], or a dual number
/// over either.
///
/// The closed loop must be differentiable for its sensitivity to exist, so every operation is
/// smooth on its domain except [`Real::abs`]: its derivative `sign(x)` jumps at 0 and is taken
/// as 0 there, so a sensitivity through `abs` is exact only while the argument stays away from
/// 0 ([`Real::sign`], which gives that derivative, is piecewise constant). There is still no
/// `max` or `min`: write a kink (Coulomb friction, saturation) with a smooth stand-in such as
/// `tanh(v/ε)`. On a dual number each function takes its value from the same `f64` function
/// (per lane for [`Lanes`]) and its tangents from the derivative in its documentation.
///
/// Rigid-body algorithms ([`crate::rbd::dh`]) are written against this trait, so the
/// same code runs on one candidate or on [`LANES`] candidates at once.
pub trait Real:
    Copy
    + Send
    + Sync
    + Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + AddAssign<f64>
    + SubAssign<f64>
    + MulAssign<f64>
{
    /// The type of the value (real part): `f64`, or [`Lanes`] for batched types.
    type Re: Real<Re = Self::Re>;
    /// A constant (zero tangent, the same in every lane).
    fn cst(v: f64) -> Self;
    /// The value `v` with first-order tangents `eps` (`∂v/∂p_j`, the same in every lane),
    /// for a rollout whose initial state depends on the parameters
    /// ([`ClosedLoop::initial_sensitivity`](crate::ClosedLoop::initial_sensitivity)). Types
    /// without tangents (`f64`, [`Lanes`]) return the constant.
    #[inline(always)]
    fn with_tangent(v: f64, eps: &[f64]) -> Self {
        let _ = eps;
        Self::cst(v)
    }
    /// A value with zero tangent.
    fn from_re(v: Self::Re) -> Self;
    /// The value (real part).
    fn real(self) -> Self::Re;
    /// `0`.
    #[inline]
    fn zero() -> Self {
        Self::cst(0.0)
    }
    /// `1`.
    #[inline]
    fn one() -> Self {
        Self::cst(1.0)
    }
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine together.
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// Square root (derivative undefined at 0).
    fn sqrt(self) -> Self;
    /// `1 / self`.
    #[inline]
    fn recip(self) -> Self {
        Self::one() / self
    }
    /// Exponential `eˣ` (derivative `eˣ`).
    fn exp(self) -> Self;
    /// Natural logarithm (derivative `1/x`; NaN for `x < 0`).
    fn ln(self) -> Self;
    /// Hyperbolic sine (derivative `cosh x`).
    fn sinh(self) -> Self;
    /// Hyperbolic cosine (derivative `sinh x`).
    fn cosh(self) -> Self;
    /// Hyperbolic tangent (derivative `1 − tanh² x`), e.g. smooth Coulomb friction `tanh(v/ε)`.
    fn tanh(self) -> Self;
    /// Tangent (derivative `1 + tan² x`).
    fn tan(self) -> Self;
    /// Arc tangent (derivative `1 / (1 + x²)`).
    fn atan(self) -> Self;
    /// Four-quadrant arc tangent of `self / x` as `f64::atan2` (derivative
    /// `(x·dy − y·dx) / (x² + y²)`, with `y = self`; undefined at the origin).
    fn atan2(self, x: Self) -> Self;
    /// Integer power (derivative `n·xⁿ⁻¹`; `n = 0` gives the constant 1, zero tangent).
    fn powi(self, n: i32) -> Self;
    /// Power with a constant real exponent (derivative `e·xᵉ⁻¹`; `e = 0` gives the constant 1,
    /// zero tangent; NaN for `x < 0` unless `e` is an integer).
    fn powf(self, e: f64) -> Self;
    /// Absolute value (derivative `sign(x)`, taken as 0 at `x = 0`: exact only away from 0).
    fn abs(self) -> Self;
    /// Sign: `−1`, `0` or `1` (`0` at ±0, NaN for NaN), the derivative of [`Real::abs`]
    /// (derivative 0: piecewise constant, the jump at 0 is ignored).
    fn sign(self) -> Self;
    /// `self + v` for a value `v` (a dual number's tangents are untouched).
    fn add_re(self, v: Self::Re) -> Self;
    /// `self − v` for a value `v` (a dual number's tangents are untouched).
    fn sub_re(self, v: Self::Re) -> Self;
    /// True when the value and every tangent are finite (for [`Lanes`]: in every lane).
    fn is_finite(self) -> bool;
    /// The guard of a factorisation pivot: `Some(self)` when the value is positive and
    /// everything is finite, else `None`. Batched types never give `None`: each failing lane
    /// is set to NaN instead, so only that lane's result is lost.
    fn checked_pivot(self) -> Option<Self>;
}

/// A real scalar of one evaluation: `f64` or a dual number over `f64` ([`Dual<N>`]).
pub trait Scalar: Real<Re = f64> + PartialEq {
    /// Number of tangents carried (0 for `f64`), so generic code can skip derivative-only work.
    const TANGENTS: usize;
    /// The value (real part).
    #[inline(always)]
    fn re(self) -> f64 {
        self.real()
    }
}

impl Real for f64 {
    type Re = f64;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn from_re(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn real(self) -> f64 {
        self
    }
    #[inline(always)]
    fn add_re(self, v: f64) -> Self {
        self + v
    }
    #[inline(always)]
    fn sub_re(self, v: f64) -> Self {
        self - v
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        1.0 / self
    }
    #[inline(always)]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline(always)]
    fn sinh(self) -> Self {
        f64::sinh(self)
    }
    #[inline(always)]
    fn cosh(self) -> Self {
        f64::cosh(self)
    }
    #[inline(always)]
    fn tanh(self) -> Self {
        f64::tanh(self)
    }
    #[inline(always)]
    fn tan(self) -> Self {
        f64::tan(self)
    }
    #[inline(always)]
    fn atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    #[inline(always)]
    fn powf(self, e: f64) -> Self {
        f64::powf(self, e)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sign(self) -> Self {
        if self == 0.0 { 0.0 } else { f64::signum(self) }
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn checked_pivot(self) -> Option<Self> {
        (self > 0.0 && self.is_finite()).then_some(self)
    }
}

impl Scalar for f64 {
    const TANGENTS: usize = 0;
}

/// Candidates scored together in one batch of [`Lanes`]: 4 `f64` (one AVX2 register) when the
/// build targets AVX2 (this repository's `.cargo/config.toml` builds for the host CPU, AVX-512
/// off), else 2 (one SSE2 register). Measured on the UR10e hand tangent (README): 8 lanes
/// (AVX-512) are no faster than 4 (1,223 against 1,212 ns per candidate and step), and 4
/// lanes without AVX2 are slower than one candidate at a time. This is the crate's one public
/// lane count; the affine scoring path's blocks of 8 candidates are private to its kernel.
#[cfg(target_feature = "avx2")]
pub const LANES: usize = 4;
/// Candidates scored together in one batch of [`Lanes`] (see the AVX2 build's documentation).
#[cfg(not(target_feature = "avx2"))]
pub const LANES: usize = 2;

/// [`LANES`] independent values, one per candidate, with element-wise arithmetic that the
/// compiler turns into SIMD instructions. Every lane sees exactly the `f64` operations a
/// single evaluation would do (same order, same rounding; `sin`, `exp`, `powi` and the other
/// functions per lane by the same `f64` functions), so a batch reproduces the one-by-one
/// results bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct Lanes(pub [f64; LANES]);

impl Lanes {
    /// The same value in every lane.
    #[inline(always)]
    pub const fn splat(v: f64) -> Self {
        Self([v; LANES])
    }
    // plain loops over the lanes (not `array::from_fn`, which is not always inlined and then
    // costs a call per operation)
    #[inline(always)]
    fn map(mut self, f: impl Fn(f64) -> f64) -> Self {
        for v in &mut self.0 {
            *v = f(*v);
        }
        self
    }
    #[inline(always)]
    fn zip(mut self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        for (v, &w) in self.0.iter_mut().zip(&o.0) {
            *v = f(*v, w);
        }
        self
    }
}

impl Real for Lanes {
    type Re = Lanes;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Self::splat(v)
    }
    #[inline(always)]
    fn from_re(v: Lanes) -> Self {
        v
    }
    #[inline(always)]
    fn real(self) -> Lanes {
        self
    }
    #[inline(always)]
    fn add_re(self, v: Lanes) -> Self {
        self + v
    }
    #[inline(always)]
    fn sub_re(self, v: Lanes) -> Self {
        self - v
    }
    #[inline]
    fn sin(self) -> Self {
        self.map(f64::sin)
    }
    #[inline]
    fn cos(self) -> Self {
        self.map(f64::cos)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; LANES];
        let mut c = [0.0; LANES];
        for l in 0..LANES {
            (s[l], c[l]) = self.0[l].sin_cos();
        }
        (Self(s), Self(c))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        self.map(|v| 1.0 / v)
    }
    #[inline]
    fn exp(self) -> Self {
        self.map(f64::exp)
    }
    #[inline]
    fn ln(self) -> Self {
        self.map(f64::ln)
    }
    #[inline]
    fn sinh(self) -> Self {
        self.map(f64::sinh)
    }
    #[inline]
    fn cosh(self) -> Self {
        self.map(f64::cosh)
    }
    #[inline]
    fn tanh(self) -> Self {
        self.map(f64::tanh)
    }
    #[inline]
    fn tan(self) -> Self {
        self.map(f64::tan)
    }
    #[inline]
    fn atan(self) -> Self {
        self.map(f64::atan)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        self.zip(x, f64::atan2)
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        self.map(|v| v.powi(n))
    }
    #[inline]
    fn powf(self, e: f64) -> Self {
        self.map(|v| v.powf(e))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn sign(self) -> Self {
        self.map(<f64 as Real>::sign)
    }
    #[inline]
    fn is_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }
    #[inline]
    fn checked_pivot(self) -> Option<Self> {
        Some(self.map(|v| {
            if v > 0.0 && v.is_finite() {
                v
            } else {
                f64::NAN
            }
        }))
    }
}

macro_rules! lane_ops {
    ($($tr:ident $m:ident $atr:ident $am:ident $op:tt;)*) => {$(
        impl $tr for Lanes {
            type Output = Self;
            #[inline(always)]
            fn $m(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl $tr<f64> for Lanes {
            type Output = Self;
            #[inline(always)]
            fn $m(self, o: f64) -> Self {
                self.map(|a| a $op o)
            }
        }
        impl $atr for Lanes {
            #[inline(always)]
            fn $am(&mut self, o: Self) {
                *self = *self $op o;
            }
        }
        impl $atr<f64> for Lanes {
            #[inline(always)]
            fn $am(&mut self, o: f64) {
                *self = *self $op o;
            }
        }
    )*};
}
lane_ops! {
    Add add AddAssign add_assign +;
    Sub sub SubAssign sub_assign -;
    Mul mul MulAssign mul_assign *;
    Div div DivAssign div_assign /;
}
impl Neg for Lanes {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

/// Dual number `re + Σ_j eps_j ε_j` with `N` independent infinitesimals (`ε_i ε_j = 0`), over
/// `f64` (the default) or over a batch of [`Lanes`].
///
/// `eps[j]` carries the derivative with respect to the `j`-th uncertain parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize, T = f64> {
    /// Value.
    pub re: T,
    /// Tangents: one partial derivative per uncertain parameter.
    pub eps: [T; N],
}

impl<const N: usize, T: Real> Dual<N, T> {
    /// A value with the given tangents.
    #[inline(always)]
    pub const fn new(re: T, eps: [T; N]) -> Self {
        Self { re, eps }
    }
    /// The independent variable number `j`: value `re`, tangent `e_j`.
    #[inline]
    pub fn variable(re: T, j: usize) -> Self {
        let mut eps = [T::zero(); N];
        eps[j] = T::one();
        Self { re, eps }
    }
    /// `f(re) + f'(re)·eps`: the chain rule for a scalar function.
    #[inline(always)]
    fn chain(self, value: T, derivative: T) -> Self {
        let mut eps = self.eps;
        for e in eps.iter_mut() {
            *e *= derivative;
        }
        Self { re: value, eps }
    }
}

impl<const N: usize, T: Real<Re = T>> Real for Dual<N, T> {
    type Re = T;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Self::from_re(T::cst(v))
    }
    #[inline(always)]
    fn with_tangent(v: f64, eps: &[f64]) -> Self {
        let mut d = Self::cst(v);
        for (e, &g) in d.eps.iter_mut().zip(eps) {
            *e = T::cst(g);
        }
        d
    }
    #[inline(always)]
    fn from_re(v: T) -> Self {
        Self {
            re: v,
            eps: [T::zero(); N],
        }
    }
    #[inline(always)]
    fn real(self) -> T {
        self.re
    }
    #[inline(always)]
    fn add_re(mut self, v: T) -> Self {
        self.re += v;
        self
    }
    #[inline(always)]
    fn sub_re(mut self, v: T) -> Self {
        self.re -= v;
        self
    }
    #[inline]
    fn sin(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c)
    }
    #[inline]
    fn cos(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    #[inline]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        self.chain(r, T::cst(0.5) / r)
    }
    #[inline]
    fn recip(self) -> Self {
        let r = self.re.recip();
        self.chain(r, -(r * r))
    }
    #[inline]
    fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e)
    }
    #[inline]
    fn ln(self) -> Self {
        self.chain(self.re.ln(), self.re.recip())
    }
    #[inline]
    fn sinh(self) -> Self {
        self.chain(self.re.sinh(), self.re.cosh())
    }
    #[inline]
    fn cosh(self) -> Self {
        self.chain(self.re.cosh(), self.re.sinh())
    }
    #[inline]
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        self.chain(t, T::one() - t * t)
    }
    #[inline]
    fn tan(self) -> Self {
        let t = self.re.tan();
        self.chain(t, t * t + 1.0)
    }
    #[inline]
    fn atan(self) -> Self {
        self.chain(self.re.atan(), (self.re * self.re + 1.0).recip())
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        let (y0, x0) = (self.re, x.re);
        let inv = (x0 * x0 + y0 * y0).recip();
        let (a, b) = (x0 * inv, y0 * inv);
        let mut eps = self.eps;
        for j in 0..N {
            eps[j] = a * self.eps[j] - b * x.eps[j];
        }
        Self {
            re: y0.atan2(x0),
            eps,
        }
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        if n == 0 {
            return Self::one();
        }
        let v = self.re.powi(n);
        // n·xⁿ⁻¹; n − 1 overflows only for i32::MIN, where xⁿ / x is used instead
        let d = match n.checked_sub(1) {
            Some(m) => self.re.powi(m),
            None => v / self.re,
        };
        self.chain(v, d * n as f64)
    }
    #[inline]
    fn powf(self, e: f64) -> Self {
        if e == 0.0 {
            return Self::one();
        }
        self.chain(self.re.powf(e), self.re.powf(e - 1.0) * e)
    }
    #[inline]
    fn abs(self) -> Self {
        self.chain(self.re.abs(), self.re.sign())
    }
    #[inline]
    fn sign(self) -> Self {
        Self::from_re(self.re.sign())
    }
    #[inline]
    fn is_finite(self) -> bool {
        self.re.is_finite() && self.eps.iter().all(|e| e.is_finite())
    }
    #[inline]
    fn checked_pivot(self) -> Option<Self> {
        let re = self.re.checked_pivot()?;
        self.eps
            .iter()
            .all(|e| e.is_finite())
            .then_some(Self { re, eps: self.eps })
    }
}

impl<const N: usize> Scalar for Dual<N> {
    const TANGENTS: usize = N;
}

impl<const N: usize, T: Real> Add for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for j in 0..N {
            self.eps[j] += o.eps[j];
        }
        self
    }
}
impl<const N: usize, T: Real> Sub for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for j in 0..N {
            self.eps[j] -= o.eps[j];
        }
        self
    }
}
impl<const N: usize, T: Real> Mul for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut eps = self.eps;
        for j in 0..N {
            eps[j] = self.eps[j] * o.re + self.re * o.eps[j];
        }
        Self {
            re: self.re * o.re,
            eps,
        }
    }
}
impl<const N: usize, T: Real> Div for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = T::one() / o.re;
        let re = self.re * inv;
        let mut eps = self.eps;
        for j in 0..N {
            eps[j] = (self.eps[j] - re * o.eps[j]) * inv;
        }
        Self { re, eps }
    }
}
impl<const N: usize, T: Real> Neg for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn neg(mut self) -> Self {
        self.re = -self.re;
        for e in self.eps.iter_mut() {
            *e = -*e;
        }
        self
    }
}
impl<const N: usize, T: Real> Add<f64> for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}
impl<const N: usize, T: Real> Sub<f64> for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}
impl<const N: usize, T: Real> Mul<f64> for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn mul(mut self, o: f64) -> Self {
        self.re *= o;
        for e in self.eps.iter_mut() {
            *e *= o;
        }
        self
    }
}
impl<const N: usize, T: Real> Div<f64> for Dual<N, T> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        self * (1.0 / o)
    }
}

macro_rules! assign_ops {
    ($($tr:ident $m:ident $op:tt $rhs:ty;)*) => {$(
        impl<const N: usize, T: Real> $tr<$rhs> for Dual<N, T> {
            #[inline(always)]
            fn $m(&mut self, o: $rhs) {
                *self = *self $op o;
            }
        }
    )*};
}
assign_ops! {
    AddAssign add_assign + Dual<N, T>;
    SubAssign sub_assign - Dual<N, T>;
    MulAssign mul_assign * Dual<N, T>;
    DivAssign div_assign / Dual<N, T>;
    AddAssign add_assign + f64;
    SubAssign sub_assign - f64;
    MulAssign mul_assign * f64;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<S: Scalar>(x: S, y: S) -> S {
        (x * y + x.sin() * 3.0) / (y.cos() + 2.0) - x.sqrt() * y.recip()
    }

    #[test]
    fn derivatives_match_central_differences() {
        let (x0, y0) = (0.7, -1.3);
        let d = f(Dual::<2>::variable(x0, 0), Dual::<2>::variable(y0, 1));
        assert_eq!(d.re, f(x0, y0));
        let h = 1e-6;
        let dx = (f(x0 + h, y0) - f(x0 - h, y0)) / (2.0 * h);
        let dy = (f(x0, y0 + h) - f(x0, y0 - h)) / (2.0 * h);
        assert!((d.eps[0] - dx).abs() < 1e-8 * dx.abs().max(1.0));
        assert!((d.eps[1] - dy).abs() < 1e-8 * dy.abs().max(1.0));
    }

    #[test]
    fn finiteness_sees_tangents() {
        assert!(Dual::<1>::variable(1.0, 0).is_finite());
        assert!(!Dual::<1>::variable(0.0, 0).sqrt().is_finite());
    }
}
