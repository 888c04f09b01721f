//! A scaling problem on the synthetic [`SpringChain`].

use crate::error::Result;
use crate::problem::Problem;
use crate::reference::{Boundary, CurveFamily, SplineBasis};
use crate::sensitivity::{Grid, Integrator};
use crate::systems::spring_chain::SpringChain;
use crate::task::{InputLimits, TerminalKernel};
use crate::tube::{KernelNorm, Uncertainty};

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
