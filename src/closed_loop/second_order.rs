//! Second-order sensitivity of the closed loop, exact for the discrete rollout, and the
//! second-order tube (docs/DESIGN.md §10).
//!
//! [`crate::closed_loop::simulate`] is generic over the scalar and takes the plant's
//! parameters as `[S; NP]`. On `S = HyperDual<NP>`, with the state starting as constants and
//! `p_j = HyperDual::variable(p_n,j, j)` ([`seed_parameters_second_order`]), every integrator
//! step propagates value, gradient and Hessian exactly, so after each step
//!
//! * the gradients are the first-order sensitivities `Π = ∂x/∂p`, `Π_ξ = ∂ξ/∂p` and
//!   `Θ = ∂u/∂p` of eq. (3–5), bit for bit those of [`crate::closed_loop::rollout`] (the same
//!   `f64` operations in the same order, see [`crate::ad::hyperdual`]);
//! * the Hessians are `∂²x/∂p²`, `∂²ξ/∂p²` and `∂²u/∂p²` of the *discrete* trajectory (Euler
//!   or RK4 alike), the second-order counterpart of the sensitivity ODE:
//!   `d/dt ∂²z/∂p_i∂p_j = ∂F/∂z ∂²z/∂p_i∂p_j + (∂/∂p_i of the first-order right-hand side)`,
//!   with `Π_z(0) = 0` and `∂²z(0)/∂p² = 0`.
//!
//! The controller keeps `p_n` as constants, as in the true closed loop (eq. 2). A system's
//! first-order shortcuts (a hand tangent, [`UrArm::implicit_dynamics`]) are not used or are
//! wrong to second order: this path differentiates [`ClosedLoop::plant`] and
//! [`ClosedLoop::control`] directly.
//!
//! For an output `y` with gradient row `θ` and Hessian `H` the deviation over the box is
//! `δy = θᵀδp + ½ δpᵀHδp + O(|δp|³)` (the linearisation of eq. 7 plus its curvature), whose
//! worst case the second-order hyperbox radius
//! [`second_order_hyperbox_radius`](crate::tube::second_order_hyperbox_radius) bounds
//! ([`SecondOrderTrajectory::input_radius`]).
//!
//! [`UrArm::implicit_dynamics`]: crate::robots::ur::UrArm::implicit_dynamics

use crate::ad::hyperdual::HyperDual;
use crate::closed_loop::{ClosedLoop, Dims, Grid, Outcome, Trajectory, Workspace, simulate};
use crate::error::{Error, Result, check_finite, check_len};
use crate::reference::Reference;
use crate::tube::{SecondOrderRadius, Uncertainty};

/// A symmetric `NP × NP` matrix of second derivatives `∂²y/∂p_i∂p_j`.
pub type Hessian<const NP: usize> = [[f64; NP]; NP];

/// The parameters `p_n` as hyper-dual variables: value `p_n,j`, gradient `e_j`, Hessian 0
/// (the seed `∂p/∂p = I`, `∂²p/∂p² = 0`).
pub fn seed_parameters_second_order<const NP: usize>(nominal: &[f64; NP]) -> [HyperDual<NP>; NP] {
    std::array::from_fn(|j| HyperDual::variable(nominal[j], j))
}

/// A whole rollout with its first- and second-order sensitivity, stored sample by sample
/// (row-major, flat), laid out as [`Trajectory`] plus one Hessian per entry.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderTrajectory<const NP: usize> {
    /// Sizes.
    pub dims: Dims,
    /// Sample times `t_i`.
    pub t: Vec<f64>,
    /// `x_i` (`N × n_x`).
    pub x: Vec<f64>,
    /// `ξ_i` (`N × n_ξ`).
    pub xi: Vec<f64>,
    /// `u_i` (`N × n_u`).
    pub u: Vec<f64>,
    /// `Π_i = ∂x_i/∂p` (`N × n_x` rows of `NP`, eq. 3).
    pub pi: Vec<[f64; NP]>,
    /// `Π_ξ,i = ∂ξ_i/∂p` (`N × n_ξ` rows of `NP`).
    pub pi_xi: Vec<[f64; NP]>,
    /// `Θ_i = ∂u_i/∂p` (`N × n_u` rows of `NP`, eq. 4).
    pub theta: Vec<[f64; NP]>,
    /// `∂²x_i/∂p²` (`N × n_x` Hessians).
    pub x_hessian: Vec<Hessian<NP>>,
    /// `∂²ξ_i/∂p²` (`N × n_ξ` Hessians).
    pub xi_hessian: Vec<Hessian<NP>>,
    /// `∂²u_i/∂p²` (`N × n_u` Hessians).
    pub u_hessian: Vec<Hessian<NP>>,
    /// Terminal state after the last step (see [`crate::closed_loop::Integrator`]).
    pub x_final: Vec<f64>,
    /// Terminal sensitivity `Π(t_f)` (`n_x` rows).
    pub pi_final: Vec<[f64; NP]>,
    /// Terminal Hessians `∂²x(t_f)/∂p²` (`n_x`).
    pub x_final_hessian: Vec<Hessian<NP>>,
}

impl<const NP: usize> SecondOrderTrajectory<NP> {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// `x_i`.
    pub fn x_at(&self, i: usize) -> &[f64] {
        let nx = self.dims.nx;
        &self.x[i * nx..(i + 1) * nx]
    }
    /// `u_i`.
    pub fn u_at(&self, i: usize) -> &[f64] {
        let nu = self.dims.nu;
        &self.u[i * nu..(i + 1) * nu]
    }
    /// Rows of `Π_i`.
    pub fn pi_at(&self, i: usize) -> &[[f64; NP]] {
        let nx = self.dims.nx;
        &self.pi[i * nx..(i + 1) * nx]
    }
    /// Rows of `Θ_i`.
    pub fn theta_at(&self, i: usize) -> &[[f64; NP]] {
        let nu = self.dims.nu;
        &self.theta[i * nu..(i + 1) * nu]
    }
    /// `∂²x_i/∂p²`, one Hessian per state.
    pub fn x_hessian_at(&self, i: usize) -> &[Hessian<NP>] {
        let nx = self.dims.nx;
        &self.x_hessian[i * nx..(i + 1) * nx]
    }
    /// `∂²u_i/∂p²`, one Hessian per input.
    pub fn u_hessian_at(&self, i: usize) -> &[Hessian<NP>] {
        let nu = self.dims.nu;
        &self.u_hessian[i * nu..(i + 1) * nu]
    }
    /// The first-order part: the [`Trajectory`] that [`crate::closed_loop::rollout`] gives
    /// (equal to it bit for bit on the automatic-differentiation path).
    pub fn first_order(&self) -> Trajectory<NP> {
        Trajectory {
            dims: self.dims,
            t: self.t.clone(),
            x: self.x.clone(),
            xi: self.xi.clone(),
            u: self.u.clone(),
            pi: self.pi.clone(),
            pi_xi: self.pi_xi.clone(),
            theta: self.theta.clone(),
            x_final: self.x_final.clone(),
            pi_final: self.pi_final.clone(),
        }
    }
    /// The second-order radius of input `c` at sample `i` over `unc`
    /// ([`Uncertainty::second_order_radius`]: `α₂ = Σ|θ_j|Δ_j + ½ Σ|H_jk|Δ_jΔ_k` for a box,
    /// an upper bound of the worst case of `θᵀδp + ½ δpᵀHδp`).
    ///
    /// # Panics
    /// If `i` or `c` is out of range.
    pub fn input_radius(&self, unc: &Uncertainty<NP>, i: usize, c: usize) -> SecondOrderRadius {
        let k = i * self.dims.nu + c;
        unc.second_order_radius(&self.theta[k], &self.u_hessian[k])
    }
    /// The second-order radius of state `c` at sample `i` over `unc` (as
    /// [`input_radius`](Self::input_radius), with the rows of `Π` and `∂²x/∂p²`).
    ///
    /// # Panics
    /// If `i` or `c` is out of range.
    pub fn state_radius(&self, unc: &Uncertainty<NP>, i: usize, c: usize) -> SecondOrderRadius {
        let k = i * self.dims.nx + c;
        unc.second_order_radius(&self.pi[k], &self.x_hessian[k])
    }
}

impl<const NP: usize> SecondOrderTrajectory<NP> {
    /// The quadratic terms `q_{i,c} = ½ Σ_jk |∂²u_c/∂p_j∂p_k| Δ_j Δ_k` of every input at
    /// every sample (`N × n_u`, sample-major) over `unc`: what the second-order tube adds to
    /// the first-order hyperbox radius ([`crate::eval::montecarlo::MonteCarlo::second_order`]).
    pub fn input_quadratic(&self, unc: &Uncertainty<NP>) -> Vec<f64> {
        let nu = self.dims.nu;
        (0..self.len() * nu)
            .map(|k| self.input_radius(unc, k / nu, k % nu).quadratic)
            .collect()
    }
}

/// The input tubes of a [`SecondOrderTrajectory`] against symmetric limits: where the
/// first-order hyperbox tube and the second-order bound come closest to them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputBound {
    /// `max_{i,c} (|u_c| + α₁)`: the peak of the first-order hyperbox tube.
    pub first_order_peak: f64,
    /// `max_{i,c} (|u_c| + α₁ + q)`: the peak of the second-order bound.
    pub second_order_peak: f64,
    /// `min_{i,c} (u_max,c − (|u_c| + α₁))`.
    pub first_order_margin: f64,
    /// `min_{i,c} (u_max,c − (|u_c| + α₁ + q))`: negative when the curvature may take some
    /// draw of the box beyond the limit.
    pub second_order_margin: f64,
    /// The largest quadratic term `q` over samples and inputs.
    pub max_quadratic: f64,
    /// `q` where the first-order margin is smallest (what the curvature adds there).
    pub quadratic_at_first_order_min: f64,
}

impl InputBound {
    /// The bound as the examples' summaries write it (`"second_order"`): the fields by name.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "first_order_peak": self.first_order_peak,
            "second_order_peak": self.second_order_peak,
            "first_order_margin": self.first_order_margin,
            "second_order_margin": self.second_order_margin,
            "max_quadratic": self.max_quadratic,
            "quadratic_at_first_order_min": self.quadratic_at_first_order_min,
        })
    }
}

impl<const NP: usize> SecondOrderTrajectory<NP> {
    /// The [`InputBound`] of every input over `unc` against the symmetric `limits`
    /// (`f64::INFINITY` for an unconstrained input).
    ///
    /// Errors: [`Error::DimensionMismatch`] when `limits` does not have `n_u` entries.
    pub fn input_bound(&self, unc: &Uncertainty<NP>, limits: &[f64]) -> Result<InputBound> {
        let nu = self.dims.nu;
        check_len("input limits", nu, limits.len())?;
        let mut b = InputBound {
            first_order_peak: 0.0,
            second_order_peak: 0.0,
            first_order_margin: f64::INFINITY,
            second_order_margin: f64::INFINITY,
            max_quadratic: 0.0,
            quadratic_at_first_order_min: 0.0,
        };
        for i in 0..self.len() {
            for c in 0..nu {
                let r = self.input_radius(unc, i, c);
                let u = self.u[i * nu + c].abs();
                let p1 = u + r.linear;
                let p2 = p1 + r.quadratic;
                b.first_order_peak = b.first_order_peak.max(p1);
                b.second_order_peak = b.second_order_peak.max(p2);
                b.max_quadratic = b.max_quadratic.max(r.quadratic);
                if limits[c].is_finite() {
                    if limits[c] - p1 < b.first_order_margin {
                        b.first_order_margin = limits[c] - p1;
                        b.quadratic_at_first_order_min = r.quadratic;
                    }
                    b.second_order_margin = b.second_order_margin.min(limits[c] - p2);
                }
            }
        }
        Ok(b)
    }
}

/// Roll out the nominal closed loop (`p = p_n` in the plant, the controller on `p_n`, no
/// saturation) on hyper-dual numbers and store the values, the first-order sensitivities
/// `Π`, `Π_ξ`, `Θ` (eq. 3–5) and the Hessians `∂²x/∂p²`, `∂²ξ/∂p²`, `∂²u/∂p²` of every sample,
/// all exact for the discrete trajectory (see the [module documentation](self)).
///
/// It costs about `(NP + 3)/2` times a first-order rollout per operation (`1 + NP + NP²`
/// numbers per scalar instead of `1 + NP`) and always runs the generic path.
///
/// Errors: [`Error::DimensionMismatch`] if the reference does not have `n_y` outputs,
/// [`Error::NonFinite`] for non-finite nominal parameters, [`Error::Diverged`] if the closed
/// loop (or a derivative) blows up.
pub fn rollout_second_order<const NP: usize, Sys, R>(
    sys: &Sys,
    reference: &R,
    grid: &Grid,
) -> Result<SecondOrderTrajectory<NP>>
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
{
    let dims = sys.dims();
    check_len("reference outputs", dims.ny, reference.ny())?;
    let nominal = sys.nominal();
    check_finite("nominal parameters", &nominal)?;
    let p = seed_parameters_second_order(&nominal);
    let mut ws = Workspace::<HyperDual<NP>>::new(dims);
    let n = grid.samples;
    let mut tr = SecondOrderTrajectory {
        dims,
        t: Vec::with_capacity(n),
        x: Vec::with_capacity(n * dims.nx),
        xi: Vec::with_capacity(n * dims.nxi),
        u: Vec::with_capacity(n * dims.nu),
        pi: Vec::with_capacity(n * dims.nx),
        pi_xi: Vec::with_capacity(n * dims.nxi),
        theta: Vec::with_capacity(n * dims.nu),
        x_hessian: Vec::with_capacity(n * dims.nx),
        xi_hessian: Vec::with_capacity(n * dims.nxi),
        u_hessian: Vec::with_capacity(n * dims.nu),
        x_final: Vec::new(),
        pi_final: Vec::new(),
        x_final_hessian: Vec::new(),
    };
    let out = simulate(sys, reference, &p, grid, None, &mut ws, |s| {
        tr.t.push(s.t);
        for v in s.x {
            tr.x.push(v.re);
            tr.pi.push(v.g);
            tr.x_hessian.push(v.h);
        }
        for v in s.xi {
            tr.xi.push(v.re);
            tr.pi_xi.push(v.g);
            tr.xi_hessian.push(v.h);
        }
        for v in s.u {
            tr.u.push(v.re);
            tr.theta.push(v.g);
            tr.u_hessian.push(v.h);
        }
        true
    });
    match out {
        Outcome::Completed => {}
        Outcome::Diverged(i) | Outcome::Stopped(i) => return Err(Error::Diverged { sample: i }),
    }
    for v in &ws.state()[..dims.nx] {
        tr.x_final.push(v.re);
        tr.pi_final.push(v.g);
        tr.x_final_hessian.push(v.h);
    }
    Ok(tr)
}
