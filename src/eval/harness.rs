//! The closed-loop harness: true plants (parameters drawn in the box and its vertices, with
//! disturbances the controller never sees) simulated on the problem's grid, each driven by
//! its own online controller ([`Mpc`]) that it calls every period as a robot would: measure
//! `(x, ξ)(t_k)`, [`Mpc::replan`], track the returned schedule.
//!
//! [`run_plants`] runs the loop for each true plant of a [`PlantSet`] in parallel across
//! plants, deterministic for a seed (each plant has its own random stream, each cycle's
//! planner is seeded by `(seed, plant, cycle)`), and reports per plant ([`PlantOutcome`]) and
//! per cycle ([`CycleStats`]). Disturbances ([`Disturbance`]) act on the true plant only: an
//! input pulse (a force on the mass) and a step in the parameters (a payload picked up).
//! [`run_modes`] compares the three [`Mode`]s on the same plants, starting from the offline
//! plans of [`offline_plans`]; [`crate::eval::stats`] summarises them.

use std::time::{Duration, Instant};

use crate::closed_loop::{ClosedLoop, Dims, Grid, Integrator, RefPoint, Trajectory};
use crate::error::{Error, Result, check_finite, check_len};
use crate::eval::certify::{Certification, CertifyConfig, certify_bounds};
use crate::eval::stats::{median, quantile};
use crate::online::{Constraints, CycleStats, Mpc, MpcSettings, Schedule, nominal_problem};
use crate::planner::{NoObserver, PlanResult, Planner, PlannerConfig};
use crate::problem::Problem;
use crate::reference::{Reference, SplineReference};
use crate::seed::mix;
use crate::task::Obstacles;
use crate::tube::TubeShape;
use rayon::prelude::*;
use serde_json::{Value, json};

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
    /// What the mode's controller plans against (`None`: no controller, offline).
    pub fn constraints(self) -> Option<Constraints> {
        match self {
            Mode::Offline => None,
            Mode::Nominal => Some(Constraints::Nominal),
            Mode::Tube => Some(Constraints::Tube),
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
    /// A pulse on the state's rate `(start, duration, a)`: the plant's `ẋ` gets `+ a` (one
    /// entry per state) over `[start, start + duration)`. A force `F` on a body of mass `m` is
    /// `F/m` on its velocity states: a wind gust on the quadrotor.
    pub rate: Option<(f64, f64, Vec<f64>)>,
}

impl<const NP: usize> Disturbance<NP> {
    fn validate(&self, nu: usize, nx: usize) -> Result<()> {
        if let Some((t, d, a)) = &self.rate {
            check_len("state-rate pulse", nx, a.len())?;
            check_finite("state-rate pulse", &[*t, *d])?;
            check_finite("state-rate pulse", a)?;
        }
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

/// Settings of the harness: the controller's, and what the harness simulates and reports.
#[derive(Debug, Clone, PartialEq)]
pub struct HarnessConfig<const NP: usize> {
    /// The controller of every online plant; its [`MpcSettings::constraints`] is set by the
    /// mode ([`Mode::constraints`]). Its [`MpcSettings::goal_states`] are the tracked
    /// outputs' states of every mode, offline included: the final error and the recorded
    /// outputs are taken on them.
    pub controller: MpcSettings,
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
    /// Keep each cycle's planned reference and its rollout with sensitivity
    /// ([`PlantOutcome::plans`]), for recording; costly, meant for one showcased plant.
    pub keep_plans: bool,
}

impl<const NP: usize> HarnessConfig<NP> {
    /// `controller` on plants whose final error is taken on its goal states: no obstacles,
    /// no disturbance, no saturation, one plant at a time, no plans kept.
    pub fn new(controller: MpcSettings) -> Self {
        Self {
            controller,
            obstacles: Vec::new(),
            disturbance: Disturbance::default(),
            saturate: false,
            plant_threads: 1,
            keep_plans: false,
        }
    }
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
    /// `max_{t,i} max(u_i − upper_i, lower_i − u_i)₊` (0: within the limits; for symmetric
    /// limits `(|u_i| − u_max,i)₊`).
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
    pub cycles: Vec<CycleStats>,
    /// With [`HarnessConfig::keep_plans`], per cycle: the planned reference (local time) and
    /// its nominal rollout with sensitivity (from the predicted state, [`crate::online::Cycle::tube`]);
    /// empty otherwise.
    pub plans: Vec<(SplineReference, Trajectory<NP>)>,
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

/// The input bounds of the problem, `(lower, upper)` (`∓∞` where none).
fn limits_of<Sys: ClosedLoop<NP>, const NP: usize>(pb: &Problem<Sys, NP>) -> (Vec<f64>, Vec<f64>) {
    let nu = pb.system().dims().nu;
    match pb.input_limits() {
        Some(l) => (l.0.lower().to_vec(), l.0.upper().to_vec()),
        None => (vec![f64::NEG_INFINITY; nu], vec![f64::INFINITY; nu]),
    }
}

/// The true closed loop, one step at a time (Euler or RK4 on the grid step, the reference of
/// the schedule, the plant with parameters `p` and the input pulse `d` added to the commanded
/// input).
struct TrueLoop<'a, Sys, const NP: usize> {
    sys: &'a Sys,
    dims: Dims,
    ts: f64,
    integrator: Integrator,
    limits: Option<(&'a [f64], &'a [f64])>,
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
    fn new(sys: &'a Sys, grid: &Grid, limits: Option<(&'a [f64], &'a [f64])>) -> Self {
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
        (pulse, rate): (Option<&[f64]>, Option<&[f64]>),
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
        if let Some((lo, hi)) = self.limits {
            for ((v, &l), &h) in self.up.iter_mut().zip(lo).zip(hi) {
                *v = v.clamp(l, h);
            }
        }
        if let Some(d) = pulse {
            for (v, &e) in self.up.iter_mut().zip(d) {
                *v += e;
            }
        }
        let (dx, dxi) = self.k[slot].split_at_mut(nx);
        self.sys.plant(x, &self.up, p, dx);
        if let Some(a) = rate {
            for (v, &e) in dx.iter_mut().zip(a) {
                *v += e;
            }
        }
        self.sys.controller_state(t, xi, x, &rp, dxi);
    }

    /// Advance `z` from `t` by one step; returns the commanded input at `t`.
    fn step<'d>(
        &mut self,
        t: f64,
        z: &mut [f64],
        r: &dyn Reference,
        p: &[f64; NP],
        pulse: impl Fn(f64) -> (Option<&'d [f64]>, Option<&'d [f64]>),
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

/// What drives a true plant: the offline plan's schedule, or an online controller.
enum Driver<Sys, const NP: usize> {
    Offline(Schedule),
    Online(Box<Mpc<Sys, NP>>),
}

/// What one plant's loop recorded, for [`finish_outcome`].
struct Run<const NP: usize> {
    schedule: Schedule,
    cycles: Vec<CycleStats>,
    plans: Vec<(SplineReference, Trajectory<NP>)>,
    t: Vec<f64>,
    x: Vec<f64>,
    u: Vec<f64>,
}

/// Run one true plant with parameters `p` through `mode`, starting on `initial` (the offline
/// plan of the mode) and, online, calling its controller every period (module docs).
///
/// `plant_seed` seeds the controller ([`Mpc::new`]: its cycles' planners use
/// `mix(plant_seed, cycle)`).
pub fn run_plant<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    mode: Mode,
    initial: &SplineReference,
    p: [f64; NP],
    cfg: &HarnessConfig<NP>,
    plant_seed: u64,
) -> Result<PlantOutcome<NP>> {
    let sys = problem.system();
    let dims = sys.dims();
    let g = *problem.grid();
    let settings = MpcSettings {
        constraints: mode.constraints().unwrap_or(Constraints::Tube),
        ..cfg.controller.clone()
    };
    let per = settings.steps_per_period(&g)?;
    cfg.disturbance.validate(dims.nu, dims.nx)?;
    // (the goal states, on which the final error is taken, included)
    settings.validate(problem)?;
    let limits = limits_of(problem);
    let sat = cfg
        .saturate
        .then_some((limits.0.as_slice(), limits.1.as_slice()));
    let mut tl = TrueLoop::<Sys, NP>::new(sys, &g, sat);
    let (mut x0, mut xi0) = (vec![0.0; dims.nx], vec![0.0; dims.nxi]);
    sys.initial_state(&mut x0, &mut xi0);
    let mut z: Vec<f64> = x0.iter().chain(&xi0).copied().collect();
    // the robot's controller, or the offline plan's schedule
    let mut driver = match mode {
        Mode::Offline => Driver::Offline(Schedule::tabled(initial.clone(), g.ts)?),
        _ => Driver::Online(Box::new(Mpc::new(problem, settings, initial, plant_seed)?)),
    };
    fn window(w: &Option<(f64, f64, Vec<f64>)>, t: f64) -> Option<&[f64]> {
        w.as_ref()
            .and_then(|(s, d, v)| (t >= *s && t < s + d).then_some(v.as_slice()))
    }
    let pulse = |t: f64| {
        (
            window(&cfg.disturbance.pulse, t),
            window(&cfg.disturbance.rate, t),
        )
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
    let (mut cycles, mut plans) = (Vec::new(), Vec::new());
    for i in 0..n {
        let t = g.time(i);
        // a cycle: measure at t, the controller plans for t + T_r
        if let Driver::Online(m) = &mut driver
            && i % per == 0
            && let Some(c) = m.replan(t, &z[..dims.nx], &z[dims.nx..])?
        {
            if cfg.keep_plans {
                let tube = c.tube()?;
                plans.push((c.plan, tube));
            }
            cycles.push(c.stats);
        }
        let schedule = match &driver {
            Driver::Online(m) => m.reference(),
            Driver::Offline(s) => s,
        };
        xs.extend_from_slice(&z[..dims.nx]);
        ts_out.push(t);
        let pi = params(t);
        tl.step(t, &mut z, schedule, &pi, pulse, &mut u);
        us.extend_from_slice(&u);
        if !(z.iter().all(|v| v.is_finite()) && u.iter().all(|v| v.is_finite())) {
            return Err(Error::Diverged { sample: i });
        }
    }
    let schedule = match driver {
        Driver::Online(m) => m.into_reference(),
        Driver::Offline(s) => s,
    };
    let run = Run {
        schedule,
        cycles,
        plans,
        t: ts_out,
        x: xs,
        u: us,
    };
    finish_outcome(problem, cfg, p, &limits, run)
}

fn finish_outcome<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    cfg: &HarnessConfig<NP>,
    p: [f64; NP],
    (lower, upper): &(Vec<f64>, Vec<f64>),
    run: Run<NP>,
) -> Result<PlantOutcome<NP>> {
    let Run {
        schedule,
        cycles,
        plans,
        t,
        x,
        u,
    } = run;
    let x_final = &x[x.len() - problem.system().dims().nx..];
    let dims = problem.system().dims();
    let mut peak_u = vec![0.0f64; dims.nu];
    let mut limit_excess = 0.0f64;
    for row in u.chunks(dims.nu) {
        for (c, (m, v)) in peak_u.iter_mut().zip(row).enumerate() {
            *m = m.max(v.abs());
            limit_excess = limit_excess.max(v - upper[c]).max(lower[c] - v);
        }
    }
    let mut obstacle_distance = f64::INFINITY;
    for o in &cfg.obstacles {
        for row in x.chunks(dims.nx) {
            let q = o.position.map(|s| row[s]);
            obstacle_distance = obstacle_distance.min(o.distance(&q, &[0.0; 3]));
        }
    }
    let (_, end) = problem.family().boundaries();
    let final_error = cfg
        .controller
        .goal_states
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
        plans,
        schedule,
        t,
        x,
        u,
    })
}

/// Run every plant of `plants` through `mode` (module docs), in parallel across plants
/// ([`HarnessConfig::plant_threads`]); plant `j` uses the stream `mix(seed, j)`. The results
/// are in plant order and do not depend on the number of threads.
///
/// `initial` is the mode's reference at `t = 0`: the offline robust plan for [`Mode::Offline`]
/// and [`Mode::Tube`], the offline nominal plan for [`Mode::Nominal`].
pub fn run_plants<Sys: ClosedLoop<NP> + Clone + Send, const NP: usize>(
    problem: &Problem<Sys, NP>,
    mode: Mode,
    initial: &SplineReference,
    plants: &PlantSet<NP>,
    cfg: &HarnessConfig<NP>,
    seed: u64,
) -> Result<Vec<PlantOutcome<NP>>> {
    cfg.controller.validate(problem)?;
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

/// The offline plans the modes start from, and the back-off of the tube controller's cycles
/// ([`MpcSettings::back_off`]); made by [`offline_plans`].
#[derive(Debug, Clone)]
pub struct OfflinePlans {
    /// The robust plan (certified, when asked): the start of [`Mode::Offline`] and
    /// [`Mode::Tube`].
    pub robust: PlanResult,
    /// The nominal plan (every tube radius zero): the start of [`Mode::Nominal`].
    pub nominal: PlanResult,
    /// The tube cycles' back-off per input (of the upper bounds, when it differs by side).
    pub back_off: Vec<f64>,
    /// The tube cycles' back-off of the lower bounds per input (equal to
    /// [`back_off`](Self::back_off) for symmetric limits; [`MpcSettings::back_off_lower`]).
    pub back_off_lower: Vec<f64>,
    /// The certification of the robust plan.
    pub certification: Option<Certification>,
    /// With a certification: the robust plan before it, on the first-order tubes.
    pub first_order: Option<PlanResult>,
    /// Wall time of the two plans.
    pub planning_wall: Duration,
    /// Wall time of the certification.
    pub certification_wall: Option<Duration>,
}

impl OfflinePlans {
    /// The mode's reference at `t = 0`: the nominal plan for [`Mode::Nominal`], else the
    /// robust plan.
    pub fn initial(&self, mode: Mode) -> &SplineReference {
        if mode == Mode::Nominal {
            &self.nominal.reference
        } else {
            &self.robust.reference
        }
    }
}

/// The offline plans of a comparison: each by `iterations` iterations of 64 candidates,
/// seeded by `seed`.
///
/// The robust plan is made on `pb` with its input limits backed off by `disturbance` (per
/// input: what an unmodelled disturbance can add to `u`) and, with `certify_plan`, certified
/// against the first-order tube's linearisation error ([`certify_bounds`]: the true closed
/// loop at the box's vertices and fresh draws, without the disturbance); the back-off is then
/// `disturbance` plus the certification's tightening, per side ([`OfflinePlans::back_off`] and
/// [`OfflinePlans::back_off_lower`]). The nominal plan is made on `pb` with
/// every tube radius zero ([`nominal_problem`]) and no back-off.
///
/// Errors: those of the planner and of [`certify_bounds`]; certification of a problem
/// without input limits ([`Error::Unsupported`]).
pub fn offline_plans<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    pb: &Problem<Sys, NP>,
    disturbance: &[f64],
    certify_plan: bool,
    iterations: usize,
    seed: u64,
) -> Result<OfflinePlans> {
    let cfg = PlannerConfig {
        samples: 64,
        max_iterations: iterations,
        seed,
        ..PlannerConfig::default()
    };
    let nominal_pb = nominal_problem(pb)?;
    let robust_pb = pb.with_input_back_off(disturbance)?;
    let t0 = Instant::now();
    let mut robust = Planner::new(&robust_pb, cfg.clone())?.optimise(&mut NoObserver)?;
    let nominal = Planner::new(&nominal_pb, cfg)?.optimise(&mut NoObserver)?;
    let planning_wall = t0.elapsed();
    let mut back_off = disturbance.to_vec();
    let mut back_off_lower = disturbance.to_vec();
    let (mut certification, mut certification_wall, mut first_order) = (None, None, None);
    if certify_plan {
        let t0 = Instant::now();
        let limits = robust_pb
            .input_limits()
            .ok_or(Error::Unsupported {
                what: "certification without input limits",
            })?
            .0
            .clone();
        let cc = CertifyConfig {
            seed,
            ..CertifyConfig::default()
        };
        let (certified, c) =
            certify_bounds(&robust_pb, &robust, &limits, TubeShape::Hyperbox, &cc)?;
        certification_wall = Some(t0.elapsed());
        // per side: an excess over the upper bound backs off only the upper bound
        for (b, t) in back_off.iter_mut().zip(&c.tightening_upper) {
            *b += t;
        }
        for (b, t) in back_off_lower.iter_mut().zip(&c.tightening_lower) {
            *b += t;
        }
        first_order = Some(std::mem::replace(&mut robust, certified));
        certification = Some(c);
    }
    Ok(OfflinePlans {
        robust,
        nominal,
        back_off,
        back_off_lower,
        certification,
        first_order,
        planning_wall,
        certification_wall,
    })
}

/// A comparison of the three modes on the same plants ([`run_modes`]).
#[derive(Debug, Clone, Copy)]
pub struct Comparison<'a, Sys, const NP: usize> {
    /// The problem.
    pub problem: &'a Problem<Sys, NP>,
    /// The offline plans the modes start from.
    pub plans: &'a OfflinePlans,
    /// The true plants.
    pub plants: &'a PlantSet<NP>,
    /// The harness's and the controller's settings.
    pub config: &'a HarnessConfig<NP>,
    /// Plant `j` uses the stream `mix(seed, j)`.
    pub seed: u64,
    /// A plant run once more in each mode with its plans kept ([`HarnessConfig::keep_plans`]),
    /// for recording ([`ModeRun::shown`]); `None`: none.
    pub shown: Option<usize>,
}

/// One mode of a [`Comparison`].
#[derive(Debug, Clone)]
pub struct ModeRun<const NP: usize> {
    /// The mode.
    pub mode: Mode,
    /// Its summary over all plants (strict limits: tolerance 0).
    pub summary: ModeSummary,
    /// Wall time of its plants and summary.
    pub wall: Duration,
    /// [`Comparison::shown`]'s plant through the mode, its plans kept.
    pub shown: Option<PlantOutcome<NP>>,
}

/// The modes of a [`Comparison`] in [`Mode::ALL`]'s order.
#[derive(Debug, Clone)]
pub struct ModeRows<const NP: usize> {
    /// One per mode.
    pub runs: Vec<ModeRun<NP>>,
}

impl<const NP: usize> ModeRows<NP> {
    /// An object with one [`ModeSummary::to_json`] per mode, keyed by [`Mode::name`] (the
    /// `offline`, `nominal` and `tube` entries of the online examples' summaries).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::Value::Object(
            self.runs
                .iter()
                .map(|r| (r.mode.name().to_string(), r.summary.to_json()))
                .collect(),
        )
    }
}

/// Run every plant through the three modes ([`run_plants`]; offline and tube from the robust
/// plan, nominal from the nominal one), and [`Comparison::shown`]'s plant once more per mode
/// with its plans kept; `each` sees every mode as soon as it has run (to report or record
/// it) and can stop the comparison with an error.
pub fn run_modes<Sys: ClosedLoop<NP> + Clone + Send, const NP: usize>(
    c: &Comparison<'_, Sys, NP>,
    mut each: impl FnMut(&ModeRun<NP>) -> Result<()>,
) -> Result<ModeRows<NP>> {
    let mut runs = Vec::with_capacity(Mode::ALL.len());
    for mode in Mode::ALL {
        let initial = c.plans.initial(mode);
        let t = Instant::now();
        let out = run_plants(c.problem, mode, initial, c.plants, c.config, c.seed)?;
        let summary = summarise(&out, &c.config.controller, 0.0);
        let wall = t.elapsed();
        let shown = c
            .shown
            .map(|j| {
                let parameters = *c.plants.parameters.get(j).ok_or(Error::OutOfRange {
                    what: "shown plant (must be below the number of plants)",
                    value: j as f64,
                })?;
                let keep = HarnessConfig {
                    keep_plans: true,
                    ..c.config.clone()
                };
                let mut o = run_plant(
                    c.problem,
                    mode,
                    initial,
                    parameters,
                    &keep,
                    mix(c.seed, j as u64),
                )?;
                o.vertex = c.plants.vertex[j];
                Ok(o)
            })
            .transpose()?;
        let run = ModeRun {
            mode,
            summary,
            wall,
            shown,
        };
        each(&run)?;
        runs.push(run);
    }
    Ok(ModeRows { runs })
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
    /// The harness reported obstacle clearances (some plant's
    /// [`PlantOutcome::obstacle_distance`] is finite).
    pub obstacles: bool,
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
    /// The cycles' deadline (s) in deadline mode ([`MpcSettings::deadline`]), `None` with the
    /// fixed budget.
    pub deadline: Option<f64>,
    /// Rollouts of the 1 % of cycles that achieved the fewest (the first percentile) and the
    /// fewest of any cycle: what a deadline left the planner.
    pub rollouts_p1_min: (f64, f64),
    /// Cycles in all.
    pub cycles: usize,
    /// Cycles whose planning time exceeded the deadline (the period with the fixed budget).
    pub deadline_misses: usize,
    /// Cycles that kept the previous reference (no feasible plan, or refused by the guard).
    pub kept_previous: usize,
    /// Of those, cycles whose feasible plan the guard refused
    /// ([`MpcSettings::guard_switch`](crate::online::MpcSettings::guard_switch)).
    pub guard_rejected: usize,
}

impl ModeSummary {
    /// The summary as JSON (one mode's entry in the online examples'
    /// `logs/mpc_*.summary.json`): every count and figure, the median and max pairs as
    /// `{"median", "max"}`, the cycle times as `{"p50", "p99", "max"}` (non-finite values,
    /// as without cycles, as `null`), in deadline mode `deadline_ms` and the rollouts per cycle
    /// as `{"p50", "p1", "min"}` (else their median), and `obstacle_hits` and
    /// `worst_penetration` only when [`Self::obstacles`].
    pub fn to_json(&self) -> Value {
        let mut v = json!({
            "plants": self.plants,
            "limit_violations": self.limit_violations,
            "worst_limit_excess": self.worst_limit_excess,
            "final_error": {"median": self.final_error.0, "max": self.final_error.1},
            "cost": {"median": self.cost.0, "max": self.cost.1},
            "cycle_ms": {
                "p50": finite_or_null(self.cycle_ms.0),
                "p99": finite_or_null(self.cycle_ms.1),
                "max": finite_or_null(self.cycle_ms.2),
            },
            "rollouts_per_cycle": finite_or_null(self.rollouts_per_cycle),
            "cycles": self.cycles,
            "deadline_misses": self.deadline_misses,
            "kept_previous": self.kept_previous,
            "guard_rejected": self.guard_rejected,
        });
        if let Some(d) = self.deadline {
            v["deadline_ms"] = json!(d * 1e3);
            v["rollouts_per_cycle"] = json!({
                "p50": finite_or_null(self.rollouts_per_cycle),
                "p1": finite_or_null(self.rollouts_p1_min.0),
                "min": finite_or_null(self.rollouts_p1_min.1),
            });
        }
        if self.obstacles {
            v["obstacle_hits"] = json!(self.obstacle_hits);
            v["worst_penetration"] = json!(self.worst_penetration);
        }
        v
    }
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// Summarise `outcomes` of a controller with `settings` (the limits of `tolerance` above: an
/// excess at most `tolerance` is not counted as a violation, 0 for the strict count; a cycle
/// longer than the deadline, or without one the period, is a deadline miss).
pub fn summarise<const NP: usize>(
    outcomes: &[PlantOutcome<NP>],
    settings: &MpcSettings,
    tolerance: f64,
) -> ModeSummary {
    let limit_ms = settings.deadline.unwrap_or(settings.period) * 1e3;
    let cyc: Vec<&CycleStats> = outcomes.iter().flat_map(|o| &o.cycles).collect();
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
        obstacles: outcomes.iter().any(|o| o.obstacle_distance.is_finite()),
        obstacle_hits: outcomes
            .iter()
            .filter(|o| o.obstacle_distance < 0.0)
            .count(),
        worst_penetration: outcomes
            .iter()
            .map(|o| (-o.obstacle_distance).max(0.0))
            .fold(0.0, f64::max),
        final_error: (median(&fe), fe.iter().copied().fold(0.0, f64::max)),
        cost: (median(&cost), cost.iter().copied().fold(0.0, f64::max)),
        cycle_ms: (
            median(&ms),
            quantile(&ms, 0.99),
            ms.iter().copied().fold(f64::NAN, f64::max),
        ),
        rollouts_per_cycle: median(&ro),
        deadline: settings.deadline,
        rollouts_p1_min: (
            quantile(&ro, 0.01),
            ro.iter().copied().fold(f64::NAN, f64::min),
        ),
        cycles: cyc.len(),
        deadline_misses: ms.iter().filter(|&&m| m > limit_ms).count(),
        kept_previous: cyc.iter().filter(|c| c.kept_previous).count(),
        guard_rejected: cyc.iter().filter(|c| c.guard_rejected).count(),
    }
}
