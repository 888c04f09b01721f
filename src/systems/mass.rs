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

use crate::dual::Scalar;
use crate::error::Result;
use crate::reference::{Boundary, CurveFamily, SplineBasis};
use crate::sensitivity::{ClosedLoop, Dims, Grid, Integrator, RefPoint};
use crate::tube::Uncertainty;

/// The point mass with nominal parameters and controller gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointMass {
    /// Nominal mass `m_n` [kg].
    pub m_n: f64,
    /// Nominal damping `b_n` [N s/m].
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
        for i in 0..3 {
            let e = (x[i] - r.y[i]) * (-self.kp);
            let ed = (x[3 + i] - r.dy[i]) * (-self.kd);
            u[i] = x[3 + i] * self.b_n + (e + ed + r.ddy[i]) * self.m_n;
        }
    }
}

/// The paper's mass problem (Sec. IV-A) assembled: system, uncertainty, time grid, reference
/// family and actuator limits.
#[derive(Debug, Clone)]
pub struct MassProblem {
    /// Plant and controller.
    pub system: PointMass,
    /// `p_n ± 25 %`.
    pub uncertainty: Uncertainty<2>,
    /// Time grid (Euler, 5 ms by default).
    pub grid: Grid,
    /// Reference curves from `z_0` to `z_f`.
    pub family: CurveFamily,
    /// `u_max = 16 N` per axis.
    pub limits: [f64; 3],
    /// Samples at the start where the tube radius is forced to 0 (3 in the paper).
    pub tube_skip: usize,
}

/// Final position of the paper's mass problem.
pub const MASS_GOAL: [f64; 3] = [1.0, 3.0, -1.0];
/// Horizon of the paper's mass problem [s].
pub const MASS_TF: f64 = 5.0;

impl MassProblem {
    /// The paper's problem with degree-8 Bézier references and the given integrator.
    pub fn paper(integrator: Integrator) -> Result<Self> {
        Self::with_control_points(integrator, 9)
    }
    /// The paper's problem with `n` control points per axis (clamped degree-8 B-spline; `n = 9`
    /// is the paper's degree-8 polynomial).
    pub fn with_control_points(integrator: Integrator, n: usize) -> Result<Self> {
        let system = PointMass::default();
        let family = CurveFamily::new(
            SplineBasis::new(8, n)?,
            MASS_TF,
            &Boundary::rest(&[0.0; 3]),
            &Boundary::rest(&MASS_GOAL),
        )?;
        Ok(Self {
            system,
            uncertainty: Uncertainty::relative(system.nominal(), 0.25)?,
            grid: Grid::new(integrator, 0.005, MASS_TF)?,
            family,
            limits: [16.0; 3],
            tube_skip: 3,
        })
    }
}
