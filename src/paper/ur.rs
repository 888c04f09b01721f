//! The paper's arm problem (Sec. IV-B) on the UR arms of [`crate::robots::ur`].
//!
//! Settings (docs/DESIGN.md §6): `q0 = [0, −3π/5, 3π/5, −π/2, −π/2, 0]`, `q_f` = `q0` with
//! joint 1 at `π/2`, `t_f = 1 s`, at rest at both ends, masses ±20 %, superquadric order 10,
//! forward Euler with `t_s = 5 ms` (201 samples).

use std::f64::consts::{FRAC_PI_2, PI};

use crate::closed_loop::{ClosedLoop, Grid, Integrator};
use crate::error::{Error, Result};
use crate::paper::arm::PointToPoint;
use crate::problem::Problem;
use crate::rbd::dh::SerialChain;
use crate::reference::{Boundary, CurveFamily, SplineBasis};
use crate::robots::ur::{UR5E_EFFORT, UR10E_EFFORT, UrArm, ur5e_paper, ur10e};
use crate::task::{InputLimits, TerminalKernel};
use crate::tube::{KernelNorm, Uncertainty};

pub use crate::paper::arm::UR_Q0;
/// Goal configuration: [`UR_Q0`] with joint 1 at `π/2` (rad).
pub const UR_QF: [f64; 6] = [FRAC_PI_2, -0.6 * PI, 0.6 * PI, -FRAC_PI_2, -FRAC_PI_2, 0.0];
/// Horizon of the paper's arm problem (s).
pub const UR_TF: f64 = 1.0;
/// Relative uncertainty of the link masses in the paper's arm problem (±20 %).
pub const UR_MASS_UNCERTAINTY: f64 = 0.20;
/// Superquadric order of the paper's arm problem.
pub const UR_SUPERQUADRIC_ORDER: f64 = 10.0;

/// The paper's motion ([`UR_Q0`] to [`UR_QF`] in [`UR_TF`], `t_s = 5 ms`) with `integrator`,
/// for [`crate::paper::arm::point_to_point`] or the run-time door.
pub fn paper_motion(integrator: Integrator) -> PointToPoint {
    PointToPoint {
        q0: UR_Q0.to_vec(),
        qf: UR_QF.to_vec(),
        tf: UR_TF,
        ts: 0.005,
        integrator,
    }
}

/// The best values known for the paper's arm problem on one model, from independent tools
/// (docs/results.md), and a lower bound of the minimal torque bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BestKnown {
    /// The objective `‖Π(t_f) W Π(t_f)ᵀ‖₂` under the paper's rule limit.
    pub cost: f64,
    /// The minimal worst-case torque bound `max_{t,j} (|u_j| + α_B,j)` (Nm).
    pub min_bound: f64,
    /// A lower bound of it: the elbow's gravity torque at `q0` (Nm).
    pub gravity_floor: f64,
}

/// [`BestKnown`] on the real UR10e.
pub const UR10E_BEST_KNOWN: BestKnown = BestKnown {
    cost: 0.01920,
    min_bound: 43.76,
    gravity_floor: 42.585,
};

/// [`BestKnown`] on the authors' point-mass UR5e.
pub const UR5E_PAPER_BEST_KNOWN: BestKnown = BestKnown {
    cost: 0.009009,
    min_bound: 20.44,
    gravity_floor: 20.264,
};

/// The paper's arm problem (Sec. IV-B, eq. 46): link masses `p_n ± 20 %`, Euler or RK4 at
/// `t_s = 5 ms` over `t_f = 1 s` (201 samples), degree-8 Bézier references from rest at `q0`
/// to rest at `q_f`, objective `‖Π(t_f) W Π(t_f)ᵀ‖₂`, no tube skip.
pub type UrProblem = Problem<UrArm, 6>;

/// The arm problem for `model` with the given torque limits `τ_max` (Nm) and integrator.
///
/// Errors: [`Error::ImpossibleLimit`] for a limit that is not
/// positive and finite; model errors of [`UrArm::new`].
pub fn paper_problem(
    model: SerialChain,
    limits: [f64; 6],
    integrator: Integrator,
) -> Result<UrProblem> {
    for (index, &value) in limits.iter().enumerate() {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::ImpossibleLimit { index, value });
        }
    }
    let system = UrArm::new(model, UR_Q0)?;
    let family = CurveFamily::new(
        SplineBasis::new(8, 9)?,
        UR_TF,
        &Boundary::rest(&UR_Q0),
        &Boundary::rest(&UR_QF),
    )?;
    Problem::builder(
        system.clone(),
        Uncertainty::relative(system.nominal(), UR_MASS_UNCERTAINTY)?,
        Grid::new(integrator, 0.005, UR_TF)?,
        family,
    )
    .term(TerminalKernel::new(KernelNorm::Spectral))
    .term(InputLimits::symmetric(limits.to_vec())?)
    .build()
}

/// The problem on the real UR10e ([`ur10e`]) with its rated torques (replace the limits with
/// the paper's rule, [`paper_torque_limit`], for the paper's problem).
pub fn ur10e_problem(integrator: Integrator) -> Result<UrProblem> {
    paper_problem(ur10e(), UR10E_EFFORT, integrator)
}

/// The problem on the authors' point-mass UR5e ([`ur5e_paper`]) with its rated torques.
pub fn ur5e_paper_problem(integrator: Integrator) -> Result<UrProblem> {
    paper_problem(ur5e_paper(), UR5E_EFFORT, integrator)
}

/// The paper's torque-limit rule: `0.92 · ⌊max_{t,j} (|u_j(t)| + α_Q,j(t))⌋` from the peak of
/// the superquadric torque tube (`k = 10`) at the initial guess (UR5e model: 25.15 → 23.0 Nm;
/// UR10e: 52.79 → 47.84 Nm).
pub fn paper_torque_limit(peak: f64) -> f64 {
    0.92 * peak.floor()
}
