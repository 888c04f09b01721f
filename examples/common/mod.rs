//! Shared pieces of the examples: flag types, the progress bar, tables and summary JSON.
#![allow(dead_code)]

use indicatif::{ProgressBar, ProgressStyle};
use sensitivity_tubes::dynamic::{AnyEvaluation, AnyPlanner};
use sensitivity_tubes::eval::montecarlo::Report;
use sensitivity_tubes::paper::ur::{self, UrProblem};
use sensitivity_tubes::planner::{IterationView, Observer, PlanResult};
use sensitivity_tubes::{Error, Integrator, TubeShape};
use serde_json::{Value, json};
use std::process::ExitCode;

mod online;
#[allow(unused_imports)] // the offline examples use none of it
pub use online::*;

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
/// or the door's [`AnyEvaluation`].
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

impl Evaluated for AnyEvaluation {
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
/// or the run-time-sized door's [`AnyPlanner`].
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

impl Optimise for AnyPlanner<'_> {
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
pub fn certification_json(c: &sensitivity_tubes::eval::certify::Certification) -> Value {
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
pub fn print_certification(c: &sensitivity_tubes::eval::certify::Certification, unit: &str) {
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
pub fn second_order_json(b: &sensitivity_tubes::closed_loop::second_order::InputBound) -> Value {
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
pub fn print_second_order(
    b: &sensitivity_tubes::closed_loop::second_order::InputBound,
    unit: &str,
) {
    println!(
        "second order: max(|u| + alpha_box) = {:.4} {unit} (margin {:+.4}), with the curvature bound q = 1/2 sum |H_jk| d_j d_k: {:.4} {unit} (margin {:+.4}); q = {:.4} {unit} where the first-order margin is smallest",
        b.first_order_peak,
        b.first_order_margin,
        b.second_order_peak,
        b.second_order_margin,
        b.quadratic_at_first_order_min
    );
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
    labels: sensitivity_tubes::record::export::ExportLabels,
) -> Result<(), Box<dyn std::error::Error>>
where
    Sys: sensitivity_tubes::ClosedLoop<NP>,
    R: sensitivity_tubes::Reference + ?Sized,
{
    let samples = sensitivity_tubes::record::export::sample_evaluation(
        problem, reference, ev, shape, period, labels,
    )?;
    export_samples(path, samples, shape)
}

/// `--export` of samples already taken with their `shape` tube (the door's [`AnyProblem::sample`](sensitivity_tubes::dynamic::AnyProblem::sample)):
/// writes them to `path` (CSV or JSON, by the extension) and says so.
pub fn export_samples(
    path: &str,
    samples: sensitivity_tubes::record::export::PlanSamples,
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
    model: &sensitivity_tubes::rbd::Model,
) -> sensitivity_tubes::record::export::ExportLabels {
    sensitivity_tubes::record::export::ExportLabels::arm(
        model.joints().iter().map(|j| j.name.clone()),
    )
}
