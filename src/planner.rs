//! Gradient-free, sampling-based planner (MPPI family with covariance adaptation,
//! docs/DESIGN.md §5) for a robust planning [`Problem`] (paper eq. 46 and any other
//! [`Task`](crate::task::Task)) with the **exact** tube radii (eq. 8).
//!
//! Decision vector `θ` = the free control points of the reference ([`CurveFamily`](crate::CurveFamily)). Each
//! iteration draws `K` candidates `θ_k = θ̄ + σ B D z_k`, `z_k ~ N(0, I)` (plus the unperturbed
//! mean and the best-so-far), rolls all out in parallel with their sensitivity, and scores
//! them ([`Score`]):
//!
//! `J_k = ln(objective_k) + μ · v_k`, for the paper's task `objective = ‖Π_k(t_f) W Π_k(t_f)ᵀ‖_γ`
//! and `v_k = Σ_t Σ_i (|u_i| + α_i − u_max,i)₊ / u_max,i`,
//!
//! an exact penalty (for `μ` above the constraint's multiplier the penalised optimum is the
//! constrained one). The update is **invariant to the cost's scale** (costs span 1e-4 … 1e-9
//! here): weights are a softmax of the candidates' *ranks*, `w_r ∝ exp(−r/(λK))`, with the
//! temperature `λ` set so the effective sample size `1/Σw²` is a fixed fraction of `K`. The
//! mean moves to the weighted mean and the exploration covariance `σ² C` adapts as in CMA-ES
//! (rank-μ and rank-one updates, cumulative step-size adaptation), so the sampler learns the
//! problem's scaling instead of needing it tuned. Non-finite rollouts get `J = ∞` and weight
//! 0. The returned plan is the best candidate that satisfies the exact constraint with zero
//! violation; if none was ever found, the result says infeasible and carries the least
//! violation.
//!
//! Every random draw comes from a generator seeded by `(seed, iteration, candidate)` and
//! reductions run in candidate order, so the plan is bit-identical for any thread count.
//!
//! Candidates are scored by a [`Scorer`] on one of the exact [`Path`]s (AD, the system's
//! hand-written tangent, or superposition); whatever the path, the returned plan's score is
//! re-computed on the generic AD path. [`Planner::with_warmup`] runs the first iterations on
//! a cheaper problem (a coarser time grid, [`Problem::coarsened`]) and hands the learnt
//! search distribution over to the real one.
//!
//! The algorithm ([`Planner::step`]), the loop that drives it ([`Planner::optimise`], or a
//! user's own loop over `step` with [`Planner::stop_reason`] and [`Planner::result`]) and the
//! observers that watch it ([`Observer`]) are separate; all the loop's state (stall counter,
//! restarts, warm-up) lives in the planner, so both loops behave the same.

use crate::closed_loop::ClosedLoop;
use crate::error::{Error, Result};
use crate::problem::Problem;
use crate::reference::SplineReference;
use crate::scoring::{Path, Score, Scorer, Scratch, evaluate};
use crate::seed::mix;
use crate::tube::TubeShape;
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The most free coordinates `n` (the decision vector's size) a [`Planner`] takes, so that a
/// run with the default settings stays at seconds: each iteration scores its candidates
/// (for the affine path in `O(n)`) and updates a dense `n × n` covariance (an eigen
/// decomposition and matrix products, `O(n³)`), which takes over from a few hundred
/// coordinates and reaches minutes per iteration in the thousands.
///
/// Measured with the `mass` example (release build, 2-core AMD EPYC VM shared with other
/// builds, load about 6; the mass has `3 (control points − 6)` free coordinates): 600
/// iterations took 4.3 s for 20 control points per axis (`n = 42`), 7.8–9.8 s for 30
/// (`n = 72`, this limit), 10.9 s for 36 and 17.4 s for 50; one iteration took 14 ms at
/// `n = 72`, 78 ms at 282, 0.41 s at 582 and 4.3 s at 1,182, so 2,000 control points
/// (`n = 5,982`) would take about 9 minutes per iteration.
pub const MAX_FREE_COORDINATES: usize = 72;

/// [`Error::TooManyFreeCoordinates`] beyond [`MAX_FREE_COORDINATES`].
fn check_free_coordinates(n: usize) -> Result<()> {
    if n > MAX_FREE_COORDINATES {
        return Err(Error::TooManyFreeCoordinates {
            n,
            max: MAX_FREE_COORDINATES,
        });
    }
    Ok(())
}

/// Planner settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerConfig {
    /// Candidates per iteration `K`.
    pub samples: usize,
    /// Iteration budget.
    pub max_iterations: usize,
    /// Wall-time budget (`None`: unlimited), from the first iteration's start. It is a
    /// deadline: no iteration starts after it, and the iteration in progress when it runs out
    /// stops starting candidates ([`Scorer::score_batch_until`]) and moves nothing but the
    /// best-so-far, so the run ends at most one block of candidates after it (then the plan's
    /// re-check on the generic path, [`PlannerConfig::recheck_all`]). Which candidates the
    /// last iteration scored depends on timing: with a time budget the plan is not
    /// reproducible.
    pub time_budget: Option<Duration>,
    /// Initial exploration scale `σ₀`, in the units of the free coordinates.
    pub sigma0: f64,
    /// Exact-penalty weight `μ` on the relative tube violation (≥ 0).
    pub penalty: f64,
    /// Tube shape used in the constraint (hyperbox by default; for a Gaussian uncertainty a
    /// chance tube, [`TubeShape::chance`] or [`TubeShape::chance_joint`]).
    pub shape: TubeShape,
    /// Target effective sample size as a fraction of `K` (sets the temperature).
    pub ess_fraction: f64,
    /// Stop when `σ · sqrt(λ_max(C))` falls below this (convergence in θ).
    pub x_tol: f64,
    /// Stop after this many iterations without a relative improvement of the best cost
    /// above `1e-12` (0: never), counted once the best has improved on the first
    /// iteration's.
    pub stall_iterations: usize,
    /// Seed of all random draws.
    pub seed: u64,
    /// How candidates are scored (all paths are exact; [`Path::Auto`] picks the fastest).
    pub path: Path,
    /// Active covariance adaptation: the worse half of the candidates gets negative weights
    /// in the covariance update (never in the mean), so directions that fail are shrunk
    /// instead of only unused (Hansen 2016, "The CMA Evolution Strategy: A Tutorial", §A).
    pub active_covariance: bool,
    /// Restarts (0: never): when the best of the current run has improved by less than
    /// `restart_tolerance` (relative) over the last `restart_window` iterations, the search
    /// starts again from the initial guess with the initial exploration and fresh draws,
    /// keeping the best plan found so far. A restart strategy against the several basins of
    /// the arm problems (Auger & Hansen 2005 restart their CMA-ES the same way).
    pub restart_window: usize,
    /// Relative improvement over `restart_window` iterations below which the run restarts.
    pub restart_tolerance: f64,
    /// How the fast path's best candidates are re-checked on the generic path at the end:
    /// all of them (the best feasible one by generic objective wins; the default), or in the
    /// fast path's order until the first feasible one (what an online planner with a
    /// deadline wants: usually one generic rollout instead of up to 16).
    pub recheck_all: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            samples: 64,
            max_iterations: 400,
            time_budget: None,
            sigma0: 0.3,
            penalty: 1e3,
            shape: TubeShape::Hyperbox,
            ess_fraction: 0.25,
            x_tol: 1e-10,
            stall_iterations: 60,
            seed: 0,
            path: Path::Auto,
            active_covariance: true,
            restart_window: 0,
            restart_tolerance: 1e-3,
            recheck_all: true,
        }
    }
}

impl PlannerConfig {
    /// Checks the configuration.
    pub fn validate(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(Error::Zero {
                what: "candidates per iteration K",
            });
        }
        if self.max_iterations == 0 && self.time_budget.is_none_or(|t| t.is_zero()) {
            return Err(Error::Zero {
                what: "iteration and time budget",
            });
        }
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0) {
            return Err(Error::OutOfRange {
                what: "exploration scale sigma0 (must be positive and finite)",
                value: self.sigma0,
            });
        }
        if !(self.penalty.is_finite() && self.penalty >= 0.0) {
            return Err(Error::OutOfRange {
                what: "penalty weight (must be >= 0 and finite)",
                value: self.penalty,
            });
        }
        if !(self.ess_fraction > 0.0 && self.ess_fraction <= 1.0) {
            return Err(Error::OutOfRange {
                what: "ESS fraction (must be in (0, 1])",
                value: self.ess_fraction,
            });
        }
        if !(self.restart_tolerance.is_finite() && self.restart_tolerance >= 0.0) {
            return Err(Error::OutOfRange {
                what: "restart_tolerance (must be >= 0 and finite)",
                value: self.restart_tolerance,
            });
        }
        if self.x_tol.is_nan() || self.x_tol < 0.0 {
            return Err(Error::OutOfRange {
                what: "x_tol (must be >= 0)",
                value: self.x_tol,
            });
        }
        self.shape.validate()
    }
}

/// What the planner reports after each iteration (handed to the [`Observer`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationStats {
    /// Iteration index (0-based).
    pub iteration: usize,
    /// Rollouts so far.
    pub rollouts: usize,
    /// Best objective among feasible candidates so far (`∞` if none).
    pub best_objective: f64,
    /// Best penalised cost so far.
    pub best_cost: f64,
    /// Mean penalised cost of this iteration's finite candidates.
    pub mean_cost: f64,
    /// Largest violation among this iteration's candidates.
    pub max_violation: f64,
    /// Fraction of this iteration's candidates that are feasible.
    pub feasible_fraction: f64,
    /// Effective sample size `1/Σw²`.
    pub ess: f64,
    /// Temperature `λ` of the rank softmax.
    pub temperature: f64,
    /// Exploration scale `σ · sqrt(λ_max(C))`.
    pub sigma: f64,
    /// Wall time since the start (s).
    pub elapsed_s: f64,
}

/// One iteration as the observer sees it: statistics, the candidates (`K × n_free`), their
/// scores and weights.
pub struct IterationView<'a> {
    /// Statistics.
    pub stats: IterationStats,
    /// Candidates, row-major.
    pub candidates: &'a [f64],
    /// Scores in candidate order.
    pub scores: &'a [Score],
    /// Update weights in candidate order.
    pub weights: &'a [f64],
}

/// Receives every iteration (logging, progress bars, recording) and the end of the run;
/// never called from the rollout hot loop. An observer can fail: the run then stops with its
/// error.
///
/// Two observers combine as a pair, `planner.optimise(&mut (&mut a, &mut b))`, more as a
/// slice of trait objects; a closure `FnMut(&IterationView)` is an observer that never
/// fails.
pub trait Observer {
    /// Called after each iteration.
    fn observe(&mut self, view: &IterationView<'_>) -> Result<()>;
    /// Called once when the run ends, with its result (default: nothing).
    fn finish(&mut self, _result: &PlanResult) -> Result<()> {
        Ok(())
    }
}

/// An observer that does nothing.
pub struct NoObserver;
impl Observer for NoObserver {
    fn observe(&mut self, _view: &IterationView<'_>) -> Result<()> {
        Ok(())
    }
}
impl<F: FnMut(&IterationView<'_>)> Observer for F {
    fn observe(&mut self, view: &IterationView<'_>) -> Result<()> {
        self(view);
        Ok(())
    }
}
impl<A: Observer + ?Sized, B: Observer + ?Sized> Observer for (&mut A, &mut B) {
    fn observe(&mut self, view: &IterationView<'_>) -> Result<()> {
        self.0.observe(view)?;
        self.1.observe(view)
    }
    fn finish(&mut self, result: &PlanResult) -> Result<()> {
        // both are told, even when the first fails
        let a = self.0.finish(result);
        let b = self.1.finish(result);
        a.and(b)
    }
}
impl Observer for [&mut dyn Observer] {
    fn observe(&mut self, view: &IterationView<'_>) -> Result<()> {
        self.iter_mut().try_for_each(|o| o.observe(view))
    }
    fn finish(&mut self, result: &PlanResult) -> Result<()> {
        let mut first = Ok(());
        for o in self.iter_mut() {
            let r = o.finish(result);
            if first.is_ok() {
                first = r;
            }
        }
        first
    }
}

/// Why the planner stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// Iteration budget spent.
    Iterations,
    /// Time budget spent.
    Time,
    /// Exploration collapsed below `x_tol`.
    Converged,
    /// No improvement for `stall_iterations`.
    Stalled,
    /// The interrupt flag was raised (e.g. Ctrl-C, see [`Planner::set_interrupt`]).
    Interrupted,
    /// Not planned: a stored reference scored as it is
    /// ([`AnyProblem::plan_of`](crate::dynamic::AnyProblem::plan_of)).
    Given,
}

/// The planner's answer.
#[derive(Debug, Clone)]
pub struct PlanResult {
    /// Free coordinates of the plan.
    pub free: Vec<f64>,
    /// The plan as a reference curve.
    pub reference: SplineReference,
    /// Its score.
    pub score: Score,
    /// True when the plan satisfies the exact constraint (zero violation).
    pub feasible: bool,
    /// Iterations run.
    pub iterations: usize,
    /// Rollouts spent.
    pub rollouts: usize,
    /// Wall time.
    pub wall: Duration,
    /// Why it stopped.
    pub stop: StopReason,
    /// Restarts made ([`PlannerConfig::restart_window`]).
    pub restarts: usize,
    /// The scoring path that scored the candidates.
    pub path: Path,
    /// Why that path is not the one asked for ([`Scorer::fallback`]), if it is not.
    pub fallback: Option<String>,
    /// Per-iteration statistics.
    pub history: Vec<IterationStats>,
}

/// The loop's state between iterations: the stall counter and the current run's history.
#[derive(Debug, Clone)]
struct LoopState {
    last_best: f64,
    stall: usize,
    moved: bool,
    run_history: Vec<f64>,
}

impl Default for LoopState {
    fn default() -> Self {
        Self {
            last_best: f64::INFINITY,
            stall: 0,
            moved: false,
            run_history: Vec::new(),
        }
    }
}

/// The sampling planner (MuJoCo-MPC-style interface: reset, optimise, best trajectory).
pub struct Planner<'p, Sys, const NP: usize> {
    problem: &'p Problem<Sys, NP>,
    scorer: Scorer<'p, Sys, NP>,
    /// A cheaper problem for the first iterations, and how many.
    warmup: Option<(Scorer<'p, Sys, NP>, usize)>,
    /// The best feasible candidates of the fast path, re-checked on the generic path at the end.
    archive: Vec<(Vec<f64>, Score)>,
    cfg: PlannerConfig,
    n: usize,
    mean: DVector<f64>,
    sigma: f64,
    cov: DMatrix<f64>,
    b: DMatrix<f64>,
    d: DVector<f64>,
    p_sigma: DVector<f64>,
    p_c: DVector<f64>,
    rank_weights: Vec<f64>,
    temperature: f64,
    best: Option<(Vec<f64>, Score)>,
    /// The best candidate of the current run (since the last restart): injected into each
    /// iteration, and what the stall and restart tests watch.
    run_best: Option<(Vec<f64>, Score)>,
    initial: Vec<f64>,
    restarts: usize,
    least_violation: Option<(Vec<f64>, Score)>,
    iteration: usize,
    rollouts: usize,
    interrupt: Option<Arc<AtomicBool>>,
    /// An absolute deadline ([`Planner::set_deadline`]).
    deadline: Option<Instant>,
    /// When the first iteration started.
    start: Option<Instant>,
    history: Vec<IterationStats>,
    lp: LoopState,
    /// Set by an iteration that found the search stalled or converged.
    stopped: Option<StopReason>,
}

fn better(a: &Score, b: &Score) -> bool {
    match (a.feasible(), b.feasible()) {
        (true, false) => true,
        (false, true) => false,
        (true, true) => a.objective < b.objective,
        (false, false) => a.cost < b.cost,
    }
}

impl<'p, Sys: ClosedLoop<NP>, const NP: usize> Planner<'p, Sys, NP> {
    /// A planner for `problem` started at its min-norm initial guess.
    ///
    /// Errors: configuration and problem validation, a constraint shape that does not fit the
    /// problem's uncertainty ([`Uncertainty::check_shape`](crate::Uncertainty::check_shape):
    /// plan a Gaussian with a chance tube), [`Error::TooManyFreeCoordinates`] for a reference
    /// family with more than [`MAX_FREE_COORDINATES`] free coordinates (checked before the
    /// scorer is built), and the [`Scorer`]'s errors.
    pub fn new(problem: &'p Problem<Sys, NP>, cfg: PlannerConfig) -> Result<Self> {
        cfg.validate()?;
        check_free_coordinates(problem.family().n_free())?;
        let scorer = Scorer::new(problem, cfg.path)?;
        Self::with_scorer(scorer, cfg)
    }

    /// A planner on a prepared [`Scorer`] (its problem and path; `cfg.path` is not read),
    /// started at the problem's min-norm initial guess: for instance one from
    /// [`Scorer::reusing`], which rebases a previous problem's affine model.
    ///
    /// Errors: as [`Planner::new`].
    pub fn with_scorer(scorer: Scorer<'p, Sys, NP>, cfg: PlannerConfig) -> Result<Self> {
        cfg.validate()?;
        let problem = scorer.problem();
        problem.validate()?;
        problem.uncertainty().check_shape(cfg.shape)?;
        let n = problem.family().n_free();
        if n == 0 {
            return Err(Error::Zero {
                what: "free coordinates of the reference",
            });
        }
        check_free_coordinates(n)?;
        let k = cfg.samples;
        let (rank_weights, temperature) = rank_softmax(k.div_ceil(2), cfg.ess_fraction * 2.0);
        let mut me = Self {
            problem,
            scorer,
            warmup: None,
            archive: Vec::new(),
            n,
            mean: DVector::zeros(n),
            sigma: cfg.sigma0,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            rank_weights,
            temperature,
            best: None,
            run_best: None,
            initial: Vec::new(),
            restarts: 0,
            least_violation: None,
            iteration: 0,
            rollouts: 0,
            interrupt: None,
            deadline: None,
            start: None,
            history: Vec::new(),
            lp: LoopState::default(),
            stopped: None,
            cfg,
        };
        me.reset(&problem.family().min_norm_guess()?)?;
        Ok(me)
    }

    /// A planner that spends its first `iterations` on `warmup` — typically
    /// [`problem.coarsened(f)`](Problem::coarsened), the same problem on a coarser time grid,
    /// `f` times cheaper per rollout — and then continues on `problem` with the search
    /// distribution it has learnt (mean, covariance, step size). Candidates found on the warm-up
    /// problem are never returned: the best-so-far, the archive and the stall counter restart
    /// when the switch happens, so the plan is always scored on `problem`'s own grid.
    ///
    /// Errors: as [`Planner::new`], and [`Error::DimensionMismatch`] when the two problems'
    /// references have different numbers of free coordinates.
    pub fn with_warmup(
        problem: &'p Problem<Sys, NP>,
        warmup: &'p Problem<Sys, NP>,
        iterations: usize,
        cfg: PlannerConfig,
    ) -> Result<Self> {
        let mut me = Self::new(problem, cfg)?;
        crate::error::check_len(
            "free coordinates of the warm-up problem",
            me.n,
            warmup.family().n_free(),
        )?;
        if iterations > 0 {
            me.warmup = Some((Scorer::new(warmup, me.cfg.path)?, iterations));
        }
        Ok(me)
    }

    /// The scoring path in use on the problem (never [`Path::Auto`]).
    pub fn path(&self) -> Path {
        self.scorer.path()
    }

    /// The scorer of the problem (its path, its affine model).
    pub fn scorer(&self) -> &Scorer<'p, Sys, NP> {
        &self.scorer
    }

    /// Why the scoring path is not the one asked for ([`Scorer::fallback`]), if it is not.
    pub fn fallback(&self) -> Option<&str> {
        self.scorer.fallback()
    }

    /// True while the iterations run on the warm-up problem.
    pub fn warming_up(&self) -> bool {
        self.warmup
            .as_ref()
            .is_some_and(|(_, n)| self.iteration < *n)
    }

    /// Restart from the free coordinates `initial` with the initial exploration: a new run
    /// (iteration count, budgets, history and best plan start afresh).
    pub fn reset(&mut self, initial: &[f64]) -> Result<()> {
        crate::error::check_len("initial free coordinates", self.n, initial.len())?;
        crate::error::check_finite("initial free coordinates", initial)?;
        self.initial = initial.to_vec();
        self.scorer.set_pivot(initial)?;
        self.restart_search();
        self.best = None;
        self.least_violation = None;
        self.archive.clear();
        self.iteration = 0;
        self.rollouts = 0;
        self.restarts = 0;
        self.start = None;
        self.history.clear();
        self.lp = LoopState::default();
        self.stopped = None;
        Ok(())
    }

    /// A fresh search distribution at the initial guess (the best so far is kept).
    fn restart_search(&mut self) {
        let n = self.n;
        self.mean = DVector::from_column_slice(&self.initial);
        self.sigma = self.cfg.sigma0;
        self.cov = DMatrix::identity(n, n);
        self.b = DMatrix::identity(n, n);
        self.d = DVector::from_element(n, 1.0);
        self.p_sigma = DVector::zeros(n);
        self.p_c = DVector::zeros(n);
        self.run_best = None;
    }

    /// Stop [`optimise`](Self::optimise) at the next iteration boundary once `flag` is set
    /// (from a Ctrl-C handler, another thread, a GUI); the result is the best plan so far,
    /// with [`StopReason::Interrupted`].
    pub fn set_interrupt(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = Some(flag);
    }

    /// Stop sampling at `deadline` (`None`: no deadline), an instant on the caller's clock (a
    /// real-time loop's cycle end, less what it does after planning), as
    /// [`PlannerConfig::time_budget`] does from the first iteration's start: no iteration
    /// starts after it, and the one in progress stops starting candidates. The earlier of the
    /// two applies.
    pub fn set_deadline(&mut self, deadline: Option<Instant>) {
        self.deadline = deadline;
    }

    /// The earlier of the time budget's end and the deadline.
    fn deadline(&self) -> Option<Instant> {
        let budget = self.cfg.time_budget.zip(self.start).map(|(t, s)| s + t);
        match (budget, self.deadline) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// The best candidate so far (feasible first, then least penalised cost).
    pub fn best(&self) -> Option<(&[f64], Score)> {
        self.best.as_ref().map(|(f, s)| (f.as_slice(), *s))
    }

    /// Current mean of the sampling distribution.
    pub fn mean(&self) -> &[f64] {
        self.mean.as_slice()
    }

    /// One iteration: sample, evaluate in parallel, update the search distribution, then the
    /// loop's bookkeeping (restart, stall and convergence tests). Returns the statistics and
    /// calls `observer`. After it, [`stop_reason`](Self::stop_reason) says whether the run is
    /// over; [`result`](Self::result) gives the plan at any time.
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<IterationStats> {
        let start = *self.start.get_or_insert_with(Instant::now);
        let n = self.n;
        let k = self.cfg.samples;
        let it = self.iteration;
        // candidates: 0 = unperturbed mean, 1 = best so far (if any), the rest perturbed; with
        // fewer than 3 candidates all are perturbed
        let inject = match (k >= 3, &self.run_best) {
            (false, _) => 0,
            (true, None) => 1,
            (true, Some(_)) => 2,
        };
        let mut cand = vec![0.0; k * n];
        let bd = &self.b * DMatrix::from_diagonal(&self.d);
        for c in 0..k {
            let row = &mut cand[c * n..(c + 1) * n];
            match (c < inject, c, &self.run_best) {
                (true, 0, _) => row.copy_from_slice(self.mean.as_slice()),
                (true, _, Some(best)) => row.copy_from_slice(&best.0),
                _ => {
                    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(
                        mix(self.cfg.seed, it as u64),
                        c as u64,
                    ));
                    let z = DVector::from_fn(n, |_, _| StandardNormal.sample(&mut rng));
                    let y = &bd * z;
                    for j in 0..n {
                        row[j] = self.mean[j] + self.sigma * y[j];
                    }
                }
            }
        }
        let mut scores = vec![Score::DIVERGED; k];
        let warming = self.warming_up();
        let scorer = match &self.warmup {
            Some((w, _)) if warming => w,
            _ => &self.scorer,
        };
        // the time budget also cuts the iteration in progress: candidates that would start
        // after it are not scored
        let deadline = self.deadline();
        let scored = scorer.score_batch_until(
            self.cfg.shape,
            self.cfg.penalty,
            &cand,
            &mut scores,
            deadline,
        )?;
        let cut = scored < k;
        self.rollouts += scored;

        // bookkeeping: best feasible and least violation
        for (c, s) in scores.iter().enumerate() {
            let row = &cand[c * n..(c + 1) * n];
            if s.feasible() && !warming && self.scorer.path() != Path::Generic {
                archive_insert(&mut self.archive, row, *s);
            }
            if s.cost.is_finite() || s.feasible() {
                if self.best.as_ref().is_none_or(|b| better(s, &b.1)) {
                    self.best = Some((row.to_vec(), *s));
                }
                if self.run_best.as_ref().is_none_or(|b| better(s, &b.1)) {
                    self.run_best = Some((row.to_vec(), *s));
                }
                if self
                    .least_violation
                    .as_ref()
                    .is_none_or(|b| s.violation < b.1.violation)
                {
                    self.least_violation = Some((row.to_vec(), *s));
                }
            }
        }

        // Rank-softmax weights over the finite perturbed candidates. The mean and the
        // best-so-far compete for the result but get no update weight: re-injecting the elite
        // into the update collapses the search onto local optima.
        let mut order: Vec<usize> = (inject..k)
            .filter(|&c| scores[c].cost.is_finite())
            .collect();
        order.sort_by(|&a, &b| scores[a].cost.total_cmp(&scores[b].cost).then(a.cmp(&b)));
        let mut weights = vec![0.0; k];
        let m = order.len();
        if m > 0 {
            // only the better half is averaged (truncation selection, as in CMA-ES)
            let mu = m.div_ceil(2);
            let wsum: f64 = self.rank_weights[..mu].iter().sum();
            for (r, &c) in order.iter().take(mu).enumerate() {
                weights[c] = self.rank_weights[r] / wsum;
            }
        }
        let ess = if m > 0 {
            1.0 / weights.iter().map(|w| w * w).sum::<f64>()
        } else {
            0.0
        };

        // active covariance update (Hansen 2016, eq. 53): the worse half gets negative
        // weights w'_r = ln((m + 1)/2) − ln(r + 1), normalised to sum −1, in the covariance
        // only (never in the mean)
        let mut negative = Vec::new();
        if self.cfg.active_covariance && m > 2 {
            let mu = m.div_ceil(2);
            let half = ((m + 1) as f64 / 2.0).ln();
            let raw: Vec<(usize, f64)> = order
                .iter()
                .enumerate()
                .skip(mu)
                .map(|(r, &c)| (c, half - ((r + 1) as f64).ln()))
                .filter(|&(_, w)| w < 0.0)
                .collect();
            let total: f64 = raw.iter().map(|(_, w)| -w).sum();
            if total > 0.0 {
                negative = raw.into_iter().map(|(c, w)| (c, w / total)).collect();
            }
        }
        if cut {
            // an iteration cut short by the time budget is the run's last: its candidates
            // compete for the plan but do not move the search
        } else if m > 0 {
            self.update(&cand, &weights, ess, &negative);
        } else {
            // every candidate diverged: shrink the exploration around the mean
            self.sigma *= 0.5;
        }
        self.iteration += 1;
        if warming && !self.warming_up() {
            // switch to the real problem: what was found on the warm-up grid is not a plan
            self.best = None;
            self.run_best = None;
            self.least_violation = None;
            self.archive.clear();
        }

        let finite: Vec<&Score> = scores.iter().filter(|s| s.cost.is_finite()).collect();
        let stats = IterationStats {
            iteration: it,
            rollouts: self.rollouts,
            best_objective: self
                .best
                .as_ref()
                .filter(|b| b.1.feasible())
                .map_or(f64::INFINITY, |b| b.1.objective),
            best_cost: self.best.as_ref().map_or(f64::INFINITY, |b| b.1.cost),
            mean_cost: if finite.is_empty() {
                f64::INFINITY
            } else {
                finite.iter().map(|s| s.cost).sum::<f64>() / finite.len() as f64
            },
            max_violation: scores.iter().map(|s| s.violation).fold(0.0, f64::max),
            feasible_fraction: scores.iter().filter(|s| s.feasible()).count() as f64
                / scored.max(1) as f64,
            ess,
            temperature: self.temperature,
            sigma: self.sigma * self.d.max(),
            elapsed_s: start.elapsed().as_secs_f64(),
        };
        self.history.push(stats);
        self.bookkeeping(warming, &stats);
        observer.observe(&IterationView {
            stats,
            candidates: &cand,
            scores: &scores,
            weights: &weights,
        })?;
        Ok(stats)
    }

    /// The loop's tests after an iteration: the switch from the warm-up problem, restarts,
    /// the stall counter and convergence.
    fn bookkeeping(&mut self, warming: bool, stats: &IterationStats) {
        if warming && !self.warming_up() {
            // on the real problem now: its costs are not comparable with the warm-up's
            self.lp = LoopState::default();
            return;
        }
        let l = &mut self.lp;
        // the current run's best (the same as the overall best until a restart)
        let (b, run_objective) =
            self.run_best
                .as_ref()
                .map_or((f64::INFINITY, f64::INFINITY), |(_, s)| {
                    (
                        s.cost,
                        if s.feasible() {
                            s.objective
                        } else {
                            f64::INFINITY
                        },
                    )
                });
        l.run_history.push(run_objective);
        let w = self.cfg.restart_window;
        if w > 0 && l.run_history.len() > w && run_objective.is_finite() {
            let before = l.run_history[l.run_history.len() - 1 - w];
            if before - run_objective <= self.cfg.restart_tolerance * run_objective {
                *l = LoopState::default();
                self.restarts += 1;
                self.restart_search();
                return;
            }
        }
        if b < l.last_best
            && (l.last_best.is_infinite() || l.last_best - b > 1e-12 * l.last_best.abs())
        {
            l.moved |= l.last_best.is_finite();
            l.last_best = b;
            l.stall = 0;
        } else if l.moved {
            // a search that has not yet beaten its first iteration is still exploring
            // (measured: a min-bound UR run stopped at the initial guess after 60)
            l.stall += 1;
        }
        if self.cfg.stall_iterations > 0 && l.stall >= self.cfg.stall_iterations {
            self.stopped = Some(StopReason::Stalled);
        } else if stats.sigma < self.cfg.x_tol {
            self.stopped = Some(StopReason::Converged);
        }
    }

    /// Why the run should stop now (`None`: go on): a budget spent, the interrupt flag set,
    /// or the last [`step`](Self::step) found the search stalled or converged.
    pub fn stop_reason(&self) -> Option<StopReason> {
        if self.cfg.max_iterations > 0 && self.iteration >= self.cfg.max_iterations {
            return Some(StopReason::Iterations);
        }
        if self.deadline().is_some_and(|d| Instant::now() >= d) {
            return Some(StopReason::Time);
        }
        if self
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
        {
            return Some(StopReason::Interrupted);
        }
        self.stopped
    }

    /// CMA-style update of mean, covariance and step size from the weighted candidates.
    fn update(&mut self, cand: &[f64], weights: &[f64], mu_eff: f64, negative: &[(usize, f64)]) {
        let n = self.n;
        let nf = n as f64;
        let old = self.mean.clone();
        // C^{-1/2} = B D^{-1} Bᵀ
        let inv_sqrt =
            &self.b * DMatrix::from_diagonal(&self.d.map(|v| 1.0 / v)) * self.b.transpose();
        let clip = nf.sqrt() + 2.0 * nf / (nf + 2.0);
        let mut ys: Vec<(f64, DVector<f64>)> = Vec::new();
        for (c, &w) in weights.iter().enumerate() {
            if w > 0.0 {
                let mut y =
                    (DVector::from_column_slice(&cand[c * n..(c + 1) * n]) - &old) / self.sigma;
                // a safeguard from Hansen (2011, injecting solutions): clip a step's
                // Mahalanobis length; for the perturbed samples (z ~ N(0, I)) it rarely binds

                let mlen = (&inv_sqrt * &y).norm();
                if mlen > clip {
                    y *= clip / mlen;
                }
                ys.push((w, y));
            }
        }
        let yw = ys
            .iter()
            .fold(DVector::zeros(n), |acc, (w, y)| acc + y * *w);
        self.mean = &old + &yw * self.sigma;

        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));

        self.p_sigma = &self.p_sigma * (1.0 - c_sigma)
            + (&inv_sqrt * &yw) * (c_sigma * (2.0 - c_sigma) * mu_eff).sqrt();
        let g = (self.iteration + 1) as f64;
        let ps_norm = self.p_sigma.norm();
        let h_sigma = if ps_norm / (1.0 - (1.0 - c_sigma).powf(2.0 * g)).sqrt()
            < (1.4 + 2.0 / (nf + 1.0)) * chi_n
        {
            1.0
        } else {
            0.0
        };
        self.p_c = &self.p_c * (1.0 - c_c) + &yw * (h_sigma * (c_c * (2.0 - c_c) * mu_eff).sqrt());
        let mut rank_mu = DMatrix::zeros(n, n);
        for (w, y) in &ys {
            rank_mu += y * y.transpose() * *w;
        }
        // negative weights, scaled so the update stays positive definite (Hansen 2016,
        // eq. 50-53), each step normalised to the Mahalanobis length sqrt(n)
        let mut weight_sum = 1.0;
        if !negative.is_empty() {
            let mu_neg = 1.0 / negative.iter().map(|(_, w)| w * w).sum::<f64>();
            let alpha = (1.0 + c_1 / c_mu)
                .min(1.0 + 2.0 * mu_neg / (mu_eff + 2.0))
                .min((1.0 - c_1 - c_mu) / (nf * c_mu));
            for &(c, w) in negative {
                let y = (DVector::from_column_slice(&cand[c * n..(c + 1) * n]) - &old) / self.sigma;
                let m2 = (&inv_sqrt * &y).norm_squared();
                if m2 > 0.0 && m2.is_finite() {
                    rank_mu += &y * y.transpose() * (alpha * w * nf / m2);
                    weight_sum += alpha * w;
                }
            }
        }
        let delta = (1.0 - h_sigma) * c_c * (2.0 - c_c);
        self.cov = &self.cov * (1.0 - c_1 - c_mu * weight_sum)
            + (&self.p_c * self.p_c.transpose() + &self.cov * delta) * c_1
            + rank_mu * c_mu;
        self.sigma *= ((c_sigma / d_sigma) * (ps_norm / chi_n - 1.0))
            .min(1.0)
            .exp();

        // eigen decomposition (symmetrised), with a floor against numerical collapse
        let sym = (&self.cov + self.cov.transpose()) * 0.5;
        let eig = sym.symmetric_eigen();
        let lmax = eig.eigenvalues.max().max(1e-300);
        self.d = eig.eigenvalues.map(|l| l.max(lmax * 1e-14).sqrt());
        self.b = eig.eigenvectors;
        self.cov = &self.b * DMatrix::from_diagonal(&self.d.map(|v| v * v)) * self.b.transpose();
    }

    /// Run [`step`](Self::step) until [`stop_reason`](Self::stop_reason) says stop, then
    /// return [`result`](Self::result); the observer sees every iteration and the result.
    pub fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult> {
        self.start.get_or_insert_with(Instant::now);
        let stop = loop {
            if let Some(stop) = self.stop_reason() {
                break stop;
            }
            self.step(observer)?;
        };
        let result = self.result(stop)?;
        observer.finish(&result)?;
        Ok(result)
    }

    /// The plan so far, as the run would return it if it stopped now for `stop`: the best
    /// candidate feasible on the generic path (the fast paths' best ones are re-checked
    /// there), else the least violation.
    pub fn result(&self, stop: StopReason) -> Result<PlanResult> {
        let (mut free, mut score) = match (&self.best, &self.least_violation) {
            (Some(b), _) if b.1.feasible() => b.clone(),
            (_, Some(l)) => l.clone(),
            (Some(b), None) => b.clone(),
            (None, None) => (self.mean.as_slice().to_vec(), Score::DIVERGED),
        };
        if self.scorer.path() != Path::Generic {
            // The answer is always the generic path's score. Near an active constraint a
            // round-off of 1e-16 can flip feasibility between paths, so the best archived
            // candidates are re-checked and the best one feasible on the generic path wins.
            let mut scratch = Scratch::new(self.problem)?;
            let (shape, mu) = (self.cfg.shape, self.cfg.penalty);
            let mut checked = None::<(Vec<f64>, Score)>;
            if self.cfg.recheck_all {
                // in parallel, then chosen in archive order (the first of equal objectives)
                let scores: Vec<Score> = self
                    .archive
                    .par_iter()
                    .map_init(
                        || scratch.clone(),
                        |sc, (f, _)| evaluate(self.problem, shape, mu, f, sc),
                    )
                    .collect();
                for ((f, _), s) in self.archive.iter().zip(scores) {
                    if s.feasible() && checked.as_ref().is_none_or(|c| s.objective < c.1.objective)
                    {
                        checked = Some((f.clone(), s));
                    }
                }
            } else {
                for (f, _) in &self.archive {
                    let s = evaluate(self.problem, shape, mu, f, &mut scratch);
                    if s.feasible() {
                        checked = Some((f.clone(), s));
                        break;
                    }
                }
            }
            match checked {
                Some(c) => (free, score) = c,
                None => score = evaluate(self.problem, shape, mu, &free, &mut scratch),
            }
        }
        let reference = self.problem.family().curve(&free)?;
        Ok(PlanResult {
            feasible: score.feasible(),
            free,
            reference,
            score,
            iterations: self.iteration,
            rollouts: self.rollouts,
            wall: self.start.map_or(Duration::ZERO, |s| s.elapsed()),
            stop,
            restarts: self.restarts,
            path: self.scorer.path(),
            fallback: self.scorer.fallback().map(str::to_owned),
            history: self.history.clone(),
        })
    }
}

/// Candidates kept for the final generic re-check.
const ARCHIVE: usize = 16;

/// Insert a feasible candidate into the archive of the best [`ARCHIVE`] by objective.
fn archive_insert(archive: &mut Vec<(Vec<f64>, Score)>, free: &[f64], s: Score) {
    if archive.len() == ARCHIVE && archive[ARCHIVE - 1].1.objective <= s.objective {
        return;
    }
    if archive.iter().any(|(f, _)| f == free) {
        return;
    }
    let at = archive.partition_point(|(_, a)| a.objective <= s.objective);
    archive.insert(at, (free.to_vec(), s));
    archive.truncate(ARCHIVE);
}

/// Rank weights `w_r ∝ exp(−r/(λK))`, `r = 0 … K−1`, with `λ` chosen by bisection so that the
/// effective sample size `1/Σw²` equals `ess_fraction · K`. Returns the unnormalised weights
/// and `λ`.
fn rank_softmax(k: usize, ess_fraction: f64) -> (Vec<f64>, f64) {
    let target = (ess_fraction * k as f64).max(1.0);
    let weights = |lambda: f64| -> Vec<f64> {
        (0..k)
            .map(|r| (-(r as f64) / (lambda * k as f64)).exp())
            .collect()
    };
    let ess = |w: &[f64]| {
        let s: f64 = w.iter().sum();
        s * s / w.iter().map(|v| v * v).sum::<f64>()
    };
    if k == 1 || target >= k as f64 {
        return (vec![1.0; k], f64::INFINITY);
    }
    let (mut lo, mut hi) = (1e-6f64, 1e6f64);
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if ess(&weights(mid)) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (weights(hi), hi)
}
