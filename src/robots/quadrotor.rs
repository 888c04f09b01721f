//! A quadrotor under the geometric tracking controller on SE(3) of Lee, Leok and McClamroch
//! (*Geometric tracking control of a quadrotor UAV on SE(3)*, CDC 2010), with the vehicle
//! numbers of that paper, written once over the scalar like the other robots.
//!
//! **Frames.** World `z` up, gravity `−g e₃`, `g = 9.81 m/s²`. Body frame `b₁` forward, `b₂`
//! left, `b₃` up along the thrust. (The paper's `e₃` points down; its equations are written
//! here with the signs of a `z`-up world, the usual form of the controller today.)
//!
//! **State** `x ∈ R¹³`: position `p` (0–2), velocity `v` (3–5), attitude as a quaternion
//! `q = (w, x, y, z)` (6–9, body to world), body rates `Ω` (10–12). The rotation is taken as
//! `R(q) = R_h(q)/‖q‖²` from the homogeneous quadratic form `R_h`, which is a rotation for
//! every `q ≠ 0`: the integrator's drift of `‖q‖` away from 1 (the quaternion kinematics keep
//! `‖q‖` constant, RK4 only to its truncation error) changes nothing the plant or the
//! controller computes. The drift is measured by the `quadrotor` example.
//!
//! **Inputs** `u = (f₁, f₂, f₃, f₄)`, the rotor thrusts (N), rotors 1–4 at `(d, 0)`, `(0, d)`,
//! `(−d, 0)`, `(0, −d)` in the body `x–y` plane, rotors 1 and 3 turning so that their drag
//! torque is `−c_τf f` about `b₃`, rotors 2 and 4 `+c_τf f`:
//!
//! ```text
//! f  = f₁ + f₂ + f₃ + f₄
//! M₁ = d (f₂ − f₄) − c_y f,   M₂ = d (f₃ − f₁) + c_x f,   M₃ = c_τf (−f₁ + f₂ − f₃ + f₄)
//! ```
//!
//! (about the centre of mass, at `(c_x, c_y, 0)` from the rotors' centre).
//!
//! **Uncertain parameters** `p = (m, J₁, J₂, J₃, c_τf, c_x, c_y)` (mass, principal inertias,
//! drag-to-thrust ratio, horizontal centre-of-mass offset). **Plant** (eq. 1):
//!
//! ```text
//! ṗ = v,   v̇ = (f/m) R e₃ − g e₃,   q̇ = ½ q ⊗ (0, Ω),   Ω̇ = J⁻¹ (M − Ω × J Ω)
//! ```
//!
//! **Controller** (eq. 2, static), on the nominal `m_n`, `J_n`, `c_τf,n` and a centre of mass at
//! the rotors' centre, tracking the flat outputs `y_d = (x, y, z, ψ)`:
//!
//! ```text
//! e_x = p − p_d,   e_v = v − ṗ_d
//! A   = −k_x e_x − k_v e_v + m_n (g e₃ + p̈_d)                  desired force
//! f   = A · R e₃                                                 collective thrust
//! b₃d = A/‖A‖,  b₂d = (b₃d × b₁c)/‖b₃d × b₁c‖,  b₁d = b₂d × b₃d,  b₁c = (cos ψ_d, sin ψ_d, 0)
//! R_d = [b₁d b₂d b₃d]
//! e_R = ½ (R_dᵀR − RᵀR_d)^∨
//! Ȧ   = −k_x e_v − k_v ė_v,   ė_v = (f/m_n) R e₃ − g e₃ − p̈_d   nominal-model acceleration
//! ḃ₃d = (Ȧ − b₃d (b₃d·Ȧ))/‖A‖,   ḃ₁c = ψ̇_d (−sin ψ_d, cos ψ_d, 0)
//! Ċ   = ḃ₃d × b₁c + b₃d × ḃ₁c,   ḃ₂d = (Ċ − b₂d (b₂d·Ċ))/‖C‖,   C = b₃d × b₁c
//! ḃ₁d = ḃ₂d × b₃d + b₂d × ḃ₃d
//! Ω_d = (R_dᵀṘ_d)^∨ = (b₃d·ḃ₂d, b₁d·ḃ₃d, b₂d·ḃ₁d),   Ω̇_d = 0
//! e_Ω = Ω − RᵀR_d Ω_d
//! M   = −k_R e_R − k_Ω e_Ω + Ω × J_n Ω − J_n (Ω × RᵀR_d Ω_d)
//! (f₁, f₂, f₃, f₄) = mixer⁻¹(f, M) on d and c_τf,n
//! ```
//!
//! with the paper's gains `k_x = 16 m_n`, `k_v = 5.6 m_n`, `k_R = 8.81`, `k_Ω = 2.54`. Two
//! simplifications, both in the desired rates: the reference's jerk is taken as zero in `Ȧ`
//! (the reference family's curves give `y_d`, `ẏ_d`, `ÿ_d`), and `Ω̇_d = 0` (it needs the snap
//! and `Ä`). The feedback part of `Ω_d` stays: without it (`Ω_d = (0, 0, ψ̇_d)`, tried first)
//! the attitude loop's slow pole, `−3.98 rad/s` for these gains, sits under the position
//! loop's `4 rad/s` and the loop is unstable at some vertices of the default box (a lighter,
//! stiffer-to-turn vehicle). `tests/quadrotor.rs` shows that the nominal tracking error stays
//! small and decays to zero at hover, and that every vertex of the default box settles.
//! docs/DESIGN.md §13 has the same equations.
//!
//! **Fast path.** [`ClosedLoop::closed_loop_tangent`] evaluates the same controller and
//! plant on `Dual<7, T>` with the parameters seeded at `p_n`, sharing the attitude matrix
//! between them, so the `lanes` scoring path runs it on [`crate::ad::LANES`] candidates at
//! once.

use crate::ad::dual::{Dual, Real, Scalar};
use crate::closed_loop::{ClosedLoop, Dims, RefPoint, TangentScratch, Trajectory};
use crate::error::{Error, Result};
use crate::problem::{Evaluation, Problem};
use crate::reference::{Boundary, CurveFamily, SplineBasis};
use crate::task::{InputLimits, Obstacle, Obstacles, StateLimits, TerminalKernel};
use crate::tube::{KernelNorm, TubeShape, Uncertainty};
use crate::{Grid, Integrator};

/// Gravity (m/s²), along `−z`.
pub const GRAVITY: f64 = 9.81;
/// Number of uncertain parameters, `(m, J₁, J₂, J₃, c_τf, c_x, c_y)`.
pub const NP: usize = 7;
/// Names of the uncertain parameters, in order.
pub const PARAMETER_NAMES: [&str; NP] =
    ["mass", "J_xx", "J_yy", "J_zz", "c_tau_f", "com_x", "com_y"];
/// State indices of the position `p`.
pub const POSITION: [usize; 3] = [0, 1, 2];
/// How the controller takes its desired rates, in words (the `quadrotor` example's summary,
/// `model.desired_rates`): the simplification of the [module docs](self).
pub const DESIRED_RATES: &str = "Omega_d = (R_d^T dR_d/dt)^vee, with dR_d/dt from dA/dt = -k_x e_v - k_v de_v, de_v = (f/m_n) R e_3 - g e_3 - ddp_d (the nominal model's acceleration; the reference's jerk taken as 0); dOmega_d = 0";

/// The vehicle's parameters: the uncertain ones and the arm length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadrotorParams {
    /// Mass `m` (kg).
    pub mass: f64,
    /// Principal moments of inertia `J = diag(J₁, J₂, J₃)` (kg m²).
    pub inertia: [f64; 3],
    /// Arm length `d` (m): rotor centre to rotor.
    pub arm_length: f64,
    /// Drag-to-thrust ratio `c_τf` (m): rotor drag torque per newton of thrust.
    pub c_tau_f: f64,
    /// Horizontal centre-of-mass offset `(c_x, c_y)` from the rotors' centre (m).
    pub com: [f64; 2],
}

impl Default for QuadrotorParams {
    /// Lee, Leok and McClamroch (CDC 2010), Sec. V: `m = 4.34 kg`,
    /// `J = diag(0.0820, 0.0845, 0.1377) kg m²`, `d = 0.315 m`, `c_τf = 8.004e-4 m`, centre of
    /// mass at the rotors' centre.
    fn default() -> Self {
        Self {
            mass: 4.34,
            inertia: [0.0820, 0.0845, 0.1377],
            arm_length: 0.315,
            c_tau_f: 8.004e-4,
            com: [0.0, 0.0],
        }
    }
}

impl QuadrotorParams {
    /// `p = (m, J₁, J₂, J₃, c_τf, c_x, c_y)`.
    pub fn vector(&self) -> [f64; NP] {
        [
            self.mass,
            self.inertia[0],
            self.inertia[1],
            self.inertia[2],
            self.c_tau_f,
            self.com[0],
            self.com[1],
        ]
    }
}

/// The geometric controller's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Position gain `k_x` (N/m).
    pub kx: f64,
    /// Velocity gain `k_v` (N s/m).
    pub kv: f64,
    /// Attitude gain `k_R` (N m).
    pub kr: f64,
    /// Rate gain `k_Ω` (N m s).
    pub kw: f64,
}

impl Gains {
    /// The paper's gains for a vehicle of mass `m`: `k_x = 16 m`, `k_v = 5.6 m`, `k_R = 8.81`,
    /// `k_Ω = 2.54`.
    pub fn lee(m: f64) -> Self {
        Self {
            kx: 16.0 * m,
            kv: 5.6 * m,
            kr: 8.81,
            kw: 2.54,
        }
    }
}

#[inline]
fn dot<S: Real>(a: [S; 3], b: [S; 3]) -> S {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline]
fn cross<S: Real>(a: [S; 3], b: [S; 3]) -> [S; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `d/dt (v/‖v‖) = (v̇ − u (u·v̇))/‖v‖` for `u = v/‖v‖`, `inv = 1/‖v‖`.
#[inline]
fn unit_rate<S: Real>(u: [S; 3], dv: [S; 3], inv: S) -> [S; 3] {
    let p = dot(u, dv);
    [
        (dv[0] - u[0] * p) * inv,
        (dv[1] - u[1] * p) * inv,
        (dv[2] - u[2] * p) * inv,
    ]
}

/// The quadrotor with its geometric tracking controller (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrotor {
    /// Nominal parameters (the controller's model).
    pub nominal: QuadrotorParams,
    /// Controller gains.
    pub gains: Gains,
    /// Initial hover: position and yaw `(x, y, z, ψ)`.
    pub start: [f64; 4],
}

impl Quadrotor {
    /// The paper's vehicle and gains, hovering at `start = (x, y, z, ψ)`.
    pub fn lee(start: [f64; 4]) -> Self {
        let nominal = QuadrotorParams::default();
        Self {
            gains: Gains::lee(nominal.mass),
            nominal,
            start,
        }
    }
    /// Checked construction: positive mass, inertias, arm length and drag ratio, positive
    /// gains, finite numbers.
    pub fn new(nominal: QuadrotorParams, gains: Gains, start: [f64; 4]) -> Result<Self> {
        crate::error::check_finite("quadrotor start", &start)?;
        crate::error::check_finite("quadrotor centre-of-mass offset", &nominal.com)?;
        let positive = [
            ("quadrotor mass (must be positive)", nominal.mass),
            (
                "quadrotor inertia J_xx (must be positive)",
                nominal.inertia[0],
            ),
            (
                "quadrotor inertia J_yy (must be positive)",
                nominal.inertia[1],
            ),
            (
                "quadrotor inertia J_zz (must be positive)",
                nominal.inertia[2],
            ),
            (
                "quadrotor arm length (must be positive)",
                nominal.arm_length,
            ),
            (
                "quadrotor drag-to-thrust ratio (must be positive)",
                nominal.c_tau_f,
            ),
            ("quadrotor gain k_x (must be positive)", gains.kx),
            ("quadrotor gain k_v (must be positive)", gains.kv),
            ("quadrotor gain k_R (must be positive)", gains.kr),
            ("quadrotor gain k_Omega (must be positive)", gains.kw),
        ];
        for (what, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::OutOfRange { what, value });
            }
        }
        Ok(Self {
            nominal,
            gains,
            start,
        })
    }
    /// The hover thrust of each rotor on the nominal model, `m_n g / 4`.
    pub fn hover_thrust(&self) -> f64 {
        self.nominal.mass * GRAVITY / 4.0
    }

    /// The rotation matrix `R(q) = R_h(q)/‖q‖²`, row-major.
    #[inline(always)]
    fn rotation<S: Real>(q: &[S]) -> [[S; 3]; 3] {
        let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
        let (ww, xx, yy, zz) = (w * w, x * x, y * y, z * z);
        let s = (ww + xx + yy + zz).recip();
        let (xy, xz, yz, wx, wy, wz) = (x * y, x * z, y * z, w * x, w * y, w * z);
        let s2 = s * 2.0;
        [
            [(ww + xx - yy - zz) * s, (xy - wz) * s2, (xz + wy) * s2],
            [(xy + wz) * s2, (ww - xx + yy - zz) * s, (yz - wx) * s2],
            [(xz - wy) * s2, (yz + wx) * s2, (ww - xx - yy + zz) * s],
        ]
    }

    /// The controller (module docs) on the measured state and its attitude matrix `r`.
    #[inline(always)]
    fn control_law<S: Real>(&self, x: &[S], r: &[[S; 3]; 3], y: &RefPoint<'_, S::Re>) -> [S; 4] {
        let Gains { kx, kv, kr, kw } = self.gains;
        let m = self.nominal.mass;
        let [j1, j2, j3] = self.nominal.inertia;
        // desired force A = −k_x e_x − k_v e_v + m (g e₃ + p̈_d)
        // (plain loops and functions, not closures or `array::from_fn`, which are not
        // always inlined and then cost a call per operation on duals)
        let mut a = [S::zero(); 3];
        for k in 0..3 {
            let g = if k == 2 { GRAVITY * m } else { 0.0 };
            let ff = S::from_re(y.ddy[k] * m) + g;
            a[k] = x[k].sub_re(y.y[k]) * (-kx) + x[3 + k].sub_re(y.dy[k]) * (-kv) + ff;
        }
        // collective thrust along the body's b₃ = R e₃
        let f = a[0] * r[0][2] + a[1] * r[1][2] + a[2] * r[2][2];
        // desired attitude
        let inv_a = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt().recip();
        let b3 = [a[0] * inv_a, a[1] * inv_a, a[2] * inv_a];
        let (sp, cp) = y.y[3].sin_cos();
        let (sp, cp) = (S::from_re(sp), S::from_re(cp));
        // b₃d × b₁c with b₁c = (cos ψ, sin ψ, 0)
        let c = [-(b3[2] * sp), b3[2] * cp, b3[0] * sp - b3[1] * cp];
        let inv_c = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt().recip();
        let b2 = [c[0] * inv_c, c[1] * inv_c, c[2] * inv_c];
        let b1 = [
            b2[1] * b3[2] - b2[2] * b3[1],
            b2[2] * b3[0] - b2[0] * b3[2],
            b2[0] * b3[1] - b2[1] * b3[0],
        ];
        let bd = [b1, b2, b3];
        // E = R_dᵀ R: E_ij = b_id · R e_j
        let mut e = [[S::zero(); 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                e[i][j] = bd[i][0] * r[0][j] + bd[i][1] * r[1][j] + bd[i][2] * r[2][j];
            }
        }
        // e_R = ½ (E − Eᵀ)^∨
        let er = [
            (e[2][1] - e[1][2]) * 0.5,
            (e[0][2] - e[2][0]) * 0.5,
            (e[1][0] - e[0][1]) * 0.5,
        ];
        // Ω_d = (R_dᵀṘ_d)^∨ from Ṙ_d = [ḃ₁d ḃ₂d ḃ₃d], with Ȧ = −k_x e_v − k_v ė_v (the
        // reference's jerk taken as 0) and ė_v = v̇ − p̈_d from the nominal model's
        // acceleration v̇ = (f/m_n) R e₃ − g e₃
        let fm = f * (1.0 / m);
        let mut da = [S::zero(); 3];
        for k in 0..3 {
            let g = if k == 2 { GRAVITY } else { 0.0 };
            let dev = (fm * r[k][2]).sub_re(y.ddy[k]) - g;
            da[k] = x[3 + k].sub_re(y.dy[k]) * (-kx) - dev * kv;
        }
        let db3 = unit_rate(b3, da, inv_a);
        let wd = S::from_re(y.dy[3]);
        let b1c = [cp, sp, S::zero()];
        let db1c = [-(sp * wd), cp * wd, S::zero()];
        let (c1, c2) = (cross(db3, b1c), cross(b3, db1c));
        let dc = [c1[0] + c2[0], c1[1] + c2[1], c1[2] + c2[2]];
        let db2 = unit_rate(b2, dc, inv_c);
        let (d1, d2) = (cross(db2, b3), cross(b2, db3));
        let db1 = [d1[0] + d2[0], d1[1] + d2[1], d1[2] + d2[2]];
        let omega_d = [dot(b3, db2), dot(b1, db3), dot(b2, db1)];
        // RᵀR_d Ω_d = Eᵀ Ω_d; Ω̇_d is taken as 0
        let w = [x[10], x[11], x[12]];
        let mut wref = [S::zero(); 3];
        for k in 0..3 {
            wref[k] = e[0][k] * omega_d[0] + e[1][k] * omega_d[1] + e[2][k] * omega_d[2];
        }
        let jn = [j1, j2, j3];
        let jw = [w[0] * j1, w[1] * j2, w[2] * j3];
        let gyro = cross(w, jw);
        let wxr = cross(w, wref);
        let mut moment = [S::zero(); 3];
        for k in 0..3 {
            let ew = w[k] - wref[k];
            moment[k] = er[k] * (-kr) - ew * kw + gyro[k] - wxr[k] * jn[k];
        }
        // mixer⁻¹ on d and the nominal c_τf
        let d = self.nominal.arm_length;
        let yaw = moment[2] * (1.0 / self.nominal.c_tau_f);
        let (odd, even) = ((f - yaw) * 0.5, (f + yaw) * 0.5);
        let (mx, my) = (moment[0] * (1.0 / d), moment[1] * (1.0 / d));
        [
            (odd - my) * 0.5,
            (even + mx) * 0.5,
            (odd + my) * 0.5,
            (even - mx) * 0.5,
        ]
    }

    /// The plant (module docs) with its attitude matrix `r`.
    #[inline(always)]
    fn plant_law<S: Real>(x: &[S], r: &[[S; 3]; 3], u: &[S], p: &[S; NP], d: f64, dx: &mut [S]) {
        let (m, c, cx, cy) = (p[0], p[4], p[5], p[6]);
        let f = u[0] + u[1] + u[2] + u[3];
        let fm = f / m;
        for k in 0..3 {
            dx[k] = x[3 + k];
            dx[3 + k] = fm * r[k][2];
        }
        dx[5] -= GRAVITY;
        let (qw, qx, qy, qz) = (x[6], x[7], x[8], x[9]);
        let (w1, w2, w3) = (x[10], x[11], x[12]);
        dx[6] = -(qx * w1 + qy * w2 + qz * w3) * 0.5;
        dx[7] = (qw * w1 + qy * w3 - qz * w2) * 0.5;
        dx[8] = (qw * w2 + qz * w1 - qx * w3) * 0.5;
        dx[9] = (qw * w3 + qx * w2 - qy * w1) * 0.5;
        let m1 = (u[1] - u[3]) * d - cy * f;
        let m2 = (u[2] - u[0]) * d + cx * f;
        let m3 = (u[1] + u[3] - u[0] - u[2]) * c;
        let (j1, j2, j3) = (p[1], p[2], p[3]);
        dx[10] = (m1 - (j3 - j2) * w2 * w3) / j1;
        dx[11] = (m2 - (j1 - j3) * w3 * w1) / j2;
        dx[12] = (m3 - (j2 - j1) * w1 * w2) / j3;
    }
}

impl ClosedLoop<NP> for Quadrotor {
    fn dims(&self) -> Dims {
        Dims {
            nx: 13,
            nxi: 0,
            nu: 4,
            ny: 4,
        }
    }
    fn nominal(&self) -> [f64; NP] {
        self.nominal.vector()
    }
    /// Hover at `start`: at rest, level, yawed by `ψ₀`.
    fn initial_state(&self, x0: &mut [f64], _xi0: &mut [f64]) {
        x0.fill(0.0);
        x0[..3].copy_from_slice(&self.start[..3]);
        let (s, c) = (0.5 * self.start[3]).sin_cos();
        x0[6] = c;
        x0[9] = s;
    }
    #[inline]
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; NP], dx: &mut [S]) {
        let r = Self::rotation(&x[6..10]);
        Self::plant_law(x, &r, u, p, self.nominal.arm_length, dx);
    }
    #[inline]
    fn control<S: Scalar>(&self, _t: f64, _xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        let rot = Self::rotation(&x[6..10]);
        u.copy_from_slice(&self.control_law(x, &rot, r));
    }
    /// The controller and the plant on duals whose tangents are `Π_z`, with `p` seeded at
    /// `p_n` (exactly the automatic path's operations), the attitude matrix computed once for
    /// both: what makes it faster is that sharing and the lanes it runs on.
    #[inline]
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        _t: f64,
        z: &[Dual<NP, T>],
        r: &RefPoint<'_, T>,
        u: &mut [Dual<NP, T>],
        dz: &mut [Dual<NP, T>],
        _scratch: &mut TangentScratch,
    ) -> bool {
        let rot = Self::rotation(&z[6..10]);
        u[..4].copy_from_slice(&self.control_law(z, &rot, r));
        let pn = self.nominal.vector();
        let mut p = [Dual::<NP, T>::cst(0.0); NP];
        for (j, pj) in p.iter_mut().enumerate() {
            *pj = Dual::variable(T::cst(pn[j]), j);
        }
        Self::plant_law(z, &rot, u, &p, self.nominal.arm_length, dz);
        true
    }
}

/// The flight through a forest of vertical cylinders (the `quadrotor` example's task).
#[derive(Debug, Clone, PartialEq)]
pub struct Forest {
    /// Hover at the start, `(x, y, z, ψ)`.
    pub start: [f64; 4],
    /// Hover at the goal, `(x, y, z, ψ)`.
    pub goal: [f64; 4],
    /// The trees: [`Obstacle::Cylinder`]s (any [`Obstacle`] is accepted).
    pub obstacles: Vec<Obstacle>,
    /// Every rotor's thrust tube must stay in `[f_min, f_max]` (N).
    pub rotor_limits: [f64; 2],
    /// The altitude tube (the `z` state's) must stay in `[z_min, z_max]` (m): the ground and a
    /// ceiling, without which a plan may trade height for anything else.
    pub altitude: [f64; 2],
    /// Distance the position tube must keep from every tree (m): a margin for what the
    /// first-order tube does not cover (its linearisation error, millimetres at the defaults:
    /// measured in docs/results.md).
    pub clearance: f64,
    /// Flight time `t_f` (s).
    pub tf: f64,
    /// Time step `t_s` (s), RK4.
    pub ts: f64,
    /// Polynomial coefficients per flat output (degree `control_points − 1`).
    pub control_points: usize,
}

impl Default for Forest {
    /// 6 m along `x` at 1.5 m height in 6 s, RK4 at 10 ms, degree-9 polynomials, rotor thrust
    /// in `[1, 18] N` (hover 10.64 N), altitude in `[0.5, 3] m`, four trees of radius 0.3 m
    /// across the line kept 1 cm clear.
    fn default() -> Self {
        Self {
            start: [0.0, 0.0, 1.5, 0.0],
            goal: [6.0, 0.0, 1.5, 0.0],
            obstacles: default_trees(),
            rotor_limits: [1.0, 18.0],
            altitude: [0.5, 3.0],
            clearance: 0.01,
            tf: 6.0,
            ts: 0.01,
            control_points: 10,
        }
    }
}

/// Four vertical cylinders of radius 0.3 m that block the straight line from `(0, 0)` to
/// `(6, 0)`: one on it at `x = 2`, a pair at `x = 4` leaving a gap of 0.8 m between them
/// about `y = 0.2`, and one off the line at `(3, −1)`.
pub fn default_trees() -> Vec<Obstacle> {
    [
        ([2.0, 0.0], 0.3),
        ([4.0, 0.8], 0.3),
        ([4.0, -0.4], 0.3),
        ([3.0, -1.0], 0.3),
    ]
    .into_iter()
    .map(|(center, radius)| Obstacle::Cylinder { center, radius })
    .collect()
}

/// The parameter box around `nominal`: ±`mass` (relative) on the mass, ±`inertia`
/// (relative) on each principal inertia, ±`c_tau_f` (relative) on the drag-to-thrust ratio,
/// ±`com` (m) on each horizontal centre-of-mass offset. The `quadrotor` example's defaults are
/// 0.2, 0.2, 0.2 and 0.01 m.
///
/// Errors: as [`Uncertainty::boxed`] (a negative or non-finite half-width).
pub fn parameter_box(
    nominal: &QuadrotorParams,
    mass: f64,
    inertia: f64,
    c_tau_f: f64,
    com: f64,
) -> Result<Uncertainty<NP>> {
    let p = nominal.vector();
    Uncertainty::boxed(
        p,
        [
            mass * p[0],
            inertia * p[1],
            inertia * p[2],
            inertia * p[3],
            c_tau_f * p[4],
            com,
            com,
        ],
    )
}

/// The forest problem's type.
pub type ForestProblem = Problem<Quadrotor, NP>;

/// The forest problem: the paper's vehicle and gains hovering at `forest.start`, the
/// reference a polynomial per flat output pinned to hover (rest) at both ends, RK4; the
/// objective the spectral norm of the terminal kernel of the position states,
/// `‖Π_p(t_f) W Π_p(t_f)ᵀ‖₂`; the constraints every rotor's thrust tube in
/// `[f_min, f_max]`, the position tube clear of every obstacle and the altitude tube in
/// `[z_min, z_max]`.
pub fn forest_problem(forest: &Forest, uncertainty: Uncertainty<NP>) -> Result<ForestProblem> {
    let system = Quadrotor::lee(forest.start);
    let family = CurveFamily::new(
        SplineBasis::new(forest.control_points.max(1) - 1, forest.control_points)?,
        forest.tf,
        &Boundary::rest(&forest.start),
        &Boundary::rest(&forest.goal),
    )?;
    let [lo, hi] = forest.rotor_limits;
    let (mut z_lower, mut z_upper) = (vec![f64::NEG_INFINITY; 13], vec![f64::INFINITY; 13]);
    (z_lower[2], z_upper[2]) = (forest.altitude[0], forest.altitude[1]);
    Problem::builder(
        system,
        uncertainty,
        Grid::new(Integrator::Rk4, forest.ts, forest.tf)?,
        family,
    )
    .term(TerminalKernel {
        states: Some(POSITION),
        ..TerminalKernel::new(KernelNorm::Spectral)
    })
    .term(InputLimits::new(vec![lo; 4], vec![hi; 4])?)
    .term(Obstacles {
        clearance: forest.clearance,
        ..Obstacles::new(POSITION, forest.obstacles.clone())
    })
    .term(StateLimits::new(z_lower, z_upper)?)
    .build()
}

/// The two margins of an evaluated flight (negative: violated): the rotors'
/// (`min (f − f_min − α, f_max − f − α)` of the hyperbox thrust tube) and the trees' (the
/// least signed distance between the position tube's hyperbox and a tree, less the
/// clearance); `∞` without rotor bounds, NaN without trees (a forest problem has both).
pub fn forest_margins(problem: &ForestProblem, evaluation: &Evaluation<NP>) -> (f64, f64) {
    let trees = problem.task().obstacles().next().map_or(f64::NAN, |o| {
        o.margin(
            &evaluation.trajectory,
            problem.uncertainty(),
            TubeShape::Hyperbox,
            problem.tube_skip(),
        ) - o.clearance
    });
    (
        evaluation
            .margin_of(TubeShape::Hyperbox)
            .unwrap_or(f64::NAN),
        trees,
    )
}

/// `max_t | ‖q(t)‖ − 1 |` along a rollout: how far the integrator lets the quaternion drift
/// from the unit sphere (RK4 keeps `‖q‖` only to its truncation error; the rotation
/// `R_h(q)/‖q‖²` makes the drift change nothing computed).
pub fn attitude_drift(trajectory: &Trajectory<NP>) -> f64 {
    (0..trajectory.len())
        .map(|i| {
            let q = &trajectory.x_at(i)[6..10];
            ((q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt() - 1.0).abs()
        })
        .fold(0.0f64, f64::max)
}
