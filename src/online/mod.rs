//! Online robust MPPI: the controller a robot runs, [`Mpc`], which replans the reference to
//! track every period from the measured state.
//!
//! # The loop
//!
//! The plant tracks the reference in force with the closed loop's controller, on the
//! problem's own grid (`t_s`), from `t = 0` to `t_f`. Every replanning period `T_r` (a
//! multiple of `t_s`), at `t_k = k T_r`, the robot measures `(x, ξ)(t_k)` and calls
//! [`Mpc::replan`], which plans a new reference for the remaining motion `[t_k + T_r, t_f]` (a
//! shrinking horizon, for the point-to-point tasks of [`crate::paper`]). The new reference
//! takes over one period after its measurement, so the planning latency is real: planning
//! starts from the state *predicted* at `t_k + T_r` by the nominal closed loop on the
//! reference still in force ([`Mpc::reference`]).
//!
//! * **Continuity.** The new reference starts with the position, velocity and acceleration of
//!   the old one at the switch (its [`CurveFamily`](crate::reference::CurveFamily) pins them),
//!   so the controller sees no jump.
//! * **Warm start.** The old reference on the remaining interval, re-expressed exactly as a
//!   curve of its own ([`SplineReference::tail`], de Casteljau subdivision: nothing is lost),
//!   is the planner's initial mean. Its first three and last three control points are the
//!   pinned ones, so it is a member of the new family.
//! * **Sensitivity at the switch.** The sensitivity restarts from `Π = 0` at the *measured*
//!   state (time `t_k`): the measurement has removed the parameter-induced deviation
//!   accumulated so far. The one-period prediction to `t_k + T_r` is a rollout with
//!   sensitivity, so the cycle starts from the predicted state with the `Π(t_k + T_r)` that
//!   the parameters cause during the latency. The alternative
//!   ([`MpcSettings::carry_sensitivity`]) carries the total `Π(t_k + T_r)` over: that of the
//!   nominal closed loop on the references executed since `t = 0`; `docs/DESIGN.md` §11
//!   compares them.
//! * **Back-off** ([`MpcSettings::back_off`]). The tube cycles may plan against input limits
//!   moved inwards, for what the first-order tube leaves out: its linearisation error
//!   (measured offline by [`certify`](crate::eval::certify::certify)) and a bounded disturbance
//!   (for the mass, [`pulse_back_off`](crate::paper::mass::pulse_back_off)).
//! * **Horizon.** The whole remaining motion, or a fixed window ([`MpcSettings::window`]) that
//!   rejoins the reference in force at its end ([`Schedule::piece`] gives the warm start).
//! * **Budget, anytime.** Each cycle runs the planner with a fixed budget
//!   ([`PlannerConfig::samples`] × [`PlannerConfig::max_iterations`] rollouts, and optionally
//!   [`PlannerConfig::time_budget`]), deterministic but as long as the machine makes it, or in
//!   deadline mode ([`MpcSettings::deadline`]) until a wall-clock deadline on the whole cycle,
//!   the same on any machine but with as many rollouts as it allows. The best feasible
//!   candidate found is used. When none is feasible the previous reference stays in force and
//!   the cycle is counted ([`CycleStats::kept_previous`]). Planning time above the deadline
//!   (or `T_r`) is a deadline miss ([`CycleStats::deadline_missed`]).
//! * **Terminal goal and switch guard.** With `Π = 0` at the measurement the kernel does not
//!   see the tracking error already there; a goal cost on the nominal rollout's end
//!   ([`MpcSettings::goal_weight`]) does. A plan replaces the reference in force only if it is
//!   no worse on the rest of the motion to `t_f` ([`MpcSettings::guard_switch`]): a window's
//!   objective at its end can prefer a reference that ends worse.
//! * **Constraints** ([`Constraints`]): the exact hyperbox tubes (robust MPPI), or nominal
//!   constraints only (every tube radius zero: the non-robust baseline).
//!
//! The time of every task term is the cycle's own (0 at the switch): terms that look at
//! absolute time (a via point at `t = 2 s`) are not re-timed.
//!
//! The closed-loop harness of [`crate::eval::harness`] runs true plants through this
//! controller, calling [`Mpc::replan`] every period as a robot would.
//!
//! # A robot's loop
//!
//! ```no_run
//! use sensitivity_tubes::online::{Constraints, Mpc, MpcSettings};
//! use sensitivity_tubes::paper::mass;
//! use sensitivity_tubes::{Integrator, Reference};
//!
//! # fn main() -> Result<(), sensitivity_tubes::Error> {
//! let problem = mass::paper_problem(Integrator::Euler, 9)?;
//! let offline = mass::paper_solution(&mass::RES_BOX)?;
//! let settings = MpcSettings {
//!     period: 0.1,
//!     planner: MpcSettings::cycle_planner(128, 8, 0.05),
//!     min_horizon: 1.0,
//!     window: Some(1.5),
//!     constraints: Constraints::Tube,
//!     carry_sensitivity: false,
//!     back_off: vec![],
//!     back_off_lower: vec![],
//!     goal_states: vec![0, 1, 2],
//!     goal_weight: 1.0,
//!     guard_switch: true,
//!     deadline: None,
//! };
//! let mut mpc = Mpc::new(&problem, settings, &offline, 0)?;
//! let (x, xi) = (vec![0.0; 6], vec![]); // measured at t = 0.5 s
//! if let Some(cycle) = mpc.replan(0.5, &x, &xi)? {
//!     println!("{:.1} ms, kept the previous: {}", cycle.stats.planning_ms, cycle.stats.kept_previous);
//! }
//! // the reference to track now and after the switch at 0.6 s
//! let (mut y, mut dy, mut ddy) = ([0.0; 3], [0.0; 3], [0.0; 3]);
//! mpc.reference().eval(0.65, &mut y, &mut dy, &mut ddy);
//! # Ok(())
//! # }
//! ```

mod cycle;
mod schedule;

pub use cycle::{Constraints, CycleStart, cycle_problem, nominal_problem};
pub use schedule::{Schedule, StartAt};

use std::time::{Duration, Instant};

use crate::closed_loop::{ClosedLoop, Grid, Tangent, Trajectory, has_hand_tangent};
use crate::error::{Error, Result, check_len};
use crate::planner::{NoObserver, Planner, PlannerConfig};
use crate::problem::{Evaluation, Problem};
use crate::reference::SplineReference;
use crate::scoring::{AffineModel, Path, Scorer};
use crate::seed::mix;
use crate::tube::TubeShape;
use cycle::with_goal;
use schedule::{Shifted, tabled};

/// The settings of the controller: what a robot's online planner is configured with.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// Replanning period `T_r` (s), a multiple of the grid step.
    pub period: f64,
    /// The planner of each cycle: its budget is the per-cycle budget (its seed is mixed with
    /// the cycle's number and the controller's seed).
    pub planner: PlannerConfig,
    /// No replanning once less than this remains of the horizon (s).
    pub min_horizon: f64,
    /// Plan a fixed window of this length (s) instead of the whole remaining motion: the new
    /// reference rejoins the one in force at the window's end (its position, velocity and
    /// acceleration there), and the cycle's objective is the task's at the window's end.
    /// `None`: the shrinking horizon to `t_f`.
    pub window: Option<f64>,
    /// What the cycles plan against: the tubes, or nominal constraints only.
    pub constraints: Constraints,
    /// Carry the sensitivity over: each cycle starts from the total `Π(t_k + T_r)` of the
    /// nominal closed loop on the executed references since `t = 0` (its state rows; the
    /// controller-state rows 0) instead of the `Π` of the latency from the measured state.
    /// [`Mpc::replan`] must then be called every period from `t = 0`.
    pub carry_sensitivity: bool,
    /// Back-off of the input limits in the cycles of [`Constraints::Tube`], per input (empty:
    /// none): they plan against `u_max,i − b_i` ([`Problem::with_input_back_off`]) while the
    /// plant is held to `u_max,i`. A margin for what the first-order tube does not cover: its
    /// linearisation error (as [`certify`](crate::eval::certify::certify) measures it) and a
    /// bounded disturbance the planner does not model. Nominal cycles never back off.
    pub back_off: Vec<f64>,
    /// Back-off of the lower input bounds, per input, when it differs from
    /// [`back_off`](Self::back_off) (empty: the same): for one-sided bounds such as a rotor's
    /// `[f_min, f_max]`, whose certification tightens each side by its own excess
    /// ([`Problem::with_input_back_off_sides`]).
    pub back_off_lower: Vec<f64>,
    /// The tracked outputs' states (`y = x[goal_states]`, one per output) of the goal cost;
    /// the first outputs only when the last are not states (the quadrotor's position, not its
    /// yaw).
    pub goal_states: Vec<usize>,
    /// Weight `w` of a terminal goal cost added to every cycle (0: none): `w ‖y(t_e) − y_e‖²`
    /// on the nominal rollout from the measured state, with `y = x[goal_states]` and `y_e`
    /// the reference's position at the cycle's end `t_e` ([`crate::task::Goal`]). With `Π = 0`
    /// at the measurement, the terminal kernel sees only what the parameters do from then on;
    /// the tracking error already there shows only in the nominal rollout's end, and this
    /// term lets the cycle correct it. The kernel `‖Π W Πᵀ‖` has the units of a squared
    /// output, so `w = 1` weighs the two alike.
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
    /// Deadline mode: each whole cycle (prediction, set-up, planning, the plan's re-check and
    /// the guard) ends within this many seconds of its start (`None`: the fixed budget of
    /// [`MpcSettings::planner`], whatever time it takes; deterministic). The planner gets
    /// what is left after the set-up, less a reserve for what follows it (the guard's score
    /// of the reference in force, taken before planning and timed, and the plan's re-check,
    /// timed on the last cycles), as its deadline ([`Planner::set_deadline`]), which stops it
    /// sampling mid-iteration; the best candidate so far is used if it passes the same exact
    /// checks (feasible on the generic path, the guard), else the reference in force is kept.
    /// [`PlannerConfig::max_iterations`] still caps the iterations (0: none). Planning time
    /// above the deadline is a [`CycleStats::deadline_missed`].
    pub deadline: Option<f64>,
}

impl MpcSettings {
    /// The planner of a cycle with the fixed budget of `samples × iterations` rollouts (the
    /// deadline is the budget): candidates drawn around the warm start with exploration
    /// scale `sigma`, no stall stop, the fastest exact scoring path ([`Path::Auto`]), no
    /// re-check of every candidate on the generic path; the rest [`PlannerConfig::default`].
    pub fn cycle_planner(samples: usize, iterations: usize, sigma: f64) -> PlannerConfig {
        PlannerConfig {
            samples,
            max_iterations: iterations,
            sigma0: sigma,
            stall_iterations: 0,
            path: Path::Auto,
            recheck_all: false,
            ..PlannerConfig::default()
        }
    }

    /// Grid steps per replanning period on `grid`.
    ///
    /// Errors: a period that is not positive ([`Error::OutOfRange`]) or not a multiple of the
    /// grid step ([`Error::StepDoesNotDivideHorizon`]).
    pub fn steps_per_period(&self, grid: &Grid) -> Result<usize> {
        if !(self.period.is_finite() && self.period > 0.0) {
            return Err(Error::OutOfRange {
                what: "replanning period (must be positive)",
                value: self.period,
            });
        }
        let per = (self.period / grid.ts).round() as usize;
        if per == 0 || (per as f64 * grid.ts - self.period).abs() > 1e-9 * self.period {
            return Err(Error::StepDoesNotDivideHorizon {
                tf: self.period,
                ts: grid.ts,
            });
        }
        Ok(per)
    }

    /// Check the settings against `problem`: the period ([`Self::steps_per_period`]), the
    /// planner ([`PlannerConfig::validate`]), the goal's states (one per output, each below
    /// `n_x`) and weight (finite, `≥ 0`).
    pub fn validate<Sys: ClosedLoop<NP>, const NP: usize>(
        &self,
        problem: &Problem<Sys, NP>,
    ) -> Result<()> {
        self.steps_per_period(problem.grid())?;
        if let Some(d) = self.deadline
            && !(d.is_finite() && d > 0.0)
        {
            return Err(Error::OutOfRange {
                what: "cycle deadline (s, must be positive and finite)",
                value: d,
            });
        }
        // in deadline mode the deadline is the planner's time budget (no iteration cap needed)
        let mut planner = self.planner.clone();
        if let Some(d) = self.deadline {
            planner.time_budget = Some(Duration::from_secs_f64(d));
        }
        planner.validate()?;
        let dims = problem.system().dims();
        for &s in &self.goal_states {
            if s >= dims.nx {
                return Err(Error::OutOfRange {
                    what: "output state index (must be below n_x)",
                    value: s as f64,
                });
            }
        }
        if self.goal_states.is_empty() || self.goal_states.len() > dims.ny {
            return Err(Error::DimensionMismatch {
                what: "output states (one per output, the first of them when an output is not a state)",
                expected: dims.ny,
                got: self.goal_states.len(),
            });
        }
        if !(self.goal_weight.is_finite() && self.goal_weight >= 0.0) {
            return Err(Error::OutOfRange {
                what: "goal weight (must be >= 0 and finite)",
                value: self.goal_weight,
            });
        }
        Ok(())
    }
}

/// One replanning cycle's statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleStats {
    /// Measurement time `t_k` (s).
    pub t_measure: f64,
    /// When its reference takes over, `t_k + T_r` (s).
    pub t_switch: f64,
    /// Wall time of the whole cycle: prediction, problem set-up, planning, plan selection
    /// (ms).
    pub planning_ms: f64,
    /// The planning time exceeded the deadline ([`MpcSettings::deadline`], else the period
    /// `T_r`).
    pub deadline_missed: bool,
    /// Rollouts spent.
    pub rollouts: usize,
    /// A feasible candidate was found.
    pub feasible: bool,
    /// The previous reference was kept: no feasible candidate, or (with
    /// [`MpcSettings::guard_switch`]) the plan was worse than it on the rest of the motion.
    pub kept_previous: bool,
    /// A feasible plan was refused by [`MpcSettings::guard_switch`] (so the previous
    /// reference was kept).
    pub guard_rejected: bool,
    /// The plan's objective on the cycle's problem.
    pub cost: f64,
    /// The plan's violation (0: feasible).
    pub violation: f64,
    /// The scoring path the cycle's planner used.
    pub path: Path,
}

/// What one call of [`Mpc::replan`] planned.
#[derive(Debug, Clone)]
pub struct Cycle<Sys, const NP: usize> {
    /// Its statistics.
    pub stats: CycleStats,
    /// The planned reference, in the cycle's local time (0 at [`CycleStats::t_switch`]). It is
    /// in force from `t_switch` on unless [`CycleStats::kept_previous`]; [`Mpc::reference`]
    /// has the schedule in force either way.
    pub plan: SplineReference,
    /// The cycle's problem (from the predicted state, with its goal term), on which `plan`
    /// was scored.
    pub problem: Problem<StartAt<Sys>, NP>,
}

impl<Sys: ClosedLoop<NP> + Clone, const NP: usize> Cycle<Sys, NP> {
    /// The plan's nominal rollout with sensitivity from the predicted state, and its tubes
    /// under `shapes` (a rollout: not part of the cycle's time).
    pub fn evaluate(&self, shapes: &[TubeShape]) -> Result<Evaluation<NP>> {
        self.problem.evaluate(&self.plan, shapes)
    }
    /// The plan's nominal rollout with sensitivity (from the predicted state; `Π` as at the
    /// start of the cycle), the trajectory of its hyperbox tube.
    pub fn tube(&self) -> Result<Trajectory<NP>> {
        Ok(self.evaluate(&[TubeShape::Hyperbox])?.trajectory)
    }
}

/// The online controller: the problem it plans on, its settings and its state (the schedule
/// of references in force, the warm affine model, the cycle count and seed, and with
/// [`MpcSettings::carry_sensitivity`] the nominal closed loop since `t = 0`). Module docs: the
/// loop.
#[derive(Debug, Clone)]
pub struct Mpc<Sys, const NP: usize> {
    /// The problem the cycles plan on (the input limits backed off for the tube cycles).
    problem: Problem<Sys, NP>,
    settings: MpcSettings,
    /// Grid steps per period.
    per: usize,
    seed: u64,
    /// The tangent the guard scores with: the cycles' fast paths' when there is one.
    guard_tangent: Tangent,
    schedule: Schedule,
    /// The previous cycle's affine model, rebased by the next one.
    model: Option<AffineModel<NP>>,
    cycles: u64,
    /// For carrying Π over: the nominal closed loop's state `z` and total sensitivity `Π`
    /// (state rows; the controller-state rows are not carried) at `carried_t`.
    carried: (Vec<f64>, Vec<f64>),
    carried_t: f64,
    /// Deadline mode: the reserve for the plan's re-check on the generic path (s), a
    /// decaying maximum of the last cycles' (`None` until the first cycle times it).
    recheck_s: Option<f64>,
    /// Deadline mode: the margin (s) the planner stops before what the timings predict, fed
    /// back from the cycles' lengths (what the timings do not see: the last block of
    /// candidates, the threads' wake-ups, the switch's bookkeeping).
    margin_s: Option<f64>,
}

impl<Sys: ClosedLoop<NP> + Clone, const NP: usize> Mpc<Sys, NP> {
    /// A controller for `problem` that tracks `initial` (a reference of the problem's family,
    /// from `t = 0`) until its first cycle; each cycle's planner is seeded by
    /// `mix(seed, cycle)`.
    ///
    /// Errors: settings [`MpcSettings::validate`] refuses; a back-off the problem refuses
    /// ([`Problem::with_input_back_off`]).
    pub fn new(
        problem: &Problem<Sys, NP>,
        settings: MpcSettings,
        initial: &SplineReference,
        seed: u64,
    ) -> Result<Self> {
        settings.validate(problem)?;
        let per = settings.steps_per_period(problem.grid())?;
        let tube = settings.constraints == Constraints::Tube;
        let planning = if tube && !settings.back_off_lower.is_empty() {
            let nu = problem.system().dims().nu;
            let upper = match settings.back_off.is_empty() {
                true => vec![0.0; nu],
                false => settings.back_off.clone(),
            };
            problem.with_input_back_off_sides(&settings.back_off_lower, &upper)?
        } else if tube && !settings.back_off.is_empty() {
            problem.with_input_back_off(&settings.back_off)?
        } else {
            problem.clone()
        };
        let sys = problem.system();
        let guard_tangent = if has_hand_tangent(sys) {
            Tangent::Hand
        } else {
            Tangent::Automatic
        };
        let dims = sys.dims();
        let (mut x0, mut xi0) = (vec![0.0; dims.nx], vec![0.0; dims.nxi]);
        sys.initial_state(&mut x0, &mut xi0);
        let nz = dims.nx + dims.nxi;
        let mut pi = vec![0.0; nz * NP];
        if !sys.initial_sensitivity(&mut pi) {
            pi.iter_mut().for_each(|v| *v = 0.0);
        }
        let z = x0.iter().chain(&xi0).copied().collect();
        let schedule = Schedule::tabled(initial.clone(), problem.grid().ts)?;
        Ok(Self {
            problem: planning,
            settings,
            per,
            seed,
            guard_tangent,
            schedule,
            model: None,
            cycles: 0,
            carried: (z, pi),
            carried_t: 0.0,
            recheck_s: None,
            margin_s: None,
        })
    }

    /// The schedule of references in force: what the plant tracks now and until the next
    /// switch.
    pub fn reference(&self) -> &Schedule {
        &self.schedule
    }

    /// The schedule of references executed and in force, giving up the controller.
    pub fn into_reference(self) -> Schedule {
        self.schedule
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// Cycles planned so far.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// One cycle (module docs): from the plant state `x` and controller state `xi` measured
    /// at `t` (a time of the problem's grid), plan the reference to track from `t + T_r` and
    /// switch the schedule to it (unless the plan is infeasible or the guard refuses it).
    /// `Ok(None)`: less than [`MpcSettings::min_horizon`] (or one grid step) remains after
    /// `t + T_r`, so there is nothing to replan and the schedule in force runs to `t_f`.
    ///
    /// Errors: `t` not a grid time ([`Error::OutOfRange`]; with
    /// [`MpcSettings::carry_sensitivity`] also a `t` that is not one period after the last
    /// cycle's, or 0), states of the wrong length ([`Error::DimensionMismatch`]), and what
    /// the cycle's problem, planner or scoring return.
    pub fn replan(&mut self, t: f64, x: &[f64], xi: &[f64]) -> Result<Option<Cycle<Sys, NP>>> {
        let g = *self.problem.grid();
        let sys = self.problem.system();
        let dims = sys.dims();
        check_len("measured plant state", dims.nx, x.len())?;
        check_len("measured controller state", dims.nxi, xi.len())?;
        let k = (t / g.ts).round();
        if !(t.is_finite() && t >= 0.0 && (k * g.ts - t).abs() <= 1e-9 * g.ts.max(t)) {
            return Err(Error::OutOfRange {
                what: "measurement time (must be a time of the problem's grid)",
                value: t,
            });
        }
        let per = self.per;
        let t_switch = g.time(k as usize + per);
        if g.tf - t_switch < self.settings.min_horizon.max(g.ts) {
            return Ok(None);
        }
        let cfg = &self.settings;
        if cfg.carry_sensitivity && (t - self.carried_t).abs() > 1e-9 * g.ts.max(t) {
            return Err(Error::OutOfRange {
                what: "measurement time (carrying the sensitivity, replan every period from 0)",
                value: t,
            });
        }
        let started = Instant::now();
        let nz = dims.nx + dims.nxi;
        // predict (x, ξ)(t_switch) and Π(t_switch) with the nominal closed loop on the
        // schedule, from the measured state with Π = 0 there
        let measured = StartAt {
            inner: sys.clone(),
            t0: t,
            x0: x.to_vec(),
            xi0: xi.to_vec(),
            pi0: Vec::new(),
        };
        let shifted = Shifted {
            schedule: &self.schedule,
            t0: t,
        };
        let pgrid = Grid::new(g.integrator, g.ts, per as f64 * g.ts)?;
        let pr = crate::closed_loop::rollout(&measured, &shifted, &pgrid)?;
        let xp = pr.x_at(per);
        let xip = &pr.xi[per * dims.nxi..(per + 1) * dims.nxi];
        let pi0 = if cfg.carry_sensitivity {
            // the total sensitivity at the switch: the nominal closed loop from t = 0
            let total = &mut self.carried;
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
            self.carried_t = t_switch;
            total.1.clone()
        } else {
            sensitivity_seed(&pr, per, nz)
        };
        let t_end = cfg.window.map_or(g.tf, |w| {
            let e = t_switch + w;
            if g.tf - e < cfg.min_horizon { g.tf } else { e }
        });
        let planning = &self.problem;
        let schedule = &self.schedule;
        let cycle = |t_end: f64, pi0: Vec<f64>| {
            let start = CycleStart {
                t_switch,
                t_end,
                x0: xp,
                xi0: xip,
                pi0,
            };
            let pb = cycle_problem(planning, cfg.constraints, schedule, start)?;
            with_goal(pb, &cfg.goal_states, cfg.goal_weight)
        };
        let pb = cycle(t_end, pi0.clone())?;
        let t_end = t_switch + pb.grid().tf;
        let warm_curve = schedule.piece(t_switch, t_end, pb.family().basis())?;
        let warm = pb.family().free_of(&warm_curve)?;
        // the reference in force after a window, to rejoin
        let after = (t_end < g.tf - 0.5 * g.ts)
            .then(|| schedule.piece(t_end, g.tf, planning.family().basis()))
            .transpose()?;
        let mut pcfg = cfg.planner.clone();
        pcfg.seed = mix(self.seed, self.cycles);
        // the problem the guard scores the switch on: the rest of the motion, to t_f
        let whole = (cfg.guard_switch && t_end < g.tf - 0.5 * g.ts)
            .then(|| cycle(g.tf, pi0.clone()))
            .transpose()?;
        let full = whole.as_ref().unwrap_or(&pb);
        let guard_score = |s: &Schedule| {
            let r = Shifted {
                schedule: s,
                t0: t_switch,
            };
            crate::scoring::evaluate_reference(
                full,
                cfg.planner.shape,
                cfg.planner.penalty,
                &r,
                self.guard_tangent,
            )
        };
        let deadline = cfg.deadline.map(|d| started + Duration::from_secs_f64(d));
        if let Some(d) = cfg.deadline {
            // the planner's own budget can be no longer than the cycle (and is then never 0)
            let d = Duration::from_secs_f64(d);
            pcfg.time_budget = Some(pcfg.time_budget.map_or(d, |t| t.min(d)));
        }
        // deadline mode: the guard's score of the reference in force is taken now, and timed
        // (the plan's own costs as much); the re-check's reserve is timed on the first cycle
        let mut old_score = None;
        let mut reserve = Duration::ZERO;
        if deadline.is_some() {
            if cfg.guard_switch {
                let t0 = Instant::now();
                old_score = Some(guard_score(schedule)?);
                reserve += t0.elapsed();
            }
            let recheck = match self.recheck_s {
                Some(r) => r,
                None => {
                    let t0 = Instant::now();
                    let mut scratch = crate::scoring::Scratch::new(&pb)?;
                    crate::scoring::evaluate(&pb, pcfg.shape, pcfg.penalty, &warm, &mut scratch);
                    t0.elapsed().as_secs_f64()
                }
            };
            self.recheck_s = Some(recheck);
            let margin = *self
                .margin_s
                .get_or_insert(MARGIN_MIN * cfg.deadline.unwrap_or(0.0));
            reserve = (reserve + Duration::from_secs_f64(recheck)).mul_f64(1.2)
                + Duration::from_secs_f64(margin);
        }
        // the planner stops sampling at the deadline less the reserve
        let stop_at = deadline.map(|d| d.checked_sub(reserve).unwrap_or(started));
        let mut res = None;
        let mut model = None;
        if stop_at.is_none_or(|s| Instant::now() < s) {
            // a fixed window keeps the affine model's columns: rebase the last one
            let scorer = Scorer::reusing(&pb, pcfg.path, self.model.as_ref())?;
            let mut planner = Planner::with_scorer(scorer, pcfg)?;
            planner.reset(&warm)?;
            planner.set_deadline(stop_at);
            let stop = loop {
                if let Some(stop) = planner.stop_reason() {
                    break stop;
                }
                planner.step(&mut NoObserver)?;
            };
            let t0 = Instant::now();
            res = Some(planner.result(stop)?);
            if let Some(r) = &mut self.recheck_s {
                *r = t0.elapsed().as_secs_f64().max(0.9 * *r);
            }
            model = planner.scorer().affine_model().cloned();
        }
        let feasible = res.as_ref().is_some_and(|r| r.feasible);
        let mut next = schedule.clone();
        if let Some(r) = res.as_ref().filter(|r| r.feasible) {
            next.push(t_switch, tabled(r.reference.clone(), g.ts)?)?;
            if let Some(rest) = after {
                next.push(t_end, rest)?;
            }
        }
        // the guard: the switch must not make the rest of the motion, to t_f, worse than
        // the reference in force (both scored from the same predicted state)
        let accepted = feasible
            && (!cfg.guard_switch || {
                let (new, old) = match old_score {
                    Some(old) => (guard_score(&next), Ok(old)),
                    None => rayon::join(|| guard_score(&next), || guard_score(schedule)),
                };
                let (new, old) = (new?, old?);
                new.feasible() && (!old.feasible() || new.objective <= old.objective)
            });
        let planning_ms = started.elapsed().as_secs_f64() * 1e3;
        if let (Some(d), Some(m)) = (cfg.deadline, &mut self.margin_s) {
            // feedback on the cycle's end: a late cycle moves the planner's stop earlier by
            // its lateness, an early one later by a tenth of its earliness
            let late = planning_ms * 1e-3 - TARGET * d;
            let step = if late > 0.0 { late } else { 0.1 * late };
            *m = (*m + step).clamp(MARGIN_MIN * d, 0.5 * d);
        }
        // without a plan (no time left to plan) the warm start is what the cycle has
        let plan = match &res {
            Some(r) => r.reference.clone(),
            None => pb.family().curve(&warm)?,
        };
        let stats = CycleStats {
            t_measure: t,
            t_switch,
            planning_ms,
            deadline_missed: planning_ms > cfg.deadline.unwrap_or(cfg.period) * 1e3,
            rollouts: res.as_ref().map_or(0, |r| r.rollouts),
            feasible,
            kept_previous: !accepted,
            guard_rejected: feasible && !accepted,
            cost: res.as_ref().map_or(f64::INFINITY, |r| r.score.objective),
            violation: res.as_ref().map_or(f64::INFINITY, |r| r.score.violation),
            path: res.as_ref().map_or(cfg.planner.path, |r| r.path),
        };
        if accepted {
            self.schedule = next;
        }
        if model.is_some() {
            self.model = model;
        }
        self.cycles += 1;
        Ok(Some(Cycle {
            stats,
            plan,
            problem: pb,
        }))
    }
}

/// Deadline mode: where a cycle aims to end, as a fraction of the deadline.
const TARGET: f64 = 0.95;
/// Deadline mode: the least margin, as a fraction of the deadline.
const MARGIN_MIN: f64 = 0.02;

/// `Π` of sample `k` of `tr` as a [`StartAt::pi0`] seed (row-major `n_z × NP`): the state
/// rows, the controller-state rows 0.
fn sensitivity_seed<const NP: usize>(tr: &Trajectory<NP>, k: usize, nz: usize) -> Vec<f64> {
    let mut v: Vec<f64> = tr.pi_at(k).iter().flatten().copied().collect();
    v.resize(nz * NP, 0.0);
    v
}
