//! The planning problem of one replanning cycle, and the nominal problem of the non-robust
//! baseline.

use super::schedule::{Schedule, StartAt};
use crate::closed_loop::{ClosedLoop, Grid};
use crate::error::Result;
use crate::problem::Problem;
use crate::reference::CurveFamily;
use crate::task::Goal;

/// What the cycles of a controller plan against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Constraints {
    /// The task with the exact hyperbox tubes (robust MPPI).
    Tube,
    /// The task with every tube radius zero (nominal MPPI, the non-robust baseline).
    Nominal,
}

/// Where one cycle starts and how far it plans ([`cycle_problem`]).
#[derive(Debug, Clone, PartialEq)]
pub struct CycleStart<'a> {
    /// Absolute time `t_s` at which the cycle's reference takes over (s).
    pub t_switch: f64,
    /// Absolute end of the cycle's horizon (s): `t_f` (or beyond it) for the remaining
    /// motion, else a window that ends on the schedule's `(y, ẏ, ÿ)` at `t_end`.
    pub t_end: f64,
    /// Plant state `x̂(t_s)`.
    pub x0: &'a [f64],
    /// Controller state `ξ̂(t_s)`.
    pub xi0: &'a [f64],
    /// Sensitivity `Π_z(t_s)` (row-major `n_z × NP`), or empty for `Π = 0`.
    pub pi0: Vec<f64>,
}

/// The problem of one cycle: `problem`'s task on `StartAt(system, t_s, x̂, ξ̂, Π₀)` over the
/// interval `[t_s, t_end]` of `start` (`t_end = t_f`: the remaining motion, to the original
/// end; else a window that ends on the schedule's `(y, ẏ, ÿ)` at `t_end`), from the
/// schedule's `(y, ẏ, ÿ)` at `t_s`; every tube radius zero for [`Constraints::Nominal`].
pub fn cycle_problem<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    constraints: Constraints,
    schedule: &Schedule,
    start: CycleStart<'_>,
) -> Result<Problem<StartAt<Sys>, NP>> {
    let CycleStart {
        t_switch,
        t_end,
        x0,
        xi0,
        pi0,
    } = start;
    let g = problem.grid();
    let start = schedule.boundary_at(t_switch);
    let steps = ((t_end.min(g.tf) - t_switch) / g.ts).round();
    let grid = Grid::new(g.integrator, g.ts, steps * g.ts)?;
    let end = if t_switch + grid.tf < g.tf - 0.5 * g.ts {
        // a window: rejoin the reference in force at its end
        schedule.boundary_at(t_switch + grid.tf)
    } else {
        problem.family().boundaries().1.clone()
    };
    let family = CurveFamily::new(problem.family().basis().clone(), grid.tf, &start, &end)?;
    let system = StartAt {
        inner: problem.system().clone(),
        t0: t_switch,
        x0: x0.to_vec(),
        xi0: xi0.to_vec(),
        pi0,
    };
    let skip = match constraints {
        Constraints::Nominal => grid.samples,
        // the cycle starts with the sensitivity of the latency period (or a carried one), so
        // no sample may be skipped; with Π₀ = 0 the problem's own skip applies
        _ if !system.pi0.is_empty() => 0,
        Constraints::Tube => problem.tube_skip().min(grid.samples - 1),
    };
    let mut b =
        Problem::builder(system, problem.uncertainty().clone(), grid, family).tube_skip(skip);
    for t in problem.task().terms() {
        b = b.term(t.clone());
    }
    b.build()
}

/// `pb` with the terminal goal cost `w ‖x[states](t_e) − y_e‖²` of
/// [`MpcSettings::goal_weight`](super::MpcSettings::goal_weight) (`y_e`: the position of its
/// family's end boundary); `pb` itself for `w = 0`.
pub(crate) fn with_goal<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    pb: Problem<Sys, NP>,
    states: &[usize],
    weight: f64,
) -> Result<Problem<Sys, NP>> {
    if weight == 0.0 {
        return Ok(pb);
    }
    // the first outputs, one per goal state (an output that is no state, the quadrotor's
    // yaw, comes last and has no goal)
    let target = pb.family().boundaries().1.y[..states.len()].to_vec();
    pb.to_builder()
        .term(Goal {
            states: states.to_vec(),
            target,
            weight,
        })
        .build()
}

/// The nominal problem of `problem` (every tube radius zero), for the offline plan of the
/// nominal baseline.
pub fn nominal_problem<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
) -> Result<Problem<Sys, NP>> {
    problem
        .to_builder()
        .tube_skip(problem.grid().samples)
        .build()
}
