//! The generic scoring path: one rollout with sensitivity per candidate, by AD (the oracle)
//! or on the system's hand-written tangent ([`Path::Hand`](super::Path::Hand)).

use super::Score;
use super::tally::{Tally, input_bound_only};
use crate::ad::dual::Dual;
use crate::closed_loop::{
    ClosedLoop, Outcome, Sample, Tangent, Workspace, check_tangent, simulate_nominal,
};
use crate::error::Result;
use crate::problem::Problem;
use crate::reference::{Reference, SplineReference};
use crate::task::{Task, excess};
use crate::tube::{TubeShape, Uncertainty};

/// Per-thread scratch of [`evaluate`]: the reference being scored, the rollout workspace,
/// the task's tally and how the tangents are obtained.
#[derive(Clone)]
pub(crate) struct Scratch<const NP: usize> {
    reference: SplineReference,
    ws: Workspace<Dual<NP>>,
    tally: Tally<NP>,
    tangent: Tangent,
}

impl<const NP: usize> Scratch<NP> {
    /// Scratch for `problem` with AD tangents.
    pub(crate) fn new<Sys: ClosedLoop<NP>>(problem: &Problem<Sys, NP>) -> Result<Self> {
        Self::with_tangent(problem, Tangent::Automatic)
    }
    /// Scratch for `problem` with the tangents obtained as `tangent` says.
    ///
    /// Errors: [`Error::Unsupported`](crate::Error::Unsupported) for [`Tangent::Hand`] on a
    /// system without one.
    pub(crate) fn with_tangent<Sys: ClosedLoop<NP>>(
        problem: &Problem<Sys, NP>,
        tangent: Tangent,
    ) -> Result<Self> {
        check_tangent(problem.system(), tangent)?;
        let reference = problem.scoring_reference()?;
        let d = problem.system().dims();
        Ok(Self {
            reference,
            ws: Workspace::new(d),
            tally: new_tally(problem, TubeShape::Hyperbox),
            tangent,
        })
    }
}

/// The task's tally for `problem` under `shape`.
pub(super) fn new_tally<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    shape: TubeShape,
) -> Tally<NP> {
    Tally::new(
        problem.task(),
        problem.system().dims(),
        problem.grid().ts,
        problem.tube_skip(),
        shape,
    )
}

/// Score one candidate (free coordinates `free`): one rollout with sensitivity, the tube
/// radii every term asks for at every sample, the task's costs and violations, the penalty.
/// Allocation-free given the scratch.
pub(crate) fn evaluate<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    shape: TubeShape,
    penalty: f64,
    free: &[f64],
    scratch: &mut Scratch<NP>,
) -> Score {
    if free.iter().any(|v| !v.is_finite()) {
        return Score::DIVERGED;
    }
    problem
        .family()
        .fill(free, scratch.reference.control_points_mut());
    let Scratch {
        reference,
        ws,
        tally,
        tangent,
    } = scratch;
    score_rollout(problem, shape, penalty, &*reference, *tangent, ws, tally)
}

/// Score any reference of the right size (not only one of the problem's family) with fresh
/// working memory, its tangents obtained as `tangent` says (AD: the generic path's score;
/// [`Tangent::Hand`]: the hand and lanes paths' score, the same up to round-off): for checks,
/// reports and the receding-horizon switch guard, not for the hot loop.
///
/// Errors: problem validation, [`Uncertainty::check_shape`], a reference of the wrong size,
/// [`Error::Unsupported`](crate::Error::Unsupported) for [`Tangent::Hand`] on a system without
/// a hand tangent.
pub(crate) fn evaluate_reference<Sys: ClosedLoop<NP>, const NP: usize, R: Reference + ?Sized>(
    problem: &Problem<Sys, NP>,
    shape: TubeShape,
    penalty: f64,
    reference: &R,
    tangent: Tangent,
) -> Result<Score> {
    check_tangent(problem.system(), tangent)?;
    problem.validate()?;
    problem.uncertainty().check_shape(shape)?;
    crate::error::check_len(
        "reference outputs",
        problem.system().dims().ny,
        reference.ny(),
    )?;
    let mut ws = Workspace::new(problem.system().dims());
    let mut tally = new_tally(problem, shape);
    Ok(score_rollout(
        problem, shape, penalty, reference, tangent, &mut ws, &mut tally,
    ))
}

/// The general case: the sample through the task's tally (out of line, so the common case's
/// visitor stays small enough to inline into the integrator loop).
#[inline(never)]
fn sample_terms<const NP: usize>(
    task: &Task<NP>,
    unc: &Uncertainty<NP>,
    s: &Sample<'_, Dual<NP>>,
    tally: &mut Tally<NP>,
) {
    tally.sample_duals(
        task,
        unc,
        s.i,
        s.t,
        s.x.iter().copied(),
        s.u.iter().copied(),
    );
}

fn score_rollout<Sys: ClosedLoop<NP>, const NP: usize, R: Reference + ?Sized>(
    problem: &Problem<Sys, NP>,
    shape: TubeShape,
    penalty: f64,
    reference: &R,
    tangent: Tangent,
    ws: &mut Workspace<Dual<NP>>,
    tally: &mut Tally<NP>,
) -> Score {
    let (task, unc) = (problem.task(), problem.uncertainty());
    let nx = problem.system().dims().nx;
    tally.reset(shape);
    // the paper's tasks in one pass over the inputs, the same operations as their terms
    let bound_only = input_bound_only(task);
    let skip = problem.tube_skip();
    let (mut peak, mut integral) = (0.0f64, 0.0f64);
    let out = simulate_nominal(
        problem.system(),
        reference,
        problem.grid(),
        tangent,
        ws,
        |s| {
            match bound_only {
                Some(limits) => {
                    let tube = s.i >= skip;
                    for (k, u) in s.u.iter().enumerate() {
                        let a = if tube { unc.radius(shape, &u.eps) } else { 0.0 };
                        let b = u.re.abs() + a;
                        peak = peak.max(b);
                        let limit = limits.map_or(f64::INFINITY, |l| l[k]);
                        // an infinite limit adds 0 (`excess` of NaN)
                        integral += excess(b, limit);
                    }
                }
                None => sample_terms(task, unc, s, tally),
            }
            true
        },
    );
    if out != Ok(Outcome::Completed) {
        return Score::DIVERGED;
    }
    if bound_only.is_some() {
        tally.set_input_bound(task, peak, integral);
    }
    let (objective, violation) = tally.finish(
        task,
        unc,
        problem.grid().tf,
        ws.state()[..nx].iter().copied(),
    );
    Score::from_parts(objective, violation, penalty)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::Integrator;
    use crate::error::Error;
    use crate::paper::mass;
    use crate::robots::spring_chain;

    /// `evaluate_reference` (the receding-horizon switch guard's score) on the hand tangent
    /// gives the AD score up to round-off, and a typed error for a system without a hand
    /// tangent.
    #[test]
    fn evaluate_reference_on_the_hand_tangent_matches_ad() {
        let close =
            |a: f64, b: f64| a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300);
        let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
        let g = pb.family().min_norm_guess().unwrap();
        for c in 0..3 {
            let free: Vec<f64> = g
                .iter()
                .enumerate()
                .map(|(j, v)| v + 0.15 * (((c * 7 + j * 3) % 11) as f64 - 5.0) / 5.0)
                .collect();
            let curve = pb.family().curve(&free).unwrap();
            let score = |t| evaluate_reference(&pb, TubeShape::Hyperbox, 1e3, &curve, t).unwrap();
            let (ad, hand) = (score(Tangent::Automatic), score(Tangent::Hand));
            assert!(close(ad.objective, hand.objective), "{ad:?} {hand:?}");
            assert!(close(ad.violation, hand.violation), "{ad:?} {hand:?}");
        }
        let chain = spring_chain::problem::<3>(Integrator::Euler, 0.01, 1.0).unwrap();
        let curve = chain
            .family()
            .curve(&chain.family().min_norm_guess().unwrap())
            .unwrap();
        assert!(matches!(
            evaluate_reference(&chain, TubeShape::Hyperbox, 1e3, &curve, Tangent::Hand),
            Err(Error::Unsupported { .. })
        ));
    }
}
