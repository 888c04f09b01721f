//! A synthetic system for scaling studies: `NP` masses on a line, neighbours joined by springs
//! and dampers, every mass actuated and tracking its own reference with computed-force
//! control. The uncertain parameters are the `NP` masses, so the number of sensitivity
//! columns grows with the chain.
//!
//! State `x = (z, ż) ∈ R^{2NP}`, input `u ∈ R^{NP}`:
//!
//! * plant: `m_i z̈_i = u_i − s_i(z) − c ż_i`, with the spring force
//!   `s_i = k (2 z_i − z_{i−1} − z_{i+1})` (ends fixed at 0);
//! * controller: `u_i = m_n,i (z̈_d,i + K_p (z_d,i − z_i) + K_d (ż_d,i − ż_i)) + s_i(z) + c ż_i`.
//!
//! Like the paper's two systems the controller cancels the nominal model exactly, but the
//! springs couple the sensitivity columns. [`problem`] is the scaling problem posed on it.

use crate::ad::dual::Scalar;
use crate::closed_loop::{ClosedLoop, Dims, Grid, Integrator, RefPoint};
use crate::error::Result;
use crate::problem::Problem;
use crate::reference::{Boundary, CurveFamily, SplineBasis};
use crate::task::{InputLimits, TerminalKernel};
use crate::tube::{KernelNorm, Uncertainty};

/// The chain of `NP` masses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringChain<const NP: usize> {
    /// Nominal masses (kg).
    pub masses: [f64; NP],
    /// Spring stiffness between neighbours (N/m).
    pub stiffness: f64,
    /// Viscous damping of every mass (N s/m).
    pub damping: f64,
    /// Proportional gain.
    pub kp: f64,
    /// Derivative gain.
    pub kd: f64,
}

impl<const NP: usize> Default for SpringChain<NP> {
    /// Masses 1, 1.5, 2, … kg, `k = 20`, `c = 0.5`, `K_p = 100`, `K_d = 10`.
    fn default() -> Self {
        Self {
            masses: std::array::from_fn(|i| 1.0 + 0.5 * i as f64),
            stiffness: 20.0,
            damping: 0.5,
            kp: 100.0,
            kd: 10.0,
        }
    }
}

impl<const NP: usize> SpringChain<NP> {
    #[inline]
    fn spring<S: Scalar>(&self, z: &[S], i: usize) -> S {
        let left = if i > 0 { z[i - 1] } else { S::zero() };
        let right = if i + 1 < NP { z[i + 1] } else { S::zero() };
        (z[i] * 2.0 - left - right) * self.stiffness
    }
}

impl<const NP: usize> ClosedLoop<NP> for SpringChain<NP> {
    fn dims(&self) -> Dims {
        Dims {
            nx: 2 * NP,
            nxi: 0,
            nu: NP,
            ny: NP,
        }
    }
    fn nominal(&self) -> [f64; NP] {
        self.masses
    }
    fn initial_state(&self, x0: &mut [f64], _xi0: &mut [f64]) {
        x0.fill(0.0);
    }
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; NP], dx: &mut [S]) {
        let (z, zd) = x.split_at(NP);
        for i in 0..NP {
            dx[i] = zd[i];
            dx[NP + i] = (u[i] - self.spring(z, i) - zd[i] * self.damping) / p[i];
        }
    }
    fn control<S: Scalar>(&self, _t: f64, _xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        let (z, zd) = x.split_at(NP);
        for i in 0..NP {
            let v = (z[i] - r.y[i]) * (-self.kp) + (zd[i] - r.dy[i]) * (-self.kd) + r.ddy[i];
            u[i] = v * self.masses[i] + self.spring(z, i) + zd[i] * self.damping;
        }
    }
    /// Linear springs and dampers with a cancelling controller: at `p = p_n`,
    /// `∂f/∂m_i = −(u_i − s_i − c ż_i)/m_i²` is linear in `(x, u)`.
    fn affine_in_reference(&self) -> bool {
        true
    }
}

/// A planning problem on the chain: every mass from 0 to 1 m in `tf` seconds at rest at both
/// ends (degree-8 Bézier references), masses ± 20 %, `|u_i| ≤ 50 N`, step `ts`.
pub fn problem<const NP: usize>(
    integrator: Integrator,
    ts: f64,
    tf: f64,
) -> Result<Problem<SpringChain<NP>, NP>> {
    let system = SpringChain::<NP>::default();
    Problem::builder(
        system,
        Uncertainty::relative(system.masses, 0.2)?,
        Grid::new(integrator, ts, tf)?,
        CurveFamily::new(
            SplineBasis::new(8, 9)?,
            tf,
            &Boundary::rest(&[0.0; NP]),
            &Boundary::rest(&[1.0; NP]),
        )?,
    )
    .term(TerminalKernel::new(KernelNorm::Frobenius))
    .term(InputLimits::symmetric(vec![50.0; NP])?)
    .build()
}
