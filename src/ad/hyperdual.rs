//! Second-order forward-mode automatic differentiation: the hyper-dual number
//! [`HyperDual<N>`], a value with its gradient and its Hessian in `N` variables.
//!
//! A system written once, generic over `S: Scalar`, runs on `HyperDual<NP>` as it runs on
//! [`Dual<NP>`]: seeding the uncertain parameters as [`HyperDual::variable`]s and the state as
//! constants, one rollout gives the exact first *and* second derivatives of the discrete
//! trajectory, `∂x/∂p`, `∂u/∂p` (the `Π`, `Θ` of eq. 3–5) and `∂²x/∂p²`, `∂²u/∂p²`
//! ([`crate::closed_loop::second_order`]).
//!
//! Every operation propagates the truncated Taylor expansion
//! `a(p_n + δ) = a + ∇aᵀδ + ½ δᵀH_a δ + O(δ³)` exactly:
//!
//! * a smooth scalar function `f` gives `re = f(a)`, `∇ = f'(a) ∇a` and
//!   `H = f'(a) H_a + f''(a) ∇a ∇aᵀ`;
//! * a product gives `∇(ab) = b ∇a + a ∇b` and `H(ab) = a H_b + b H_a + ∇a ∇bᵀ + ∇b ∇aᵀ`;
//! * a quotient `q = a/b` gives `∇q = (∇a − q ∇b)/b` and
//!   `H_q = (H_a − q H_b − ∇q ∇bᵀ − ∇b ∇qᵀ)/b` (from `a = q b`).
//!
//! The value and the gradient are computed with the same `f64` operations, in the same order,
//! as [`Dual<N>`] computes its value and tangents, so the first-order part of a hyper-dual
//! computation is bit for bit the dual one ([`HyperDual::to_dual`]). The Hessian is stored in
//! full (`[[f64; N]; N]`, so the type stays `Copy` and never allocates) and is symmetric bit
//! for bit: each operation computes the upper triangle and mirrors it.
//!
//! First-order shortcuts in generic code (values computed on `f64` and only the first-order
//! tangents repaired afterwards, as
//! [`forward_dynamics_implicit`](crate::rbd::dh::forward_dynamics_implicit) does with one
//! Newton step) keep the gradient exact but not the Hessian.
//!
//! The arithmetic operations are `#[inline(never)]`: a second-order rollout runs once per plan
//! (the second-order bound, [`crate::eval::certify`]), never in the planner's loop, and inlining
//! them unrolled every `N × N` Hessian update into every caller. On a 7-joint arm at
//! `N = 16` one inlined forward-dynamics call was 1 MB of machine code, and the `arm` example
//! compiled for minutes; the results are the same bits either way (no operation is fused or
//! reordered).

use crate::ad::dual::{Dual, Real, Scalar};
use std::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// Hyper-dual number: value `re`, gradient `g = ∇re` and Hessian `h = ∇²re` with respect to
/// `N` independent variables (the uncertain parameters), over `f64`.
///
/// `h` is symmetric (`h[i][j] == h[j][i]` bit for bit). See the [module documentation](self)
/// for the propagation rules.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HyperDual<const N: usize> {
    /// Value.
    pub re: f64,
    /// Gradient: `g[j] = ∂re/∂p_j`.
    pub g: [f64; N],
    /// Hessian: `h[i][j] = ∂²re/∂p_i∂p_j` (symmetric).
    pub h: [[f64; N]; N],
}

impl<const N: usize> HyperDual<N> {
    /// A value with the given gradient and Hessian (the caller keeps `h` symmetric).
    #[inline(always)]
    pub const fn new(re: f64, g: [f64; N], h: [[f64; N]; N]) -> Self {
        Self { re, g, h }
    }
    /// A constant: zero gradient and Hessian.
    #[inline(always)]
    pub const fn constant(re: f64) -> Self {
        Self {
            re,
            g: [0.0; N],
            h: [[0.0; N]; N],
        }
    }
    /// The independent variable number `j`: value `re`, gradient `e_j`, Hessian 0.
    #[inline]
    pub fn variable(re: f64, j: usize) -> Self {
        let mut v = Self::constant(re);
        v.g[j] = 1.0;
        v
    }
    /// The first-order part: the dual number with value `re` and tangents `g`.
    #[inline]
    pub fn to_dual(self) -> Dual<N> {
        Dual::new(self.re, self.g)
    }
    /// `f(a)` from `value = f(a)`, `d1 = f'(a)`, `d2 = f''(a)`: `∇ = f' ∇a`,
    /// `H = f' H_a + f'' ∇a ∇aᵀ`.
    #[inline(never)]
    fn chain(self, value: f64, d1: f64, d2: f64) -> Self {
        let mut out = self;
        out.re = value;
        for j in 0..N {
            out.g[j] = self.g[j] * d1;
        }
        for i in 0..N {
            for j in i..N {
                let v = self.h[i][j] * d1 + self.g[i] * self.g[j] * d2;
                out.h[i][j] = v;
                out.h[j][i] = v;
            }
        }
        out
    }
}

impl<const N: usize> Real for HyperDual<N> {
    type Re = f64;
    #[inline(always)]
    fn cst(v: f64) -> Self {
        Self::constant(v)
    }
    /// The gradient is `eps`, the Hessian zero (an initial second-order sensitivity is not
    /// carried).
    #[inline(never)]
    fn with_tangent(v: f64, eps: &[f64]) -> Self {
        let mut d = Self::constant(v);
        for (e, &g) in d.g.iter_mut().zip(eps) {
            *e = g;
        }
        d
    }
    #[inline(always)]
    fn from_re(v: f64) -> Self {
        Self::constant(v)
    }
    #[inline(always)]
    fn real(self) -> f64 {
        self.re
    }
    #[inline(never)]
    fn add_re(mut self, v: f64) -> Self {
        self.re += v;
        self
    }
    #[inline(never)]
    fn sub_re(mut self, v: f64) -> Self {
        self.re -= v;
        self
    }
    /// `f' = cos`, `f'' = −sin`.
    #[inline]
    fn sin(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c, -s)
    }
    /// `f' = −sin`, `f'' = −cos`.
    #[inline]
    fn cos(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s, -c)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c, -s), self.chain(c, -s, -c))
    }
    /// `f' = 1/(2√x)`, `f'' = −1/(4 x^{3/2}) = −f'/(2x)`.
    #[inline]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        let d1 = 0.5 / r;
        self.chain(r, d1, -0.5 * d1 / self.re)
    }
    /// `f' = −1/x²`, `f'' = 2/x³`.
    #[inline]
    fn recip(self) -> Self {
        let r = self.re.recip();
        let r2 = r * r;
        self.chain(r, -r2, 2.0 * r2 * r)
    }
    /// `f' = f'' = eˣ`.
    #[inline]
    fn exp(self) -> Self {
        let e = self.re.exp();
        self.chain(e, e, e)
    }
    /// `f' = 1/x`, `f'' = −1/x²`.
    #[inline]
    fn ln(self) -> Self {
        let r = self.re.recip();
        self.chain(self.re.ln(), r, -(r * r))
    }
    /// `f' = cosh`, `f'' = sinh`.
    #[inline]
    fn sinh(self) -> Self {
        let s = self.re.sinh();
        self.chain(s, self.re.cosh(), s)
    }
    /// `f' = sinh`, `f'' = cosh`.
    #[inline]
    fn cosh(self) -> Self {
        let c = self.re.cosh();
        self.chain(c, self.re.sinh(), c)
    }
    /// `f' = 1 − t²`, `f'' = −2t(1 − t²)` with `t = tanh x`.
    #[inline]
    fn tanh(self) -> Self {
        let t = self.re.tanh();
        let d1 = 1.0 - t * t;
        self.chain(t, d1, -2.0 * t * d1)
    }
    /// `f' = 1 + t²`, `f'' = 2t(1 + t²)` with `t = tan x`.
    #[inline]
    fn tan(self) -> Self {
        let t = self.re.tan();
        let d1 = t * t + 1.0;
        self.chain(t, d1, 2.0 * t * d1)
    }
    /// `f' = 1/(1 + x²)`, `f'' = −2x/(1 + x²)²`.
    #[inline]
    fn atan(self) -> Self {
        let d1 = (self.re * self.re + 1.0).recip();
        self.chain(self.re.atan(), d1, -2.0 * self.re * d1 * d1)
    }
    /// `θ = atan2(y, x)` with `y = self`, `r² = x² + y²`: `θ_y = x/r²`, `θ_x = −y/r²`,
    /// `θ_yy = −2xy/r⁴ = −θ_xx`, `θ_xy = (y² − x²)/r⁴`;
    /// `H = θ_y H_y + θ_x H_x + θ_yy (∇y∇yᵀ − ∇x∇xᵀ) + θ_xy (∇y∇xᵀ + ∇x∇yᵀ)`.
    #[inline]
    fn atan2(self, x: Self) -> Self {
        let (y0, x0) = (self.re, x.re);
        let inv = (x0 * x0 + y0 * y0).recip();
        let (a, b) = (x0 * inv, y0 * inv);
        let (hyy, hxy) = (-2.0 * a * b, b * b - a * a);
        let mut out = self;
        out.re = y0.atan2(x0);
        for j in 0..N {
            out.g[j] = a * self.g[j] - b * x.g[j];
        }
        let (gy, gx) = (self.g, x.g);
        for i in 0..N {
            for j in i..N {
                let v = a * self.h[i][j] - b * x.h[i][j]
                    + hyy * (gy[i] * gy[j] - gx[i] * gx[j])
                    + hxy * (gy[i] * gx[j] + gx[i] * gy[j]);
                out.h[i][j] = v;
                out.h[j][i] = v;
            }
        }
        out
    }
    /// `f' = n xⁿ⁻¹`, `f'' = n(n−1) xⁿ⁻²` (`n = 0`: the constant 1; `n = 1`: `x` itself, so
    /// `f'' = 0` even at `x = 0`).
    #[inline]
    fn powi(self, n: i32) -> Self {
        match n {
            0 => return Self::one(),
            1 => return self.chain(self.re.powi(1), self.re.powi(0), 0.0),
            _ => {}
        }
        let v = self.re.powi(n);
        // as Dual: n − 1 overflows only for i32::MIN, where xⁿ / x is used instead
        let d = match n.checked_sub(1) {
            Some(m) => self.re.powi(m),
            None => v / self.re,
        };
        let d2 = match n.checked_sub(2) {
            Some(m) => self.re.powi(m),
            None => v / (self.re * self.re),
        };
        let nf = n as f64;
        self.chain(v, d * nf, d2 * (nf * (nf - 1.0)))
    }
    /// `f' = e xᵉ⁻¹`, `f'' = e(e−1) xᵉ⁻²` (`e = 0`: the constant 1; `e = 1`: `f'' = 0`).
    #[inline]
    fn powf(self, e: f64) -> Self {
        if e == 0.0 {
            return Self::one();
        }
        let d2 = if e == 1.0 {
            0.0
        } else {
            self.re.powf(e - 2.0) * (e * (e - 1.0))
        };
        self.chain(self.re.powf(e), self.re.powf(e - 1.0) * e, d2)
    }
    /// `f' = sign x` (0 at 0), `f'' = 0`: exact away from 0.
    #[inline]
    fn abs(self) -> Self {
        self.chain(self.re.abs(), self.re.sign(), 0.0)
    }
    #[inline]
    fn sign(self) -> Self {
        Self::constant(self.re.sign())
    }
    #[inline]
    fn is_finite(self) -> bool {
        self.re.is_finite()
            && self.g.iter().all(|e| e.is_finite())
            && self.h.iter().flatten().all(|e| e.is_finite())
    }
    #[inline]
    fn checked_pivot(self) -> Option<Self> {
        let re = self.re.checked_pivot()?;
        (self.g.iter().all(|e| e.is_finite()) && self.h.iter().flatten().all(|e| e.is_finite()))
            .then_some(Self { re, ..self })
    }
}

impl<const N: usize> Scalar for HyperDual<N> {
    /// The `N` first-order tangents (the Hessian comes on top).
    const TANGENTS: usize = N;
}

impl<const N: usize> Add for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for j in 0..N {
            self.g[j] += o.g[j];
        }
        for i in 0..N {
            for j in 0..N {
                self.h[i][j] += o.h[i][j];
            }
        }
        self
    }
}
impl<const N: usize> Sub for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for j in 0..N {
            self.g[j] -= o.g[j];
        }
        for i in 0..N {
            for j in 0..N {
                self.h[i][j] -= o.h[i][j];
            }
        }
        self
    }
}
impl<const N: usize> Mul for HyperDual<N> {
    type Output = Self;
    /// `H(ab) = a H_b + b H_a + ∇a ∇bᵀ + ∇b ∇aᵀ`.
    #[inline(never)]
    fn mul(self, o: Self) -> Self {
        let mut out = self;
        out.re = self.re * o.re;
        for j in 0..N {
            out.g[j] = self.g[j] * o.re + self.re * o.g[j];
        }
        for i in 0..N {
            for j in i..N {
                let v = self.h[i][j] * o.re
                    + self.re * o.h[i][j]
                    + (self.g[i] * o.g[j] + o.g[i] * self.g[j]);
                out.h[i][j] = v;
                out.h[j][i] = v;
            }
        }
        out
    }
}
impl<const N: usize> Div for HyperDual<N> {
    type Output = Self;
    /// `q = a/b`: `∇q = (∇a − q∇b)/b`, `H_q = (H_a − q H_b − ∇q∇bᵀ − ∇b∇qᵀ)/b`.
    #[inline(never)]
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.re;
        let re = self.re * inv;
        let mut out = self;
        out.re = re;
        for j in 0..N {
            out.g[j] = (self.g[j] - re * o.g[j]) * inv;
        }
        let gq = out.g;
        for i in 0..N {
            for j in i..N {
                let v = (self.h[i][j] - re * o.h[i][j] - (gq[i] * o.g[j] + o.g[i] * gq[j])) * inv;
                out.h[i][j] = v;
                out.h[j][i] = v;
            }
        }
        out
    }
}
impl<const N: usize> Neg for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn neg(mut self) -> Self {
        self.re = -self.re;
        for e in self.g.iter_mut() {
            *e = -*e;
        }
        for e in self.h.iter_mut().flatten() {
            *e = -*e;
        }
        self
    }
}
impl<const N: usize> Add<f64> for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn add(mut self, o: f64) -> Self {
        self.re += o;
        self
    }
}
impl<const N: usize> Sub<f64> for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn sub(mut self, o: f64) -> Self {
        self.re -= o;
        self
    }
}
impl<const N: usize> Mul<f64> for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn mul(mut self, o: f64) -> Self {
        self.re *= o;
        for e in self.g.iter_mut() {
            *e *= o;
        }
        for e in self.h.iter_mut().flatten() {
            *e *= o;
        }
        self
    }
}
impl<const N: usize> Div<f64> for HyperDual<N> {
    type Output = Self;
    #[inline(never)]
    fn div(self, o: f64) -> Self {
        self * (1.0 / o)
    }
}

macro_rules! assign_ops {
    ($($tr:ident $m:ident $op:tt $rhs:ty;)*) => {$(
        impl<const N: usize> $tr<$rhs> for HyperDual<N> {
            #[inline(never)]
            fn $m(&mut self, o: $rhs) {
                *self = *self $op o;
            }
        }
    )*};
}
assign_ops! {
    AddAssign add_assign + HyperDual<N>;
    SubAssign sub_assign - HyperDual<N>;
    MulAssign mul_assign * HyperDual<N>;
    DivAssign div_assign / HyperDual<N>;
    AddAssign add_assign + f64;
    SubAssign sub_assign - f64;
    MulAssign mul_assign * f64;
}
