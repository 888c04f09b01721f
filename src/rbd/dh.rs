//! Rigid-body dynamics of a serial chain of revolute joints, generic over the [`Scalar`].
//!
//! The model is plain data (Pinocchio style): a [`SerialChain`] is a list of [`Link`]s, and the
//! algorithms are free functions over `(model, data)` named after the algorithm, with a
//! [`ChainData`] workspace of fixed-size arrays (no allocation). Written once for any scalar,
//! the same code runs on `f64` (simulation) and on [`Dual`](crate::ad::dual::Dual) numbers (sensitivity
//! with respect to the link masses, or to the state).
//!
//! # Conventions
//!
//! * Standard (distal) Denavit–Hartenberg rows, theta offsets 0:
//!   `A_i(q_i) = Rz(q_i)·Tz(d_i)·Tx(a_i)·Rx(α_i)`; joint `i` turns about `z_{i−1}`, link `i` is
//!   fixed to DH frame `i`. The flange (`tool0`) is the last DH frame.
//! * Per link: mass `m_i`, centre of mass `c_i` in DH frame `i`, inertia tensor `I_{c,i}` about
//!   the centre of mass in DH-frame-`i` axes.
//! * Gravity `g₀` in the base frame (DH frame 0), `(0, 0, −9.81)` by default.
//! * Masses are passed to every dynamics algorithm separately from the model, as scalars, so
//!   they can be dual variables. Varying `m_i` keeps `c_i` and `I_{c,i}` fixed (Pinocchio's
//!   "fixed_com_inertia" mode), so the dynamics are affine in the masses.
//!
//! # Algorithms
//!
//! With `R_i = Rz(q_i)Rx(α_i)` the rotation of `A_i`, the joint axis in frame `i` is
//! `z_i = R_iᵀe_z = (0, sin α_i, cos α_i)` and the vector from `o_{i−1}` to `o_i` in frame `i` is
//! `p_i = (a_i, d_i sin α_i, d_i cos α_i)`.
//!
//! * [`rnea`]: recursive Newton–Euler, `τ = M(q)q̈ + C(q,q̇)q̇ + g(q)`. Forward pass (frame
//!   `i`, `ω₀ = ω̇₀ = 0`, `a₀ = −g₀`):
//!   `ω_i = R_iᵀω_{i−1} + z_i q̇_i`,
//!   `ω̇_i = R_iᵀω̇_{i−1} + z_i q̈_i + (R_iᵀω_{i−1}) × z_i q̇_i`,
//!   `a_i = R_iᵀa_{i−1} + ω̇_i × p_i + ω_i × (ω_i × p_i)`,
//!   `F_i = m_i (a_i + ω̇_i × c_i + ω_i × (ω_i × c_i))`, `N_i = I_{c,i}ω̇_i + ω_i × I_{c,i}ω_i`.
//!   Backward pass (moments about `o_{i−1}`):
//!   `f_i = R_{i+1}f_{i+1} + F_i`,
//!   `n_i = R_{i+1}n_{i+1} + p_i × R_{i+1}f_{i+1} + (p_i + c_i) × F_i + N_i`, `τ_i = z_i·n_i`.
//! * [`crba`]: composite rigid bodies. The composite inertia of links `i…n` about `o_{i−1}` in
//!   frame-`i` axes is `(m, h = m c, I)` (mass, first moment, rotational inertia about the
//!   reference point); a child's is rotated by `R_{i+1}` and shifted by `r = p_i`:
//!   `h' = h + m r`, `I' = I − r hᵀ − h rᵀ − m r rᵀ + (2 h·r + m|r|²) 1`. Then
//!   `M_ii = z_i·I z_i` and the force `(n, f) = (I z_i, z_i × h)` is carried towards the base,
//!   `f ← R_j f`, `n ← R_j n + p_{j−1} × f`, giving `M_{i,j−1} = z_{j−1}·n`.
//! * [`gravity`] `= rnea(q, 0, 0)`, [`nonlinear_effects`] `= rnea(q, q̇, 0) = C(q,q̇)q̇ + g(q)`,
//!   [`coriolis_times_qdot`] `= C(q,q̇)q̇` (unique, unlike the matrix `C`).
//! * [`forward_dynamics`]: `q̈ = M⁻¹(τ − C(q,q̇)q̇ − g(q))` by an `LDLᵀ` factorisation of the
//!   symmetric positive definite `M`.
//! * [`forward_kinematics`]: `T_{0,i} = A_1(q_1)⋯A_i(q_i)` for every link frame.
//!
//! Twists `α = 0` and `α = ±π/2` (all of the UR arms') skip the products with 0 and ±1; any
//! other twist takes the general formulas. On `Dual<6>` one forward-dynamics call costs about
//! 3 µs (one RNEA ≈ 1.3 µs, one CRBA ≈ 1.3 µs, the `LDLᵀ` solve the rest).

use crate::ad::dual::{Real, Scalar};
use crate::error::{Error, Result, check_finite, check_len};
use std::ops::Mul;

/// Standard gravity in the base frame, `(0, 0, −9.81)` m/s².
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

/// One link of a serial chain: its DH row and its inertial parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// DH link length `a_i` (m) (along `x_i`).
    pub a: f64,
    /// DH link offset `d_i` (m) (along `z_{i−1}`).
    pub d: f64,
    /// DH link twist `α_i` (rad) (about `x_i`).
    pub alpha: f64,
    /// Nominal mass `m_i` (kg) (the algorithms take the masses separately).
    pub mass: f64,
    /// Centre of mass `c_i` in DH frame `i` (m).
    pub com: [f64; 3],
    /// Inertia tensor about the centre of mass in DH-frame-`i` axes,
    /// `[Ixx, Ixy, Ixz, Iyy, Iyz, Izz]` (kg m²).
    pub inertia: [f64; 6],
}

impl Link {
    /// The inertia about the centre of mass as a symmetric 3×3 matrix.
    pub fn inertia_matrix(&self) -> [[f64; 3]; 3] {
        let [xx, xy, xz, yy, yz, zz] = self.inertia;
        [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    }
}

/// A serial chain of revolute joints (the model: plain data).
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    /// Links from the base to the flange; link `i` is moved by joint `i`.
    pub links: Vec<Link>,
    /// Gravity in the base frame (m/s²).
    pub gravity: [f64; 3],
}

impl SerialChain {
    /// A chain with the standard gravity [`GRAVITY`].
    pub fn new(links: Vec<Link>) -> Self {
        Self {
            links,
            gravity: GRAVITY,
        }
    }
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.links.len()
    }
    /// The nominal masses as an array of `N` entries.
    ///
    /// Errors: [`Error::DimensionMismatch`] when the chain does not have `N` links.
    pub fn masses<const N: usize>(&self) -> Result<[f64; N]> {
        check_len("links of the serial chain", N, self.links.len())?;
        Ok(std::array::from_fn(|i| self.links[i].mass))
    }
    /// Checks that the chain has `n` links with finite parameters and positive masses, as the
    /// algorithms over [`ChainData<S, n>`](ChainData) require.
    pub fn validate(&self, n: usize) -> Result<()> {
        check_len("links of the serial chain", n, self.links.len())?;
        for l in &self.links {
            check_finite("DH parameters", &[l.a, l.d, l.alpha])?;
            check_finite("centre of mass", &l.com)?;
            check_finite("inertia tensor", &l.inertia)?;
            if !(l.mass.is_finite() && l.mass > 0.0) {
                return Err(Error::OutOfRange {
                    what: "link mass (must be positive and finite)",
                    value: l.mass,
                });
            }
        }
        check_finite("gravity", &self.gravity)
    }
}

/// A rigid transform: `x_parent = rotation · x_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame<S> {
    /// Rotation matrix, row-major.
    pub rotation: [[S; 3]; 3],
    /// Translation (origin of the child frame in the parent frame).
    pub translation: [S; 3],
}

impl Frame<f64> {
    /// The frame as (position, orientation), for drawing ([`crate::record::Recorder::arm`]).
    pub fn pose(&self) -> (glam::DVec3, glam::DQuat) {
        let r = self.rotation;
        let m = glam::DMat3::from_cols(
            glam::DVec3::new(r[0][0], r[1][0], r[2][0]),
            glam::DVec3::new(r[0][1], r[1][1], r[2][1]),
            glam::DVec3::new(r[0][2], r[1][2], r[2][2]),
        );
        (
            glam::DVec3::from_array(self.translation),
            glam::DQuat::from_mat3(&m),
        )
    }
}

/// Workspace and results of the algorithms for a chain of `N` joints on scalar `S`.
///
/// Fixed-size arrays only, so it lives on the stack and the algorithms never allocate. A data
/// object works with any model of `N` links (the algorithms panic on a model with fewer links;
/// check once with [`SerialChain::validate`]).
#[derive(Debug, Clone, Copy)]
pub struct ChainData<S, const N: usize> {
    /// `(sin q_i, cos q_i)` of the last evaluation.
    sincos: [(S, S); N],
    /// Force per unit mass `a_i + ω̇_i × c_i + ω_i × (ω_i × c_i)` on each link (frame `i`),
    /// from the last RNEA forward pass.
    unit_force: [[S; 3]; N],
    /// Net force `F_i = m_i` × the unit force on each link (frame `i`).
    force: [[S; 3]; N],
    /// Net moment `N_i` about each centre of mass (frame `i`).
    moment: [[S; 3]; N],
    /// Joint torques of the last [`rnea`] call.
    pub tau: [S; N],
    /// Joint-space inertia matrix of the last [`crba`] (or [`forward_dynamics`]) call.
    pub mass_matrix: [[S; N]; N],
    /// Joint accelerations of the last [`forward_dynamics`] call.
    pub ddq: [S; N],
}

impl<S: Real, const N: usize> ChainData<S, N> {
    /// A zeroed workspace.
    pub fn new() -> Self {
        let z = S::zero();
        Self {
            sincos: [(z, z); N],
            unit_force: [[z; 3]; N],
            force: [[z; 3]; N],
            moment: [[z; 3]; N],
            tau: [z; N],
            mass_matrix: [[z; N]; N],
            ddq: [z; N],
        }
    }
}

impl<S: Real, const N: usize> Default for ChainData<S, N> {
    fn default() -> Self {
        Self::new()
    }
}

// ---------------------------------------------------------------------------------------------
// Small fixed-size helpers.

#[inline(always)]
fn cross<S: Real>(a: [S; 3], b: [S; 3]) -> [S; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `c × v` with a constant `c`.
#[inline(always)]
fn cross_cv<S: Real>(c: [f64; 3], v: [S; 3]) -> [S; 3] {
    [
        v[2] * c[1] - v[1] * c[2],
        v[0] * c[2] - v[2] * c[0],
        v[1] * c[0] - v[0] * c[1],
    ]
}

/// `−a`, written out: `array::map` is not always inlined (measured: four `try_map` calls per
/// link cost the UR10e lanes step a fifth of its time in one binary and nothing in another).
#[inline(always)]
fn neg<S: Real>(a: [S; 3]) -> [S; 3] {
    [-a[0], -a[1], -a[2]]
}

#[inline(always)]
fn add<S: Real>(a: [S; 3], b: [S; 3]) -> [S; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `I v` with a constant symmetric matrix `I`.
#[inline(always)]
fn mat_cv<S: Real>(m: &[[f64; 3]; 3], v: [S; 3]) -> [S; 3] {
    // written out: `array::from_fn` is not always inlined, and a call per product is costly
    // on wide scalars (measured on `Dual<6, Lanes>`)
    [
        v[0] * m[0][0] + v[1] * m[0][1] + v[2] * m[0][2],
        v[0] * m[1][0] + v[1] * m[1][1] + v[2] * m[1][2],
        v[0] * m[2][0] + v[1] * m[2][1] + v[2] * m[2][2],
    ]
}

#[inline(always)]
fn mat_v<S: Real>(m: &[[S; 3]; 3], v: [S; 3]) -> [S; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// The twist `α_i` of a DH row, classified so the common `0` and `±π/2` skip the products
/// with `0` and `±1` (exact: `cos(π/2)` is snapped to 0).
#[derive(Clone, Copy, PartialEq)]
enum Twist {
    /// `sin α = 0`, `cos α = 1`.
    Zero,
    /// `sin α = ±1` (`true` for `+1`), `cos α = 0`.
    Quarter(bool),
    /// Any other angle.
    General,
}

/// Constant geometry of one joint: `(sin α, cos α)` and `p_i`.
#[derive(Clone, Copy)]
struct Geometry {
    twist: Twist,
    sa: f64,
    ca: f64,
    p: [f64; 3],
}

#[inline(always)]
fn sgn<S: Real>(v: S, positive: bool) -> S {
    if positive { v } else { -v }
}

impl Geometry {
    /// No twist, no offset.
    const IDENTITY: Geometry = Geometry {
        twist: Twist::Zero,
        sa: 0.0,
        ca: 1.0,
        p: [0.0; 3],
    };
    #[inline(always)]
    fn of(l: &Link) -> Self {
        // the UR twists (0, ±π/2) need no sine: this runs on every dynamics call
        let (mut sa, mut ca) = if l.alpha == 0.0 {
            (0.0, 1.0)
        } else if l.alpha.abs() == std::f64::consts::FRAC_PI_2 {
            (l.alpha.signum(), 0.0)
        } else {
            l.alpha.sin_cos()
        };
        let twist = if l.alpha == 0.0 {
            Twist::Zero
        } else if ca.abs() < 1e-15 {
            sa = sa.signum();
            ca = 0.0;
            Twist::Quarter(sa > 0.0)
        } else {
            Twist::General
        };
        Self {
            twist,
            sa,
            ca,
            p: [l.a, l.d * sa, l.d * ca],
        }
    }
    /// `z_i · v` with `z_i = (0, sin α, cos α)`.
    #[inline(always)]
    fn axis_dot<S: Real>(&self, v: [S; 3]) -> S {
        match self.twist {
            Twist::Zero => v[2],
            Twist::Quarter(pos) => sgn(v[1], pos),
            Twist::General => v[1] * self.sa + v[2] * self.ca,
        }
    }
    /// `z_i s`.
    #[inline(always)]
    fn axis_times<S: Real>(&self, s: S) -> [S; 3] {
        let z = S::zero();
        match self.twist {
            Twist::Zero => [z, z, s],
            Twist::Quarter(pos) => [z, sgn(s, pos), z],
            Twist::General => [z, s * self.sa, s * self.ca],
        }
    }
    /// `v × z_i s` (with `z_i s` from [`Self::axis_times`]), skipping the products with the
    /// zeros of `z_i`.
    #[inline(always)]
    fn cross_axis_times<S: Real>(&self, v: [S; 3], s: S) -> [S; 3] {
        let z = S::zero();
        match self.twist {
            Twist::Zero => [v[1] * s, -(v[0] * s), z],
            Twist::Quarter(pos) => {
                let t = sgn(s, pos);
                [-(v[2] * t), z, v[0] * t]
            }
            Twist::General => cross(v, self.axis_times(s)),
        }
    }
    /// `R_iᵀ v` (parent axes to child axes), `R_i = Rz(q)Rx(α)`.
    #[inline(always)]
    fn rot_t<S: Real>(&self, (s, c): (S, S), v: [S; 3]) -> [S; 3] {
        let w0 = c * v[0] + s * v[1];
        let w1 = c * v[1] - s * v[0];
        match self.twist {
            Twist::Zero => [w0, w1, v[2]],
            Twist::Quarter(pos) => [w0, sgn(v[2], pos), sgn(w1, !pos)],
            Twist::General => [
                w0,
                w1 * self.ca + v[2] * self.sa,
                v[2] * self.ca - w1 * self.sa,
            ],
        }
    }
    /// `R_i v` (child axes to parent axes).
    #[inline(always)]
    fn rot<S: Real>(&self, (s, c): (S, S), v: [S; 3]) -> [S; 3] {
        let (w1, w2) = match self.twist {
            Twist::Zero => (v[1], v[2]),
            Twist::Quarter(pos) => (sgn(v[2], !pos), sgn(v[1], pos)),
            Twist::General => (
                v[1] * self.ca - v[2] * self.sa,
                v[1] * self.sa + v[2] * self.ca,
            ),
        };
        [c * v[0] - s * w1, s * v[0] + c * w1, w2]
    }
    /// `R_i X R_iᵀ` for a symmetric `X = [xx, xy, xz, yy, yz, zz]`: first `Rx(α)` (constant),
    /// then `Rz(q)` with `Z₀₀ = c²Y₀₀ − 2csY₀₁ + s²Y₁₁`, `Z₁₁ = s²Y₀₀ + 2csY₀₁ + c²Y₁₁`,
    /// `Z₀₁ = cs(Y₀₀ − Y₁₁) + (c² − s²)Y₀₁`, `Z₀₂ = cY₀₂ − sY₁₂`, `Z₁₂ = sY₀₂ + cY₁₂`.
    #[inline(always)]
    fn rotate_inertia<S: Real>(&self, (s, c): (S, S), x: &[S; 6]) -> [S; 6] {
        let [xx, xy, xz, yy, yz, zz] = *x;
        let y = match self.twist {
            Twist::Zero => *x,
            Twist::Quarter(pos) => [xx, sgn(xz, !pos), sgn(xy, pos), zz, -yz, yy],
            Twist::General => {
                let (sa, ca) = (self.sa, self.ca);
                [
                    xx,
                    xy * ca - xz * sa,
                    xy * sa + xz * ca,
                    yy * (ca * ca) - yz * (2.0 * sa * ca) + zz * (sa * sa),
                    (yy - zz) * (sa * ca) + yz * (ca * ca - sa * sa),
                    yy * (sa * sa) + yz * (2.0 * sa * ca) + zz * (ca * ca),
                ]
            }
        };
        let [y00, y01, y02, y11, y12, y22] = y;
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let cs01 = cs * y01 * 2.0;
        [
            cc * y00 - cs01 + ss * y11,
            cs * (y00 - y11) + (cc - ss) * y01,
            c * y02 - s * y12,
            ss * y00 + cs01 + cc * y11,
            s * y02 + c * y12,
            y22,
        ]
    }
}

#[inline(always)]
fn geometry<const N: usize>(model: &SerialChain) -> [Geometry; N] {
    let links = &model.links[..N];
    // a loop, not `array::from_fn`: in one build that was not inlined (a call per dynamics
    // step, and RNEA lost its inlined `sin_cos`: the UR10e hand path ran 13 % slower)
    let mut out = [Geometry::IDENTITY; N];
    for (g, l) in out.iter_mut().zip(links) {
        *g = Geometry::of(l);
    }
    out
}

#[inline(always)]
fn sincos_all<S: Real, const N: usize>(q: &[S; N]) -> [(S, S); N] {
    let mut out = [(S::zero(), S::zero()); N];
    for (o, v) in out.iter_mut().zip(q) {
        *o = v.sin_cos();
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Recursive Newton–Euler.

/// RNEA forward pass with precomputed `(sin q, cos q)`: `data.unit_force[i]` gets the force
/// per unit mass `a_i + ω̇_i × c_i + ω_i × (ω_i × c_i)` and `data.moment[i]` the moment `N_i`;
/// `gravity_on` selects `a₀ = −g₀` or `0`.
#[inline(always)]
fn rnea_forward<S: Real, const N: usize>(
    model: &SerialChain,
    geo: &[Geometry; N],
    data: &mut ChainData<S, N>,
    qd: &[S; N],
    qdd: &[S; N],
    gravity_on: bool,
) {
    let links = &model.links[..N];
    let z = S::zero();
    let mut w = [z; 3];
    let mut wd = [z; 3];
    let mut acc = if gravity_on {
        let g = model.gravity;
        [S::cst(-g[0]), S::cst(-g[1]), S::cst(-g[2])]
    } else {
        [z; 3]
    };
    for i in 0..N {
        let l = &links[i];
        let g = geo[i];
        let sc = data.sincos[i];
        let wp = g.rot_t(sc, w);
        w = add(wp, g.axis_times(qd[i]));
        wd = add(
            add(g.rot_t(sc, wd), g.axis_times(qdd[i])),
            g.cross_axis_times(wp, qd[i]),
        );
        let ap = g.rot_t(sc, acc);
        acc = add(
            add(ap, neg(cross_cv(g.p, wd))),
            cross(w, neg(cross_cv(g.p, w))),
        );
        // ω̇ × c + ω × (ω × c), written with constant c on the left: −c × ω̇ etc.
        let wc = neg(cross_cv(l.com, w)); // ω × c
        let ac = add(add(acc, neg(cross_cv(l.com, wd))), cross(w, wc));
        data.unit_force[i] = ac;
        let ic = l.inertia_matrix();
        data.moment[i] = add(mat_cv(&ic, wd), cross(w, mat_cv(&ic, w)));
    }
}

/// RNEA with precomputed `(sin q, cos q)`; `gravity_on` selects `a₀ = −g₀` or `0`.
#[inline]
fn rnea_sc<S, M, const N: usize>(
    model: &SerialChain,
    geo: &[Geometry; N],
    data: &mut ChainData<S, N>,
    qd: &[S; N],
    qdd: &[S; N],
    masses: &[M; N],
    gravity_on: bool,
) -> [S; N]
where
    S: Real + Mul<M, Output = S>,
    M: Copy,
{
    let links = &model.links[..N];
    let z = S::zero();
    rnea_forward(model, geo, data, qd, qdd, gravity_on);
    for i in 0..N {
        let (u, m) = (data.unit_force[i], masses[i]);
        data.force[i] = [u[0] * m, u[1] * m, u[2] * m];
    }
    let mut f = [z; 3];
    let mut n = [z; 3];
    let mut tau = [z; N];
    for i in (0..N).rev() {
        let g = geo[i];
        let (fp, np) = if i + 1 < N {
            let gc = geo[i + 1];
            let sc = data.sincos[i + 1];
            (gc.rot(sc, f), gc.rot(sc, n))
        } else {
            ([z; 3], [z; 3])
        };
        let l = &links[i];
        let r = [g.p[0] + l.com[0], g.p[1] + l.com[1], g.p[2] + l.com[2]];
        n = add(
            add(np, cross_cv(g.p, fp)),
            add(cross_cv(r, data.force[i]), data.moment[i]),
        );
        f = add(fp, data.force[i]);
        tau[i] = g.axis_dot(n);
    }
    data.tau = tau;
    tau
}

/// Inverse dynamics by the recursive Newton–Euler algorithm:
/// `τ = M(q, m) q̈ + C(q, q̇, m) q̇ + g(q, m)` for link masses `m` (centre of mass and inertia
/// about it fixed). Also stored in `data.tau`. The masses are scalars of the same type (to
/// differentiate in them) or constants `f64` (which skip the products with a zero tangent).
///
/// # Panics
/// If the model has fewer than `N` links (see [`SerialChain::validate`]).
pub fn rnea<S, M, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    qd: &[S; N],
    qdd: &[S; N],
    masses: &[M; N],
) -> [S; N]
where
    S: Real + Mul<M, Output = S>,
    M: Copy,
{
    data.sincos = sincos_all(q);
    rnea_sc(model, &geometry(model), data, qd, qdd, masses, true)
}

/// The inverse-dynamics regressor in the link masses, `Y(q, q̇, q̈) = ∂τ/∂m` (`Y[i][j] =
/// ∂τ_i/∂m_j`): RNEA is affine in the masses (centre of mass and inertia about it fixed), so
/// column `j` is the backward pass of link `j`'s force per unit mass alone,
/// `F_j = a_j + ω̇_j × c_j + ω_j × (ω_j × c_j)` with moment `(p_j + c_j) × F_j` about
/// `o_{j−1}`, carried towards the base (`Y[i][j] = 0` for `i > j`). On `f64`, one forward pass
/// and `N(N+1)/2` link steps — no dual numbers.
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn mass_regressor<const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<f64, N>,
    q: &[f64; N],
    qd: &[f64; N],
    qdd: &[f64; N],
) -> [[f64; N]; N] {
    data.sincos = sincos_all(q);
    regressor_sc(model, &geometry(model), data, qd, qdd)
}

#[inline]
fn regressor_sc<const N: usize>(
    model: &SerialChain,
    geo: &[Geometry; N],
    data: &mut ChainData<f64, N>,
    qd: &[f64; N],
    qdd: &[f64; N],
) -> [[f64; N]; N] {
    rnea_forward(model, geo, data, qd, qdd, true);
    regressor_backward(model, geo, data)
}

/// The backward half of [`mass_regressor`], from the unit forces of the last forward pass.
#[inline]
fn regressor_backward<R: Real, const N: usize>(
    model: &SerialChain,
    geo: &[Geometry; N],
    data: &ChainData<R, N>,
) -> [[R; N]; N] {
    let links = &model.links[..N];
    let mut y = [[R::zero(); N]; N];
    for j in 0..N {
        let g = geo[j];
        let l = &links[j];
        let r = [g.p[0] + l.com[0], g.p[1] + l.com[1], g.p[2] + l.com[2]];
        let mut f = data.unit_force[j];
        let mut n = cross_cv(r, f);
        y[j][j] = g.axis_dot(n);
        for i in (0..j).rev() {
            let gc = geo[i + 1];
            let sc = data.sincos[i + 1];
            f = gc.rot(sc, f);
            n = add(gc.rot(sc, n), cross_cv(geo[i].p, f));
            y[i][j] = geo[i].axis_dot(n);
        }
    }
    y
}

/// `∂q̈/∂m = −M(q, m)⁻¹ Y(q, q̇, q̈)` (docs/DESIGN.md §9.5): the derivative of the forward dynamics in
/// the link masses at the acceleration `q̈` it produced, from one CRBA, one [`mass_regressor`]
/// and one `LDLᵀ` factorisation with `N` right-hand sides, all on `f64`. `None` when `M` is not
/// positive definite.
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn forward_dynamics_mass_derivative<const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<f64, N>,
    q: &[f64; N],
    qd: &[f64; N],
    qdd: &[f64; N],
    masses: &[f64; N],
) -> Option<[[f64; N]; N]> {
    data.sincos = sincos_all(q);
    let geo = geometry(model);
    rnea_forward(model, &geo, data, qd, qdd, true);
    mass_derivative_sc(model, &geo, data, masses)
}

/// [`forward_dynamics_mass_derivative`] at the `(q, q̇, q̈)` of the last [`rnea`] call on
/// `data` (any scalar; its values are used), reusing that call's `sin q`, `cos q` and forward
/// pass: the hand tangent of a computed-torque loop gets `∂q̈/∂m` for the price of one f64
/// CRBA, the regressor's backward half and one factorisation. `values` is the workspace on
/// values (any contents: what is read is written first; also gets `M` in `mass_matrix`).
///
/// # Panics
/// If the model has fewer than `N` links.
pub(crate) fn forward_dynamics_mass_derivative_after_rnea<S: Real, const N: usize>(
    model: &SerialChain,
    data: &ChainData<S, N>,
    values: &mut ChainData<S::Re, N>,
    masses: &[f64; N],
) -> Option<[[S::Re; N]; N]> {
    for i in 0..N {
        values.sincos[i] = (data.sincos[i].0.real(), data.sincos[i].1.real());
        let f = &data.unit_force[i];
        values.unit_force[i] = [f[0].real(), f[1].real(), f[2].real()];
    }
    mass_derivative_sc(model, &geometry(model), values, masses)
}

/// `−M⁻¹Y` from the sines, cosines and unit forces in `data`.
#[inline]
fn mass_derivative_sc<R: Real, const N: usize>(
    model: &SerialChain,
    geo: &[Geometry; N],
    data: &mut ChainData<R, N>,
    masses: &[f64; N],
) -> Option<[[R; N]; N]> {
    let mut m_r = [R::zero(); N];
    for i in 0..N {
        m_r[i] = R::cst(masses[i]);
    }
    crba_sc(model, geo, data, &m_r);
    let y = regressor_backward(model, geo, data);
    let mut m = data.mass_matrix;
    if !ldlt_factor(&mut m) {
        return None;
    }
    let mut out = [[R::zero(); N]; N];
    for j in 0..N {
        let mut col = [R::zero(); N];
        for i in 0..N {
            col[i] = -y[i][j];
        }
        ldlt_substitute(&m, &mut col);
        for i in 0..N {
            out[i][j] = col[i];
        }
    }
    Some(out)
}

/// Generalised gravity `g(q, m) = rnea(q, 0, 0, m)`.
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn gravity<S: Real, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    masses: &[S; N],
) -> [S; N] {
    let zero = [S::zero(); N];
    rnea(model, data, q, &zero, &zero, masses)
}

/// Non-linear effects `C(q, q̇, m) q̇ + g(q, m) = rnea(q, q̇, 0, m)`.
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn nonlinear_effects<S: Real, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    qd: &[S; N],
    masses: &[S; N],
) -> [S; N] {
    let zero = [S::zero(); N];
    rnea(model, data, q, qd, &zero, masses)
}

/// Coriolis and centrifugal torques `C(q, q̇, m) q̇`: RNEA with `q̈ = 0` and no gravity (equal
/// to `nonlinear_effects − gravity`).
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn coriolis_times_qdot<S: Real, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    qd: &[S; N],
    masses: &[S; N],
) -> [S; N] {
    let zero = [S::zero(); N];
    data.sincos = sincos_all(q);
    rnea_sc(model, &geometry(model), data, qd, &zero, masses, false)
}

// ---------------------------------------------------------------------------------------------
// Composite rigid bodies.

#[inline]
fn crba_sc<S: Real, const N: usize>(
    model: &SerialChain,
    geo: &[Geometry; N],
    data: &mut ChainData<S, N>,
    masses: &[S; N],
) {
    let links = &model.links[..N];
    let z = S::zero();
    // Composite (m, h, I) about o_{i−1}, frame-i axes, built from the flange down; I is stored
    // as [xx, xy, xz, yy, yz, zz].
    const SYM: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];
    let mut cm = z;
    let mut comp_h = [[z; 3]; N];
    let mut comp_i = [[z; 6]; N];
    for i in (0..N).rev() {
        let g = geo[i];
        let l = &links[i];
        let m = masses[i];
        let r = g.p;
        // Child composite rotated into frame i and moved from o_i to o_{i−1} (r = p_i).
        let (mut h, mut inertia) = if i + 1 < N {
            let gc = geo[i + 1];
            let sc = data.sincos[i + 1];
            let h = gc.rot(sc, comp_h[i + 1]);
            let mut inertia = gc.rotate_inertia(sc, &comp_i[i + 1]);
            let hr = h[0] * r[0] + h[1] * r[1] + h[2] * r[2];
            let rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
            let diag = hr * 2.0 + cm * rr;
            for (k, &(a, b)) in SYM.iter().enumerate() {
                let mut v = inertia[k] - h[b] * r[a] - h[a] * r[b] - cm * (r[a] * r[b]);
                if a == b {
                    v += diag;
                }
                inertia[k] = v;
            }
            (
                [h[0] + cm * r[0], h[1] + cm * r[1], h[2] + cm * r[2]],
                inertia,
            )
        } else {
            ([z; 3], [z; 6])
        };
        // Link i itself about o_{i−1}: CoM at r_b = p_i + c_i.
        let rb = [r[0] + l.com[0], r[1] + l.com[1], r[2] + l.com[2]];
        let rbb = rb[0] * rb[0] + rb[1] * rb[1] + rb[2] * rb[2];
        for (k, &(a, b)) in SYM.iter().enumerate() {
            let geom = if a == b { rbb } else { 0.0 } - rb[a] * rb[b];
            inertia[k] += m * geom + l.inertia[k];
        }
        for a in 0..3 {
            h[a] += m * rb[a];
        }
        cm += m;
        comp_h[i] = h;
        comp_i[i] = inertia;
    }
    // Columns of M: the force of a unit rate of joint i carried towards the base.
    for i in 0..N {
        let g = geo[i];
        let [_, xy, xz, yy, yz, zz] = comp_i[i];
        let mut n = match g.twist {
            Twist::Zero => [xz, yz, zz],
            Twist::Quarter(pos) => [sgn(xy, pos), sgn(yy, pos), sgn(yz, pos)],
            Twist::General => [
                xy * g.sa + xz * g.ca,
                yy * g.sa + yz * g.ca,
                yz * g.sa + zz * g.ca,
            ],
        };
        let mut f = cross_cv([0.0, g.sa, g.ca], comp_h[i]);
        data.mass_matrix[i][i] = g.axis_dot(n);
        for j in (1..=i).rev() {
            let gj = geo[j];
            let sc = data.sincos[j];
            f = gj.rot(sc, f);
            n = add(gj.rot(sc, n), cross_cv(geo[j - 1].p, f));
            let mij = geo[j - 1].axis_dot(n);
            data.mass_matrix[i][j - 1] = mij;
            data.mass_matrix[j - 1][i] = mij;
        }
    }
}

/// Joint-space inertia matrix `M(q, m)` by the composite-rigid-body algorithm (full symmetric
/// matrix, row-major). Also stored in `data.mass_matrix`.
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn crba<S: Real, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    masses: &[S; N],
) -> [[S; N]; N] {
    data.sincos = sincos_all(q);
    crba_sc(model, &geometry(model), data, masses);
    data.mass_matrix
}

/// Solve `A x = b` in place for a symmetric positive definite `A` by `LDLᵀ` (no square roots).
///
/// `a` is overwritten by the factors (`L` strictly below the diagonal, `D` on it) and `b` by
/// the solution. Returns `false`, with `b` set to NaN, when a pivot is not positive (the
/// matrix is not positive definite) — so a bad model shows up as a diverged rollout.
pub fn ldlt_solve<S: Real, const N: usize>(a: &mut [[S; N]; N], b: &mut [S; N]) -> bool {
    if !ldlt_factor(a) {
        *b = [S::cst(f64::NAN); N];
        return false;
    }
    ldlt_substitute(a, b);
    true
}

/// The `LDLᵀ` factorisation of [`ldlt_solve`] in place (`L` strictly below the diagonal, `D`
/// on it); `false` when a pivot is not positive.
#[inline(always)]
pub fn ldlt_factor<S: Real, const N: usize>(a: &mut [[S; N]; N]) -> bool {
    ldlt_factor_n(a, N)
}

/// [`ldlt_factor`] of the leading `n × n` block of `a` (`n ≤ N`; the rest is not read): the
/// same operations in the same order as on an `n × n` matrix.
#[inline(always)]
pub(crate) fn ldlt_factor_n<S: Real, const N: usize>(a: &mut [[S; N]; N], n: usize) -> bool {
    for j in 0..n {
        // t_k = L_jk D_k, d = A_jj − Σ_k L_jk² D_k, L_ij = (A_ij − Σ_k L_ik t_k) / d.
        let mut t = [S::zero(); N];
        let mut d = a[j][j];
        for k in 0..j {
            t[k] = a[j][k] * a[k][k];
            d -= t[k] * a[j][k];
        }
        let Some(d) = d.checked_pivot() else {
            return false;
        };
        a[j][j] = d;
        let inv = d.recip();
        for i in j + 1..n {
            let mut v = a[i][j];
            for k in 0..j {
                v -= a[i][k] * t[k];
            }
            a[i][j] = v * inv;
        }
    }
    true
}

/// Solve with the factors of [`ldlt_factor`]: `L y = b`, `D z = y`, `Lᵀ x = z`, in place.
#[inline(always)]
pub fn ldlt_substitute<S: Real, const N: usize>(a: &[[S; N]; N], b: &mut [S; N]) {
    ldlt_substitute_n(a, b, N)
}

/// [`ldlt_substitute`] on the leading `n` entries (the factors of [`ldlt_factor_n`]).
#[inline(always)]
pub(crate) fn ldlt_substitute_n<S: Real, const N: usize>(
    a: &[[S; N]; N],
    b: &mut [S; N],
    n: usize,
) {
    for i in 0..n {
        for k in 0..i {
            let t = a[i][k] * b[k];
            b[i] -= t;
        }
    }
    for i in 0..n {
        b[i] /= a[i][i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            let t = a[k][i] * b[k];
            b[i] -= t;
        }
    }
}

/// Forward dynamics `q̈ = M(q, m)⁻¹ (τ − C(q, q̇, m) q̇ − g(q, m))`: one RNEA for the bias, one
/// CRBA for `M`, one `LDLᵀ` solve. Also stored in `data.ddq` (and `M` in `data.mass_matrix`).
/// Returns NaN when `M` is not positive definite (non-physical masses).
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn forward_dynamics<S: Real, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    qd: &[S; N],
    tau: &[S; N],
    masses: &[S; N],
) -> [S; N] {
    data.sincos = sincos_all(q);
    let zero = [S::zero(); N];
    let geo = geometry(model);
    let bias = rnea_sc(model, &geo, data, qd, &zero, masses, true);
    crba_sc(model, &geo, data, masses);
    let mut b = [S::zero(); N];
    for i in 0..N {
        b[i] = tau[i] - bias[i];
    }
    let mut m = data.mass_matrix;
    ldlt_solve(&mut m, &mut b);
    data.ddq = b;
    b
}

/// Forward dynamics with the derivatives by the implicit-function theorem instead of through
/// the factorisation: the values `q̈₀ = M⁻¹(τ − C q̇ − g)` are computed on `f64`, then, since
/// `rnea(q, q̇, q̈, m) = τ` defines `q̈`, its tangents are
/// `dq̈ = M⁻¹ (dτ − ∂rnea/∂(q, q̇, m) · d(q, q̇, m))`, i.e. one RNEA on dual numbers with
/// `q̈₀` held constant and one solve with `M(q, m)`. Equal to [`forward_dynamics`] up to
/// round-off, and cheaper on dual numbers (no dual CRBA). On `f64` it is `forward_dynamics`.
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn forward_dynamics_implicit<S: Scalar, const N: usize>(
    model: &SerialChain,
    data: &mut ChainData<S, N>,
    q: &[S; N],
    qd: &[S; N],
    tau: &[S; N],
    masses: &[S; N],
) -> [S; N] {
    let re = |a: &[S; N]| -> [f64; N] { std::array::from_fn(|i| a[i].re()) };
    let mut values = ChainData::<f64, N>::new();
    let qdd0 = forward_dynamics(model, &mut values, &re(q), &re(qd), &re(tau), &re(masses));
    if S::TANGENTS == 0 {
        return qdd0.map(S::cst);
    }
    let acc = qdd0.map(S::cst);
    let tau_id = rnea(model, data, q, qd, &acc, masses);
    // residual: zero in value (to round-off), the tangent equation's right-hand side
    let mut r: [S; N] = std::array::from_fn(|i| tau[i] - tau_id[i]);
    let mut m = values.mass_matrix.map(|row| row.map(S::cst));
    ldlt_solve(&mut m, &mut r);
    let qdd = std::array::from_fn(|i| acc[i] + r[i]);
    data.ddq = qdd;
    qdd
}

/// Forward kinematics: the pose `T_{0,i} = A_1(q_1)⋯A_i(q_i)` of every DH frame `i = 1…N` in
/// the base frame; the last one is the flange (`tool0`).
///
/// # Panics
/// If the model has fewer than `N` links.
pub fn forward_kinematics<S: Real, const N: usize>(
    model: &SerialChain,
    q: &[S; N],
) -> [Frame<S>; N] {
    let links = &model.links[..N];
    let (z, o) = (S::zero(), S::one());
    let mut rot = [[o, z, z], [z, o, z], [z, z, o]];
    let mut pos = [z; 3];
    let mut out = [Frame {
        rotation: rot,
        translation: pos,
    }; N];
    for i in 0..N {
        let l = &links[i];
        let (s, c) = q[i].sin_cos();
        let (sa, ca) = l.alpha.sin_cos();
        // A_i = [[c, −s cα, s sα, a c], [s, c cα, −c sα, a s], [0, sα, cα, d]].
        let a_rot = [
            [c, -(s * ca), s * sa],
            [s, c * ca, -(c * sa)],
            [z, S::cst(sa), S::cst(ca)],
        ];
        let a_pos = [c * l.a, s * l.a, S::cst(l.d)];
        pos = add(pos, mat_v(&rot, a_pos));
        let mut r = [[z; 3]; 3];
        for a in 0..3 {
            for b in 0..3 {
                r[a][b] =
                    rot[a][0] * a_rot[0][b] + rot[a][1] * a_rot[1][b] + rot[a][2] * a_rot[2][b];
            }
        }
        rot = r;
        out[i] = Frame {
            rotation: rot,
            translation: pos,
        };
    }
    out
}
