//! Shared pieces of the examples: flag types, the progress bar, tables and summary JSON.
#![allow(dead_code)]

use indicatif::{ProgressBar, ProgressStyle};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sensitivity_tubes::montecarlo::{Report, mix};
use sensitivity_tubes::planner::{IterationView, Observer};
use sensitivity_tubes::systems::ur::UrProblem;
use sensitivity_tubes::{Error, Evaluation, Integrator, SplineReference, TubeShape};
use serde_json::{Value, json};
use std::process::ExitCode;

/// `--tube` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum TubeArg {
    /// Exact hyperbox (eq. 8).
    Box,
    /// Superquadric of order `--k`.
    Superquadric,
    /// Ellipsoid (eq. 9).
    Ellipsoid,
}

impl TubeArg {
    pub fn shape(self, k: f64) -> Result<TubeShape, sensitivity_tubes::Error> {
        match self {
            TubeArg::Box => Ok(TubeShape::Hyperbox),
            TubeArg::Ellipsoid => Ok(TubeShape::Ellipsoid),
            TubeArg::Superquadric => TubeShape::superquadric(k),
        }
    }
}

/// `--integrator` values.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum IntegratorArg {
    /// Forward Euler in the paper's ordering.
    Euler,
    /// Classical Runge–Kutta 4.
    Rk4,
}

impl From<IntegratorArg> for Integrator {
    fn from(a: IntegratorArg) -> Self {
        match a {
            IntegratorArg::Euler => Integrator::Euler,
            IntegratorArg::Rk4 => Integrator::Rk4,
        }
    }
}

/// `--path` values: how candidates are scored (`planner::Path`; all exact).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum PathArg {
    /// The fastest path the problem supports.
    Auto,
    /// Forward-mode AD rollouts (the oracle).
    Generic,
    /// The system's hand-written tangent (DESIGN §9.5), one candidate at a time.
    Hand,
    /// The hand-written tangent on 8 candidates at once (SIMD lanes).
    Lanes,
    /// Superposition (closed loops affine in the reference).
    Affine,
}

impl From<PathArg> for sensitivity_tubes::planner::Path {
    fn from(a: PathArg) -> Self {
        use sensitivity_tubes::planner::Path;
        match a {
            PathArg::Auto => Path::Auto,
            PathArg::Generic => Path::Generic,
            PathArg::Hand => Path::Hand,
            PathArg::Lanes => Path::Lanes,
            PathArg::Affine => Path::Affine,
        }
    }
}

/// `--model` values of the arm examples.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelArg {
    /// The real UR10e (UR-published masses, CoMs and inertia tensors), rated torques.
    Ur10e,
    /// The authors' point-mass UR5e, rated torques.
    Ur5ePaper,
}

impl ModelArg {
    /// The arm problem (±20 % masses, 5 ms, 201 samples) with this model and its rated
    /// torques as limits.
    pub fn problem(self, integrator: Integrator) -> Result<UrProblem, Error> {
        match self {
            ModelArg::Ur10e => UrProblem::ur10e(integrator),
            ModelArg::Ur5ePaper => UrProblem::ur5e_paper(integrator),
        }
    }
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ModelArg::Ur10e => "ur10e",
            ModelArg::Ur5ePaper => "ur5e-paper",
        }
    }
}

/// Settings of the random reference generator shared by `tube_ratio` and `campaign`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RandomReferenceConfig {
    /// Accepted references wanted.
    pub count: usize,
    /// Seed; candidate `j` draws from its own stream `mix(seed, j)`.
    pub seed: u64,
    /// Standard deviation of the Gaussian perturbation of the free control points (rad).
    pub sigma: f64,
    /// Give up after `count * max_attempts_per_reference` candidates.
    pub max_attempts_per_reference: usize,
}

impl RandomReferenceConfig {
    /// `count` references with seed `seed`, `σ = 0.25 rad`, up to 50 candidates per accepted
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
pub struct RandomReference {
    /// Index of the candidate it came from (its random stream).
    pub candidate: usize,
    /// The reference.
    pub reference: SplineReference,
    /// Rollout with sensitivity (`Θ` rows in `evaluation.trajectory.theta`).
    pub evaluation: Evaluation<6>,
}

/// What the generator did.
pub struct RandomReferences {
    /// The accepted references, in candidate order.
    pub accepted: Vec<RandomReference>,
    /// Candidates drawn in all.
    pub candidates: usize,
    /// Rejected because the nominal torque exceeded the rated effort on some joint.
    pub rejected_effort: usize,
    /// Rejected because the nominal rollout diverged.
    pub rejected_diverged: usize,
}

impl RandomReferences {
    /// One line saying how the references were drawn.
    pub fn describe(&self, model: &str, seed: u64, sigma: f64) -> String {
        format!(
            "{model}: {} random references (seed {seed}, sigma {sigma} rad; {} candidates, {} over the rated torque, {} diverged)",
            self.accepted.len(),
            self.candidates,
            self.rejected_effort,
            self.rejected_diverged
        )
    }
}

/// Set the global thread pool (`0`: all cores) and return its size.
pub fn init_threads(threads: usize) -> Result<usize, Box<dyn std::error::Error>> {
    if threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()?;
    }
    Ok(rayon::current_num_threads())
}

/// "Feasible-looking" random references of the arm problem `pb` (the one generator of the
/// tube-ratio study and the containment campaign; the authors' generator is unpublished).
///
/// Every candidate is the authors' min-norm initial guess (degree-8 Bézier from rest at `q0`
/// to rest at `q_f`) with each of its free control points (3 per joint, 18 in all) shifted by
/// an independent `N(0, σ²)` draw, in rad, so the boundary conditions hold by construction.
/// A candidate is rejected when its nominal rollout diverges or when its nominal torque
/// `max_t |τ_j(t)|` exceeds the limit `pb.limits[j]` (the rated effort of the model) on some
/// joint; the tubes are not part of the test (they are what is being studied). Candidate `j`
/// draws from the stream `mix(seed, j)`, so the set depends on the seed only.
///
/// Errors: `count = 0`, `σ` not positive and finite, a rollout error other than divergence, or
/// fewer than `count` acceptances within the attempt budget.
pub fn random_references(
    pb: &UrProblem,
    cfg: &RandomReferenceConfig,
) -> Result<RandomReferences, Box<dyn std::error::Error>> {
    if cfg.count == 0 {
        return Err(Error::Zero {
            what: "number of references",
        }
        .into());
    }
    if !(cfg.sigma.is_finite() && cfg.sigma > 0.0) {
        return Err(Error::OutOfRange {
            what: "reference perturbation sigma (rad, must be positive)",
            value: cfg.sigma,
        }
        .into());
    }
    let guess = pb.family.min_norm_guess()?;
    let normal = Normal::new(0.0, cfg.sigma)?;
    let budget = cfg
        .count
        .saturating_mul(cfg.max_attempts_per_reference.max(1));
    let mut out = RandomReferences {
        accepted: Vec::with_capacity(cfg.count),
        candidates: 0,
        rejected_effort: 0,
        rejected_diverged: 0,
    };
    while out.accepted.len() < cfg.count {
        if out.candidates >= budget {
            return Err(format!(
                "only {} of {} random references accepted after {} candidates ({} over the rated torque, {} diverged); lower sigma",
                out.accepted.len(),
                cfg.count,
                out.candidates,
                out.rejected_effort,
                out.rejected_diverged
            )
            .into());
        }
        let candidate = out.candidates;
        out.candidates += 1;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(cfg.seed, candidate as u64));
        let free: Vec<f64> = guess.iter().map(|g| g + normal.sample(&mut rng)).collect();
        let reference = pb.family.curve(&free)?;
        let evaluation = match pb.evaluate(&reference, &[]) {
            Ok(ev) => ev,
            Err(Error::Diverged { .. }) => {
                out.rejected_diverged += 1;
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let nu = pb.limits.len();
        let over = evaluation
            .trajectory
            .u
            .iter()
            .enumerate()
            .any(|(idx, v)| v.abs() > pb.limits[idx % nu]);
        if over {
            out.rejected_effort += 1;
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

/// A progress bar fed by the planner's observer interface.
pub struct Progress {
    bar: ProgressBar,
}

impl Progress {
    pub fn new(iterations: usize) -> Self {
        let bar = ProgressBar::new(iterations as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "planning [{bar:30}] {pos}/{len} it  {msg}  ({elapsed_precise})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        Self { bar }
    }
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for Progress {
    fn observe(&mut self, v: &IterationView<'_>) {
        self.bar.set_position(v.stats.iteration as u64 + 1);
        self.bar.set_message(format!(
            "best {:.6e}  feasible {:3.0}%  sigma {:.1e}",
            v.stats.best_objective,
            100.0 * v.stats.feasible_fraction,
            v.stats.sigma
        ));
    }
}

/// Chain two observers.
pub struct Both<'a, A: Observer, B: Observer>(pub &'a mut A, pub &'a mut B);
impl<A: Observer, B: Observer> Observer for Both<'_, A, B> {
    fn observe(&mut self, v: &IterationView<'_>) {
        self.0.observe(v);
        self.1.observe(v);
    }
}

/// The `"plan"` part of a summary shared by the planning examples: `cost` is the plan's
/// objective re-evaluated in `ev` (the kernel norm), with margins, budget spent and the plan
/// as absolute-time monomials (highest power first; `null` for B-splines with interior knots)
/// and the convergence curve (per iteration: rollouts, best feasible objective, wall time).
#[allow(clippy::too_many_arguments)]
pub fn plan_json<const NP: usize>(
    plan: &sensitivity_tubes::planner::PlanResult,
    ev: &sensitivity_tubes::Evaluation<NP>,
    shapes: &[TubeShape; 3],
    shape: TubeShape,
    threads: usize,
    integrator: IntegratorArg,
    seed: u64,
) -> Value {
    let hb = ev.margin_of(TubeShape::Hyperbox);
    json!({
        "cost": ev.cost,
        "feasible": plan.feasible,
        "violation": plan.score.violation,
        "hyperbox_margin": hb,
        "margin": {
            "hyperbox": hb,
            "superquadric": ev.margin_of(shapes[1]),
            "ellipsoid": ev.margin_of(shapes[2]),
        },
        "iterations": plan.iterations,
        "rollouts": plan.rollouts,
        "wall_s": plan.wall.as_secs_f64(),
        "threads": threads,
        "tube": shape.name(),
        "k": match shape {
            TubeShape::Superquadric { k } => Some(k),
            _ => None,
        },
        "integrator": format!("{integrator:?}"),
        "seed": seed,
        "stop": format!("{:?}", plan.stop),
        "restarts": plan.restarts,
        "coefficients": plan.reference.to_monomials(),
        "control_points": plan.reference.control_points(),
        "knots": plan.reference.basis().knots(),
        // the convergence curve: [rollouts, best feasible objective (null: none yet), wall s]
        "convergence": plan
            .history
            .iter()
            .map(|h| json!([h.rollouts, h.best_objective.is_finite().then_some(h.best_objective), h.elapsed_s]))
            .collect::<Vec<_>>(),
    })
}

/// The Monte Carlo part of a summary.
pub fn montecarlo_json<const NP: usize>(rep: &Report<NP>, seed: u64, saturated: bool) -> Value {
    let mut mc = json!({
        "samples": rep.draws,
        "vertices": rep.vertices,
        "seed": seed,
        "saturated": saturated,
        "diverged": rep.diverged,
        "max_abs_u": rep.max_abs_u,
        "limit_violations": rep.limit_violations,
        "worst_limit_excess": rep.worst_limit_excess,
    });
    let o = mc.as_object_mut().expect("object");
    for st in &rep.shapes {
        let mut v = json!({
            "outside_strict": st.outside_strict,
            "outside_2pct": st.outside_2pct,
            "paper_invalid": st.paper_invalid,
            "worst_excess_pct": st.worst_excess_pct,
            "margin": st.margin,
            "max_radius": st.max_radius,
        });
        if let TubeShape::Superquadric { k } = st.shape {
            v["k"] = json!(k);
        }
        o.insert(st.shape.name().to_string(), v);
    }
    mc
}

/// Print the Monte Carlo table.
pub fn print_montecarlo<const NP: usize>(title: &str, rep: &Report<NP>, unit: &str) {
    println!(
        "{title}: {} draws ({} vertices), {} diverged; max |u| = {:.4} {unit}, {} draws beyond the limit (worst excess {:+.4} {unit})",
        rep.draws,
        rep.vertices,
        rep.diverged,
        rep.max_abs_u,
        rep.limit_violations,
        rep.worst_limit_excess
    );
    println!(
        "  {:<14} {:>9} {:>9} {:>13} {:>14} {:>10}",
        "tube", "outside", ">2% out", "paper rule", "worst excess", "margin"
    );
    for st in &rep.shapes {
        let name = match st.shape {
            TubeShape::Superquadric { k } => format!("superquad k={k}"),
            s => s.name().to_string(),
        };
        println!(
            "  {:<14} {:>8.1}% {:>8.1}% {:>12.1}% {:>13.2}% {:>10.4}",
            name,
            100.0 * st.outside_strict,
            100.0 * st.outside_2pct,
            100.0 * st.paper_invalid,
            st.worst_excess_pct,
            st.margin
        );
    }
}

/// `--out` / `--no-log` handling: the recorder for this run, or `None`.
pub fn recorder(
    out: &str,
    no_log: bool,
) -> Result<Option<sensitivity_tubes::record::Recorder>, sensitivity_tubes::Error> {
    if no_log {
        return Ok(None);
    }
    if let Some(dir) = std::path::Path::new(out).parent() {
        // a folder that cannot be made is reported as a typed error by the recorder
        let _ = std::fs::create_dir_all(dir);
    }
    sensitivity_tubes::record::Recorder::create(out).map(Some)
}

/// Run the planner with a progress bar and, when `rec` is given, record every iteration (the
/// six heaviest candidates as 3D paths through `map`, the iterations spread over the plan's
/// duration on the log's clock).
pub fn optimise<Sys: sensitivity_tubes::ClosedLoop<NP>, const NP: usize>(
    planner: &mut sensitivity_tubes::planner::Planner<'_, Sys, NP>,
    problem: &sensitivity_tubes::Problem<Sys, NP>,
    iterations: usize,
    rec: Option<&mut sensitivity_tubes::record::Recorder>,
    map: impl Fn(&[f64]) -> [f64; 3],
) -> Result<sensitivity_tubes::planner::PlanResult, sensitivity_tubes::Error> {
    // Ctrl-C ends the optimisation at the next iteration; the example then validates and
    // records the best plan so far, so the log is complete and readable.
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let handler_flag = flag.clone();
    if ctrlc::set_handler(move || {
        if handler_flag.swap(true, std::sync::atomic::Ordering::Relaxed) {
            // a second Ctrl-C: stop at once (an unfinished log stays `<path>.tmp`)
            std::process::exit(130);
        }
    })
    .is_ok()
    {
        planner.set_interrupt(flag);
    }
    let mut progress = Progress::new(iterations);
    let plan = match rec {
        Some(r) => {
            r.set_iteration_step(
                ((problem.grid.tf * 1e9) as u64 / iterations.max(1) as u64).max(1),
            )?;
            let mut log = sensitivity_tubes::record::PlannerLog::new(
                r,
                6,
                |free: &[f64], out: &mut Vec<[f64; 3]>| {
                    reference_path(&problem.family, free, 30, &map, out)
                },
            );
            let plan = planner.optimise(&mut Both(&mut progress, &mut log))?;
            log.finish()?;
            plan
        }
        None => planner.optimise(&mut progress)?,
    };
    progress.finish();
    Ok(plan)
}

/// `points` samples of the reference with free coordinates `free`, mapped to 3D by `map`.
pub fn reference_path(
    family: &sensitivity_tubes::CurveFamily,
    free: &[f64],
    points: usize,
    map: &impl Fn(&[f64]) -> [f64; 3],
    out: &mut Vec<[f64; 3]>,
) {
    use sensitivity_tubes::Reference;
    if let Ok(r) = family.curve(free) {
        let ny = family.ny();
        let (mut y, mut dy, mut ddy) = (vec![0.0; ny], vec![0.0; ny], vec![0.0; ny]);
        for j in 0..points {
            r.eval(
                family.tf() * j as f64 / (points - 1) as f64,
                &mut y,
                &mut dy,
                &mut ddy,
            );
            out.push(map(&y));
        }
    }
}

/// Run an example's `run`, printing an error with its message (not its debug form) and
/// exiting with status 1 on failure.
pub fn main_with(run: impl FnOnce() -> Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Write a summary JSON (creating the folder).
pub fn write_summary(path: &str, v: &Value) -> Result<(), Box<dyn std::error::Error>> {
    if let Some(dir) = std::path::Path::new(path).parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, serde_json::to_string_pretty(v)?)?;
    Ok(())
}
