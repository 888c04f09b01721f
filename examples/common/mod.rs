//! Shared pieces of the examples: flag types, the progress bar, tables and summary JSON.
#![allow(dead_code)]

use indicatif::{ProgressBar, ProgressStyle};
use sensitivity_tubes::dynamic::{ArmEvaluation, ArmPlanner};
use sensitivity_tubes::montecarlo::Report;
use sensitivity_tubes::planner::{IterationView, Observer, PlanResult};
use sensitivity_tubes::problems::ur::{self, UrProblem};
use sensitivity_tubes::{Error, Integrator, TubeShape};
use serde_json::{Value, json};
use std::process::ExitCode;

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
            ModelArg::Ur10e => ur::ur10e_problem(integrator),
            ModelArg::Ur5ePaper => ur::ur5e_paper_problem(integrator),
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

/// Set the global thread pool (`0`: all cores) and return its size.
pub fn init_threads(threads: usize) -> Result<usize, Box<dyn std::error::Error>> {
    if threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build_global()?;
    }
    Ok(rayon::current_num_threads())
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
}

impl Observer for Progress {
    fn observe(&mut self, v: &IterationView<'_>) -> Result<(), Error> {
        self.bar.set_position(v.stats.iteration as u64 + 1);
        self.bar.set_message(format!(
            "best {:.6e}  feasible {:3.0}%  sigma {:.1e}",
            v.stats.best_objective,
            100.0 * v.stats.feasible_fraction,
            v.stats.sigma
        ));
        Ok(())
    }
    fn finish(&mut self, _result: &PlanResult) -> Result<(), Error> {
        self.bar.finish_and_clear();
        Ok(())
    }
}

/// What a summary reads of an evaluation: the typed [`Evaluation`](sensitivity_tubes::Evaluation)
/// or the door's [`ArmEvaluation`].
pub trait Evaluated {
    /// The objective.
    fn cost(&self) -> f64;
    /// The margin to the limits under `shape`.
    fn margin_of(&self, shape: TubeShape) -> Option<f64>;
}

impl<const NP: usize> Evaluated for sensitivity_tubes::Evaluation<NP> {
    fn cost(&self) -> f64 {
        self.cost
    }
    fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        self.margin_of(shape)
    }
}

impl Evaluated for ArmEvaluation {
    fn cost(&self) -> f64 {
        self.cost()
    }
    fn margin_of(&self, shape: TubeShape) -> Option<f64> {
        self.margin_of(shape)
    }
}

/// The `"plan"` part of a summary shared by the planning examples: `cost` is the plan's
/// objective re-evaluated in `ev` (the kernel norm), with margins (per evaluated shape, by
/// name), budget spent and the plan as absolute-time monomials (highest power first; `null`
/// for B-splines with interior knots) and the convergence curve (per iteration: rollouts, best
/// feasible objective, wall time).
#[allow(clippy::too_many_arguments)]
pub fn plan_json(
    plan: &PlanResult,
    ev: &impl Evaluated,
    shapes: &[TubeShape],
    shape: TubeShape,
    threads: usize,
    integrator: Integrator,
    seed: u64,
) -> Value {
    let hb = ev.margin_of(TubeShape::Hyperbox);
    let margin: serde_json::Map<String, Value> = shapes
        .iter()
        .map(|&s| (s.name().to_string(), json!(ev.margin_of(s))))
        .collect();
    let mut v = json!({
        "cost": ev.cost(),
        "feasible": plan.feasible,
        "violation": plan.score.violation,
        "hyperbox_margin": hb,
        "margin": margin,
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
        "path": plan.path.name(),
        "path_fallback": plan.fallback,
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
    });
    if let TubeShape::Gaussian { z } = shape {
        v["z"] = json!(z);
    }
    v
}

/// The Monte Carlo part of a summary.
pub fn montecarlo_json(rep: &Report, seed: u64, saturated: bool) -> Value {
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
        match st.shape {
            TubeShape::Superquadric { k } => v["k"] = json!(k),
            TubeShape::Gaussian { z } => v["z"] = json!(z),
            _ => {}
        }
        o.insert(st.shape.name().to_string(), v);
    }
    if let Some(st) = &rep.second_order {
        o.insert(
            "second_order_tube".to_string(),
            json!({
                "outside_strict": st.outside_strict,
                "outside_2pct": st.outside_2pct,
                "worst_excess_pct": st.worst_excess_pct,
                "margin": st.margin,
                "max_radius": st.max_radius,
            }),
        );
    }
    if let Some(g) = &rep.gaussian {
        o.insert(
            "gaussian".to_string(),
            json!({
                "target_rate": g.target_rate,
                "empirical_rate": g.empirical_rate,
                "violations": g.violations,
                "ci_low": g.ci_low,
                "ci_high": g.ci_high,
                "ci_level": 0.99,
                "as_expected": g.as_expected(),
                "draws": g.draws,
                "any_violation_rate": g.any_violation_rate,
                "predicted_rate": g.predicted_rate,
                "z": g.z,
                "active_constraint": {
                    "sample": g.active_sample,
                    "input": g.active_input,
                    "margin": g.active_margin,
                    "sigma": g.active_sigma,
                },
            }),
        );
    }
    mc
}

/// Print the Monte Carlo table.
pub fn print_montecarlo(title: &str, rep: &Report, unit: &str) {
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
            TubeShape::Gaussian { z } => format!("chance z={z:.3}"),
            s => s.name().to_string(),
        };
        let paper = if st.paper_invalid.is_nan() {
            "-".to_string()
        } else {
            format!("{:.1}%", 100.0 * st.paper_invalid)
        };
        println!(
            "  {:<14} {:>8.1}% {:>8.1}% {:>13} {:>13.2}% {:>10.4}",
            name,
            100.0 * st.outside_strict,
            100.0 * st.outside_2pct,
            paper,
            st.worst_excess_pct,
            st.margin
        );
    }
    if let Some(g) = &rep.gaussian {
        println!(
            "  chance constraint, target eps = {:.4}: at the most active constraint (sample {}, input {}, sigma = {:.4} {unit}, margin {:+.2e} {unit})",
            g.target_rate, g.active_sample, g.active_input, g.active_sigma, g.active_margin
        );
        println!(
            "    {} of {} draws beyond the limit: empirical rate {:.4}, 99 % binomial interval of eps [{:.4}, {:.4}]: {}; linearised prediction {:.4}",
            g.violations,
            g.draws,
            g.empirical_rate,
            g.ci_low,
            g.ci_high,
            if g.as_expected() {
                "as expected"
            } else {
                "OUTSIDE"
            },
            g.predicted_rate
        );
        println!(
            "    any limit exceeded anywhere: {:.4} of the draws",
            g.any_violation_rate
        );
    }
    if let Some(st) = &rep.second_order {
        println!(
            "  {:<14} {:>8.1}% {:>8.1}% {:>13} {:>13.2}% {:>10.4}",
            "2nd-order box",
            100.0 * st.outside_strict,
            100.0 * st.outside_2pct,
            "",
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

/// A planner the examples drive: the typed [`Planner`](sensitivity_tubes::planner::Planner)
/// or the run-time-sized door's [`ArmPlanner`].
pub trait Optimise {
    /// Stop at the next iteration once `flag` is set.
    fn set_interrupt(&mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>);
    /// Run to the end, telling `observer` after every iteration.
    fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult, Error>;
}

impl<Sys: sensitivity_tubes::ClosedLoop<NP>, const NP: usize> Optimise
    for sensitivity_tubes::planner::Planner<'_, Sys, NP>
{
    fn set_interrupt(&mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) {
        self.set_interrupt(flag)
    }
    fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult, Error> {
        self.optimise(observer)
    }
}

impl Optimise for ArmPlanner<'_> {
    fn set_interrupt(&mut self, flag: std::sync::Arc<std::sync::atomic::AtomicBool>) {
        self.set_interrupt(flag)
    }
    fn optimise(&mut self, observer: &mut dyn Observer) -> Result<PlanResult, Error> {
        self.optimise(observer)
    }
}

/// Run the planner with a progress bar and, when `rec` is given, record every iteration (the
/// six heaviest candidates of `family` as 3D paths through `map`, the iterations spread over
/// the plan's duration `tf` on the log's clock).
pub fn optimise(
    planner: &mut impl Optimise,
    family: &sensitivity_tubes::CurveFamily,
    tf: f64,
    iterations: usize,
    rec: Option<&mut sensitivity_tubes::record::Recorder>,
    map: impl Fn(&[f64]) -> [f64; 3],
) -> Result<PlanResult, sensitivity_tubes::Error> {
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
    match rec {
        Some(r) => {
            r.set_iteration_step(((tf * 1e9) as u64 / iterations.max(1) as u64).max(1))?;
            let mut log = sensitivity_tubes::record::PlannerLog::new(
                r,
                6,
                |free: &[f64], out: &mut Vec<[f64; 3]>| {
                    sensitivity_tubes::record::reference_path(family, free, 30, &map, out)
                },
            );
            planner.optimise(&mut (&mut progress, &mut log))
        }
        None => planner.optimise(&mut progress),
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

/// The `"certification"` part of a summary.
pub fn certification_json(c: &sensitivity_tubes::certify::Certification) -> Value {
    json!({
        "rounds": c.rounds,
        "validation_sets": c.validation_sets,
        "validation_draws": c.validation_draws,
        "validation_vertices": c.validation_vertices,
        "validation_violations": c.validation_violations,
        "validation_worst_excess": c.validation_worst_excess,
        "cost_first_order": c.cost_first_order,
        "cost_certified": c.cost_certified,
        "cost_ratio": c.cost_certified / c.cost_first_order,
        "tightening": c.tightening,
        "certified": c.certified,
    })
}

/// Print what the certification did.
pub fn print_certification(c: &sensitivity_tubes::certify::Certification, unit: &str) {
    println!(
        "certification: {} re-plan(s), tightening {:?} {unit}; fresh validation ({} draws + {} vertices): {} draws beyond the limit (worst excess {:+.4} {unit}){}",
        c.rounds,
        c.tightening
            .iter()
            .map(|t| (t * 1e4).round() / 1e4)
            .collect::<Vec<_>>(),
        c.validation_draws,
        c.validation_vertices,
        c.validation_violations,
        c.validation_worst_excess,
        if c.certified { "" } else { " NOT CERTIFIED" }
    );
    println!(
        "  cost: first order {:.7e}, certified {:.7e} ({:.4}x)",
        c.cost_first_order,
        c.cost_certified,
        c.cost_certified / c.cost_first_order
    );
}

/// The `"second_order"` part of a summary: the first-order hyperbox tube's peak and margin
/// beside the second-order bound's.
pub fn second_order_json(b: &sensitivity_tubes::second_order::InputBound) -> Value {
    json!({
        "first_order_peak": b.first_order_peak,
        "second_order_peak": b.second_order_peak,
        "first_order_margin": b.first_order_margin,
        "second_order_margin": b.second_order_margin,
        "max_quadratic": b.max_quadratic,
        "quadratic_at_first_order_min": b.quadratic_at_first_order_min,
    })
}

/// Print the second-order bound beside the first-order tube.
pub fn print_second_order(b: &sensitivity_tubes::second_order::InputBound, unit: &str) {
    println!(
        "second order: max(|u| + alpha_box) = {:.4} {unit} (margin {:+.4}), with the curvature bound q = 1/2 sum |H_jk| d_j d_k: {:.4} {unit} (margin {:+.4}); q = {:.4} {unit} where the first-order margin is smallest",
        b.first_order_peak,
        b.first_order_margin,
        b.second_order_peak,
        b.second_order_margin,
        b.quadratic_at_first_order_min
    );
}

/// One mode of an online-MPPI comparison as summary JSON (the keys of the examples'
/// `logs/mpc_*.summary.json`).
pub fn mode_json(s: &sensitivity_tubes::mpc::ModeSummary, obstacles: bool) -> Value {
    let mut v = json!({
        "plants": s.plants,
        "limit_violations": s.limit_violations,
        "worst_limit_excess": s.worst_limit_excess,
        "final_error": {"median": s.final_error.0, "max": s.final_error.1},
        "cost": {"median": s.cost.0, "max": s.cost.1},
        "cycle_ms": {"p50": nan_null(s.cycle_ms.0), "p99": nan_null(s.cycle_ms.1), "max": nan_null(s.cycle_ms.2)},
        "rollouts_per_cycle": nan_null(s.rollouts_per_cycle),
        "cycles": s.cycles,
        "deadline_misses": s.deadline_misses,
        "kept_previous": s.kept_previous,
        "guard_rejected": s.guard_rejected,
    });
    if obstacles {
        v["obstacle_hits"] = json!(s.obstacle_hits);
        v["worst_penetration"] = json!(s.worst_penetration);
    }
    v
}

fn nan_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// The three modes side by side.
pub fn print_modes(
    rows: &[(
        sensitivity_tubes::mpc::Mode,
        sensitivity_tubes::mpc::ModeSummary,
    )],
    unit: &str,
    obstacles: bool,
) {
    let cell = |f: &dyn Fn(&sensitivity_tubes::mpc::ModeSummary) -> String| {
        rows.iter()
            // a space before each cell: wide cells stay apart
            .map(|(_, s)| format!(" {:>15}", f(s)))
            .collect::<String>()
    };
    println!(
        "{:<34}{}",
        "",
        rows.iter()
            .map(|(m, _)| format!(" {:>15}", m.name()))
            .collect::<String>()
    );
    println!("{:<34}{}", "plants", cell(&|s| s.plants.to_string()));
    println!(
        "{:<34}{}",
        "over the input limit (no sat.)",
        cell(&|s| s.limit_violations.to_string())
    );
    println!(
        "{:<34}{}",
        format!("worst excess ({unit})"),
        cell(&|s| format!("{:.4}", s.worst_limit_excess))
    );
    if obstacles {
        println!(
            "{:<34}{}",
            "obstacle hits",
            cell(&|s| s.obstacle_hits.to_string())
        );
        println!(
            "{:<34}{}",
            "deepest penetration (m)",
            cell(&|s| format!("{:.2e}", s.worst_penetration))
        );
    }
    println!(
        "{:<34}{}",
        "final error median / max",
        cell(&|s| format!("{:.1e}/{:.1e}", s.final_error.0, s.final_error.1))
    );
    println!(
        "{:<34}{}",
        "executed cost median",
        cell(&|s| format!("{:.4e}", s.cost.0))
    );
    println!(
        "{:<34}{}",
        "cycle ms p50 / p99 / max",
        cell(&|s| if s.cycles == 0 {
            "-".into()
        } else {
            format!(
                "{:.1}/{:.1}/{:.1}",
                s.cycle_ms.0, s.cycle_ms.1, s.cycle_ms.2
            )
        })
    );
    println!(
        "{:<34}{}",
        "rollouts per cycle (median)",
        cell(&|s| if s.cycles == 0 {
            "-".into()
        } else {
            format!("{:.0}", s.rollouts_per_cycle)
        })
    );
    println!("{:<34}{}", "cycles", cell(&|s| s.cycles.to_string()));
    println!(
        "{:<34}{}",
        "misses / kept previous (guard)",
        cell(&|s| format!(
            "{}/{} ({})",
            s.deadline_misses, s.kept_previous, s.guard_rejected
        ))
    );
}

/// Record one true plant's run through one mode (`/mpc/<mode>/…`): its outputs, the
/// reference in force, its inputs, per cycle the new plan's 3D path and tube from `tube3d`
/// (the mass's position tube, the arm's tip tube), and in every scene the obstacles of `cfg`;
/// `point3d` maps a state to the 3D point drawn for the true plant.
pub fn record_mpc<const NP: usize>(
    rec: &mut sensitivity_tubes::record::Recorder,
    mode: sensitivity_tubes::mpc::Mode,
    outcome: &sensitivity_tubes::mpc::PlantOutcome<NP>,
    cfg: &sensitivity_tubes::mpc::MpcConfig<NP>,
    limits: &[f64],
    point3d: impl Fn(&[f64]) -> [f64; 3],
    tube3d: impl Fn(&sensitivity_tubes::Trajectory<NP>) -> (Vec<[f64; 3]>, Vec<[f64; 3]>),
) -> Result<(), sensitivity_tubes::Error> {
    use sensitivity_tubes::Reference;
    use sensitivity_tubes::record::{CycleTrace, MpcCycle, MpcTrace};
    let n = outcome.t.len();
    let nx = outcome.x.len() / n;
    let nu = outcome.u.len() / n;
    let output_states = &cfg.output_states;
    let ny = output_states.len();
    let (mut y, mut y_ref, mut path) = (Vec::new(), Vec::new(), Vec::new());
    let (mut r, mut dr, mut ddr) = (vec![0.0; ny], vec![0.0; ny], vec![0.0; ny]);
    for (i, &t) in outcome.t.iter().enumerate() {
        let x = &outcome.x[i * nx..(i + 1) * nx];
        y.extend(output_states.iter().map(|&s| x[s]));
        outcome.schedule.eval(t, &mut r, &mut dr, &mut ddr);
        y_ref.extend_from_slice(&r);
        path.push(point3d(x));
    }
    type Tube = (Vec<[f64; 3]>, Vec<[f64; 3]>);
    let tubes: Vec<Tube> = outcome
        .cycles
        .iter()
        .map(|c| match &c.plan {
            Some((_, tr)) if c.feasible => tube3d(tr),
            _ => (Vec::new(), Vec::new()),
        })
        .collect();
    let cycles: Vec<CycleTrace<'_>> = outcome
        .cycles
        .iter()
        .zip(&tubes)
        .map(|(c, (p, h))| CycleTrace {
            stats: MpcCycle {
                t_measure: c.t_measure,
                t_switch: c.t_switch,
                planning_ms: c.planning_ms,
                rollouts: c.rollouts as u64,
                feasible: c.feasible,
                kept_previous: c.kept_previous,
                cost: c.cost,
                violation: c.violation,
            },
            path: p,
            half_extents: h,
        })
        .collect();
    let obstacles: Vec<_> = cfg
        .obstacles
        .iter()
        .flat_map(|o| o.obstacles.iter().copied())
        .collect();
    rec.mpc(&MpcTrace {
        mode: mode.name(),
        t: &outcome.t,
        ny,
        nu,
        y: &y,
        y_ref: &y_ref,
        u: &outcome.u,
        limit: limits,
        path: &path,
        cycles: &cycles,
        obstacles: &obstacles,
    })
}

/// `--live`: serve the recording over the Foxglove WebSocket protocol on loopback (needs the
/// crate's `live` feature).
pub fn serve_live(
    rec: &mut sensitivity_tubes::record::Recorder,
    port: u16,
) -> Result<(), Box<dyn std::error::Error>> {
    #[cfg(feature = "live")]
    {
        let addr = rec.serve_live("127.0.0.1", port)?;
        println!("live: Foxglove → Open connection → Foxglove WebSocket → ws://{addr}");
        Ok(())
    }
    #[cfg(not(feature = "live"))]
    {
        let _ = (rec, port);
        Err(
            "--live needs the `live` feature: cargo run --release --features live --example ..."
                .into(),
        )
    }
}

/// The offline plans the modes start from, and the back-off of the tube planner's cycles
/// ([`MpcConfig::back_off`](sensitivity_tubes::mpc::MpcConfig::back_off)).
///
/// The robust plan is made on `pb` with its input limits backed off by `disturbance` (per
/// input: what an unmodelled disturbance can add to `u`) and, with `certify`, certified
/// against the first-order tube's linearisation error ([`certify`](sensitivity_tubes::certify::certify):
/// the true closed loop at the box's vertices and fresh draws, without the disturbance); the
/// back-off is then `disturbance` plus the certification's tightening. The nominal plan is
/// made on `pb` with every tube radius zero and no back-off.
pub fn offline_plans<Sys: sensitivity_tubes::ClosedLoop<NP> + Clone, const NP: usize>(
    pb: &sensitivity_tubes::Problem<Sys, NP>,
    disturbance: &[f64],
    certify: bool,
    iterations: usize,
    seed: u64,
    unit: &str,
) -> Result<OfflinePlans, sensitivity_tubes::Error> {
    use sensitivity_tubes::certify::{CertifyConfig, certify as certify_plan};
    use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
    let cfg = PlannerConfig {
        samples: 64,
        max_iterations: iterations,
        seed,
        ..PlannerConfig::default()
    };
    let nominal_pb = sensitivity_tubes::mpc::nominal_problem(pb)?;
    let robust_pb = pb.with_input_back_off(disturbance)?;
    let t0 = std::time::Instant::now();
    let mut robust = Planner::new(&robust_pb, cfg.clone())?.optimise(&mut NoObserver)?;
    let nominal = Planner::new(&nominal_pb, cfg)?.optimise(&mut NoObserver)?;
    println!(
        "offline plans ({:.1} s): robust cost {:.4e} feasible {}, nominal cost {:.4e} feasible {}",
        t0.elapsed().as_secs_f64(),
        robust.score.objective,
        robust.feasible,
        nominal.score.objective,
        nominal.feasible
    );
    let mut back_off = disturbance.to_vec();
    let mut certification = None;
    if certify {
        let t0 = std::time::Instant::now();
        let limits = robust_pb
            .symmetric_input_limits()
            .ok_or(sensitivity_tubes::Error::Unsupported {
                what: "certification without symmetric input limits",
            })?
            .to_vec();
        let cc = CertifyConfig {
            seed,
            ..CertifyConfig::default()
        };
        let (certified, c) = certify_plan(&robust_pb, &robust, &limits, TubeShape::Hyperbox, &cc)?;
        print!("({:.1} s) ", t0.elapsed().as_secs_f64());
        print_certification(&c, unit);
        for (b, t) in back_off.iter_mut().zip(&c.tightening) {
            *b += t;
        }
        robust = certified;
        certification = Some(c);
    }
    Ok(OfflinePlans {
        robust,
        nominal,
        back_off,
        certification,
    })
}

/// What [`offline_plans`] gives.
pub struct OfflinePlans {
    /// The robust plan (certified, when asked).
    pub robust: PlanResult,
    /// The nominal plan.
    pub nominal: PlanResult,
    /// The tube cycles' back-off per input.
    pub back_off: Vec<f64>,
    /// The certification of the robust plan.
    pub certification: Option<sensitivity_tubes::certify::Certification>,
}

/// The three modes' summaries in mode order, and their JSON.
pub type ModeRows = (
    Vec<(
        sensitivity_tubes::mpc::Mode,
        sensitivity_tubes::mpc::ModeSummary,
    )>,
    serde_json::Map<String, Value>,
);

/// Run every plant through the three modes (offline and tube from `robust`, nominal from
/// `nominal`), print each mode's wall time, and record plant `shown` of each mode (its plans
/// kept) when `rec` is given. Returns the summaries in mode order and their JSON.
#[allow(clippy::too_many_arguments)]
pub fn run_modes<Sys: sensitivity_tubes::ClosedLoop<NP> + Clone + Send, const NP: usize>(
    pb: &sensitivity_tubes::Problem<Sys, NP>,
    robust: &PlanResult,
    nominal: &PlanResult,
    plants: &sensitivity_tubes::mpc::PlantSet<NP>,
    cfg: &sensitivity_tubes::mpc::MpcConfig<NP>,
    seed: u64,
    mut rec: Option<&mut sensitivity_tubes::record::Recorder>,
    shown: usize,
    limits: &[f64],
    obstacles: bool,
    point3d: impl Fn(&[f64]) -> [f64; 3] + Copy,
    tube3d: impl Fn(&sensitivity_tubes::Trajectory<NP>) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) + Copy,
) -> Result<ModeRows, sensitivity_tubes::Error> {
    use sensitivity_tubes::mpc::{self, Mode, MpcConfig};
    let mut rows = Vec::new();
    let mut modes = serde_json::Map::new();
    for mode in Mode::ALL {
        let initial = if mode == Mode::Nominal {
            &nominal.reference
        } else {
            &robust.reference
        };
        let t = std::time::Instant::now();
        let out = mpc::run_plants(pb, mode, initial, plants, cfg, seed)?;
        let s = mpc::summarise(&out, cfg.period, 0.0);
        println!("{:<8} {:.1} s", mode.name(), t.elapsed().as_secs_f64());
        if let Some(r) = rec.as_deref_mut() {
            let keep = MpcConfig {
                keep_plans: true,
                ..cfg.clone()
            };
            let o = mpc::run_plant(
                pb,
                mode,
                initial,
                plants.parameters[shown],
                &keep,
                sensitivity_tubes::seed::mix(seed, shown as u64),
            )?;
            record_mpc(r, mode, &o, cfg, limits, point3d, tube3d)?;
        }
        modes.insert(mode.name().into(), mode_json(&s, obstacles));
        rows.push((mode, s));
    }
    Ok((rows, modes))
}

/// The options both online examples share (`#[command(flatten)]` into their `Args`).
#[derive(clap::Args)]
pub struct OnlineArgs {
    /// Plants run at once, each on one core with its own planner (1: one plant at a time,
    /// the planner on every core).
    #[arg(long, default_value_t = 1)]
    pub plant_threads: usize,
    /// Start each cycle from the total sensitivity since t = 0 (nominal loop on the executed
    /// references) instead of from zero at the measured state.
    #[arg(long)]
    pub carry_sensitivity: bool,
    /// Weight of the cycles' terminal goal cost on the nominal rollout from the measured
    /// state, `w ‖y(t_e) − y_e‖²` beside the kernel (0: none).
    #[arg(long, default_value_t = 1.0)]
    pub goal_weight: f64,
    /// Take every cycle's best feasible plan, even when it is worse than the reference in
    /// force on the rest of the motion (no switch guard).
    #[arg(long)]
    pub unguarded: bool,
    /// Seed of the plans, the plants and the cycles.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Do not write the MCAP log.
    #[arg(long)]
    pub no_log: bool,
    /// Also serve the log's topics live over the Foxglove WebSocket protocol on loopback
    /// while the example runs (build with `--features live`).
    #[arg(long)]
    pub live: bool,
    /// Port of the live view.
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Keep the live view up this long after the run (s).
    #[arg(long, default_value_t = 0.0)]
    pub live_hold: f64,
}

/// One cycle's budget and horizon, as each online example sets them.
pub struct CycleArgs {
    /// Replanning period `T_r` (s).
    pub period: f64,
    /// Planning window (s; 0: the whole remaining motion).
    pub window: f64,
    /// Candidates per iteration.
    pub samples: usize,
    /// Iterations per cycle.
    pub iterations: usize,
    /// Exploration scale around the warm start.
    pub sigma: f64,
    /// No replanning once less than this remains of the motion (s).
    pub min_horizon: f64,
}

impl OnlineArgs {
    /// The receding-horizon configuration: `cycle`'s budget and horizon, these options, the
    /// tube cycles' `back_off`, the goal on `output_states`; no saturation, no plans kept.
    pub fn config<const NP: usize>(
        &self,
        cycle: &CycleArgs,
        output_states: Vec<usize>,
        obstacles: Vec<sensitivity_tubes::task::Obstacles>,
        disturbance: sensitivity_tubes::mpc::Disturbance<NP>,
        back_off: Vec<f64>,
    ) -> sensitivity_tubes::mpc::MpcConfig<NP> {
        sensitivity_tubes::mpc::MpcConfig {
            period: cycle.period,
            planner: sensitivity_tubes::planner::PlannerConfig {
                samples: cycle.samples,
                max_iterations: cycle.iterations,
                sigma0: cycle.sigma,
                stall_iterations: 0,
                path: sensitivity_tubes::scoring::Path::Auto,
                recheck_all: false,
                ..Default::default()
            },
            min_horizon: cycle.min_horizon,
            window: (cycle.window > 0.0).then_some(cycle.window),
            output_states,
            obstacles,
            disturbance,
            saturate: false,
            plant_threads: self.plant_threads,
            carry_sensitivity: self.carry_sensitivity,
            back_off,
            goal_weight: self.goal_weight,
            guard_switch: !self.unguarded,
            keep_plans: false,
        }
    }

    /// The recorder of `out` (none with `--no-log` unless live), serving it live with
    /// `--live`.
    pub fn recorder(
        &self,
        out: &str,
    ) -> Result<Option<sensitivity_tubes::record::Recorder>, Box<dyn std::error::Error>> {
        let mut rec = recorder(out, self.no_log && !self.live)?;
        if self.live {
            serve_live(rec.as_mut().ok_or("--live needs the log")?, self.port)?;
        }
        Ok(rec)
    }

    /// The summary keys both examples write, `extra`'s keys merged in.
    pub fn summary(
        &self,
        cycle: &CycleArgs,
        limit: f64,
        threads: usize,
        plans: &OfflinePlans,
        modes: &serde_json::Map<String, Value>,
        extra: Value,
    ) -> Value {
        let mut v = json!({
            "period_s": cycle.period,
            "limit": limit,
            "seed": self.seed,
            "threads": threads,
            "plant_threads": self.plant_threads,
            "window_s": if cycle.window > 0.0 { json!(cycle.window) } else { Value::Null },
            "min_horizon_s": cycle.min_horizon,
            "sensitivity_at_switch": if self.carry_sensitivity { "carried over" } else { "zero" },
            "goal_weight": self.goal_weight,
            "guard_switch": !self.unguarded,
            "certification": plans.certification.as_ref().map(certification_json),
            "offline": modes["offline"],
            "nominal": modes["nominal"],
            "tube": modes["tube"],
        });
        if let (Some(m), Value::Object(e)) = (v.as_object_mut(), extra) {
            m.extend(e);
        }
        v
    }

    /// Keep the live view up for `--live-hold`, then close the log (printing where it is).
    pub fn finish(
        &self,
        rec: Option<sensitivity_tubes::record::Recorder>,
    ) -> Result<(), Box<dyn std::error::Error>> {
        if self.live && self.live_hold > 0.0 {
            std::thread::sleep(std::time::Duration::from_secs_f64(self.live_hold));
        }
        if let Some(r) = rec.filter(|_| !self.no_log) {
            let done = r.finish()?;
            println!("log: {} ({} messages)", done.path.display(), done.total());
        }
        Ok(())
    }
}

/// `--export`: samples the evaluated plan `ev` of `problem` every `period` (default: the
/// control step) with its `shape` tube, writes it to `path` (CSV or JSON, by the extension)
/// and says so.
pub fn export_plan<Sys, const NP: usize, R>(
    path: &str,
    problem: &sensitivity_tubes::Problem<Sys, NP>,
    reference: &R,
    ev: &sensitivity_tubes::Evaluation<NP>,
    shape: TubeShape,
    period: Option<f64>,
    labels: sensitivity_tubes::export::ExportLabels,
) -> Result<(), Box<dyn std::error::Error>>
where
    Sys: sensitivity_tubes::ClosedLoop<NP>,
    R: sensitivity_tubes::Reference + ?Sized,
{
    let samples = sensitivity_tubes::export::sample_evaluation(
        problem, reference, ev, shape, period, labels,
    )?;
    export_samples(path, samples, shape)
}

/// `--export` of samples already taken with their `shape` tube (the door's [`ArmProblem::sample`](sensitivity_tubes::dynamic::ArmProblem::sample)):
/// writes them to `path` (CSV or JSON, by the extension) and says so.
pub fn export_samples(
    path: &str,
    samples: sensitivity_tubes::export::PlanSamples,
    shape: TubeShape,
) -> Result<(), Box<dyn std::error::Error>> {
    samples.write(path)?;
    println!(
        "export: {path} ({} samples every {} s, {shape} tube)",
        samples.len(),
        samples.period
    );
    Ok(())
}

/// The export labels of an arm: its joints' names (rad, Nm).
pub fn arm_labels(
    model: &sensitivity_tubes::systems::arm::Model,
) -> sensitivity_tubes::export::ExportLabels {
    sensitivity_tubes::export::ExportLabels::arm(model.joints().iter().map(|j| j.name.clone()))
}
