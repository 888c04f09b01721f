//! The paper's point-to-point arm problem (Sec. IV-B, eq. 46) on any arm: from rest at `q0` to
//! rest at `q_f` in `t_f`, degree-8 Bézier references, objective `‖Π(t_f) W Π(t_f)ᵀ‖₂`, and
//! hyperbox torque tubes within the limits. [`crate::paper::ur`] is this problem on the UR
//! arms with the paper's settings.

use crate::closed_loop::{ClosedLoop, Grid, Integrator};
use crate::error::{Error, Result};
use crate::problem::Problem;
use crate::reference::{Boundary, CurveFamily, SplineBasis};
use crate::task::{InputLimits, TerminalKernel};
use crate::tube::{KernelNorm, Uncertainty};

/// The point-to-point motion of an arm: configurations, duration and time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct PointToPoint {
    /// Start configuration (the arm starts at rest there).
    pub q0: Vec<f64>,
    /// Goal configuration (reached at rest).
    pub qf: Vec<f64>,
    /// Duration `t_f` (s).
    pub tf: f64,
    /// Time step `t_s` (s); `t_f / t_s` must be an integer.
    pub ts: f64,
    /// Integration scheme.
    pub integrator: Integrator,
}

/// Start configuration of the paper's arm problem, `[0, −3π/5, 3π/5, −π/2, −π/2, 0]` (rad),
/// also the examples' start on a UR arm ([`crate::paper::ur`] uses it as its own).
pub const UR_Q0: [f64; 6] = [
    0.0,
    -0.6 * std::f64::consts::PI,
    0.6 * std::f64::consts::PI,
    -std::f64::consts::FRAC_PI_2,
    -std::f64::consts::FRAC_PI_2,
    0.0,
];

/// The Franka Panda's "ready" pose (rad), the start of the examples' motion on a 7-joint arm.
pub const PANDA_READY: [f64; 7] = [
    0.0,
    -std::f64::consts::FRAC_PI_4,
    0.0,
    -3.0 * std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_2,
    std::f64::consts::FRAC_PI_4,
];

/// The start configuration of the examples' motion on an arm of `dof` joints: the Panda's
/// ready pose ([`PANDA_READY`]) for 7, otherwise the paper's UR start
/// ([`UR_Q0`]), its first `dof` joints on a shorter chain (and only
/// its 6 on a longer one).
pub fn default_start(dof: usize) -> Vec<f64> {
    if dof == 7 {
        PANDA_READY.to_vec()
    } else {
        UR_Q0.iter().copied().take(dof).collect()
    }
}

/// `q` with joint 1 turned by `π/2`: the paper's UR goal from its start, and the examples'
/// goal from any start. An empty `q` stays empty.
pub fn quarter_turn(q: &[f64]) -> Vec<f64> {
    let mut q = q.to_vec();
    if let Some(q1) = q.first_mut() {
        *q1 += std::f64::consts::FRAC_PI_2;
    }
    q
}

/// The problem on `system` (whose outputs are the joint positions): the motion `motion`, the
/// uncertainty `uncertainty`, torque limits `limits` per joint (`None`: unconstrained, for
/// instance to measure the guess's tube before choosing limits).
///
/// Errors: sizes that disagree with the system's outputs ([`Error::DimensionMismatch`]), a
/// limit that is not positive ([`Error::ImpossibleLimit`]), and the errors of the grid and the
/// curve family.
pub fn point_to_point<Sys: ClosedLoop<NP>, const NP: usize>(
    system: Sys,
    uncertainty: Uncertainty<NP>,
    motion: &PointToPoint,
    limits: Option<&[f64]>,
) -> Result<Problem<Sys, NP>> {
    let ny = system.dims().ny;
    crate::error::check_len("start configuration", ny, motion.q0.len())?;
    crate::error::check_len("goal configuration", ny, motion.qf.len())?;
    let family = CurveFamily::new(
        SplineBasis::new(8, 9)?,
        motion.tf,
        &Boundary::rest(&motion.q0),
        &Boundary::rest(&motion.qf),
    )?;
    let mut b = Problem::builder(
        system,
        uncertainty,
        Grid::new(motion.integrator, motion.ts, motion.tf)?,
        family,
    )
    .term(TerminalKernel::new(KernelNorm::Spectral));
    if let Some(l) = limits {
        crate::error::check_len("torque limits", ny, l.len())?;
        for (index, &value) in l.iter().enumerate() {
            if value.is_nan() || value <= 0.0 {
                return Err(Error::ImpossibleLimit { index, value });
            }
        }
        b = b.term(InputLimits::symmetric(l.to_vec())?);
    }
    b.build()
}
