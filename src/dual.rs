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

/// A real scalar the dynamics can be evaluated on: `f64` or a dual number.
///
/// Only smooth operations are offered on purpose (no `abs`, no `max`): the closed loop must be
/// differentiable for its sensitivity to exist.
pub trait Scalar:
    Copy
    + Send
    + Sync
    + Debug
    + PartialEq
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
    /// Number of tangents carried (0 for `f64`), so generic code can skip derivative-only work.
    const TANGENTS: usize;
    /// A constant (zero tangent).
    fn cst(v: f64) -> Self;
    /// The value (real part).
    fn re(self) -> f64;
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
    /// True when the value and every tangent are finite.
    fn is_finite(self) -> bool;
}

impl Scalar for f64 {
    const TANGENTS: usize = 0;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self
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
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

/// Dual number `re + Σ_j eps_j ε_j` with `N` independent infinitesimals (`ε_i ε_j = 0`).
///
/// `eps[j]` carries the derivative with respect to the `j`-th uncertain parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual<const N: usize> {
    /// Value.
    pub re: f64,
    /// Tangents: one partial derivative per uncertain parameter.
    pub eps: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A value with the given tangents.
    #[inline(always)]
    pub const fn new(re: f64, eps: [f64; N]) -> Self {
        Self { re, eps }
    }
    /// The independent variable number `j`: value `re`, tangent `e_j`.
    #[inline]
    pub fn variable(re: f64, j: usize) -> Self {
        let mut eps = [0.0; N];
        eps[j] = 1.0;
        Self { re, eps }
    }
    /// `f(re) + f'(re)·eps`: the chain rule for a scalar function.
    #[inline(always)]
    fn chain(self, value: f64, derivative: f64) -> Self {
        let mut eps = self.eps;
        for e in eps.iter_mut() {
            *e *= derivative;
        }
        Self { re: value, eps }
    }
}

impl<const N: usize> Scalar for Dual<N> {
    const TANGENTS: usize = N;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Self {
            re: v,
            eps: [0.0; N],
        }
    }
    #[inline(always)]
    fn re(self) -> f64 {
        self.re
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
        self.chain(r, 0.5 / r)
    }
    #[inline]
    fn recip(self) -> Self {
        let r = 1.0 / self.re;
        self.chain(r, -r * r)
    }
    #[inline]
    fn is_finite(self) -> bool {
        self.re.is_finite() && self.eps.iter().all(|e| e.is_finite())
    }
}

impl<const N: usize> Add for Dual<N> {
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
impl<const N: usize> Sub for Dual<N> {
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
impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut eps = [0.0; N];
        for j in 0..N {
            eps[j] = self.eps[j] * o.re + self.re * o.eps[j];
        }
        Self {
            re: self.re * o.re,
            eps,
        }
    }
}
impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let re = self.re * inv;
        let mut eps = [0.0; N];
        for j in 0..N {
            eps[j] = (self.eps[j] - re * o.eps[j]) * inv;
        }
        Self { re, eps }
    }
}
impl<const N: usize> Neg for Dual<N> {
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
impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}
impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}
impl<const N: usize> Mul<f64> for Dual<N> {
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
impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: f64) -> Self {
        self * (1.0 / o)
    }
}

macro_rules! assign_ops {
    ($($tr:ident $m:ident $op:tt $rhs:ty;)*) => {$(
        impl<const N: usize> $tr<$rhs> for Dual<N> {
            #[inline(always)]
            fn $m(&mut self, o: $rhs) {
                *self = *self $op o;
            }
        }
    )*};
}
assign_ops! {
    AddAssign add_assign + Dual<N>;
    SubAssign sub_assign - Dual<N>;
    MulAssign mul_assign * Dual<N>;
    DivAssign div_assign / Dual<N>;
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
