//! A robust planning problem (paper eq. 46, generalised to any [`Task`]) and the evaluation
//! of one reference against it.
//!
//! The paper's problem is `min_a ‖Π(a, t_f) W Π(a, t_f)ᵀ‖_γ` subject to the boundary
//! conditions (by construction of the [`CurveFamily`]) and the robust input constraint
//! `−u_max + α_Θ(a) ≤ u(a) ≤ u_max − α_Θ(a)`, i.e. `|u_i| + α_i ≤ u_max,i` at every sample:
//! here a task of a [`TerminalKernel`](crate::task::TerminalKernel) and [`InputLimits`]. Any other objective or constraint
//! is another [`TaskTerm`].
//!
//! A problem is built in one checked way, [`Problem::builder`]:
//!
//! ```
//! use sensitivity_tubes::{Boundary, CurveFamily, Grid, Integrator, KernelNorm, Problem,
//!     SplineBasis, Uncertainty};
//! use sensitivity_tubes::robots::point_mass::PointMass;
//! use sensitivity_tubes::task::{InputLimits, TerminalKernel};
//! # fn main() -> sensitivity_tubes::Result<()> {
//! let system = PointMass::default();
//! let family = CurveFamily::new(SplineBasis::new(8, 9)?, 5.0,
//!     &Boundary::rest(&[0.0; 3]), &Boundary::rest(&[1.0, 3.0, -1.0]))?;
//! let problem = Problem::builder(system, Uncertainty::relative([10.0, 5.0], 0.25)?,
//!         Grid::new(Integrator::Euler, 0.005, 5.0)?, family)
//!     .tube_skip(3)
//!     .term(TerminalKernel::new(KernelNorm::Frobenius))
//!     .term(InputLimits::symmetric(vec![16.0; 3])?)
//!     .build()?;
//! assert_eq!(problem.task().terms().len(), 2);
//! # Ok(()) }
//! ```

use crate::closed_loop::{ClosedLoop, Grid, Trajectory};
use crate::error::{Error, Result, check_len};
use crate::reference::{BasisTable, CurveFamily, SplineReference};
use crate::task::{InputLimits, Task, TaskTerm};
use crate::tube::{TubeShape, Uncertainty};

/// System, uncertainty, time grid, reference family and task; made by [`Problem::builder`],
/// checked when built.
#[derive(Debug, Clone)]
pub struct Problem<Sys, const NP: usize> {
    system: Sys,
    uncertainty: Uncertainty<NP>,
    grid: Grid,
    family: CurveFamily,
    tube_skip: usize,
    task: Task<NP>,
}

/// Builds a [`Problem`] for any [`ClosedLoop`]; [`build`](Self::build) checks every field.
#[derive(Debug, Clone)]
pub struct ProblemBuilder<Sys, const NP: usize> {
    problem: Problem<Sys, NP>,
}

impl<Sys, const NP: usize> ProblemBuilder<Sys, NP> {
    /// Samples at the start where every tube radius is forced to 0 (paper: 3 for the mass,
    /// where the first inputs do not yet depend on `p`). Default 0; the number of samples sets
    /// every radius to 0: the nominal (non-robust) problem.
    pub fn tube_skip(mut self, samples: usize) -> Self {
        self.problem.tube_skip = samples;
        self
    }
    /// Append a term (an objective, a constraint, or both).
    pub fn term(mut self, term: impl Into<TaskTerm<NP>>) -> Self {
        self.problem.task.push(term);
        self
    }
    /// Replace the first term of the same built-in kind (or append): e.g. new input limits.
    pub fn set(mut self, term: impl Into<TaskTerm<NP>>) -> Self {
        self.problem.task.set(term);
        self
    }
    /// Keep only the terms for which `keep` is true (e.g. drop the objective to set another).
    pub fn retain(mut self, keep: impl FnMut(&TaskTerm<NP>) -> bool) -> Self {
        self.problem.task.retain(keep);
        self
    }
    /// A user's own term.
    pub fn custom(self, term: impl crate::task::Term<NP> + 'static) -> Self {
        self.term(TaskTerm::custom(term))
    }
    /// Replace the system (e.g. other gains).
    pub fn system(mut self, system: Sys) -> Self {
        self.problem.system = system;
        self
    }
    /// Replace the parameter set.
    pub fn uncertainty(mut self, uncertainty: Uncertainty<NP>) -> Self {
        self.problem.uncertainty = uncertainty;
        self
    }
    /// Replace the time grid.
    pub fn grid(mut self, grid: Grid) -> Self {
        self.problem.grid = grid;
        self
    }
    /// Replace the reference family.
    pub fn family(mut self, family: CurveFamily) -> Self {
        self.problem.family = family;
        self
    }
}

impl<Sys: ClosedLoop<NP>, const NP: usize> ProblemBuilder<Sys, NP> {
    /// The problem, checked: the reference has the system's output size, every term fits the
    /// system ([`Task::validate`]), the tube skip does not exceed the number of samples.
    pub fn build(self) -> Result<Problem<Sys, NP>> {
        self.problem.validate()?;
        Ok(self.problem)
    }
}

/// How one reference fares on a [`Problem`]: what [`Problem::evaluate`] returns.
#[derive(Debug, Clone)]
pub struct Evaluation<const NP: usize> {
    /// The nominal rollout with its sensitivity.
    pub trajectory: Trajectory<NP>,
    /// The objective: the sum of the task's costs under the first of the evaluated shapes
    /// (for the paper's task, `‖Π(t_f) W Π(t_f)ᵀ‖_γ`).
    pub cost: f64,
    /// The task's violation under the first shape (0: feasible).
    pub violation: f64,
    /// Input-tube margin to the input limits per shape (negative: violated; `∞` without
    /// input limits): `min_{t,i} (u_max,i − (|u_i| + α_i))` for symmetric limits.
    pub margin: Vec<(TubeShape, f64)>,
    /// Largest input-tube radius per input and shape.
    pub max_radius: Vec<(TubeShape, Vec<f64>)>,
    /// Largest `|u_i|` of the nominal rollout.
    pub max_abs_u: f64,
    /// `max_{t,i} (|u_i| + α_i)` per shape.
    pub peak: Vec<(TubeShape, f64)>,
}

impl<const NP: usize> Evaluation<NP> {
    /// `max_{t,i} (|u_i| + α_i)` under `shape` (`u_max − margin` for uniform limits); NaN if
    /// the shape was not evaluated.
    pub fn max_abs_u_plus_radius(&self, shape: TubeShape) -> f64 {
        self.peak
            .iter()
            .find(|(s, _)| *s == shape)
            .map_or(f64::NAN, |m| m.1)
    }
    /// The margin under `shape`, if it was evaluated.
    pub fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        self.margin.iter().find(|(s, _)| *s == shape).map(|m| m.1)
    }
    /// The per-input maximum radius under `shape`, if it was evaluated.
    pub fn max_radius_of(&self, shape: TubeShape) -> Option<&[f64]> {
        self.max_radius
            .iter()
            .find(|(s, _)| *s == shape)
            .map(|m| m.1.as_slice())
    }
}

impl<Sys, const NP: usize> Problem<Sys, NP> {
    /// Start building a problem: the closed loop, its parameter set, the time grid and the
    /// reference family; then add the task's terms.
    pub fn builder(
        system: Sys,
        uncertainty: Uncertainty<NP>,
        grid: Grid,
        family: CurveFamily,
    ) -> ProblemBuilder<Sys, NP> {
        ProblemBuilder {
            problem: Problem {
                system,
                uncertainty,
                grid,
                family,
                tube_skip: 0,
                task: Task::default(),
            },
        }
    }
    /// A builder holding this problem, to change some of it and build again.
    pub fn to_builder(&self) -> ProblemBuilder<Sys, NP>
    where
        Sys: Clone,
    {
        ProblemBuilder {
            problem: self.clone(),
        }
    }
    /// Plant and controller.
    pub fn system(&self) -> &Sys {
        &self.system
    }
    /// The parameter set (box or zonotope).
    pub fn uncertainty(&self) -> &Uncertainty<NP> {
        &self.uncertainty
    }
    /// Time grid and integrator.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }
    /// References with pinned boundaries; the free control points are the decision vector.
    pub fn family(&self) -> &CurveFamily {
        &self.family
    }
    /// Samples at the start where the tube radius is forced to 0.
    pub fn tube_skip(&self) -> usize {
        self.tube_skip
    }
    /// The objectives and constraints.
    pub fn task(&self) -> &Task<NP> {
        &self.task
    }
    /// The input limits, if the task has them.
    pub fn input_limits(&self) -> Option<&InputLimits> {
        self.task.input_limits()
    }
    /// The symmetric input limits `u_max` (Monte Carlo saturation and limit checks), if the
    /// task has symmetric input limits.
    pub fn symmetric_input_limits(&self) -> Option<&[f64]> {
        self.task
            .input_limits()
            .and_then(|l| l.0.symmetric_limits())
    }
}

impl<Sys: ClosedLoop<NP> + Clone, const NP: usize> Problem<Sys, NP> {
    /// The same problem with its input limits moved inwards by `back_off` per input
    /// ([`Bounds::tightened`](crate::task::Bounds::tightened)): the planner then keeps
    /// `|u_i| + α_i ≤ u_max,i − b_i`, a margin for what the first-order tube does not cover.
    ///
    /// Errors: [`Error::Unsupported`] without input limits, and `tightened`'s.
    pub fn with_input_back_off(&self, back_off: &[f64]) -> Result<Self> {
        self.with_input_back_off_sides(back_off, back_off)
    }
    /// The same problem with its input bounds moved inwards by `lower_by` from below and
    /// `upper_by` from above ([`Bounds::tightened_sides`](crate::task::Bounds::tightened_sides)):
    /// a back-off per side, for one-sided limits such as a rotor's thrust.
    ///
    /// Errors: [`Error::Unsupported`] without input limits, and `tightened_sides`'s.
    pub fn with_input_back_off_sides(&self, lower_by: &[f64], upper_by: &[f64]) -> Result<Self> {
        let limits = self.input_limits().ok_or(Error::Unsupported {
            what: "an input back-off on a problem without input limits",
        })?;
        let tight = InputLimits(limits.0.tightened_sides(lower_by, upper_by)?);
        self.to_builder().set(tight).build()
    }
    /// The same problem on a time grid `factor` times coarser (same horizon and integrator;
    /// `tube_skip` scaled to cover the same time), for the cheap first iterations of a
    /// coarse-to-fine plan ([`Planner::with_warmup`](crate::planner::Planner::with_warmup)).
    ///
    /// Errors: [`Error::Zero`] for `factor = 0`, [`Error::StepDoesNotDivideHorizon`] when the
    /// coarse step does not divide the horizon.
    pub fn coarsened(&self, factor: usize) -> Result<Self> {
        if factor == 0 {
            return Err(Error::Zero {
                what: "grid coarsening factor",
            });
        }
        let g = self.grid;
        Ok(Self {
            grid: Grid::new(g.integrator, g.ts * factor as f64, g.tf)?,
            tube_skip: self.tube_skip.div_ceil(factor),
            ..self.clone()
        })
    }
}

impl<Sys: ClosedLoop<NP>, const NP: usize> Problem<Sys, NP> {
    /// A reference of the family for scoring candidates on this grid (fill its control points
    /// per candidate), with the basis tabulated at every sample and RK4 half step once, shared
    /// by every copy.
    pub fn scoring_reference(&self) -> Result<SplineReference> {
        let g = &self.grid;
        let table = BasisTable::shared(self.family.basis(), g.tf, 0.5 * g.ts)?;
        Ok(self
            .family
            .curve(&vec![0.0; self.family.n_free()])?
            .with_table(table))
    }

    /// Checks sizes, terms and the tube skip.
    pub fn validate(&self) -> Result<()> {
        let d = self.system.dims();
        check_len("reference outputs", d.ny, self.family.ny())?;
        self.task.validate(d)?;
        if self.grid.samples < self.tube_skip {
            return Err(Error::OutOfRange {
                what: "tube_skip (must not exceed the number of samples)",
                value: self.tube_skip as f64,
            });
        }
        Ok(())
    }
    // `evaluate`, the one way to evaluate a reference, runs the scorer's tally: it is in
    // src/scoring/evaluation.rs, beside it.
}

/// Settings of [`random_references`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomReferenceConfig {
    /// Accepted references wanted.
    pub count: usize,
    /// Seed; candidate `j` draws from its own stream `mix(seed, j)` ([`crate::seed::mix`]).
    pub seed: u64,
    /// Standard deviation of the Gaussian perturbation of the free control points (in the
    /// units of the reference: rad for the arms).
    pub sigma: f64,
    /// Give up after `count * max_attempts_per_reference` candidates.
    pub max_attempts_per_reference: usize,
}

impl RandomReferenceConfig {
    /// `count` references with seed `seed`, `σ = 0.25`, up to 50 candidates per accepted
    /// reference.
    pub fn new(count: usize, seed: u64) -> Self {
        Self {
            count,
            seed,
            sigma: 0.25,
            max_attempts_per_reference: 50,
        }
    }
}

/// One accepted random reference with its nominal rollout and sensitivity.
#[derive(Debug, Clone)]
pub struct RandomReference<const NP: usize> {
    /// Index of the candidate it came from (its random stream).
    pub candidate: usize,
    /// The reference.
    pub reference: SplineReference,
    /// Its evaluation (no tube shapes: the rollout with `Θ` in `trajectory.theta`).
    pub evaluation: Evaluation<NP>,
}

/// What [`random_references`] did.
#[derive(Debug, Clone)]
pub struct RandomReferences<const NP: usize> {
    /// The accepted references, in candidate order.
    pub accepted: Vec<RandomReference<NP>>,
    /// Candidates drawn in all.
    pub candidates: usize,
    /// Rejected because the nominal input left the input limits somewhere.
    pub rejected_limits: usize,
    /// Rejected because the nominal rollout diverged.
    pub rejected_diverged: usize,
}

impl<const NP: usize> RandomReferences<NP> {
    /// One line saying how the references were drawn.
    pub fn describe(&self, name: &str, seed: u64, sigma: f64) -> String {
        format!(
            "{name}: {} random references (seed {seed}, sigma {sigma}; {} candidates, {} beyond the input limits, {} diverged)",
            self.accepted.len(),
            self.candidates,
            self.rejected_limits,
            self.rejected_diverged
        )
    }
}

/// "Feasible-looking" random references of `problem`, for studies of the tubes themselves
/// (the tube-ratio study, the containment campaign): the min-norm initial guess of the
/// problem's family with each free control point shifted by an independent `N(0, σ²)` draw,
/// so the boundary conditions hold by construction. A candidate is rejected when its nominal
/// rollout diverges or when its nominal input leaves the task's input limits (the tubes are
/// not part of the test). Candidate `j` draws from the stream `mix(seed, j)`, so the set
/// depends on the seed only.
///
/// Errors: [`Error::Zero`] for `count = 0`, [`Error::OutOfRange`] for `σ` not positive and
/// finite, [`Error::Exhausted`] when fewer than `count` are accepted within the attempt
/// budget, and rollout errors other than divergence.
pub fn random_references<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    cfg: &RandomReferenceConfig,
) -> Result<RandomReferences<NP>> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    if cfg.count == 0 {
        return Err(Error::Zero {
            what: "number of references",
        });
    }
    if !(cfg.sigma.is_finite() && cfg.sigma > 0.0) {
        return Err(Error::OutOfRange {
            what: "reference perturbation sigma (must be positive)",
            value: cfg.sigma,
        });
    }
    let guess = problem.family.min_norm_guess()?;
    let normal = Normal::new(0.0, cfg.sigma).map_err(|_| Error::OutOfRange {
        what: "reference perturbation sigma (must be positive)",
        value: cfg.sigma,
    })?;
    let budget = cfg
        .count
        .saturating_mul(cfg.max_attempts_per_reference.max(1));
    let mut out = RandomReferences {
        accepted: Vec::with_capacity(cfg.count),
        candidates: 0,
        rejected_limits: 0,
        rejected_diverged: 0,
    };
    let nu = problem.system.dims().nu;
    while out.accepted.len() < cfg.count {
        if out.candidates >= budget {
            return Err(Error::Exhausted {
                what: "random references within the input limits",
                found: out.accepted.len(),
                wanted: cfg.count,
                attempts: out.candidates,
            });
        }
        let candidate = out.candidates;
        out.candidates += 1;
        let mut rng =
            rand_chacha::ChaCha8Rng::seed_from_u64(crate::seed::mix(cfg.seed, candidate as u64));
        let free: Vec<f64> = guess.iter().map(|g| g + normal.sample(&mut rng)).collect();
        let reference = problem.family.curve(&free)?;
        let evaluation = match problem.evaluate(&reference, &[]) {
            Ok(ev) => ev,
            Err(Error::Diverged { .. }) => {
                out.rejected_diverged += 1;
                continue;
            }
            Err(e) => return Err(e),
        };
        let over = problem.input_limits().is_some_and(|l| {
            evaluation
                .trajectory
                .u
                .iter()
                .enumerate()
                .any(|(idx, &v)| l.0.margin(idx % nu, v, 0.0) < 0.0)
        });
        if over {
            out.rejected_limits += 1;
            continue;
        }
        out.accepted.push(RandomReference {
            candidate,
            reference,
            evaluation,
        });
    }
    Ok(out)
}
