//! The 3D point mass of the paper (Sec. IV-A, eq. 47–48) with its PD + friction-compensation
//! controller.
//!
//! State `x = (z, ż) ∈ R⁶`, input `u ∈ R³` (force), uncertain `p = (m, b)`:
//!
//! * plant (47): `ż̇ = (u − b ż)/m`;
//! * controller (48): `u = b_n ż + m_n (z̈_d + K_p (z_d − z) + K_d (ż_d − ż))`,
//!   `K_p = 100`, `K_d = 10` (from the authors' code; not printed in the paper).
//!
//! The paper's problem on it is [`crate::paper::mass`].

use crate::ad::dual::{Dual, Real, Scalar};
use crate::closed_loop::{ClosedLoop, Dims, RefPoint, TangentScratch};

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
    /// docs/DESIGN.md §9.5: at `p = p_n` the controller cancels the plant, so the closed loop is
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
    /// Linear error dynamics and `∂f/∂p` linear in `(x, u)`.
    fn affine_in_reference(&self) -> bool {
        true
    }
}
