//! Online robust MPPI: the planner in a receding-horizon loop, and a closed-loop harness that
//! runs many true plants (parameters drawn in the box and its vertices) through it.
//!
//! # The loop
//!
//! A true plant tracks the current reference with the controller on the nominal parameters,
//! on the problem's own grid (`t_s`), from `t = 0` to `t_f`. Every replanning period `T_r`
//! (a multiple of `t_s`), at `t_k = k T_r`, the state `(x, ξ)(t_k)` is measured and a new
//! reference is planned for the remaining motion `[t_k + T_r, t_f]` (a shrinking horizon, for
//! the point-to-point tasks of [`crate::paper`]). The new reference takes over one period
//! after its measurement, so the planning latency is real: planning starts from the state
//! *predicted* at `t_k + T_r` by the nominal closed loop on the reference still in force.
//!
//! * **Continuity.** The new reference starts with the position, velocity and acceleration of
//!   the old one at the switch (its [`CurveFamily`] pins them), so the controller sees no jump.
//! * **Warm start.** The old reference on the remaining interval, re-expressed exactly as a
//!   curve of its own ([`SplineReference::tail`], de Casteljau subdivision: nothing is lost),
//!   is the planner's initial mean. Its first three and last three control points are the
//!   pinned ones, so it is a member of the new family.
//! * **Sensitivity at the switch.** The sensitivity restarts from `Π = 0` at the *measured*
//!   state (time `t_k`): the measurement has removed the parameter-induced deviation
//!   accumulated so far. The one-period prediction to `t_k + T_r` is a rollout with
//!   sensitivity, so the cycle starts from the predicted state with the `Π(t_k + T_r)` that
//!   the parameters cause during the latency. The alternative
//!   ([`MpcConfig::carry_sensitivity`]) carries the total `Π(t_k + T_r)` over: that of the
//!   nominal closed loop on the references executed since `t = 0`; `docs/DESIGN.md` §11
//!   compares them.
//! * **Back-off** ([`MpcConfig::back_off`]). The tube cycles may plan against input limits
//!   moved inwards, for what the first-order tube leaves out: its linearisation error
//!   (measured offline by [`certify`](crate::eval::certify::certify)) and a bounded disturbance
//!   (for the mass, [`pulse_back_off`](crate::paper::mass::pulse_back_off)).
//! * **Horizon.** The whole remaining motion, or a fixed window ([`MpcConfig::window`]) that
//!   rejoins the reference in force at its end ([`Schedule::piece`] gives the warm start).
//! * **Budget, anytime.** Each cycle runs the planner with a fixed budget
//!   ([`PlannerConfig::samples`] × [`PlannerConfig::max_iterations`] rollouts, and optionally
//!   [`PlannerConfig::time_budget`]); the best feasible candidate found is used. When none is
//!   feasible the previous reference stays in force and the cycle is counted
//!   ([`CycleStats::kept_previous`]). Planning time above `T_r` is a deadline miss.
//! * **Terminal goal and switch guard.** With `Π = 0` at the measurement the kernel does not
//!   see the tracking error already there; a goal cost on the nominal rollout's end
//!   ([`MpcConfig::goal_weight`]) does. A plan replaces the reference in force only if it is
//!   no worse on the rest of the motion to `t_f` ([`MpcConfig::guard_switch`]): a window's
//!   objective at its end can prefer a reference that ends worse.
//! * **Modes** ([`Mode`]): the offline robust plan executed without replanning; online MPPI
//!   with nominal constraints only (every tube radius zero: the non-robust baseline); online
//!   MPPI with the exact hyperbox tubes.
//!
//! The time of every task term is the cycle's own (0 at the switch): terms that look at
//! absolute time (a via point at `t = 2 s`) are not re-timed.
//!
//! # The harness
//!
//! [`run_plants`] runs the loop for each true plant of a [`PlantSet`] in parallel across
//! plants, deterministic for a seed (each plant has its own random stream, each cycle's
//! planner is seeded by `(seed, plant, cycle)`), and reports per plant ([`PlantOutcome`]) and
//! per cycle ([`CycleStats`]). Disturbances ([`Disturbance`]) act on the true plant only: an
//! input pulse (a force on the mass) and a step in the parameters (a payload picked up).

use std::time::Instant;

use crate::closed_loop::{
    ClosedLoop, Dims, Grid, Integrator, RefPoint, Tangent, TangentScratch, Trajectory,
    has_hand_tangent,
};
use crate::error::{Error, Result, check_finite, check_len};
use crate::planner::{NoObserver, Planner, PlannerConfig};
use crate::problem::Problem;
use crate::reference::{BasisTable, Boundary, CurveFamily, Reference, SplineReference};
use crate::scoring::Scorer;
use crate::seed::mix;
use crate::task::{Goal, Obstacles};
use crate::tube::TubeShape;
use crate::{Dual, Real};
use rayon::prelude::*;

/// A closed loop started at a given state and time: the system `inner` whose time `t = 0` is
/// the absolute time `t0`, started at `(x0, ξ0)`. The planning problem of one replanning
/// cycle is posed on it; everything else (plant, controller, hand tangent, affinity) is the
/// inner system's.
#[derive(Debug, Clone, PartialEq)]
pub struct StartAt<Sys> {
    /// The closed loop.
    pub inner: Sys,
    /// Absolute time of the local `t = 0` (s).
    pub t0: f64,
    /// Plant state at `t0`.
    pub x0: Vec<f64>,
    /// Controller state at `t0`.
    pub xi0: Vec<f64>,
    /// Sensitivity `Π_z(t0)` carried over (row-major, `n_z × NP`), or empty for `Π_z = 0`.
    pub pi0: Vec<f64>,
}

impl<Sys: ClosedLoop<NP>, const NP: usize> ClosedLoop<NP> for StartAt<Sys> {
    fn dims(&self) -> Dims {
        self.inner.dims()
    }
    fn nominal(&self) -> [f64; NP] {
        self.inner.nominal()
    }
    fn initial_state(&self, x0: &mut [f64], xi0: &mut [f64]) {
        x0.copy_from_slice(&self.x0);
        xi0.copy_from_slice(&self.xi0);
    }
    fn initial_sensitivity(&self, pi0: &mut [f64]) -> bool {
        if self.pi0.len() == pi0.len() {
            pi0.copy_from_slice(&self.pi0);
            true
        } else {
            false
        }
    }
    #[inline]
    fn plant<S: crate::Scalar>(&self, x: &[S], u: &[S], p: &[S; NP], dx: &mut [S]) {
        self.inner.plant(x, u, p, dx);
    }
    #[inline]
    fn control<S: crate::Scalar>(&self, t: f64, xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        self.inner.control(t + self.t0, xi, x, r, u);
    }
    #[inline]
    fn controller_state<S: crate::Scalar>(
        &self,
        t: f64,
        xi: &[S],
        x: &[S],
        r: &RefPoint<'_>,
        dxi: &mut [S],
    ) {
        self.inner.controller_state(t + self.t0, xi, x, r, dxi);
    }
    #[inline]
    fn closed_loop_tangent<T: Real<Re = T>>(
        &self,
        t: f64,
        z: &[Dual<NP, T>],
        r: &RefPoint<'_, T>,
        u: &mut [Dual<NP, T>],
        dz: &mut [Dual<NP, T>],
        scratch: &mut TangentScratch,
    ) -> bool {
        self.inner
            .closed_loop_tangent(t + self.t0, z, r, u, dz, scratch)
    }
    fn affine_in_reference(&self) -> bool {
        self.inner.affine_in_reference()
    }
}

/// The references in force over time: segment `k` starts at absolute time `start_k` and is
/// evaluated at `t − start_k` (clamped to its end beyond it), until the next one starts.
#[derive(Debug, Clone)]
pub struct Schedule {
    segments: Vec<(f64, SplineReference)>,
}

impl Schedule {
    /// A schedule of one reference from `t = 0`.
    pub fn new(first: SplineReference) -> Self {
        Self {
            segments: vec![(0.0, first)],
        }
    }
    /// `reference` takes over at absolute time `start` (> 0), replacing every segment that
    /// starts at or after it.
    pub fn push(&mut self, start: f64, reference: SplineReference) -> Result<()> {
        if !(start.is_finite() && start > 0.0) {
            return Err(Error::OutOfRange {
                what: "start of a new reference (must be after 0)",
                value: start,
            });
        }
        self.segments.retain(|s| s.0 < start);
        self.segments.push((start, reference));
        Ok(())
    }
    /// The reference in force on `[t0, t1]` as one curve of `basis` over `t1 − t0`: exact (de
    /// Casteljau subdivision) when one Bézier segment covers the interval, else the
    /// interpolant at the Greville abscissae (exact for pieces of degree ≤ the basis').
    pub fn piece(&self, t0: f64, t1: f64, basis: &crate::SplineBasis) -> Result<SplineReference> {
        let (s, r) = self.at(t0);
        let next = self
            .segments
            .iter()
            .find(|x| x.0 > t0)
            .map_or(f64::INFINITY, |x| x.0);
        let end = s + r.tf();
        if t1 <= next.min(end) + 1e-12 && r.basis().is_bezier() && basis == r.basis() {
            let tail = r.tail(t0 - s)?;
            if (end - t1).abs() <= 1e-9 * end.max(1.0) {
                return Ok(tail);
            }
            return tail.head(t1 - t0);
        }
        let ny = self.ny();
        let h = t1 - t0;
        SplineReference::interpolate(basis.clone(), h, ny, |tau, out| {
            let (mut dy, mut ddy) = (vec![0.0; ny], vec![0.0; ny]);
            self.eval(t0 + tau * h, out, &mut dy, &mut ddy);
        })
    }
    /// The segments, as `(start, reference)`.
    pub fn segments(&self) -> &[(f64, SplineReference)] {
        &self.segments
    }
    /// Position, velocity and acceleration of the reference in force at `t`.
    pub fn boundary_at(&self, t: f64) -> Boundary {
        let ny = self.ny();
        let mut b = Boundary {
            y: vec![0.0; ny],
            dy: vec![0.0; ny],
            ddy: vec![0.0; ny],
        };
        self.eval(t, &mut b.y, &mut b.dy, &mut b.ddy);
        b
    }
    /// The segment in force at `t`.
    pub fn at(&self, t: f64) -> &(f64, SplineReference) {
        let k = self.segments.partition_point(|s| s.0 <= t);
        &self.segments[k.saturating_sub(1)]
    }
}

impl Reference for Schedule {
    fn ny(&self) -> usize {
        self.segments[0].1.ny()
    }
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        let (s, r) = self.at(t);
        r.eval(t - s, y, dy, ddy);
    }
}

/// The schedule seen from `t0`: its time 0 is the absolute time `t0`.
struct Shifted<'a> {
    schedule: &'a Schedule,
    t0: f64,
}

impl Reference for Shifted<'_> {
    fn ny(&self) -> usize {
        self.schedule.ny()
    }
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        self.schedule.eval(t + self.t0, y, dy, ddy);
    }
}

/// Which planner drives the true plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The offline robust plan, executed without replanning.
    Offline,
    /// Online MPPI with nominal constraints only (every tube radius zero).
    Nominal,
    /// Online MPPI with the exact hyperbox tubes.
    Tube,
}

impl Mode {
    /// All three, in report order.
    pub const ALL: [Mode; 3] = [Mode::Offline, Mode::Nominal, Mode::Tube];
    /// `offline`, `nominal` or `tube`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Offline => "offline",
            Mode::Nominal => "nominal",
            Mode::Tube => "tube",
        }
    }
}

/// What acts on the true plant besides the controller (never seen by the planner).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Disturbance<const NP: usize> {
    /// An input pulse `(start, duration, extra input)`: the plant receives `u + d` over
    /// `[start, start + duration)` (a force on the mass). The limits are checked on the
    /// controller's `u`.
    pub pulse: Option<(f64, f64, Vec<f64>)>,
    /// A step in the parameters `(time, Δp)`: from `time` on the plant has `p + Δp` (a payload
    /// picked up).
    pub step: Option<(f64, [f64; NP])>,
}

impl<const NP: usize> Disturbance<NP> {
    fn validate(&self, nu: usize) -> Result<()> {
        if let Some((t, d, u)) = &self.pulse {
            check_len("disturbance pulse input", nu, u.len())?;
            check_finite("disturbance pulse", &[*t, *d])?;
            check_finite("disturbance pulse input", u)?;
        }
        if let Some((t, dp)) = &self.step {
            check_finite("parameter step", &[*t])?;
            check_finite("parameter step", dp)?;
        }
        Ok(())
    }
}

/// Settings of the receding-horizon loop and the harness.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcConfig<const NP: usize> {
    /// Replanning period `T_r` (s), a multiple of the grid step.
    pub period: f64,
    /// The planner of each cycle: its budget is the per-cycle budget (the seed is mixed with
    /// the plant and cycle).
    pub planner: PlannerConfig,
    /// No replanning once less than this remains of the horizon (s).
    pub min_horizon: f64,
    /// Plan a fixed window of this length (s) instead of the whole remaining motion: the new
    /// reference rejoins the one in force at the window's end (its position, velocity and
    /// acceleration there), and the cycle's objective is the task's at the window's end.
    /// `None`: the shrinking horizon to `t_f`.
    pub window: Option<f64>,
    /// The tracked outputs' states (`y = x[output_states]`), for the final error.
    pub output_states: Vec<usize>,
    /// Obstacles whose clearance by the true position is reported (point, no tube).
    pub obstacles: Vec<Obstacles>,
    /// Disturbances of the true plants.
    pub disturbance: Disturbance<NP>,
    /// Clamp the controller's input to the limits on the true plant (the limits are the
    /// problem's input limits; the peak reported is then the commanded one before clamping).
    pub saturate: bool,
    /// Plants run at once (each on one thread, its planner on that thread; 1: one plant at a
    /// time with the planner on all threads). Results do not depend on it.
    pub plant_threads: usize,
    /// Carry the sensitivity over: each cycle starts from the total `Π(t_k + T_r)` of the
    /// nominal closed loop on the executed references since `t = 0` (its state rows; the
    /// controller-state rows 0) instead of the `Π` of the latency from the measured state.
    pub carry_sensitivity: bool,
    /// Back-off of the input limits in the cycles of [`Mode::Tube`], per input (empty: none):
    /// they plan against `u_max,i − b_i` ([`Problem::with_input_back_off`]) while the true
    /// plants are judged against `u_max,i`. A margin for what the first-order tube does not
    /// cover: its linearisation error (as [`certify`](crate::eval::certify::certify) measures it)
    /// and a bounded disturbance the planner does not model. Nominal cycles never back off.
    pub back_off: Vec<f64>,
    /// Weight `w` of a terminal goal cost added to the cycles of [`Mode::Tube`] and
    /// [`Mode::Nominal`] (0: none): `w ‖y(t_e) − y_e‖²` on the nominal rollout from the
    /// measured state, with `y = x[output_states]` and `y_e` the reference's position at the
    /// cycle's end `t_e` ([`crate::task::Goal`]). With `Π = 0` at the measurement, the terminal
    /// kernel sees only what the parameters do from then on; the tracking error already there
    /// shows only in the nominal rollout's end, and this term lets the cycle correct it. The
    /// kernel `‖Π W Πᵀ‖` has the units of a squared output, so `w = 1` weighs the two alike.
    pub goal_weight: f64,
    /// Guard each switch: a cycle's plan replaces the reference in force only when, scored
    /// on the rest of the motion to `t_f` from the same predicted state (the cycle's task, its
    /// goal term included, and the planner's shape and penalty), it is feasible and its
    /// objective is no larger than that of the reference in force (or that one is
    /// infeasible). Otherwise the cycle keeps the previous reference
    /// ([`CycleStats::kept_previous`]). Costs two rollouts to `t_f` per cycle, run side by
    /// side on the system's hand tangent when it has one (the tangent the cycle's lanes or
    /// hand path scored its candidates with), else on AD.
    pub guard_switch: bool,
    /// Keep each cycle's planned reference and its rollout with sensitivity
    /// ([`CycleStats::plan`]), for recording; costly, meant for one showcased plant.
    pub keep_plans: bool,
}

/// One replanning cycle.
#[derive(Debug, Clone)]
pub struct CycleStats<const NP: usize> {
    /// Measurement time `t_k` (s).
    pub t_measure: f64,
    /// When its reference takes over, `t_k + T_r` (s).
    pub t_switch: f64,
    /// Wall time of the whole cycle: problem set-up, planning, plan selection (ms).
    pub planning_ms: f64,
    /// Rollouts spent.
    pub rollouts: usize,
    /// A feasible candidate was found.
    pub feasible: bool,
    /// The previous reference was kept: no feasible candidate, or (with
    /// [`MpcConfig::guard_switch`]) the plan was worse than it on the rest of the motion.
    pub kept_previous: bool,
    /// A feasible plan was refused by [`MpcConfig::guard_switch`] (so the previous reference
    /// was kept).
    pub guard_rejected: bool,
    /// The plan's objective on the cycle's problem.
    pub cost: f64,
    /// The plan's violation (0: feasible).
    pub violation: f64,
    /// The scoring path the cycle's planner used.
    pub path: crate::scoring::Path,
    /// With [`MpcConfig::keep_plans`]: the planned reference (local time) and its nominal
    /// rollout with sensitivity (from the predicted state, `Π = 0` there).
    pub plan: Option<(SplineReference, Trajectory<NP>)>,
}

/// One true plant through one mode.
#[derive(Debug, Clone)]
pub struct PlantOutcome<const NP: usize> {
    /// Its parameters (before any [`Disturbance::step`]).
    pub parameters: [f64; NP],
    /// A vertex of the box.
    pub vertex: bool,
    /// Peak `|u_i|` of the commanded input per input.
    pub peak_u: Vec<f64>,
    /// `max_{t,i} (|u_i| − u_max,i)₊` (0: within the limits).
    pub limit_excess: f64,
    /// Min over time and obstacles of the signed distance of the true position (negative: a
    /// hit); `+∞` without obstacles.
    pub obstacle_distance: f64,
    /// `‖y(t_f) − y_goal‖` of the tracked outputs.
    pub final_error: f64,
    /// The task's objective of the reference that was executed (the schedule, from the start
    /// of the motion).
    pub cost: f64,
    /// Per-cycle statistics (empty offline).
    pub cycles: Vec<CycleStats<NP>>,
    /// The executed schedule of references.
    pub schedule: Schedule,
    /// The true trajectory: times, states, commanded inputs.
    pub t: Vec<f64>,
    /// States, `n_x` per sample.
    pub x: Vec<f64>,
    /// Commanded inputs, `n_u` per sample.
    pub u: Vec<f64>,
}

/// The true plants: uniform draws in the parameter box plus its vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSet<const NP: usize> {
    /// Parameters per plant.
    pub parameters: Vec<[f64; NP]>,
    /// Whether each is a vertex.
    pub vertex: Vec<bool>,
}

impl<const NP: usize> PlantSet<NP> {
    /// `draws` uniform draws in the box (or zonotope) of `problem`, seeded by `(seed, draw)`,
    /// then its `2^{n_p}` vertices (or the zonotope's).
    ///
    /// Errors: a Gaussian uncertainty ([`Error::Unsupported`]: it has no box to draw in).
    pub fn uniform<Sys>(problem: &Problem<Sys, NP>, draws: usize, seed: u64) -> Result<Self> {
        let unc = problem.uncertainty();
        if unc.is_gaussian() {
            return Err(Error::Unsupported {
                what: "true plants drawn from a Gaussian (use a box or zonotope)",
            });
        }
        let mut parameters: Vec<[f64; NP]> = (0..draws)
            .map(|d| crate::eval::montecarlo::draw(unc, seed, d as u64))
            .collect();
        let vertices = unc.vertices();
        let mut vertex = vec![false; draws];
        vertex.extend(std::iter::repeat_n(true, vertices.len()));
        parameters.extend(vertices);
        Ok(Self { parameters, vertex })
    }
    /// Number of plants.
    pub fn len(&self) -> usize {
        self.parameters.len()
    }
    /// No plants.
    pub fn is_empty(&self) -> bool {
        self.parameters.is_empty()
    }
}

/// Symmetric input limits of the problem (`+∞` where none).
fn limits_of<Sys: ClosedLoop<NP>, const NP: usize>(pb: &Problem<Sys, NP>) -> Vec<f64> {
    let nu = pb.system().dims().nu;
    match pb.input_limits() {
        Some(l) => (0..nu)
            .map(|i| l.0.upper()[i].max(-l.0.lower()[i]))
            .collect(),
        None => vec![f64::INFINITY; nu],
    }
}

/// The problem of one cycle: `problem`'s task on `StartAt(system, t_s, x̂, ξ̂, Π₀)` (`Π₀`
/// row-major `n_z × NP`, or empty for `Π = 0`), over the
/// interval `[t_s, t_end]` (`t_end = t_f`: the remaining motion, to the original end; else a
/// window that ends on the schedule's `(y, ẏ, ÿ)` at `t_end`), from the schedule's
/// `(y, ẏ, ÿ)` at `t_s`; every tube radius zero for [`Mode::Nominal`].
pub fn cycle_problem<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    mode: Mode,
    schedule: &Schedule,
    t_switch: f64,
    t_end: f64,
    x0: &[f64],
    xi0: &[f64],
    pi0: Vec<f64>,
) -> Result<Problem<StartAt<Sys>, NP>> {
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
    let skip = match mode {
        Mode::Nominal => grid.samples,
        // the cycle starts with the sensitivity of the latency period (or a carried one), so
        // no sample may be skipped; with Π₀ = 0 the problem's own skip applies
        _ if !system.pi0.is_empty() => 0,
        _ => problem.tube_skip().min(grid.samples - 1),
    };
    let mut b =
        Problem::builder(system, problem.uncertainty().clone(), grid, family).tube_skip(skip);
    for t in problem.task().terms() {
        b = b.term(t.clone());
    }
    b.build()
}

/// `pb` with the terminal goal cost `w ‖x[states](t_e) − y_e‖²` of
/// [`MpcConfig::goal_weight`] (`y_e`: the position of its family's end boundary); `pb` itself
/// for `w = 0`.
fn with_goal<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    pb: Problem<Sys, NP>,
    states: &[usize],
    weight: f64,
) -> Result<Problem<Sys, NP>> {
    if weight == 0.0 {
        return Ok(pb);
    }
    let target = pb.family().boundaries().1.y.clone();
    pb.to_builder()
        .term(Goal {
            states: states.to_vec(),
            target,
            weight,
        })
        .build()
}

/// The nominal problem of `problem` (every tube radius zero), for the offline plan of
/// [`Mode::Nominal`].
pub fn nominal_problem<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
) -> Result<Problem<Sys, NP>> {
    problem
        .to_builder()
        .tube_skip(problem.grid().samples)
        .build()
}

/// The true closed loop, one step at a time (Euler or RK4 on the grid step, the reference of
/// the schedule, the plant with parameters `p` and the input pulse `d` added to the commanded
/// input).
struct TrueLoop<'a, Sys, const NP: usize> {
    sys: &'a Sys,
    dims: Dims,
    ts: f64,
    integrator: Integrator,
    limits: Option<&'a [f64]>,
    y: Vec<f64>,
    dy: Vec<f64>,
    ddy: Vec<f64>,
    uc: Vec<f64>,
    /// The input the plant receives (saturated, plus the pulse).
    up: Vec<f64>,
    k: [Vec<f64>; 4],
    zs: Vec<f64>,
}

impl<'a, Sys: ClosedLoop<NP>, const NP: usize> TrueLoop<'a, Sys, NP> {
    fn new(sys: &'a Sys, grid: &Grid, limits: Option<&'a [f64]>) -> Self {
        let dims = sys.dims();
        let nz = dims.nx + dims.nxi;
        Self {
            sys,
            dims,
            ts: grid.ts,
            integrator: grid.integrator,
            limits,
            y: vec![0.0; dims.ny],
            dy: vec![0.0; dims.ny],
            ddy: vec![0.0; dims.ny],
            uc: vec![0.0; dims.nu],
            up: vec![0.0; dims.nu],
            k: std::array::from_fn(|_| vec![0.0; nz]),
            zs: vec![0.0; nz],
        }
    }

    /// `dz` at `(t, z)`; the commanded input in `self.uc`.
    fn rhs(
        &mut self,
        t: f64,
        z: &[f64],
        r: &dyn Reference,
        p: &[f64; NP],
        pulse: Option<&[f64]>,
        slot: usize,
    ) {
        let nx = self.dims.nx;
        r.eval(t, &mut self.y, &mut self.dy, &mut self.ddy);
        let rp = RefPoint {
            y: &self.y,
            dy: &self.dy,
            ddy: &self.ddy,
        };
        let (x, xi) = z.split_at(nx);
        self.sys.control(t, xi, x, &rp, &mut self.uc);
        self.up.copy_from_slice(&self.uc);
        if let Some(l) = self.limits {
            for (v, &m) in self.up.iter_mut().zip(l) {
                *v = v.clamp(-m, m);
            }
        }
        if let Some(d) = pulse {
            for (v, &e) in self.up.iter_mut().zip(d) {
                *v += e;
            }
        }
        let (dx, dxi) = self.k[slot].split_at_mut(nx);
        self.sys.plant(x, &self.up, p, dx);
        self.sys.controller_state(t, xi, x, &rp, dxi);
    }

    /// Advance `z` from `t` by one step; returns the commanded input at `t`.
    fn step<'d>(
        &mut self,
        t: f64,
        z: &mut [f64],
        r: &dyn Reference,
        p: &[f64; NP],
        pulse: impl Fn(f64) -> Option<&'d [f64]>,
        u_out: &mut [f64],
    ) {
        let ts = self.ts;
        self.rhs(t, z, r, p, pulse(t), 0);
        u_out.copy_from_slice(&self.uc);
        match self.integrator {
            Integrator::Euler => {
                for (zj, kj) in z.iter_mut().zip(&self.k[0]) {
                    *zj += kj * ts;
                }
            }
            Integrator::Rk4 => {
                let h = 0.5 * ts;
                let dh = pulse(t + h);
                let d1 = pulse(t + ts);
                for (s, (a, b)) in [(1usize, (h, 0usize)), (2, (h, 1)), (3, (ts, 2))] {
                    for j in 0..z.len() {
                        self.zs[j] = z[j] + self.k[b][j] * a;
                    }
                    let zs = std::mem::take(&mut self.zs);
                    let tt = if s == 3 { t + ts } else { t + h };
                    let d = if s == 3 { d1 } else { dh };
                    self.rhs(tt, &zs, r, p, d, s);
                    self.zs = zs;
                }
                let c = ts / 6.0;
                for j in 0..z.len() {
                    z[j] += (self.k[0][j] + (self.k[1][j] + self.k[2][j]) * 2.0 + self.k[3][j]) * c;
                }
            }
        }
    }
}

/// Run one true plant with parameters `p` through `mode`, starting on `initial` (the offline
/// plan of the mode) and, online, replanning every period (module docs).
///
/// `plant_seed` seeds the cycles' planners (`mix(seed, cycle)`).
pub fn run_plant<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    mode: Mode,
    initial: &SplineReference,
    p: [f64; NP],
    cfg: &MpcConfig<NP>,
    plant_seed: u64,
) -> Result<PlantOutcome<NP>> {
    let sys = problem.system();
    let dims = sys.dims();
    let g = *problem.grid();
    let per = (cfg.period / g.ts).round() as usize;
    if per == 0 || (per as f64 * g.ts - cfg.period).abs() > 1e-9 * cfg.period {
        return Err(Error::StepDoesNotDivideHorizon {
            tf: cfg.period,
            ts: g.ts,
        });
    }
    cfg.disturbance.validate(dims.nu)?;
    for &s in &cfg.output_states {
        if s >= dims.nx {
            return Err(Error::OutOfRange {
                what: "output state index (must be below n_x)",
                value: s as f64,
            });
        }
    }
    check_len("output states", dims.ny, cfg.output_states.len())?;
    if !(cfg.goal_weight.is_finite() && cfg.goal_weight >= 0.0) {
        return Err(Error::OutOfRange {
            what: "goal weight (must be >= 0 and finite)",
            value: cfg.goal_weight,
        });
    }
    let limits = limits_of(problem);
    let sat = cfg.saturate.then_some(limits.as_slice());
    // the problem the cycles plan on
    let backed_off;
    let planning = if mode == Mode::Tube && !cfg.back_off.is_empty() {
        backed_off = problem.with_input_back_off(&cfg.back_off)?;
        &backed_off
    } else {
        problem
    };
    // the guard scores with the tangent the cycles' fast paths use, when there is one
    let guard_tangent = if has_hand_tangent(sys) {
        Tangent::Hand
    } else {
        Tangent::Automatic
    };
    let mut tl = TrueLoop::<Sys, NP>::new(sys, &g, sat);
    let (mut x0, mut xi0) = (vec![0.0; dims.nx], vec![0.0; dims.nxi]);
    sys.initial_state(&mut x0, &mut xi0);
    let mut z: Vec<f64> = x0.iter().chain(&xi0).copied().collect();
    // the references in force are evaluated at grid times (and half steps) by the true loop,
    // the prediction and the guard: give them the scorers' basis tables (shared per thread,
    // the cycle's scorer has just made the one of its horizon)
    let tabled = |r: SplineReference| -> Result<SplineReference> {
        let table = BasisTable::shared(r.basis(), r.tf(), 0.5 * g.ts)?;
        Ok(r.with_table(table))
    };
    let mut schedule = Schedule::new(tabled(initial.clone())?);
    let pulse = |t: f64| {
        cfg.disturbance
            .pulse
            .as_ref()
            .and_then(|(s, d, u)| (t >= *s && t < s + d).then_some(u.as_slice()))
    };
    let params = |t: f64| match cfg.disturbance.step {
        Some((ts, dp)) if t >= ts => std::array::from_fn(|j| p[j] + dp[j]),
        _ => p,
    };
    let n = g.samples;
    let (mut ts_out, mut xs, mut us) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n * dims.nx),
        Vec::with_capacity(n * dims.nu),
    );
    let mut u = vec![0.0; dims.nu];
    let mut cycles = Vec::new();
    // for carrying Π over: the nominal closed loop on the executed schedule from t = 0 and
    // its total sensitivity Π (state rows; the controller-state rows are not carried), at
    // the cycle's measurement time, advanced one period per cycle
    let nz = dims.nx + dims.nxi;
    let mut total_pi = vec![0.0; nz * NP];
    if !sys.initial_sensitivity(&mut total_pi) {
        total_pi.iter_mut().for_each(|v| *v = 0.0);
    }
    let mut total = (z.clone(), total_pi);
    let mut model = None;
    for i in 0..n {
        let t = g.time(i);
        // a cycle: measure at t, plan for t + T_r
        if mode != Mode::Offline && i % per == 0 {
            let t_switch = g.time(i + per);
            if g.tf - t_switch >= cfg.min_horizon.max(g.ts) {
                let started = Instant::now();
                // predict (x, ξ)(t_switch) and Π(t_switch) with the nominal closed loop on the
                // schedule, from the measured state with Π = 0 there
                let measured = StartAt {
                    inner: sys.clone(),
                    t0: t,
                    x0: z[..dims.nx].to_vec(),
                    xi0: z[dims.nx..].to_vec(),
                    pi0: Vec::new(),
                };
                let shifted = Shifted {
                    schedule: &schedule,
                    t0: t,
                };
                let pgrid = Grid::new(g.integrator, g.ts, per as f64 * g.ts)?;
                let pr = crate::closed_loop::rollout(&measured, &shifted, &pgrid)?;
                let xp = pr.x_at(per);
                let xip = &pr.xi[per * dims.nxi..(per + 1) * dims.nxi];
                let pi0 = if cfg.carry_sensitivity {
                    // the total sensitivity at the switch: the nominal closed loop from t = 0
                    let from_start = StartAt {
                        inner: sys.clone(),
                        t0: t,
                        x0: total.0[..dims.nx].to_vec(),
                        xi0: total.0[dims.nx..].to_vec(),
                        pi0: total.1.clone(),
                    };
                    let tr = crate::closed_loop::rollout(&from_start, &shifted, &pgrid)?;
                    total.1 = sensitivity_seed(&tr, per, nz);
                    total.0 = tr.x_at(per).to_vec();
                    total
                        .0
                        .extend_from_slice(&tr.xi[per * dims.nxi..(per + 1) * dims.nxi]);
                    total.1.clone()
                } else {
                    sensitivity_seed(&pr, per, nz)
                };
                let t_end = cfg.window.map_or(g.tf, |w| {
                    let e = t_switch + w;
                    if g.tf - e < cfg.min_horizon { g.tf } else { e }
                });
                let cycle = |t_end: f64, pi0: Vec<f64>| {
                    let pb =
                        cycle_problem(planning, mode, &schedule, t_switch, t_end, xp, xip, pi0)?;
                    with_goal(pb, &cfg.output_states, cfg.goal_weight)
                };
                let pb = cycle(t_end, pi0.clone())?;
                let t_end = t_switch + pb.grid().tf;
                let warm_curve = schedule.piece(t_switch, t_end, pb.family().basis())?;
                let warm = pb.family().free_of(&warm_curve)?;
                // the reference in force after a window, to rejoin
                let after = (t_end < g.tf - 0.5 * g.ts)
                    .then(|| schedule.piece(t_end, g.tf, problem.family().basis()))
                    .transpose()?;
                let mut pcfg = cfg.planner.clone();
                pcfg.seed = mix(plant_seed, cycles.len() as u64);
                // a fixed window keeps the affine model's columns: rebase the last one
                let scorer = Scorer::reusing(&pb, pcfg.path, model.as_ref())?;
                let mut planner = Planner::with_scorer(scorer, pcfg)?;
                planner.reset(&warm)?;
                let res = planner.optimise(&mut NoObserver)?;
                model = planner.scorer().affine_model().cloned();
                let plan = cfg
                    .keep_plans
                    .then(|| pb.evaluate(&res.reference, &[TubeShape::Hyperbox]))
                    .transpose()?
                    .map(|ev| (res.reference.clone(), ev.trajectory));
                let mut next = schedule.clone();
                if res.feasible {
                    next.push(t_switch, tabled(res.reference)?)?;
                    if let Some(rest) = after {
                        next.push(t_end, rest)?;
                    }
                }
                // the guard: the switch must not make the rest of the motion, to t_f, worse
                // than the reference in force (both scored from the same predicted state)
                let accepted = res.feasible
                    && (!cfg.guard_switch || {
                        let whole;
                        let full = if t_end < g.tf - 0.5 * g.ts {
                            whole = cycle(g.tf, pi0)?;
                            &whole
                        } else {
                            &pb
                        };
                        let score = |s: &Schedule| {
                            let r = Shifted {
                                schedule: s,
                                t0: t_switch,
                            };
                            crate::scoring::evaluate_reference(
                                full,
                                cfg.planner.shape,
                                cfg.planner.penalty,
                                &r,
                                guard_tangent,
                            )
                        };
                        let (new, old) = rayon::join(|| score(&next), || score(&schedule));
                        let (new, old) = (new?, old?);
                        new.feasible() && (!old.feasible() || new.objective <= old.objective)
                    });
                let planning_ms = started.elapsed().as_secs_f64() * 1e3;
                if accepted {
                    schedule = next;
                }
                cycles.push(CycleStats {
                    t_measure: t,
                    t_switch,
                    planning_ms,
                    rollouts: res.rollouts,
                    feasible: res.feasible,
                    kept_previous: !accepted,
                    guard_rejected: res.feasible && !accepted,
                    cost: res.score.objective,
                    path: res.path,
                    violation: res.score.violation,
                    plan,
                });
            }
        }
        xs.extend_from_slice(&z[..dims.nx]);
        ts_out.push(t);
        let pi = params(t);
        tl.step(t, &mut z, &schedule, &pi, pulse, &mut u);
        us.extend_from_slice(&u);
        if !(z.iter().all(|v| v.is_finite()) && u.iter().all(|v| v.is_finite())) {
            return Err(Error::Diverged { sample: i });
        }
    }
    finish_outcome(problem, cfg, p, &limits, schedule, cycles, ts_out, xs, us)
}

/// `Π` of sample `k` of `tr` as a [`StartAt::pi0`] seed (row-major `n_z × NP`): the state
/// rows, the controller-state rows 0.
fn sensitivity_seed<const NP: usize>(tr: &Trajectory<NP>, k: usize, nz: usize) -> Vec<f64> {
    let mut v: Vec<f64> = tr.pi_at(k).iter().flatten().copied().collect();
    v.resize(nz * NP, 0.0);
    v
}

fn finish_outcome<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    cfg: &MpcConfig<NP>,
    p: [f64; NP],
    limits: &[f64],
    schedule: Schedule,
    cycles: Vec<CycleStats<NP>>,
    t: Vec<f64>,
    x: Vec<f64>,
    u: Vec<f64>,
) -> Result<PlantOutcome<NP>> {
    let x_final = &x[x.len() - problem.system().dims().nx..];
    let dims = problem.system().dims();
    let mut peak_u = vec![0.0f64; dims.nu];
    for row in u.chunks(dims.nu) {
        for (m, v) in peak_u.iter_mut().zip(row) {
            *m = m.max(v.abs());
        }
    }
    let limit_excess = peak_u
        .iter()
        .zip(limits)
        .map(|(m, l)| (m - l).max(0.0))
        .fold(0.0, f64::max);
    let mut obstacle_distance = f64::INFINITY;
    for o in &cfg.obstacles {
        for row in x.chunks(dims.nx) {
            let q = o.position.map(|s| row[s]);
            obstacle_distance = obstacle_distance.min(o.distance(&q, &[0.0; 3]));
        }
    }
    let (_, end) = problem.family().boundaries();
    let final_error = cfg
        .output_states
        .iter()
        .zip(&end.y)
        .map(|(&s, g)| (x_final[s] - g).powi(2))
        .sum::<f64>()
        .sqrt();
    let cost = problem.evaluate(&schedule, &[TubeShape::Hyperbox])?.cost;
    Ok(PlantOutcome {
        parameters: p,
        vertex: false,
        peak_u,
        limit_excess,
        obstacle_distance,
        final_error,
        cost,
        cycles,
        schedule,
        t,
        x,
        u,
    })
}

/// Run every plant of `plants` through `mode` (module docs), in parallel across plants
/// ([`MpcConfig::plant_threads`]); plant `j` uses the stream `mix(seed, j)`. The results are
/// in plant order and do not depend on the number of threads.
///
/// `initial` is the mode's reference at `t = 0`: the offline robust plan for [`Mode::Offline`]
/// and [`Mode::Tube`], the offline nominal plan for [`Mode::Nominal`].
pub fn run_plants<Sys: ClosedLoop<NP> + Clone + Send, const NP: usize>(
    problem: &Problem<Sys, NP>,
    mode: Mode,
    initial: &SplineReference,
    plants: &PlantSet<NP>,
    cfg: &MpcConfig<NP>,
    seed: u64,
) -> Result<Vec<PlantOutcome<NP>>> {
    if !(cfg.period.is_finite() && cfg.period > 0.0) {
        return Err(Error::OutOfRange {
            what: "replanning period (must be positive)",
            value: cfg.period,
        });
    }
    cfg.planner.validate()?;
    let one = |j: usize| -> Result<PlantOutcome<NP>> {
        let mut o = run_plant(
            problem,
            mode,
            initial,
            plants.parameters[j],
            cfg,
            mix(seed, j as u64),
        )?;
        o.vertex = plants.vertex[j];
        Ok(o)
    };
    let threads = cfg.plant_threads.max(1);
    if threads == 1 {
        return (0..plants.len()).map(one).collect();
    }
    // each worker thread owns a one-thread pool, so its planner's parallel loops stay on it
    let chunks: Vec<Vec<usize>> = (0..threads)
        .map(|w| (w..plants.len()).step_by(threads).collect())
        .collect();
    let pools: Vec<rayon::ThreadPool> = (0..threads)
        .map(|_| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .map_err(|_| Error::Unsupported {
                    what: "a thread pool for the plants",
                })
        })
        .collect::<Result<_>>()?;
    let mut results: Vec<Option<Result<PlantOutcome<NP>>>> =
        (0..plants.len()).map(|_| None).collect();
    let per_worker: Vec<Vec<(usize, Result<PlantOutcome<NP>>)>> = chunks
        .par_iter()
        .zip(pools.par_iter())
        .map(|(idx, pool)| pool.install(|| idx.iter().map(|&j| (j, one(j))).collect()))
        .collect();
    for w in per_worker {
        for (j, r) in w {
            results[j] = Some(r);
        }
    }
    results
        .into_iter()
        .map(|r| r.expect("every plant ran"))
        .collect()
}

/// Summary of one mode over all plants.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSummary {
    /// Plants run.
    pub plants: usize,
    /// Plants whose peak `|u|` exceeds the limit (without saturation).
    pub limit_violations: usize,
    /// Largest excess of any plant over its limit.
    pub worst_limit_excess: f64,
    /// Plants whose true position entered an obstacle.
    pub obstacle_hits: usize,
    /// Deepest penetration of any plant (m, ≥ 0).
    pub worst_penetration: f64,
    /// Median and largest final error.
    pub final_error: (f64, f64),
    /// Median and largest executed cost.
    pub cost: (f64, f64),
    /// Planning time per cycle over all plants (ms): p50, p99, max.
    pub cycle_ms: (f64, f64, f64),
    /// Median rollouts per cycle.
    pub rollouts_per_cycle: f64,
    /// Cycles in all.
    pub cycles: usize,
    /// Cycles whose planning time exceeded the period.
    pub deadline_misses: usize,
    /// Cycles that kept the previous reference (no feasible plan, or refused by the guard).
    pub kept_previous: usize,
    /// Of those, cycles whose feasible plan the guard refused ([`MpcConfig::guard_switch`]).
    pub guard_rejected: usize,
}

/// The `q`-quantile (nearest rank) of `v`; NaN when empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    s[k]
}

/// Summarise `outcomes` (the limits of `tolerance` above: an excess at most `tolerance` is
/// not counted as a violation, 0 for the strict count).
pub fn summarise<const NP: usize>(
    outcomes: &[PlantOutcome<NP>],
    period: f64,
    tolerance: f64,
) -> ModeSummary {
    let cyc: Vec<&CycleStats<NP>> = outcomes.iter().flat_map(|o| &o.cycles).collect();
    let ms: Vec<f64> = cyc.iter().map(|c| c.planning_ms).collect();
    let fe: Vec<f64> = outcomes.iter().map(|o| o.final_error).collect();
    let cost: Vec<f64> = outcomes.iter().map(|o| o.cost).collect();
    let ro: Vec<f64> = cyc.iter().map(|c| c.rollouts as f64).collect();
    ModeSummary {
        plants: outcomes.len(),
        limit_violations: outcomes
            .iter()
            .filter(|o| o.limit_excess > tolerance)
            .count(),
        worst_limit_excess: outcomes.iter().map(|o| o.limit_excess).fold(0.0, f64::max),
        obstacle_hits: outcomes
            .iter()
            .filter(|o| o.obstacle_distance < 0.0)
            .count(),
        worst_penetration: outcomes
            .iter()
            .map(|o| (-o.obstacle_distance).max(0.0))
            .fold(0.0, f64::max),
        final_error: (quantile(&fe, 0.5), fe.iter().copied().fold(0.0, f64::max)),
        cost: (
            quantile(&cost, 0.5),
            cost.iter().copied().fold(0.0, f64::max),
        ),
        cycle_ms: (
            quantile(&ms, 0.5),
            quantile(&ms, 0.99),
            ms.iter().copied().fold(f64::NAN, f64::max),
        ),
        rollouts_per_cycle: quantile(&ro, 0.5),
        cycles: cyc.len(),
        deadline_misses: ms.iter().filter(|&&m| m > period * 1e3).count(),
        kept_previous: cyc.iter().filter(|c| c.kept_previous).count(),
        guard_rejected: cyc.iter().filter(|c| c.guard_rejected).count(),
    }
}
