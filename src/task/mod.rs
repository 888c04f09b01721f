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

use crate::ad::dual::Dual;
use crate::closed_loop::{Dims, Trajectory};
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

/// `w ‖Π(t_f) W Π(t_f)ᵀ‖_γ`, the paper's objective (eq. 46), Frobenius or spectral.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerminalKernel {
    /// Matrix norm.
    pub norm: KernelNorm,
    /// Weight `w > 0`.
    pub weight: f64,
}

impl TerminalKernel {
    /// Weight 1.
    pub fn new(norm: KernelNorm) -> Self {
        Self { norm, weight: 1.0 }
    }
}

impl<const NP: usize> Term<NP> for TerminalKernel {
    fn name(&self) -> &str {
        "terminal kernel"
    }
    #[inline]
    fn terminal(&self, s: &TerminalView<'_, NP>, acc: &mut Accumulator) {
        acc.cost += self.weight * s.uncertainty.kernel_norm(self.norm, s.pi.iter());
    }
    fn validate(&self, _dims: Dims) -> Result<()> {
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

/// An obstacle in the space of a position output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Obstacle {
    /// A ball.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// An axis-aligned box `[min, max]`.
    Aabb {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
}

impl Obstacle {
    /// Signed distance between the box `p ± a` (the hyperbox tube of a position) and the
    /// obstacle: the Euclidean gap when they are apart, minus the depth of the shallowest
    /// way out when they overlap (0 when they touch).
    ///
    /// * Sphere: with `q = clamp(c, p − a, p + a)` the box's point nearest to the centre,
    ///   `d = |c − q| − r` when `c` is outside the box, else `−(r + min_k (a_k − |c_k − p_k|))`.
    /// * Box: the gaps `g_k = max(lo_k − (p_k + a_k), (p_k − a_k) − hi_k)` per axis give
    ///   `d = |g₊|` when some `g_k > 0`, else `max_k g_k ≤ 0`.
    #[inline]
    pub fn signed_distance(&self, p: &[f64; 3], a: &[f64; 3]) -> f64 {
        match *self {
            Obstacle::Sphere { center, radius } => {
                let mut outside = 0.0f64;
                let mut inside = f64::INFINITY;
                for k in 0..3 {
                    let (lo, hi) = (p[k] - a[k], p[k] + a[k]);
                    let c = center[k];
                    let g = if c < lo {
                        lo - c
                    } else if c > hi {
                        c - hi
                    } else {
                        0.0
                    };
                    outside += g * g;
                    inside = inside.min(a[k] - (c - p[k]).abs());
                }
                if outside > 0.0 {
                    outside.sqrt() - radius
                } else {
                    -(radius + inside)
                }
            }
            Obstacle::Aabb { min, max } => {
                let mut outside = 0.0f64;
                let mut deepest = f64::NEG_INFINITY;
                for k in 0..3 {
                    let g = (min[k] - (p[k] + a[k])).max((p[k] - a[k]) - max[k]);
                    if g > 0.0 {
                        outside += g * g;
                    }
                    deepest = deepest.max(g);
                }
                if outside > 0.0 {
                    outside.sqrt()
                } else {
                    deepest
                }
            }
        }
    }
    /// A cheap test that the box `p ± a` is more than `clearance` away from the obstacle
    /// (true only when [`signed_distance`](Self::signed_distance) `> clearance`, with a
    /// relative slack of 1e-9 against round-off; false says nothing). Sphere: the box lies
    /// within `‖a‖₁` of `p`, so `|p − c| ≥ r + clearance + ‖a‖₁` suffices; box: one axis gap
    /// `g_k > clearance` suffices.
    #[inline]
    pub fn clearly_apart(&self, p: &[f64; 3], a: &[f64; 3], clearance: f64) -> bool {
        match *self {
            Obstacle::Sphere { center, radius } => {
                let d2 = (p[0] - center[0]).powi(2)
                    + (p[1] - center[1]).powi(2)
                    + (p[2] - center[2]).powi(2);
                let reach =
                    (radius + clearance + a[0].abs() + a[1].abs() + a[2].abs()) * (1.0 + 1e-9);
                d2 > reach * reach
            }
            Obstacle::Aabb { min, max } => (0..3).any(|k| {
                let g = (min[k] - (p[k] + a[k])).max((p[k] - a[k]) - max[k]);
                g > clearance * (1.0 + 1e-9) + 1e-12 * (max[k] - min[k])
            }),
        }
    }
    /// The length that makes a penetration relative: the radius, or the smallest half extent.
    pub fn size(&self) -> f64 {
        match *self {
            Obstacle::Sphere { radius, .. } => radius,
            Obstacle::Aabb { min, max } => (0..3)
                .map(|k| 0.5 * (max[k] - min[k]))
                .fold(f64::INFINITY, f64::min),
        }
    }
    pub(crate) fn validate(&self) -> Result<()> {
        match *self {
            Obstacle::Sphere { center, radius } => {
                crate::error::check_finite("obstacle centre", &center)?;
                if !(radius.is_finite() && radius > 0.0) {
                    return Err(Error::OutOfRange {
                        what: "obstacle radius (must be positive and finite)",
                        value: radius,
                    });
                }
            }
            Obstacle::Aabb { min, max } => {
                crate::error::check_finite("obstacle box corners", &min)?;
                crate::error::check_finite("obstacle box corners", &max)?;
                if let Some(k) = (0..3).find(|&k| min[k] >= max[k]) {
                    return Err(Error::OutOfRange {
                        what: "obstacle box extent (max must exceed min on every axis)",
                        value: max[k] - min[k],
                    });
                }
            }
        }
        Ok(())
    }
}

/// Obstacle clearance of a position tube: the position `p = (x_{s0}, x_{s1}, x_{s2})` (three
/// states) with its hyperbox tube `p ± α` must keep `clearance` away from every obstacle at
/// every sample. Violation `Σ_t Σ_o (clearance − d_o)₊ / size_o` with `d_o` from
/// [`Obstacle::signed_distance`].
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacles {
    /// The three state indices of the position.
    pub position: [usize; 3],
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Required distance between the tube and each obstacle (m, ≥ 0).
    pub clearance: f64,
}

impl Obstacles {
    /// Obstacles for the position states `position`, no extra clearance.
    pub fn new(position: [usize; 3], obstacles: Vec<Obstacle>) -> Self {
        Self {
            position,
            obstacles,
            clearance: 0.0,
        }
    }
    /// `min_o d_o` at position `p` with tube half-extents `a`.
    #[inline]
    pub fn distance(&self, p: &[f64; 3], a: &[f64; 3]) -> f64 {
        self.obstacles
            .iter()
            .map(|o| o.signed_distance(p, a))
            .fold(f64::INFINITY, f64::min)
    }
    /// The violation at position `p` with tube half-extents `a`.
    #[inline]
    pub fn violation(&self, p: &[f64; 3], a: &[f64; 3]) -> f64 {
        let mut v = 0.0;
        for o in &self.obstacles {
            if o.clearly_apart(p, a, self.clearance) {
                continue;
            }
            let e = (self.clearance - o.signed_distance(p, a)) / o.size();
            if e > 0.0 {
                v += e;
            }
        }
        v
    }
}

impl Obstacles {
    /// `min_{t,o} d_o` along a rollout: the signed distance between the position tube of
    /// shape `shape` (radii 0 on the first `tube_skip` samples) and the nearest obstacle
    /// (negative: overlap), the obstacle margin of a plan.
    pub fn margin<const NP: usize>(
        &self,
        traj: &Trajectory<NP>,
        unc: &Uncertainty<NP>,
        shape: TubeShape,
        tube_skip: usize,
    ) -> f64 {
        let (p, a) = position_tube(traj, unc, self.position, shape, tube_skip);
        p.iter()
            .zip(&a)
            .map(|(p, a)| self.distance(p, a))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The position `(x_{s0}, x_{s1}, x_{s2})` at every sample of a rollout and its tube
/// half-extents (the radii of shape `shape` of those states' sensitivity rows, 0 on the first
/// `tube_skip` samples): the box `p ± α` that [`Obstacles`] keeps clear.
pub fn position_tube<const NP: usize>(
    traj: &Trajectory<NP>,
    unc: &Uncertainty<NP>,
    states: [usize; 3],
    shape: TubeShape,
    tube_skip: usize,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    (0..traj.len())
        .map(|i| {
            let (x, pi) = (traj.x_at(i), traj.pi_at(i));
            (
                states.map(|k| x[k]),
                states.map(|k| {
                    if i < tube_skip {
                        0.0
                    } else {
                        unc.radius(shape, &pi[k])
                    }
                }),
            )
        })
        .unzip()
}

impl<const NP: usize> Term<NP> for Obstacles {
    fn name(&self) -> &str {
        "obstacles"
    }
    fn channels(&self, _dims: Dims) -> Channels {
        Channels::states(self.position)
    }
    #[inline]
    fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        let [a, b, c] = self.position;
        let p = [s.x[a], s.x[b], s.x[c]];
        let r = [s.x_radius[a], s.x_radius[b], s.x_radius[c]];
        acc.violation += self.violation(&p, &r);
    }
    fn validate(&self, dims: Dims) -> Result<()> {
        check_states(&self.position, dims)?;
        for o in &self.obstacles {
            o.validate()?;
        }
        if !(self.clearance.is_finite() && self.clearance >= 0.0) {
            return Err(Error::OutOfRange {
                what: "obstacle clearance (must be >= 0 and finite)",
                value: self.clearance,
            });
        }
        Ok(())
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

/// One term of a [`Task`]: a built-in (plain data the fast scoring paths recognise) or a
/// user's own [`Term`].
#[derive(Clone)]
pub enum TaskTerm<const NP: usize> {
    /// [`TerminalKernel`].
    Kernel(TerminalKernel),
    /// [`TubePeak`].
    TubePeak(TubePeak),
    /// [`InputLimits`].
    InputLimits(InputLimits),
    /// [`StateLimits`].
    StateLimits(StateLimits),
    /// [`Obstacles`].
    Obstacles(Obstacles),
    /// [`Goal`].
    Goal(Goal),
    /// [`ViaPoint`].
    ViaPoint(ViaPoint),
    /// [`Effort`].
    Effort(Effort),
    /// [`Smoothness`].
    Smoothness(Smoothness),
    /// A user's term (scored on the generic, hand and lanes paths).
    Custom(Arc<dyn Term<NP>>),
}

impl<const NP: usize> std::fmt::Debug for TaskTerm<NP> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TaskTerm::Kernel(t) => t.fmt(f),
            TaskTerm::TubePeak(t) => t.fmt(f),
            TaskTerm::InputLimits(t) => t.fmt(f),
            TaskTerm::StateLimits(t) => t.fmt(f),
            TaskTerm::Obstacles(t) => t.fmt(f),
            TaskTerm::Goal(t) => t.fmt(f),
            TaskTerm::ViaPoint(t) => t.fmt(f),
            TaskTerm::Effort(t) => t.fmt(f),
            TaskTerm::Smoothness(t) => t.fmt(f),
            TaskTerm::Custom(t) => write!(f, "Custom({:?})", t.name()),
        }
    }
}

macro_rules! dispatch {
    ($self:expr, $t:ident => $e:expr) => {
        match $self {
            TaskTerm::Kernel($t) => $e,
            TaskTerm::TubePeak($t) => $e,
            TaskTerm::InputLimits($t) => $e,
            TaskTerm::StateLimits($t) => $e,
            TaskTerm::Obstacles($t) => $e,
            TaskTerm::Goal($t) => $e,
            TaskTerm::ViaPoint($t) => $e,
            TaskTerm::Effort($t) => $e,
            TaskTerm::Smoothness($t) => $e,
            TaskTerm::Custom($t) => {
                let $t: &dyn Term<NP> = &**$t;
                $e
            }
        }
    };
}

impl<const NP: usize> TaskTerm<NP> {
    /// A user's term.
    pub fn custom(term: impl Term<NP> + 'static) -> Self {
        TaskTerm::Custom(Arc::new(term))
    }
    /// The term's name.
    pub fn name(&self) -> &str {
        dispatch!(self, t => Term::<NP>::name(t))
    }
    /// The radii it reads.
    pub fn channels(&self, dims: Dims) -> Channels {
        dispatch!(self, t => Term::<NP>::channels(t, dims))
    }
    /// Adds this sample's contribution.
    #[inline]
    pub fn sample(&self, s: &SampleView<'_>, acc: &mut Accumulator) {
        dispatch!(self, t => Term::<NP>::sample(t, s, acc))
    }
    /// Adds the terminal contribution.
    #[inline]
    pub fn terminal(&self, s: &TerminalView<'_, NP>, acc: &mut Accumulator) {
        dispatch!(self, t => Term::<NP>::terminal(t, s, acc))
    }
    /// Checks the term against the system's sizes.
    pub fn validate(&self, dims: Dims) -> Result<()> {
        dispatch!(self, t => Term::<NP>::validate(t, dims))
    }
    /// True for two terms of the same kind (built-ins by variant; custom terms never).
    fn same_kind(&self, other: &Self) -> bool {
        !matches!(self, TaskTerm::Custom(_))
            && std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

macro_rules! into_term {
    ($($t:ident),*) => {$(
        impl<const NP: usize> From<$t> for TaskTerm<NP> {
            fn from(t: $t) -> Self {
                TaskTerm::$t(t)
            }
        }
    )*};
}
into_term!(
    TubePeak,
    InputLimits,
    StateLimits,
    Obstacles,
    Goal,
    ViaPoint,
    Effort,
    Smoothness
);
impl<const NP: usize> From<TerminalKernel> for TaskTerm<NP> {
    fn from(t: TerminalKernel) -> Self {
        TaskTerm::Kernel(t)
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
    /// For a task that reads only the inputs' bound `|u_i| + α_i` on its samples — terminal
    /// kernels and goals (nothing per sample), at most one tube peak and at most one set of
    /// *symmetric* input limits, as the paper's tasks and the receding-horizon cycles
    /// ([`crate::online`]) — `Some(limits)` (`None` inside when there are no limits): the
    /// scoring paths then fold the per-sample work into one pass over the inputs (the same
    /// operations as the terms, so the same numbers bit for bit) and set the accumulators with
    /// [`Tally::set_input_bound`]. `None` for any other task.
    pub fn input_bound_only(&self) -> Option<Option<&[f64]>> {
        let (mut peaks, mut limits) = (0, None);
        for t in &self.terms {
            match t {
                TaskTerm::Kernel(_) | TaskTerm::Goal(_) => {}
                TaskTerm::TubePeak(_) => peaks += 1,
                TaskTerm::InputLimits(l) if limits.is_none() => {
                    limits = Some(l.0.symmetric_limits()?)
                }
                _ => return None,
            }
        }
        (peaks <= 1).then_some(limits)
    }
    /// Checks every term against the system's sizes.
    ///
    /// Errors: [`Error::Zero`] for a task without any cost term is *not* raised: a pure
    /// feasibility task is allowed (its objective is 0).
    pub fn validate(&self, dims: Dims) -> Result<()> {
        self.terms.iter().try_for_each(|t| t.validate(dims))
    }
}

/// A small buffer written on every sample, with a cache line of padding on both sides: the
/// tallies of the rayon workers are made one after another, and unpadded their few-byte
/// buffers shared cache lines across threads (measured: the mass's generic path on 2 threads
/// at 0.64× of the unpadded-free layout before the task layer).
#[derive(Debug, Clone)]
struct Padded<T> {
    v: Vec<T>,
    pad: usize,
    len: usize,
}

impl<T: Clone> Padded<T> {
    fn new(value: T, len: usize) -> Self {
        let pad = 64usize.div_ceil(std::mem::size_of::<T>().max(1));
        Self {
            v: vec![value; len + 2 * pad],
            pad,
            len,
        }
    }
}

impl<T> std::ops::Deref for Padded<T> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        &self.v[self.pad..self.pad + self.len]
    }
}

impl<T> std::ops::DerefMut for Padded<T> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.v[self.pad..self.pad + self.len]
    }
}

/// Scores one rollout sample by sample: the tube radii each term asks for, then every term's
/// [`Accumulator`]. Shared by every scoring path that sees the rollout's dual numbers (the
/// generic, hand and lanes paths) and by [`Problem::evaluate`](crate::Problem::evaluate).
/// Allocates only when made.
#[derive(Debug, Clone)]
pub struct Tally<const NP: usize> {
    /// Some term reads the state values (`false`: they are not copied per sample).
    read_x: bool,
    /// Some term reads the previous input.
    read_prev: bool,
    want_x: Vec<bool>,
    want_u: Vec<bool>,
    x: Padded<f64>,
    u: Padded<f64>,
    u_prev: Padded<f64>,
    xr: Padded<f64>,
    ur: Padded<f64>,
    pi: Padded<[f64; NP]>,
    acc: Padded<Accumulator>,
    ts: f64,
    skip: usize,
    shape: TubeShape,
}

impl<const NP: usize> Tally<NP> {
    /// A tally for `task` on a system of sizes `dims`, time step `ts`, radii of shape `shape`
    /// forced to 0 on the first `tube_skip` samples.
    pub fn new(task: &Task<NP>, dims: Dims, ts: f64, tube_skip: usize, shape: TubeShape) -> Self {
        let (mut want_x, mut want_u) = (vec![false; dims.nx], vec![false; dims.nu]);
        for t in task.terms() {
            let c = t.channels(dims);
            for k in c.states {
                want_x[k] = true;
            }
            for k in c.inputs {
                want_u[k] = true;
            }
        }
        let any = |f: fn(&TaskTerm<NP>) -> bool| task.terms().iter().any(f);
        Self {
            read_x: any(|t| {
                !matches!(
                    t,
                    TaskTerm::Kernel(_)
                        | TaskTerm::TubePeak(_)
                        | TaskTerm::InputLimits(_)
                        | TaskTerm::Goal(_)
                        | TaskTerm::Effort(_)
                        | TaskTerm::Smoothness(_)
                )
            }),
            read_prev: any(|t| matches!(t, TaskTerm::Smoothness(_) | TaskTerm::Custom(_))),
            want_x,
            want_u,
            x: Padded::new(0.0, dims.nx),
            u: Padded::new(0.0, dims.nu),
            u_prev: Padded::new(0.0, dims.nu),
            xr: Padded::new(f64::NAN, dims.nx),
            ur: Padded::new(f64::NAN, dims.nu),
            pi: Padded::new([0.0; NP], dims.nx),
            acc: Padded::new(Accumulator::default(), task.terms().len()),
            ts,
            skip: tube_skip,
            shape,
        }
    }
    /// Start a new rollout, with radii of shape `shape`.
    #[inline]
    pub fn reset(&mut self, shape: TubeShape) {
        self.shape = shape;
        self.acc.fill(Accumulator::default());
    }
    /// Sample `i` at time `t` with states `x` and inputs `u` as dual numbers (tangents: the
    /// rows of `Π_i` and `Θ_i`).
    #[inline(always)]
    pub fn sample_duals(
        &mut self,
        task: &Task<NP>,
        unc: &Uncertainty<NP>,
        i: usize,
        t: f64,
        x: impl Iterator<Item = Dual<NP>>,
        u: impl Iterator<Item = Dual<NP>>,
    ) {
        let tube = i >= self.skip;
        for (k, v) in x.enumerate() {
            if !self.read_x {
                break;
            }
            self.x[k] = v.re;
            if self.want_x[k] {
                self.xr[k] = if tube {
                    unc.radius(self.shape, &v.eps)
                } else {
                    0.0
                };
            }
        }
        for (k, v) in u.enumerate() {
            self.u[k] = v.re;
            if self.want_u[k] {
                self.ur[k] = if tube {
                    unc.radius(self.shape, &v.eps)
                } else {
                    0.0
                };
            }
        }
        self.visit(task, i, t);
    }
    /// Run the terms on the values and radii in place.
    #[inline(always)]
    fn visit(&mut self, task: &Task<NP>, i: usize, t: f64) {
        if i == 0 && self.read_prev {
            self.u_prev.copy_from_slice(&self.u);
        }
        let view = SampleView {
            i,
            t,
            ts: self.ts,
            x: &self.x,
            u: &self.u,
            u_prev: &self.u_prev,
            x_radius: &self.xr,
            u_radius: &self.ur,
        };
        for (term, acc) in task.terms().iter().zip(self.acc.iter_mut()) {
            term.sample(&view, acc);
        }
        if self.read_prev {
            self.u_prev.copy_from_slice(&self.u);
        }
    }
    /// For a task of [`Task::input_bound_only`], whose samples a scoring path folded itself:
    /// the tube peak's cost is `peak = max_{t,i} (|u_i| + α_i)`, the input limits' violation
    /// `integral = Σ_t Σ_i (|u_i| + α_i − u_max,i)₊ / u_max,i`.
    #[inline]
    pub fn set_input_bound(&mut self, task: &Task<NP>, peak: f64, integral: f64) {
        for (term, acc) in task.terms().iter().zip(self.acc.iter_mut()) {
            match term {
                TaskTerm::TubePeak(_) => acc.cost = peak,
                TaskTerm::InputLimits(_) => acc.violation = integral,
                _ => {}
            }
        }
    }
    /// The terminal contributions with the final state `x` (duals: tangents = `Π(t_f)`) at
    /// time `t`, then `(objective, violation)`: the sums over the terms.
    #[inline]
    pub fn finish(
        &mut self,
        task: &Task<NP>,
        unc: &Uncertainty<NP>,
        t: f64,
        x: impl Iterator<Item = Dual<NP>>,
    ) -> (f64, f64) {
        for ((k, v), row) in x.enumerate().zip(self.pi.iter_mut()) {
            self.x[k] = v.re;
            *row = v.eps;
        }
        let view = TerminalView {
            t,
            x: &self.x,
            pi: &self.pi,
            uncertainty: unc,
            shape: self.shape,
        };
        let (mut objective, mut violation) = (0.0, 0.0);
        for (term, acc) in task.terms().iter().zip(self.acc.iter_mut()) {
            term.terminal(&view, acc);
            objective += acc.cost;
            violation += acc.violation;
        }
        (objective, violation)
    }
    /// Per-term accumulators of the last rollout (in task order).
    pub fn accumulators(&self) -> &[Accumulator] {
        &self.acc
    }
}
