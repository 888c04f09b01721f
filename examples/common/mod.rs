//! Shared pieces of the examples: flag types, the progress bar, tables and summary JSON.
#![allow(dead_code)]

use indicatif::{ProgressBar, ProgressStyle};
use sensitivity_tubes::montecarlo::Report;
use sensitivity_tubes::planner::{IterationView, Observer};
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::{Value, json};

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

/// Write a summary JSON (creating the folder).
pub fn write_summary(path: &str, v: &Value) -> Result<(), Box<dyn std::error::Error>> {
    if let Some(dir) = std::path::Path::new(path).parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, serde_json::to_string_pretty(v)?)?;
    Ok(())
}
