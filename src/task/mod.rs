//! Tasks: the objectives and constraints a reference is scored on, as small pluggable terms.
//!
//! A [`Task`] is a list of [`TaskTerm`]s. Every term sees each sample of the nominal rollout
//! as it is produced — time, state `x_i`, input `u_i` and the **exact tube radii** `α` of the
//! states and inputs it asks for ([`Term::channels`]) — and then the terminal state with its
//! sensitivity `Π(t_f)`, and adds to its own cost and violation ([`Accumulator`]). The score
//! of a reference (docs/DESIGN.md §5) is
//!
//! `objective = Σ_terms cost`, `J = ln(objective) + μ · Σ_terms violation`,
//!
//! an exact penalty: a violation of zero means the constraint holds at every sample. Every
//! radius is the exact one of the planner's tube shape (the hyperbox `α_i = Σ_j |Θ_ij Δp_j|`,
//! eq. 8, by default), never a smooth surrogate, so a feasible plan satisfies the robust
//! constraint exactly (to first order in the parameters, paper eq. 7).
//!
//! Built-in terms (each a plain struct implementing [`Term`]):
//!
//! | term | cost | violation |
//! |---|---|---|
//! | [`TerminalKernel`] | `w ‖Π(t_f) W Π(t_f)ᵀ‖_γ` (eq. 46) | — |
//! | [`TubePeak`] | `max_{t,i} (|u_i| + α_i)` | — |
//! | [`InputLimits`] | — | `Σ_t Σ_i` relative excess of `u_i ± α_i` over `[u_lo,i, u_hi,i]` |
//! | [`StateLimits`] | — | the same for states |
//! | [`Obstacles`] | — | `Σ_t Σ_o` penetration of the position tube box `p ± α` into obstacle `o` |
//! | [`Goal`] | `w ‖x_S(t_f) − g‖²` | — |
//! | [`ViaPoint`] | `w ‖x_S(t_v) − g‖²` | — |
//! | [`Effort`] | `w Σ_t t_s ‖u‖²` | — |
//! | [`Smoothness`] | `w Σ_t ‖u_i − u_{i−1}‖² / t_s` | — |
//!
//! A user's own term is any type implementing [`Term`], or a closure wrapped by
//! [`per_sample`] / [`at_end`]; it goes into the task as [`TaskTerm::Custom`]. Costs must be
//! non-negative (their logarithm is taken); a NaN or infinite score makes the candidate
//! infeasible with zero update weight, as a diverged rollout.
//!
//! # Adding a built-in term
//!
//! A built-in term is plain data that every scoring path recognises; it is added in one
//! place, this module, or in two when the affine fast path is to score it too:
//!
//! 1. Write the term: a struct implementing [`Term`] (its `sample` and `terminal`, its
//!    `validate`), here or in a file of its own under `src/task/` (as [`Obstacles`] in
//!    `obstacles.rs`), re-exported from this module, with its row in the table above.
//! 2. Add its line `Variant(Type) reads [..]` to the table `builtin_terms!` in this file,
//!    naming in the brackets what its `sample` reads of the [`SampleView`] besides `u` and
//!    its radii (`states` for `x`, `previous_input` for `u_prev`). The table makes the
//!    [`TaskTerm`] and [`TermKind`] variants, `From<Type> for TaskTerm`, the dispatch of every
//!    [`Term`] method and what the scorer's tally copies per sample. The generic, hand and
//!    lanes paths and [`Problem::evaluate`](crate::Problem::evaluate) then score it, and the
//!    affine path falls back for a task that has it, saying why
//!    ([`Scorer::fallback`](crate::scoring::Scorer::fallback)).
//! 3. Only for the affine path: match the term in `Forms::of` in `src/scoring/affine.rs` (the
//!    one list of what that path scores) and score it in the affine kernel there.
//!
//! `tests/fast_paths.rs` then does not compile until the new kind has examples in its
//! exhaustive `examples`, each saying whether the affine path scores it; with them, it checks
//! the term on every path against the generic (AD) path, the affine path exactly where
//! expected, and [`Problem::evaluate`](crate::Problem::evaluate). A state or previous input
//! that `sample` reads without step 2 naming it is NaN, which that test catches.

mod obstacles;

pub use obstacles::{Obstacle, Obstacles, position_tube};

use crate::closed_loop::Dims;
use crate::error::{Error, Result, check_len};
use crate::tube::{KernelNorm, TubeShape, Uncertainty};
use std::sync::Arc;

/// The states and inputs whose tube radii a term reads.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Channels {
    /// Input indices.
    pub inputs: Vec<usize>,
    /// State indices.
    pub states: Vec<usize>,
}

impl Channels {
    /// No radii.
    pub fn none() -> Self {
        Self::default()
    }
    /// The radii of these inputs.
    pub fn inputs(inputs: impl IntoIterator<Item = usize>) -> Self {
        Self {
            inputs: inputs.into_iter().collect(),
            states: Vec::new(),
        }
    }
    /// The radii of these states.
    pub fn states(states: impl IntoIterator<Item = usize>) -> Self {
        Self {
            inputs: Vec::new(),
            states: states.into_iter().collect(),
        }
    }
}

/// What a term sees at sample `i` of the nominal rollout.
#[derive(Debug, Clone, Copy)]
pub struct SampleView<'a> {
    /// Sample index.
    pub i: usize,
    /// Time `t_i`.
    pub t: f64,
    /// Time step `t_s` (for running costs: `Σ_i t_s ℓ(x_i, u_i)` approximates `∫ ℓ dt`).
    pub ts: f64,
    /// Plant state `x_i`.
    pub x: &'a [f64],
    /// Input `u_i`.
    pub u: &'a [f64],
    /// Input of the previous sample (`u_0` at `i = 0`).
    pub u_prev: &'a [f64],
    /// Tube radius `α` of every state in the term's [`Channels::states`]; NaN for the states it
    /// did not ask for, 0 in the first `tube_skip` samples of the problem.
    pub x_radius: &'a [f64],
    /// Tube radius of every input in [`Channels::inputs`]; NaN for the others.
    pub u_radius: &'a [f64],
}

/// What a term sees at the end of the rollout.
#[derive(Debug, Clone, Copy)]
pub struct TerminalView<'a, const NP: usize> {
    /// Final time (`t_f`; for the paper's Euler ordering the state is the one after the last
    /// update, see [`Integrator::Euler`](crate::Integrator::Euler)).
    pub t: f64,
    /// Final plant state.
    pub x: &'a [f64],
    /// Terminal sensitivity `Π(t_f)`, one row of `NP` per state.
    pub pi: &'a [[f64; NP]],
    /// The parameter set.
    pub uncertainty: &'a Uncertainty<NP>,
    /// The planner's tube shape.
    pub shape: TubeShape,
}

/// A term's running totals over one rollout; it may add (a sum) or take a maximum (a peak).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Accumulator {
    /// Cost (`≥ 0`).
    pub cost: f64,
    /// Constraint violation (`≥ 0`; exactly 0 when the constraint holds).
    pub violation: f64,
}

/// One objective or constraint of a task (see the [module docs](self)).
///
/// The defaults read nothing and add nothing, so a term implements only what it needs.
pub trait Term<const NP: usize>: Send + Sync {
    /// A short name for reports.
    fn name(&self) -> &str;
    /// The states and inputs whose radii [`sample`](Self::sample) reads, for a system of
    /// sizes `dims`.
    fn channels(&self, _dims: Dims) -> Channels {
        Channels::none()
    }
    /// Add this sample's cost and violation.
    fn sample(&self, _s: &SampleView<'_>, _acc: &mut Accumulator) {}
    /// Add the terminal cost and violation.
    fn terminal(&self, _s: &TerminalView<'_, NP>, _acc: &mut Accumulator) {}
    /// Check the term against the system's sizes (called once when the problem is built).
    fn validate(&self, _dims: Dims) -> Result<()> {
        Ok(())
    }
}

/// `w ‖Π(t_f) W Π(t_f)ᵀ‖_γ`, the paper's objective (eq. 46), Frobenius or spectral; with
/// [`states`](Self::states) the kernel of those rows of `Π(t_f)` only (a position).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalKernel {
    /// Matrix norm.
    pub norm: KernelNorm,
    /// Weight `w > 0`.
    pub weight: f64,
    /// The three states whose sensitivity rows enter the kernel (a position, as the
    /// quadrotor's), or `None` for every state (the paper's objective).
    pub states: Option<[usize; 3]>,
}

impl TerminalKernel {
    /// Weight 1, every state.
    pub fn new(norm: KernelNorm) -> Self {
        Self {
            norm,
            weight: 1.0,
            states: None,
        }
    }
    /// `‖·‖` of the kernel of the rows `pi` of `Π(t_f)` (all of them, or those of
    /// [`states`](Self::states)), weighted.
    pub fn value<const NP: usize>(&self, unc: &Uncertainty<NP>, pi: &[[f64; NP]]) -> f64 {
        self.weight
            * match self.states {
                None => unc.kernel_norm(self.norm, pi.iter()),
                Some(s) => unc.kernel_norm(self.norm, s.iter().map(|&k| &pi[k])),
            }
    }
}

impl<const NP: usize> Term<NP> for TerminalKernel {
    fn name(&self) -> &str {
        "terminal kernel"
    }
    #[inline]
    fn terminal(&self, s: &TerminalView<'_, NP>, acc: &mut Accumulator) {
        acc.cost += self.value(s.uncertainty, s.pi);
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        if let Some(s) = &self.states {
            check_states(s, dims)?;
        }
        check_weight(self.weight)
    }
}

/// The worst-case input bound `max_{t,i} (|u_i| + α_i)`: minimising it gives the smallest
/// uniform actuator limit the motion meets robustly.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TubePeak;

impl<const NP: usize> Term<NP> for TubePeak {
    fn name(&self) -> &str {
        "tube peak"
    }
    fn channels(&self, dims: Dims) -> Channels {
        Channels::inputs(0..dims.nu)
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        for (u, a) in s.u.iter().zip(s.u_radius) {
            acc.cost = acc.cost.max(u.abs() + a);
        }
    }
}

/// The relative excess `(b − l)₊ / l` of a tube bound `b = |v| + α` over its symmetric limit
/// `l`.
#[inline(always)]
pub(crate) fn excess(b: f64, limit: f64) -> f64 {
    let e = (b - limit) / limit;
    if e > 0.0 { e } else { 0.0 }
}

/// Interval bounds `lo_i ≤ v_i ± α_i ≤ hi_i` on inputs or states, with their violation
/// `Σ_t Σ_i e_i`:
///
/// * symmetric (`lo = −hi`): `e = (|v| + α − hi)₊ / hi`;
/// * otherwise: `e = max(v + α − hi, lo − (v − α))₊ / s`, with `s = (hi − lo)/2`, or the
///   finite bound's magnitude (1 if it is 0) when the other side is unbounded.
///
/// Components with both bounds infinite are free.
#[derive(Debug, Clone, PartialEq)]
pub struct Bounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
    scale: Vec<f64>,
    symmetric: bool,
}

impl Bounds {
    /// `|v_i| + α_i ≤ limit_i` (`f64::INFINITY` for a free component).
    ///
    /// Errors: [`Error::ImpossibleLimit`] for a limit that is NaN or not positive.
    pub fn symmetric(limit: Vec<f64>) -> Result<Self> {
        for (index, &value) in limit.iter().enumerate() {
            if value.is_nan() || value <= 0.0 {
                return Err(Error::ImpossibleLimit { index, value });
            }
        }
        Ok(Self {
            lower: limit.iter().map(|l| -l).collect(),
            scale: limit.clone(),
            upper: limit,
            symmetric: true,
        })
    }
    /// `lower_i ≤ v_i ± α_i ≤ upper_i` (infinite for an open side).
    ///
    /// Errors: [`Error::DimensionMismatch`] for different lengths, [`Error::ImpossibleLimit`]
    /// for a NaN bound or `lower_i ≥ upper_i`.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        check_len("lower and upper bounds", lower.len(), upper.len())?;
        for (index, (&lo, &hi)) in lower.iter().zip(&upper).enumerate() {
            if lo.is_nan() || hi.is_nan() || lo >= hi {
                return Err(Error::ImpossibleLimit { index, value: hi });
            }
        }
        if lower.iter().zip(&upper).all(|(lo, hi)| *lo == -*hi) {
            return Self::symmetric(upper);
        }
        let scale = lower
            .iter()
            .zip(&upper)
            .map(|(&lo, &hi)| match (lo.is_finite(), hi.is_finite()) {
                (true, true) => 0.5 * (hi - lo),
                (true, false) if lo != 0.0 => lo.abs(),
                (false, true) if hi != 0.0 => hi.abs(),
                _ => 1.0,
            })
            .collect();
        Ok(Self {
            lower,
            upper,
            scale,
            symmetric: false,
        })
    }
    /// The bounds moved inwards by `by_i ≥ 0` on each side: `[lower_i + by_i, upper_i − by_i]`
    /// (a back-off for what the tube does not cover: linearisation error, a bounded
    /// disturbance). Symmetric bounds stay symmetric.
    ///
    /// Errors: [`Error::DimensionMismatch`] for a wrong length, [`Error::OutOfRange`] for a
    /// negative or NaN back-off, [`Error::ImpossibleLimit`] when a bound closes.
    pub fn tightened(&self, by: &[f64]) -> Result<Self> {
        check_len("back-off", self.len(), by.len())?;
        if let Some(&b) = by.iter().find(|b| b.is_nan() || **b < 0.0) {
            return Err(Error::OutOfRange {
                what: "back-off (must be non-negative)",
                value: b,
            });
        }
        let upper: Vec<f64> = self.upper.iter().zip(by).map(|(u, b)| u - b).collect();
        if self.symmetric {
            return Self::symmetric(upper);
        }
        let lower = self.lower.iter().zip(by).map(|(l, b)| l + b).collect();
        Self::new(lower, upper)
    }
    /// The bounds moved inwards by `lower_by_i ≥ 0` from below and `upper_by_i ≥ 0` from
    /// above: `[lower_i + lower_by_i, upper_i − upper_by_i]` (a back-off for one side only,
    /// such as a rotor's upper thrust). Symmetric bounds stay symmetric only when both
    /// back-offs are equal.
    ///
    /// Errors: as [`tightened`](Self::tightened).
    pub fn tightened_sides(&self, lower_by: &[f64], upper_by: &[f64]) -> Result<Self> {
        check_len("back-off", self.len(), lower_by.len())?;
        check_len("back-off", self.len(), upper_by.len())?;
        if lower_by == upper_by {
            return self.tightened(upper_by);
        }
        if let Some(&b) = lower_by
            .iter()
            .chain(upper_by)
            .find(|b| b.is_nan() || **b < 0.0)
        {
            return Err(Error::OutOfRange {
                what: "back-off (must be non-negative)",
                value: b,
            });
        }
        let upper = self
            .upper
            .iter()
            .zip(upper_by)
            .map(|(u, b)| u - b)
            .collect();
        let lower = self
            .lower
            .iter()
            .zip(lower_by)
            .map(|(l, b)| l + b)
            .collect();
        Self::new(lower, upper)
    }
    /// Lower bounds.
    pub fn lower(&self) -> &[f64] {
        &self.lower
    }
    /// Upper bounds.
    pub fn upper(&self) -> &[f64] {
        &self.upper
    }
    /// The limits `l` when the bounds are symmetric (`−l ≤ v ± α ≤ l`).
    pub fn symmetric_limits(&self) -> Option<&[f64]> {
        self.symmetric.then_some(self.upper.as_slice())
    }
    /// Number of components.
    pub fn len(&self) -> usize {
        self.upper.len()
    }
    /// No components.
    pub fn is_empty(&self) -> bool {
        self.upper.is_empty()
    }
    /// Indices of the constrained components (a finite bound on either side).
    pub fn constrained(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.len()).filter(|&k| self.lower[k].is_finite() || self.upper[k].is_finite())
    }
    /// The violation `e` of component `k` with value `v` and radius `a`.
    #[inline(always)]
    pub fn excess(&self, k: usize, v: f64, a: f64) -> f64 {
        if self.symmetric {
            excess(v.abs() + a, self.upper[k])
        } else {
            let e = ((v + a) - self.upper[k]).max(self.lower[k] - (v - a)) / self.scale[k];
            if e > 0.0 { e } else { 0.0 }
        }
    }
    /// The margin `min(hi − (v + α), (v − α) − lo)` of component `k` (negative: violated).
    #[inline]
    pub fn margin(&self, k: usize, v: f64, a: f64) -> f64 {
        if self.symmetric {
            self.upper[k] - (v.abs() + a)
        } else {
            (self.upper[k] - (v + a)).min((v - a) - self.lower[k])
        }
    }
}

/// Robust input limits (`|u_i| + α_i ≤ u_max,i`, eq. 46, or asymmetric intervals).
#[derive(Debug, Clone, PartialEq)]
pub struct InputLimits(pub Bounds);

impl InputLimits {
    /// `|u_i| + α_i ≤ limit_i`. Errors as [`Bounds::symmetric`].
    pub fn symmetric(limit: Vec<f64>) -> Result<Self> {
        Bounds::symmetric(limit).map(Self)
    }
    /// `lower_i ≤ u_i ± α_i ≤ upper_i`. Errors as [`Bounds::new`].
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        Bounds::new(lower, upper).map(Self)
    }
}

impl<const NP: usize> Term<NP> for InputLimits {
    fn name(&self) -> &str {
        "input limits"
    }
    fn channels(&self, _dims: Dims) -> Channels {
        Channels::inputs(self.0.constrained())
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        for k in 0..s.u.len() {
            acc.violation += self.0.excess(k, s.u[k], s.u_radius[k]);
        }
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_len("input limits", dims.nu, self.0.len())
    }
}

/// Robust state limits (`|x_i| + α_i ≤ x_max,i`, or intervals; infinite for a free state).
#[derive(Debug, Clone, PartialEq)]
pub struct StateLimits(pub Bounds);

impl StateLimits {
    /// `|x_i| + α_i ≤ limit_i` (`f64::INFINITY` for a free state). Errors as
    /// [`Bounds::symmetric`].
    pub fn symmetric(limit: Vec<f64>) -> Result<Self> {
        Bounds::symmetric(limit).map(Self)
    }
    /// `lower_i ≤ x_i ± α_i ≤ upper_i`. Errors as [`Bounds::new`].
    pub fn new(lower: Vec<f64>, upper: Vec<f64>) -> Result<Self> {
        Bounds::new(lower, upper).map(Self)
    }
}

impl<const NP: usize> Term<NP> for StateLimits {
    fn name(&self) -> &str {
        "state limits"
    }
    fn channels(&self, _dims: Dims) -> Channels {
        Channels::states(self.0.constrained())
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        for k in self.0.constrained() {
            acc.violation += self.0.excess(k, s.x[k], s.x_radius[k]);
        }
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_len("state limits", dims.nx, self.0.len())
    }
}

/// Terminal goal cost `w Σ_k (x_{s_k}(t_f) − g_k)²`.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// State indices.
    pub states: Vec<usize>,
    /// Target values.
    pub target: Vec<f64>,
    /// Weight.
    pub weight: f64,
}

impl<const NP: usize> Term<NP> for Goal {
    fn name(&self) -> &str {
        "goal"
    }
    #[inline]
    fn terminal(&self, s: &TerminalView<'_, NP>, acc: &mut Accumulator) {
        acc.cost += self.weight * squared_error(&self.states, &self.target, s.x);
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_len("goal target", self.states.len(), self.target.len())?;
        crate::error::check_finite("goal target", &self.target)?;
        check_states(&self.states, dims)?;
        check_weight(self.weight)
    }
}

/// Via-point cost `w Σ_k (x_{s_k}(t_v) − g_k)²` at the sample nearest to time `t_v`.
#[derive(Debug, Clone, PartialEq)]
pub struct ViaPoint {
    /// Time `t_v` (s).
    pub time: f64,
    /// State indices.
    pub states: Vec<usize>,
    /// Target values.
    pub target: Vec<f64>,
    /// Weight.
    pub weight: f64,
}

impl<const NP: usize> Term<NP> for ViaPoint {
    fn name(&self) -> &str {
        "via point"
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        if s.i == (self.time / s.ts).round() as usize {
            acc.cost += self.weight * squared_error(&self.states, &self.target, s.x);
        }
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_len("via-point target", self.states.len(), self.target.len())?;
        crate::error::check_finite("via-point target", &self.target)?;
        if !(self.time.is_finite() && self.time >= 0.0) {
            return Err(Error::OutOfRange {
                what: "via-point time (must be >= 0 and finite)",
                value: self.time,
            });
        }
        check_states(&self.states, dims)?;
        check_weight(self.weight)
    }
}

/// Running effort cost `w Σ_i t_s ‖u_i‖²`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Effort {
    /// Weight.
    pub weight: f64,
}

impl<const NP: usize> Term<NP> for Effort {
    fn name(&self) -> &str {
        "effort"
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        acc.cost += self.weight * s.ts * s.u.iter().map(|u| u * u).sum::<f64>();
    }
    fn validate(&self, _dims: Dims) -> Result<()> {
        check_weight(self.weight)
    }
}

/// Running smoothness cost `w Σ_i ‖u_i − u_{i−1}‖² / t_s` (input rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothness {
    /// Weight.
    pub weight: f64,
}

impl<const NP: usize> Term<NP> for Smoothness {
    fn name(&self) -> &str {
        "smoothness"
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        let d: f64 =
            s.u.iter()
                .zip(s.u_prev)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
        acc.cost += self.weight * d / s.ts;
    }
    fn validate(&self, _dims: Dims) -> Result<()> {
        check_weight(self.weight)
    }
}

fn squared_error(states: &[usize], target: &[f64], x: &[f64]) -> f64 {
    states
        .iter()
        .zip(target)
        .map(|(&k, g)| (x[k] - g) * (x[k] - g))
        .sum()
}

fn check_weight(w: f64) -> Result<()> {
    if w.is_finite() && w > 0.0 {
        Ok(())
    } else {
        Err(Error::OutOfRange {
            what: "term weight (must be positive and finite)",
            value: w,
        })
    }
}

fn check_states(states: &[usize], dims: Dims) -> Result<()> {
    match states.iter().find(|&&k| k >= dims.nx) {
        Some(&k) => Err(Error::OutOfRange {
            what: "state index of a task term (must be below n_x)",
            value: k as f64,
        }),
        None => Ok(()),
    }
}

/// A term from a closure over each sample: `f(view) = (cost, violation)`, summed over the
/// samples (see [`per_sample`]).
pub struct PerSample<F> {
    name: String,
    channels: Channels,
    f: F,
}

/// A term from a closure over the end of the rollout (see [`at_end`]).
pub struct AtEnd<G> {
    name: String,
    g: G,
}

/// A user term from a closure `f(&SampleView) -> (cost, violation)`, summed over the samples;
/// `channels` names the radii it reads.
///
/// ```
/// use sensitivity_tubes::task::{per_sample, Channels, TaskTerm};
/// // keep the robust height x₂ − α above the floor z = 0
/// let floor = per_sample("floor", Channels::states([2]), |s| {
///     (0.0, (s.x_radius[2] - s.x[2]).max(0.0))
/// });
/// let term: TaskTerm<2> = TaskTerm::custom(floor);
/// assert_eq!(term.name(), "floor");
/// ```
pub fn per_sample<F>(name: impl Into<String>, channels: Channels, f: F) -> PerSample<F>
where
    F: Fn(&SampleView<'_>) -> (f64, f64) + Send + Sync,
{
    PerSample {
        name: name.into(),
        channels,
        f,
    }
}

/// A user term from a closure `g(&TerminalView) -> (cost, violation)` on the terminal state
/// and sensitivity.
pub fn at_end<G>(name: impl Into<String>, g: G) -> AtEnd<G> {
    AtEnd {
        name: name.into(),
        g,
    }
}

impl<F, const NP: usize> Term<NP> for PerSample<F>
where
    F: Fn(&SampleView<'_>) -> (f64, f64) + Send + Sync,
{
    fn name(&self) -> &str {
        &self.name
    }
    fn channels(&self, _dims: Dims) -> Channels {
        self.channels.clone()
    }
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        let (c, v) = (self.f)(s);
        acc.cost += c;
        acc.violation += v;
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_states(&self.channels.states, dims)?;
        match self.channels.inputs.iter().find(|&&k| k >= dims.nu) {
            Some(&k) => Err(Error::OutOfRange {
                what: "input index of a task term (must be below n_u)",
                value: k as f64,
            }),
            None => Ok(()),
        }
    }
}

impl<G, const NP: usize> Term<NP> for AtEnd<G>
where
    G: Fn(&TerminalView<'_, NP>) -> (f64, f64) + Send + Sync,
{
    fn name(&self) -> &str {
        &self.name
    }
    fn terminal(&self, s: &TerminalView<'_, NP>, acc: &mut Accumulator) {
        let (c, v) = (self.g)(s);
        acc.cost += c;
        acc.violation += v;
    }
}

/// What a built-in term's [`Term::sample`] reads of the [`SampleView`] besides the inputs
/// `u` and the radii of its [`Channels`]: the scorer's tally copies the states and the
/// previous input per sample only when some term of the task reads them. A user's term reads
/// everything.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Reads {
    /// [`SampleView::x`].
    pub(crate) states: bool,
    /// [`SampleView::u_prev`].
    pub(crate) previous_input: bool,
}

/// The table of built-in terms (see [Adding a built-in term](self#adding-a-built-in-term)):
/// each line `Variant(Type) reads [..]` makes the variant of [`TaskTerm`] and of [`TermKind`],
/// the conversion `From<Type>`, the dispatch of every [`Term`] method and [`Reads`] (the
/// fields of [`Reads`] named in the brackets are true).
macro_rules! builtin_terms {
    ($($(#[$doc:meta])* $variant:ident($ty:ident) reads [$($reads:ident),*],)*) => {
        /// One term of a [`Task`]: a built-in (plain data the fast scoring paths recognise) or
        /// a user's own [`Term`].
        #[derive(Clone)]
        pub enum TaskTerm<const NP: usize> {
            $($(#[$doc])* $variant($ty),)*
            /// A user's term (scored on the generic, hand and lanes paths).
            Custom(Arc<dyn Term<NP>>),
        }

        /// The kind of a [`TaskTerm`]: its variant, without the data.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum TermKind {
            $($(#[$doc])* $variant,)*
            /// [`TaskTerm::Custom`].
            Custom,
        }

        impl TermKind {
            /// Every kind: the built-ins in the order of their table, then
            /// [`TermKind::Custom`].
            pub const ALL: &'static [TermKind] = &[$(TermKind::$variant,)* TermKind::Custom];
        }

        $(
            impl<const NP: usize> From<$ty> for TaskTerm<NP> {
                fn from(t: $ty) -> Self {
                    TaskTerm::$variant(t)
                }
            }
        )*

        impl<const NP: usize> std::fmt::Debug for TaskTerm<NP> {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                match self {
                    $(TaskTerm::$variant(t) => t.fmt(f),)*
                    TaskTerm::Custom(t) => write!(f, "Custom({:?})", t.name()),
                }
            }
        }

        impl<const NP: usize> TaskTerm<NP> {
            /// The term's kind.
            pub fn kind(&self) -> TermKind {
                match self {
                    $(TaskTerm::$variant(_) => TermKind::$variant,)*
                    TaskTerm::Custom(_) => TermKind::Custom,
                }
            }
            /// The term's name.
            pub fn name(&self) -> &str {
                match self {
                    $(TaskTerm::$variant(t) => Term::<NP>::name(t),)*
                    TaskTerm::Custom(t) => t.name(),
                }
            }
            /// The radii it reads.
            pub fn channels(&self, dims: Dims) -> Channels {
                match self {
                    $(TaskTerm::$variant(t) => Term::<NP>::channels(t, dims),)*
                    TaskTerm::Custom(t) => t.channels(dims),
                }
            }
            /// Adds this sample's contribution.
            #[inline]
            pub fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
                match self {
                    $(TaskTerm::$variant(t) => Term::<NP>::sample(t, s, acc),)*
                    TaskTerm::Custom(t) => t.sample(s, acc),
                }
            }
            /// Adds the terminal contribution.
            #[inline]
            pub fn terminal(&self, s: &TerminalView<'_, NP>, acc: &mut Accumulator) {
                match self {
                    $(TaskTerm::$variant(t) => Term::<NP>::terminal(t, s, acc),)*
                    TaskTerm::Custom(t) => t.terminal(s, acc),
                }
            }
            /// Checks the term against the system's sizes.
            pub fn validate(&self, dims: Dims) -> Result<()> {
                match self {
                    $(TaskTerm::$variant(t) => Term::<NP>::validate(t, dims),)*
                    TaskTerm::Custom(t) => t.validate(dims),
                }
            }
            /// What its [`sample`](Self::sample) reads besides the inputs and its radii.
            pub(crate) fn reads(&self) -> Reads {
                match self {
                    $(TaskTerm::$variant(_) => Reads { $($reads: true,)* ..Reads::default() },)*
                    TaskTerm::Custom(_) => Reads {
                        states: true,
                        previous_input: true,
                    },
                }
            }
        }
    };
}

builtin_terms! {
    /// [`TerminalKernel`].
    Kernel(TerminalKernel) reads [],
    /// [`TubePeak`].
    TubePeak(TubePeak) reads [],
    /// [`InputLimits`].
    InputLimits(InputLimits) reads [],
    /// [`StateLimits`].
    StateLimits(StateLimits) reads [states],
    /// [`Obstacles`].
    Obstacles(Obstacles) reads [states],
    /// [`Goal`].
    Goal(Goal) reads [],
    /// [`ViaPoint`].
    ViaPoint(ViaPoint) reads [states],
    /// [`Effort`].
    Effort(Effort) reads [],
    /// [`Smoothness`].
    Smoothness(Smoothness) reads [previous_input],
}

impl<const NP: usize> TaskTerm<NP> {
    /// A user's term.
    pub fn custom(term: impl Term<NP> + 'static) -> Self {
        TaskTerm::Custom(Arc::new(term))
    }
    /// True for two terms of the same kind (built-ins by variant; custom terms never).
    fn same_kind(&self, other: &Self) -> bool {
        self.kind() != TermKind::Custom && self.kind() == other.kind()
    }
}

/// The objectives and constraints of a problem: a list of terms, scored in order.
#[derive(Debug, Clone)]
pub struct Task<const NP: usize> {
    terms: Vec<TaskTerm<NP>>,
}

impl<const NP: usize> Default for Task<NP> {
    fn default() -> Self {
        Self { terms: Vec::new() }
    }
}

impl<const NP: usize> Task<NP> {
    /// The terms, in scoring order.
    pub fn terms(&self) -> &[TaskTerm<NP>] {
        &self.terms
    }
    /// Append a term.
    pub fn push(&mut self, term: impl Into<TaskTerm<NP>>) {
        self.terms.push(term.into());
    }
    /// Replace the first term of the same built-in kind, or append (custom terms are always
    /// appended).
    pub fn set(&mut self, term: impl Into<TaskTerm<NP>>) {
        let term = term.into();
        match self.terms.iter_mut().find(|t| t.same_kind(&term)) {
            Some(t) => *t = term,
            None => self.terms.push(term),
        }
    }
    /// Keep only the terms for which `keep` is true.
    pub fn retain(&mut self, keep: impl FnMut(&TaskTerm<NP>) -> bool) {
        self.terms.retain(keep);
    }
    /// The input limits, if the task has them.
    pub fn input_limits(&self) -> Option<&InputLimits> {
        self.terms.iter().find_map(|t| match t {
            TaskTerm::InputLimits(l) => Some(l),
            _ => None,
        })
    }
    /// The state limits, if the task has them.
    pub fn state_limits(&self) -> Option<&StateLimits> {
        self.terms.iter().find_map(|t| match t {
            TaskTerm::StateLimits(l) => Some(l),
            _ => None,
        })
    }
    /// The obstacle terms.
    pub fn obstacles(&self) -> impl Iterator<Item = &Obstacles> {
        self.terms.iter().filter_map(|t| match t {
            TaskTerm::Obstacles(o) => Some(o),
            _ => None,
        })
    }
    /// Checks every term against the system's sizes.
    ///
    /// Errors: [`Error::Zero`] for a task without any cost term is *not* raised: a pure
    /// feasibility task is allowed (its objective is 0).
    pub fn validate(&self, dims: Dims) -> Result<()> {
        self.terms.iter().try_for_each(|t| t.validate(dims))
    }
}
