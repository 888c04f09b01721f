//! The lanes scoring path: the system's hand-written tangent on [`LANES`] candidates at once,
//! one per SIMD lane, each lane bit-identical to the hand path.

use super::Score;
use super::generic::new_tally;
use super::tally::{Tally, input_bound_only};
use crate::ad::dual::{Dual, LANES, Lanes};
use crate::closed_loop::{ClosedLoop, Sample, Workspace, simulate_nominal_lanes};
use crate::error::{Error, Result};
use crate::problem::Problem;
use crate::reference::LaneReference;
use crate::task::{Task, excess};
use crate::tube::{TubeShape, Uncertainty};

/// Per-thread scratch of [`evaluate_lanes`]: the [`LANES`] references, the rollout workspace,
/// one candidate's control points and one tally per lane.
#[derive(Clone)]
pub(super) struct LaneScratch<const NP: usize> {
    reference: LaneReference,
    ws: Workspace<Dual<NP, Lanes>>,
    ctrl: Vec<f64>,
    tallies: Vec<Tally<NP>>,
}

impl<const NP: usize> LaneScratch<NP> {
    /// Scratch for `problem`.
    pub(super) fn new<Sys: ClosedLoop<NP>>(problem: &Problem<Sys, NP>) -> Result<Self> {
        let curve = problem.scoring_reference()?;
        let ctrl = curve.control_points().to_vec();
        let d = problem.system().dims();
        Ok(Self {
            reference: LaneReference::new(curve),
            ws: Workspace::new(d),
            ctrl,
            tallies: vec![new_tally(problem, TubeShape::Hyperbox); LANES],
        })
    }
}

/// Lane `l` of a batched dual number.
#[inline(always)]
fn lane<const NP: usize>(v: &Dual<NP, Lanes>, l: usize) -> Dual<NP> {
    let mut eps = [0.0; NP];
    for (e, t) in eps.iter_mut().zip(&v.eps) {
        *e = t.0[l];
    }
    Dual::new(v.re.0[l], eps)
}

/// Accumulates `0 · v` over a batch: a lane stays exactly 0 while all its values are finite
/// and turns NaN at its first infinity or NaN.
#[inline(always)]
fn poison<const NP: usize>(acc: &mut Lanes, vs: &[Dual<NP, Lanes>]) {
    for v in vs {
        *acc += v.re * 0.0;
        for e in &v.eps {
            *acc += *e * 0.0;
        }
    }
}

/// The common case scored on whole lanes: the hyperbox over an axis-aligned box and a task
/// of [`input_bound_only`]. Returns the box half widths and the input limits (if any).
fn whole_lanes<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    shape: TubeShape,
) -> Option<(&[f64; NP], Option<&[f64]>)> {
    let hw = match shape {
        TubeShape::Hyperbox => problem.uncertainty().box_half_widths()?,
        _ => return None,
    };
    Some((hw, input_bound_only(problem.task())?))
}

/// The general case: every lane's sample through its own tally (out of line, so the common
/// case's visitor stays small enough to inline into the integrator loop).
#[inline(never)]
fn sample_per_lane<const NP: usize>(
    task: &Task<NP>,
    unc: &Uncertainty<NP>,
    s: &Sample<'_, Dual<NP, Lanes>>,
    tallies: &mut [Tally<NP>],
) {
    for (l, tally) in tallies.iter_mut().enumerate() {
        tally.sample_duals(
            task,
            unc,
            s.i,
            s.t,
            s.x.iter().map(|v| lane(v, l)),
            s.u.iter().map(|v| lane(v, l)),
        );
    }
}

/// Score up to [`LANES`] candidates (`candidates`: `m × n_free`, row-major, `1 ≤ m ≤ LANES`)
/// in one batched rollout on the system's hand-written tangent ([`Path::Lanes`](super::Path::Lanes)):
/// each candidate gets exactly the score [`evaluate`](super::evaluate) gives it on
/// [`Tangent::Hand`](crate::closed_loop::Tangent::Hand), for every task. A diverging candidate scores
/// [`Score::DIVERGED`] without touching the others.
///
/// Errors: [`Error::Unsupported`] for a system without a hand-written tangent,
/// [`Error::DimensionMismatch`] for a bad candidate matrix, and
/// [`Uncertainty::check_shape`]'s errors.
#[inline]
pub(super) fn evaluate_lanes<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    shape: TubeShape,
    penalty: f64,
    candidates: &[f64],
    scratch: &mut LaneScratch<NP>,
    scores: &mut [Score],
) -> Result<()> {
    problem.uncertainty().check_shape(shape)?;
    let family = problem.family();
    let n = family.n_free();
    let m = scores.len();
    if !(1..=LANES).contains(&m) || candidates.len() != m * n {
        return Err(Error::DimensionMismatch {
            what: "candidate block (1 to LANES rows of free coordinates)",
            expected: n * m.clamp(1, LANES),
            got: candidates.len(),
        });
    }
    let LaneScratch {
        reference,
        ws,
        ctrl,
        tallies,
    } = scratch;
    for l in 0..LANES {
        // the unused lanes repeat the last candidate
        let row = &candidates[l.min(m - 1) * n..][..n];
        family.fill(row, ctrl);
        reference.set_lane(l, ctrl);
    }
    let (task, unc) = (problem.task(), problem.uncertainty());
    let d = problem.system().dims();
    for t in tallies.iter_mut() {
        t.reset(shape);
    }
    let mut bad = Lanes::splat(0.0);
    // The common case on whole lanes: per lane exactly the operations of the input-limit and
    // tube-peak terms on `f64` (`α = Σ_j |Θ_j Δp_j|` in order, `b = |u| + α`, its running peak
    // and summed excess).
    let fast = whole_lanes(problem, shape).map(|(hw, limits)| (*hw, limits));
    let skip = problem.tube_skip();
    let (mut peak, mut integral) = ([0.0f64; LANES], [0.0f64; LANES]);
    simulate_nominal_lanes(problem.system(), reference, problem.grid(), ws, |s| {
        poison(&mut bad, s.x);
        poison(&mut bad, s.xi);
        poison(&mut bad, s.u);
        match fast {
            Some((hw, limits)) => {
                let tube = s.i >= skip;
                for (k, u) in s.u.iter().enumerate() {
                    let limit = limits.map_or(f64::INFINITY, |l| l[k]);
                    let mut a = [0.0f64; LANES];
                    if tube {
                        for (e, &h) in u.eps.iter().zip(&hw) {
                            for l in 0..LANES {
                                a[l] += (e.0[l] * h).abs();
                            }
                        }
                    }
                    for l in 0..LANES {
                        let b = u.re.0[l].abs() + a[l];
                        peak[l] = peak[l].max(b);
                        // an infinite limit adds 0 (`excess` of NaN)
                        integral[l] += excess(b, limit);
                    }
                }
            }
            None => sample_per_lane(task, unc, s, &mut tallies[..m]),
        }
        true
    })?;
    if fast.is_some() {
        for (l, tally) in tallies.iter_mut().enumerate().take(m) {
            tally.set_input_bound(task, peak[l], integral[l]);
        }
    }
    poison(&mut bad, ws.state());
    let tf = problem.grid().tf;
    for (l, score) in scores.iter_mut().enumerate() {
        let row = &candidates[l * n..][..n];
        *score = if bad.0[l] != 0.0 || row.iter().any(|v| !v.is_finite()) {
            Score::DIVERGED
        } else {
            let x = ws.state()[..d.nx].iter().map(|v| lane(v, l));
            let (objective, violation) = tallies[l].finish(task, unc, tf, x);
            Score::from_parts(objective, violation, penalty)
        };
    }
    Ok(())
}
