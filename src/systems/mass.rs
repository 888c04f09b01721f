//! The 3D point mass of the paper (Sec. IV-A, eq. 47–48) with its PD + friction-compensation
//! controller.
//!
//! State `x = (z, ż) ∈ R⁶`, input `u ∈ R³` (force), uncertain `p = (m, b)`:
//!
//! * plant (47): `ż̇ = (u − b ż)/m`;
//! * controller (48): `u = b_n ż + m_n (z̈_d + K_p (z_d − z) + K_d (ż_d − ż))`,
//!   `K_p = 100`, `K_d = 10` (from the authors' code; not printed in the paper).
//!
//! Paper settings (DESIGN §6): `p_n = (10, 5)`, ±25 %, `|u_i| ≤ 16 N`, `z: 0 → (1, 3, −1)` in
//! 5 s at rest at both ends, superquadric order 50, forward Euler with `t_s = 5 ms`.

use crate::dual::{Dual, Real, Scalar};
use crate::error::Result;
use crate::problem::{Objective, Problem};
use crate::reference::{Boundary, CurveFamily, SplineBasis, SplineReference};
use crate::sensitivity::{ClosedLoop, Dims, Grid, Integrator, RefPoint, TangentScratch};
use crate::tube::{KernelNorm, Uncertainty};

/// The point mass with nominal parameters and controller gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    /// Nominal mass `m_n` (kg).
    pub m_n: f64,
    /// Nominal damping `b_n` (N s/m).
    pub b_n: f64,
    /// Proportional gain `K_p` (same on every axis).
    pub kp: f64,
    /// Derivative gain `K_d`.
    pub kd: f64,
}

impl Default for PointMass {
    /// The paper's values: `m_n = 10`, `b_n = 5`, `K_p = 100`, `K_d = 10`.
    fn default() -> Self {
        Self {
            m_n: 10.0,
            b_n: 5.0,
            kp: 100.0,
            kd: 10.0,
        }
    }
}

impl PointMass {
    /// The tracking controller (eq. 47) on any arithmetic:
    /// `u = b_n ż + m_n (z̈_d + K_p (z_d − z) + K_d (ż_d − ż))`.
    #[inline(always)]
    fn control_law<S: Real>(&self, x: &[S], r: &RefPoint<'_, S::Re>, u: &mut [S]) {
        for i in 0..3 {
            let e = x[i].sub_re(r.y[i]) * (-self.kp);
            let ed = x[3 + i].sub_re(r.dy[i]) * (-self.kd);
            u[i] = x[3 + i] * self.b_n + (e + ed).add_re(r.ddy[i]) * self.m_n;
        }
    }
}

impl ClosedLoop<2> for PointMass {
    fn dims(&self) -> Dims {
        Dims {
            nx: 6,
            nxi: 0,
            nu: 3,
            ny: 3,
        }
    }
    fn nominal(&self) -> [f64; 2] {
        [self.m_n, self.b_n]
    }
    fn initial_state(&self, x0: &mut [f64], _xi0: &mut [f64]) {
        x0.fill(0.0);
    }
    #[inline]
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; 2], dx: &mut [S]) {
        let inv_m = p[0].recip();
        for i in 0..3 {
            dx[i] = x[3 + i];
            dx[3 + i] = (u[i] - p[1] * x[3 + i]) * inv_m;
        }
    }
    #[inline]
    fn control<S: Scalar>(&self, _t: f64, _xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        self.control_law(x, r, u);
    }
    /// DESIGN §9.5: at `p = p_n` the controller cancels the plant, so the closed loop is
    /// `z̈ = v = z̈_d + K_p (z_d − z) + K_d (ż_d − ż)` with the constant `∂F/∂x` of the error
    /// dynamics, and `∂f/∂p = (−(u − b ż)/m², −ż/m) = (−v/m_n, −ż/m_n)`.
    #[inline]
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        _t: f64,
        z: &[Dual<2, T>],
        r: &RefPoint<'_, T>,
        u: &mut [Dual<2, T>],
        dz: &mut [Dual<2, T>],
        _scratch: &mut TangentScratch,
    ) -> bool {
        self.control_law(z, r, u);
        let inv_m = 1.0 / self.m_n;
        for i in 0..3 {
            let (pos, vel) = (z[i], z[3 + i]);
            let v = (pos.sub_re(r.y[i]) * (-self.kp) + vel.sub_re(r.dy[i]) * (-self.kd))
                .add_re(r.ddy[i]);
            dz[i] = vel;
            dz[3 + i] = Dual::new(v.re, [v.eps[0] - v.re * inv_m, v.eps[1] - vel.re * inv_m]);
        }
        true
    }
    fn has_closed_loop_tangent(&self) -> bool {
        true
    }
    /// Linear error dynamics and `∂f/∂p` linear in `(x, u)`.
    fn affine_in_reference(&self) -> bool {
        true
    }
}

/// Final position of the paper's mass problem.
pub const MASS_GOAL: [f64; 3] = [1.0, 3.0, -1.0];
/// Horizon of the paper's mass problem (s).
pub const MASS_TF: f64 = 5.0;

/// The paper's mass problem (Sec. IV-A, DESIGN §6) with `n` control points per axis (clamped
/// degree-8 B-spline; `n = 9` is the paper's degree-8 polynomial as a Bézier curve): `p_n ± 25
/// %`, `t_s = 5 ms`, 16 N, `α = 0` on the first 3 samples, Frobenius objective.
pub fn paper_problem(integrator: Integrator, n: usize) -> Result<Problem<PointMass, 2>> {
    let system = PointMass::default();
    let family = CurveFamily::new(
        SplineBasis::new(8, n)?,
        MASS_TF,
        &Boundary::rest(&[0.0; 3]),
        &Boundary::rest(&MASS_GOAL),
    )?;
    Ok(Problem {
        system,
        uncertainty: Uncertainty::relative(system.nominal(), 0.25)?,
        grid: Grid::new(integrator, 0.005, MASS_TF)?,
        family,
        limits: vec![16.0; 3],
        tube_skip: 3,
        objective: Objective::Kernel(KernelNorm::Frobenius),
        state_limits: None,
    })
}

/// The authors' published solutions of the mass problem (their repository
/// `apupa/sensitivity_tubes`, recomputed with CasADi/Ipopt; `data/mass_paper_reference.json`):
/// monomial coefficients in absolute time `t ∈ [0, 5]` s, **descending** powers `t⁸ … t⁰`,
/// rows x, y, z. `RES_SQ`: Ipopt with the superquadric `k = 50` (cost 3.5481972e-08).
pub const RES_SQ: [[f64; 9]; 3] = [
    [
        -0.00014171942856048,
        0.002951090445419543,
        -0.024575307236317845,
        0.10503532743243599,
        -0.244677240058793,
        0.27585810488708173,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.0004529154661695949,
        0.009232501439851768,
        -0.07450799119876605,
        0.3046489847157199,
        -0.6736803953956456,
        0.7347236908036163,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.0001417194310700833,
        -0.0029510904995194084,
        0.024575307694723124,
        -0.10503532933053959,
        0.24467724386685635,
        -0.2758581078055626,
        0.0,
        0.0,
        0.0,
    ],
];

/// The authors' hyperbox point (Ipopt did not converge; cost 4.9003804e-05); layout as
/// [`RES_SQ`].
pub const RES_BOX: [[f64; 9]; 3] = [
    [
        7.050548890808538e-07,
        0.000305661637556174,
        -0.005475178707796013,
        0.037317116372163,
        -0.12236687594339375,
        0.17806198888640887,
        0.0,
        0.0,
        0.0,
    ],
    [
        -1.768916610591457e-05,
        0.0012492667304722764,
        -0.01810880162510039,
        0.11211347243805772,
        -0.34672932365320347,
        0.492896947987933,
        0.0,
        0.0,
        0.0,
    ],
    [
        -7.050548894875599e-07,
        -0.0003056616375480082,
        0.005475178707731682,
        -0.03731711637191455,
        0.12236687594292205,
        -0.17806198888605285,
        0.0,
        0.0,
        0.0,
    ],
];

/// A published solution as a reference curve.
pub fn paper_solution(coefficients: &[[f64; 9]; 3]) -> Result<SplineReference> {
    let c: Vec<Vec<f64>> = coefficients.iter().map(|r| r.to_vec()).collect();
    SplineReference::from_monomials(&c, MASS_TF)
}

/// The mass's position `z_i` and its hyperbox tube half-extents per axis along a rollout
/// (`α_B` of the position rows of `Π_i`), for drawing the path and its tube.
pub fn position_tube(
    traj: &crate::Trajectory<2>,
    uncertainty: &Uncertainty<2>,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    (0..traj.len())
        .map(|i| {
            let x = traj.x_at(i);
            let pi = traj.pi_at(i);
            (
                [x[0], x[1], x[2]],
                std::array::from_fn(|a| uncertainty.radius(crate::TubeShape::Hyperbox, &pi[a])),
            )
        })
        .unzip()
}
