//! Shared pieces of the examples: flag types, the progress bar and printing. What is not
//! flag parsing or printing lives in the library (the summaries in
//! `sensitivity_tubes::record::summary` and the `to_json` of the reports).
#![allow(dead_code)]

use indicatif::{ProgressBar, ProgressStyle};
use sensitivity_tubes::paper::ur::{self, UrProblem};
use sensitivity_tubes::planner::{IterationView, Observer, PlanResult};
use sensitivity_tubes::record::{PathFn, PlannerLog};
use sensitivity_tubes::{Error, Integrator};
use serde_json::Value;
use std::process::ExitCode;
#[allow(unused_imports)] // read by online.rs through `use super::*`
use {sensitivity_tubes::TubeShape, serde_json::json};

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

/// A relative half-width or spread written `20%` or `0.2`, finite and `>= 0` (the value
/// parser of the examples' relative flags; a flag that needs more checks its own range).
pub fn fraction(s: &str) -> Result<f64, String> {
    let (v, per) = match s.strip_suffix('%') {
        Some(v) => (v, 100.0),
        None => (s, 1.0),
    };
    let x = v
        .trim()
        .parse::<f64>()
        .map_err(|e| format!("cannot read {s:?} as a fraction (20% or 0.2): {e}"))?
        / per;
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err(format!("{s}: must be >= 0 and finite"))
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

/// Ctrl-C ends the optimisation at the next iteration (give the flag to the planner's
/// `set_interrupt`); the example then validates and records the best plan so far, so the log
/// is complete and readable. A second Ctrl-C stops at once (an unfinished log stays
/// `<path>.tmp`). `None` when the handler cannot be installed.
pub fn ctrl_c() -> Option<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let handler_flag = flag.clone();
    ctrlc::set_handler(move || {
        if handler_flag.swap(true, std::sync::atomic::Ordering::Relaxed) {
            std::process::exit(130);
        }
    })
    .ok()
    .map(|()| flag)
}

/// What an example watches a run with: the progress bar and, when recording, the log of every
/// iteration ([`PlannerLog::paths`]).
pub struct Watch<'r> {
    progress: Progress,
    log: Option<PlannerLog<'r, PathFn<'r>>>,
}

/// A progress bar for `iterations` and, when `rec` is given, the log of every iteration (the
/// heaviest candidates of `family` as 3D paths through `map`).
pub fn watch<'r>(
    iterations: usize,
    family: &'r sensitivity_tubes::CurveFamily,
    rec: Option<&'r mut sensitivity_tubes::record::Recorder>,
    map: impl Fn(&[f64]) -> [f64; 3] + 'r,
) -> Result<Watch<'r>, Error> {
    Ok(Watch {
        progress: Progress::new(iterations),
        log: rec
            .map(|r| PlannerLog::paths(r, family, iterations, map))
            .transpose()?,
    })
}

impl Observer for Watch<'_> {
    fn observe(&mut self, v: &IterationView<'_>) -> Result<(), Error> {
        self.progress.observe(v)?;
        self.log.as_mut().map_or(Ok(()), |l| l.observe(v))
    }
    fn finish(&mut self, result: &PlanResult) -> Result<(), Error> {
        self.progress.finish(result)?;
        self.log.as_mut().map_or(Ok(()), |l| l.finish(result))
    }
}

/// Plan `problem` with `config` as the planning examples do: print the scoring path (and why
/// a faster one was not taken), stop at Ctrl-C with the best plan so far, show the progress
/// bar and, unless `no_log`, record every iteration to the log at `out` (the heaviest
/// candidates as 3D paths of their reference through `map`). Returns the plan and the
/// recorder, for the example to add its plots and close.
pub fn plan_watched<Sys: sensitivity_tubes::ClosedLoop<NP>, const NP: usize>(
    problem: &sensitivity_tubes::Problem<Sys, NP>,
    config: sensitivity_tubes::PlannerConfig,
    out: &str,
    no_log: bool,
    map: impl Fn(&[f64]) -> [f64; 3],
) -> Result<(PlanResult, Option<sensitivity_tubes::record::Recorder>), Error> {
    let iterations = config.max_iterations;
    let mut planner = sensitivity_tubes::Planner::new(problem, config)?;
    println!("scoring path: {}", planner.path());
    if let Some(why) = planner.fallback() {
        println!("  ({why})");
    }
    let mut rec = recorder(out, no_log)?;
    if let Some(flag) = ctrl_c() {
        planner.set_interrupt(flag);
    }
    let plan = planner.optimise(&mut watch(iterations, problem.family(), rec.as_mut(), map)?)?;
    Ok((plan, rec))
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
