//! Scoring candidates: one reference's [`Score`] on a [`Problem`], and many candidates at
//! once on one of four exact paths ([`Scorer`]), below the planner.
//!
//! A user evaluates one reference with [`Problem::evaluate`] (its rollout, score and tube
//! margins) and scores many candidates with [`Scorer::score_batch`] on the [`Path`] the
//! [`Scorer`] was made for; everything else here serves those two.
//!
//! A candidate is the vector `θ` of free control points of the problem's
//! [`CurveFamily`](crate::CurveFamily). Its score is the task's (see [`crate::task`]):
//!
//! `J = ln(objective) + μ · violation`, `objective = Σ_terms cost`, `violation = Σ_terms v`,
//!
//! with every tube radius the exact one of the constraint's shape (eq. 8 for the hyperbox).
//! The paths compute the same numbers up to round-off (the tests check 1e-12; lanes is
//! bit-identical to hand) and differ in speed and in what they need (docs/DESIGN.md §9):
//!
//! | path | needs | supports |
//! |---|---|---|
//! | [`Path::Generic`] | nothing: AD through plant and controller | every term |
//! | [`Path::Hand`] | a hand-written tangent ([`ClosedLoop::closed_loop_tangent`]) | every term |
//! | [`Path::Lanes`] | the same, run on [`LANES`] SIMD lanes | every term |
//! | [`Path::Affine`] ([`AffineModel`]) | a closed loop affine in the reference | the kernel, the tube peak, symmetric input and state limits, obstacles, goals, the effort |
//!
//! When the requested (or automatically chosen) path does not support a term of the task,
//! the [`Scorer`] falls back to the fastest path that does and says why ([`Scorer::fallback`]).
//!
//! One lane count is public, [`LANES`]: the candidates of one batched rollout of the lanes
//! path (the SIMD width of [`Lanes`](crate::ad::dual::Lanes)). The affine path scores blocks
//! of 8 candidates (one AVX-512 register of `f64`), a size private to its kernel.

mod affine;
mod evaluation;
mod generic;
mod lanes;
mod tally;

pub use affine::{AFFINE_TOLERANCE, AffineModel};
pub(crate) use generic::{Scratch, evaluate, evaluate_reference};
use lanes::{LaneScratch, evaluate_lanes};

use crate::ad::dual::LANES;
use crate::closed_loop::{ClosedLoop, Tangent, has_hand_tangent};
use crate::error::{Error, Result};
use crate::problem::Problem;
use crate::tube::TubeShape;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The score of one candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// The objective `Σ_terms cost` (for the paper's task `‖Π(t_f) W Π(t_f)ᵀ‖_γ`; `∞` if the
    /// rollout diverged).
    pub objective: f64,
    /// The task's violation, e.g. the relative input-tube excess summed over the samples,
    /// `Σ_t Σ_i (|u_i| + α_i − u_max,i)₊ / u_max,i`; exactly 0 when every constraint holds at
    /// every sample.
    pub violation: f64,
    /// Penalised cost `ln(objective) + μ · violation` (`∞` if non-finite).
    pub cost: f64,
}

impl Score {
    /// True when the exact constraint holds.
    pub fn feasible(&self) -> bool {
        self.violation == 0.0 && self.objective.is_finite()
    }
    /// The score of a diverged (or non-finite) candidate: infinite everything, weight 0.
    pub const DIVERGED: Score = Score {
        objective: f64::INFINITY,
        violation: f64::INFINITY,
        cost: f64::INFINITY,
    };
    /// The score from its objective and violation: `cost = ln(objective) + μ · violation`,
    /// [`Score::DIVERGED`] when that is not finite or the objective is negative or NaN (a
    /// zero objective is kept: `cost = −∞` when feasible, `ln(f64::MIN_POSITIVE) + μ v`
    /// otherwise, so infeasible candidates of a pure feasibility task still rank by
    /// violation).
    pub fn from_parts(objective: f64, violation: f64, penalty: f64) -> Score {
        if objective == 0.0 && violation > 0.0 {
            let cost = f64::MIN_POSITIVE.ln() + penalty * violation;
            return if cost.is_finite() {
                Score {
                    objective,
                    violation,
                    cost,
                }
            } else {
                Score::DIVERGED
            };
        }
        let cost = objective.ln() + penalty * violation;
        if !(objective.is_finite() && cost.is_finite() || objective == 0.0 && violation == 0.0) {
            return Score::DIVERGED;
        }
        Score {
            objective,
            violation,
            cost,
        }
    }
}

/// How a candidate is scored. Every path computes the same numbers up to round-off (the tests
/// check 1e-12); they differ in speed and in what they need from the system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Path {
    /// The fastest exact path the problem supports: [`Path::Affine`] when the system says it
    /// is affine in the reference ([`ClosedLoop::affine_in_reference`]), that verifies and
    /// the task's terms allow it, else [`Path::Lanes`] when the system has a hand-written
    /// tangent, else [`Path::Generic`].
    #[default]
    Auto,
    /// A rollout with forward-mode AD through plant and controller (the oracle).
    Generic,
    /// A rollout with the system's hand-written tangent (docs/DESIGN.md §9.5,
    /// [`ClosedLoop::closed_loop_tangent`]), one candidate at a time.
    Hand,
    /// The hand-written tangent on [`LANES`] candidates at once, one per SIMD lane
    /// ([`crate::closed_loop::simulate_nominal_lanes`]); the same numbers as [`Path::Hand`],
    /// bit for bit.
    Lanes,
    /// Superposition of precomputed responses ([`AffineModel`]), in blocks of 8 candidates
    /// (one AVX-512 register of `f64`, the affine kernel's own size, not [`LANES`]); only for
    /// closed loops affine in the reference.
    Affine,
}

impl Path {
    /// The name used on command lines and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Path::Auto => "auto",
            Path::Generic => "generic",
            Path::Hand => "hand",
            Path::Lanes => "lanes",
            Path::Affine => "affine",
        }
    }
}

impl std::fmt::Display for Path {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Path {
    type Err = Error;
    /// `auto`, `generic`, `hand`, `lanes` or `affine`.
    fn from_str(s: &str) -> Result<Self> {
        Ok(match s {
            "auto" => Path::Auto,
            "generic" => Path::Generic,
            "hand" => Path::Hand,
            "lanes" => Path::Lanes,
            "affine" => Path::Affine,
            _ => {
                return Err(Error::Unsupported {
                    what: "scoring path (auto, generic, hand, lanes or affine)",
                });
            }
        })
    }
}

/// "Evaluate many candidates" as a first-class, parallel operation, on one of the exact
/// [`Path`]s, with everything it needs prepared once (the shared basis table, the affine
/// model).
pub struct Scorer<'p, Sys, const NP: usize> {
    problem: &'p Problem<Sys, NP>,
    path: Path,
    fallback: Option<String>,
    template: Scratch<NP>,
    lanes: Option<LaneScratch<NP>>,
    affine: Option<AffineModel<NP>>,
    /// How long one block of candidates takes (ns): the longest of the last blocks scored
    /// against a deadline, decaying by 1/8 per block ([`Scorer::score_batch_until`]).
    block_ns: AtomicU64,
}

impl<'p, Sys: ClosedLoop<NP>, const NP: usize> Scorer<'p, Sys, NP> {
    /// Prepare `path` for `problem` ([`Path::Auto`] resolves to the fastest applicable one).
    /// A path that does not support one of the task's terms falls back to the fastest one that
    /// does ([`fallback`](Self::fallback) says why).
    ///
    /// Errors: [`Error::NotAffine`] for [`Path::Affine`] on a closed loop that is not affine in
    /// the reference, [`Error::Unsupported`] for [`Path::Hand`] or [`Path::Lanes`] without a
    /// hand tangent, and problem validation errors.
    pub fn new(problem: &'p Problem<Sys, NP>, path: Path) -> Result<Self> {
        Self::reusing(problem, path, None)
    }

    /// [`new`](Self::new), with the affine model rebased from `previous` when the path is
    /// affine ([`AffineModel::rebase`]: one probe and one check instead of `n + 3` rollouts),
    /// and built afresh when that fails. The scores are those of [`new`](Self::new) up to
    /// round-off. For a sequence of similar problems, such as the cycles of a receding horizon.
    ///
    /// Errors: as [`new`](Self::new).
    pub fn reusing(
        problem: &'p Problem<Sys, NP>,
        path: Path,
        previous: Option<&AffineModel<NP>>,
    ) -> Result<Self> {
        problem.validate()?;
        let build = || match previous.map(|m| m.rebase(problem)) {
            Some(Ok(m)) => Ok(m),
            _ => AffineModel::new(problem),
        };
        let system = problem.system();
        let hand = has_hand_tangent(system);
        let rollout_path = if hand { Path::Lanes } else { Path::Generic };
        let unsupported = affine::unsupported_term(problem.task());
        let why = |name: &str| format!("the affine path does not support the term `{name}`");
        let (path, affine, fallback) = match (path, unsupported) {
            (Path::Affine, Some(name)) => (rollout_path, None, Some(why(name))),
            (Path::Affine, None) => (Path::Affine, Some(build()?), None),
            (Path::Auto, Some(name)) if system.affine_in_reference() => {
                (rollout_path, None, Some(why(name)))
            }
            (Path::Auto, None) if system.affine_in_reference() => match build() {
                Ok(m) => (Path::Affine, Some(m), None),
                Err(e @ (Error::NotAffine { .. } | Error::Diverged { .. })) => (
                    rollout_path,
                    None,
                    Some(format!("the affine model was refused: {e}")),
                ),
                Err(e) => return Err(e),
            },
            (Path::Auto, _) => (rollout_path, None, None),
            (Path::Hand | Path::Lanes, _) if !hand => {
                return Err(Error::Unsupported {
                    what: "a hand-written closed-loop tangent",
                });
            }
            (p, _) => (p, None, None),
        };
        let tangent = if matches!(path, Path::Hand | Path::Lanes) {
            Tangent::Hand
        } else {
            Tangent::Automatic
        };
        Ok(Self {
            problem,
            path,
            fallback,
            template: Scratch::with_tangent(problem, tangent)?,
            lanes: (path == Path::Lanes)
                .then(|| LaneScratch::new(problem))
                .transpose()?,
            affine,
            block_ns: AtomicU64::new(0),
        })
    }

    /// Centre the affine path's broad phases on `free` (the search's mean): candidates near
    /// it skip the samples where they provably add nothing. Scores never depend on it; the
    /// other paths ignore it. Errors: [`Error::DimensionMismatch`].
    pub fn set_pivot(&mut self, free: &[f64]) -> Result<()> {
        match &mut self.affine {
            Some(m) => m.set_pivot(free),
            None => Ok(()),
        }
    }

    /// The path in use (never [`Path::Auto`]).
    pub fn path(&self) -> Path {
        self.path
    }

    /// The affine model, on the affine path.
    pub fn affine_model(&self) -> Option<&AffineModel<NP>> {
        self.affine.as_ref()
    }

    /// Why the path in use is not the one asked for (or, for [`Path::Auto`], not the affine
    /// path the system offers): `None` when nothing fell back.
    pub fn fallback(&self) -> Option<&str> {
        self.fallback.as_deref()
    }

    /// The problem scored.
    pub fn problem(&self) -> &'p Problem<Sys, NP> {
        self.problem
    }

    /// Score `candidates` (`K × n_free`, row-major) in parallel into `scores` (length `K`), in
    /// candidate order, independently of the number of threads.
    ///
    /// Errors: [`Error::DimensionMismatch`] for a wrongly sized candidate matrix, and
    /// [`Uncertainty::check_shape`](crate::Uncertainty::check_shape)'s errors for a shape that
    /// does not fit the problem's uncertainty (e.g. a hyperbox of a Gaussian).
    pub fn score_batch(
        &self,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
    ) -> Result<()> {
        self.score_batch_until(shape, penalty, candidates, scores, None)
            .map(|_| ())
    }

    /// [`score_batch`](Self::score_batch) that stops starting candidates before `deadline`:
    /// each block of candidates (one rollout, a [`LANES`] batch or an affine block) that
    /// would not finish by it, as far as the blocks scored so far tell (the longest of the
    /// last ones, decaying by 1/8 per block), is not scored and gets [`Score::DIVERGED`]
    /// (weight 0), so the call returns about at `deadline`. Returns how many candidates were
    /// scored (all of them for `deadline = None`, and then the scores are those of
    /// [`score_batch`](Self::score_batch) bit for bit). Which blocks were scored depends on
    /// the threads' timing: a deadline trades the thread-count independence for the bound
    /// on time.
    ///
    /// Errors: as [`score_batch`](Self::score_batch).
    pub fn score_batch_until(
        &self,
        shape: TubeShape,
        penalty: f64,
        candidates: &[f64],
        scores: &mut [Score],
        deadline: Option<Instant>,
    ) -> Result<usize> {
        let n = self.problem.family().n_free();
        if n == 0 || candidates.len() != n * scores.len() {
            return Err(Error::DimensionMismatch {
                what: "candidate matrix",
                expected: n * scores.len(),
                got: candidates.len(),
            });
        }
        self.problem.uncertainty().check_shape(shape)?;
        let clock = BlockClock {
            deadline,
            block_ns: &self.block_ns,
            skipped: AtomicUsize::new(0),
        };
        if let Some(model) = &self.affine {
            // one block per task: K = 64 keeps both cores busy
            let per_task = affine::BLOCK;
            scores
                .par_chunks_mut(per_task)
                .zip(candidates.par_chunks(n * per_task))
                .try_for_each_init(
                    || model.scratch(),
                    |scratch, (s, c)| {
                        clock.run(s, |s| model.score_with(scratch, shape, penalty, c, s))
                    },
                )?;
        } else if let Some(template) = &self.lanes {
            scores
                .par_chunks_mut(LANES)
                .zip(candidates.par_chunks(n * LANES))
                .try_for_each_init(
                    || template.clone(),
                    |scratch, (s, c)| {
                        clock.run(s, |s| {
                            evaluate_lanes(self.problem, shape, penalty, c, scratch, s)
                        })
                    },
                )?;
        } else {
            scores
                .par_chunks_mut(1)
                .zip(candidates.par_chunks(n))
                .try_for_each_init(
                    || self.template.clone(),
                    |sc, (s, c)| {
                        clock.run(s, |s| {
                            s[0] = evaluate(self.problem, shape, penalty, c, sc);
                            Ok(())
                        })
                    },
                )?;
        }
        Ok(scores.len() - clock.skipped.into_inner())
    }
}

/// The deadline of one [`Scorer::score_batch_until`] call, applied block by block.
struct BlockClock<'a> {
    deadline: Option<Instant>,
    /// The scorer's estimate of one block's time (ns).
    block_ns: &'a AtomicU64,
    /// Candidates left unscored.
    skipped: AtomicUsize,
}

impl BlockClock<'_> {
    /// Score the block `s` with `score` if, by the estimate, it finishes before the deadline
    /// (always without one), timing it to update the estimate (the longest of the last
    /// blocks, decaying by 1/8 per block); else mark it unscored ([`Score::DIVERGED`]).
    fn run(&self, s: &mut [Score], score: impl FnOnce(&mut [Score]) -> Result<()>) -> Result<()> {
        let Some(deadline) = self.deadline else {
            return score(s);
        };
        let t0 = Instant::now();
        let est = self.block_ns.load(Ordering::Relaxed);
        if t0 + Duration::from_nanos(est) >= deadline {
            s.fill(Score::DIVERGED);
            self.skipped.fetch_add(s.len(), Ordering::Relaxed);
            return Ok(());
        }
        let r = score(s);
        let dt = t0.elapsed().as_nanos() as u64;
        let est = self.block_ns.load(Ordering::Relaxed);
        self.block_ns
            .store(dt.max(est - est / 8), Ordering::Relaxed);
        r
    }
}
