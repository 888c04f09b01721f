//! Plan the paper's 3D-mass problem (Sec. IV-A) with exact hyperbox input tubes, then validate
//! the plan by Monte Carlo.
//!
//! With `--uncertainty gaussian` the parameters are Gaussian instead (`σ` of `--sigma`
//! relative to the nominal, independent), the plan is constrained by the chance tube of
//! `--confidence` (per constraint, or over the whole trajectory with `--joint`), and the
//! Monte Carlo draws from the Gaussian and tests the violation rate at the plan's most active
//! constraint against `ε = 1 − confidence` (`montecarlo.gaussian` in the summary).
//!
//! `cargo run --release --example mass -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::check;
use sensitivity_tubes::closed_loop::second_order::rollout_second_order;
use sensitivity_tubes::eval::certify::certify;
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::{PlanResult, Planner, PlannerConfig};
use sensitivity_tubes::record::export::{self, ExportLabels, Format};
use sensitivity_tubes::record::summary::{GaussianMass, MassSummary, PlanRun, PlanSummary};
use sensitivity_tubes::record::{record_montecarlo, record_plan};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Error, Evaluation, Integrator, TubeShape};
use std::time::Duration;

/// `--uncertainty` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum UncertaintyArg {
    /// The paper's box, nominal ±25 %.
    Box,
    /// Independent Gaussians, standard deviation `--sigma` relative to the nominal.
    Gaussian,
}

/// A positive fraction written as `10%` or `0.1`.
fn positive_fraction(s: &str) -> Result<f64, String> {
    let x = common::fraction(s)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(format!("{s}: must be positive"))
    }
}

#[derive(Parser)]
#[command(about = "Robust planning of the paper's 3D mass (Sec. IV-A)")]
struct Args {
    /// After planning, certify the plan: simulate the true closed loop at the box's vertices
    /// and 1,000 draws, tighten the limits where they are exceeded and re-plan, until a fresh
    /// validation set (1,000 other draws and the vertices) shows no excess (box uncertainty).
    #[arg(long)]
    certify: bool,
    /// With --certify: tighten with the second-order tube (exact Hessians, a bound over the
    /// whole box) instead of the excess measured on the draws.
    #[arg(long)]
    second_order: bool,
    /// Candidates per iteration K.
    #[arg(long, default_value_t = mass::PLANNER_SAMPLES)]
    samples: usize,
    /// Iteration budget.
    #[arg(long, default_value_t = mass::PLANNER_ITERATIONS)]
    iterations: usize,
    /// Wall-time budget in seconds (0: none).
    #[arg(long, default_value_t = 0.0)]
    time_budget: f64,
    /// Seed of the planner and the Monte Carlo.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Tube used in the constraint: box, ellipsoid, superquadric:K or gaussian:Z [default: box;
    /// with --uncertainty gaussian, the chance tube of --confidence].
    #[arg(long)]
    tube: Option<TubeShape>,
    /// Parameter uncertainty: the paper's box (±25 %) or independent Gaussians.
    #[arg(long, value_enum, default_value_t = UncertaintyArg::Box)]
    uncertainty: UncertaintyArg,
    /// Confidence 1 − ε of the chance constraint (gaussian only).
    #[arg(long, default_value_t = 0.95)]
    confidence: f64,
    /// Standard deviation of each parameter relative to its nominal value, `10%` or `0.1`
    /// (gaussian only; diagonal covariance).
    #[arg(long, default_value = "10%", value_parser = positive_fraction)]
    sigma: f64,
    /// Joint chance tube over the whole trajectory, z = sqrt(χ²₂(1 − ε)), instead of the
    /// per-constraint z = Φ⁻¹(1 − ε) (gaussian only).
    #[arg(long)]
    joint: bool,
    /// Order of the superquadric tube evaluated beside the box and the ellipsoid.
    #[arg(long, default_value_t = 50.0)]
    k: f64,
    /// Integrator: euler (the paper's discretisation) or rk4.
    #[arg(long, default_value = "euler")]
    integrator: Integrator,
    /// Control points per axis (9 = the paper's degree-8 polynomial; more: clamped B-spline).
    #[arg(long, default_value_t = 9)]
    control_points: usize,
    /// Monte Carlo draws [default: 100 plus the 4 vertices; gaussian: 2000 Gaussian draws].
    #[arg(long)]
    mc: Option<usize>,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How candidates are scored (every path is exact; the plan's score is always re-checked
    /// on the generic path).
    #[arg(long, default_value = "auto")]
    path: Path,
    /// Initial exploration scale (m).
    #[arg(long, default_value_t = mass::PLANNER_SIGMA0)]
    sigma0: f64,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mass.summary.json")]
    summary: String,
    /// MCAP log path (open it in Foxglove with the layout examples/foxglove/plan.json).
    #[arg(long, default_value = "logs/mass.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
    /// Turn off the active covariance update (negative weights for the worse half).
    #[arg(long)]
    passive: bool,
    /// Write the plan as executed by the controller to this `.csv` or `.json` file: per
    /// sample t, the reference position, velocity and acceleration (y, dy, ddy), the force u
    /// and its tube u -+ alpha under the constraint's tube shape.
    #[arg(long)]
    export: Option<String>,
    /// With --export: the sampling period in seconds, a whole multiple of the 5 ms control
    /// step that divides the horizon [default: 5 ms].
    #[arg(long)]
    export_period: Option<f64>,
}

/// Every numeric flag checked where it is read (NaN, infinities, negative or meaningless
/// values), naming the flag, before any work.
fn check_flags(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    check::non_negative("--time-budget (s)", args.time_budget)?;
    check::positive("--sigma0 (m)", args.sigma0)?;
    check::open_unit_interval("--confidence", args.confidence)?;
    TubeShape::superquadric(args.k).map_err(|e| format!("--k {}: {e}", args.k))?;
    if let Some(p) = args.export_period {
        check::positive("--export-period (s)", p)?;
    }
    if let Some(path) = &args.export {
        Format::of(path).map_err(|e| format!("--export {path}: {e}"))?;
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    check_flags(&args)?;
    let threads = common::init_threads(args.threads)?;
    let gaussian = args.uncertainty == UncertaintyArg::Gaussian;
    let mut pb = mass::paper_problem(args.integrator, args.control_points)
        .map_err(|e| format!("--control-points {}: {e}", args.control_points))?;
    let epsilon = 1.0 - args.confidence;
    let shape = if gaussian {
        pb = mass::with_gaussian_parameters(&pb, args.sigma)?;
        let chance = if args.joint {
            TubeShape::chance_joint(epsilon, 2)?
        } else {
            TubeShape::chance(epsilon)?
        };
        args.tube.unwrap_or(chance)
    } else {
        args.tube.unwrap_or(TubeShape::Hyperbox)
    };
    let pb = pb;
    if args.export.is_some() {
        export::period_stride(pb.grid(), args.export_period)
            .map_err(|e| format!("--export-period: {e}"))?;
    }
    let cfg = PlannerConfig {
        samples: args.samples,
        max_iterations: args.iterations,
        time_budget: (args.time_budget > 0.0).then(|| Duration::from_secs_f64(args.time_budget)),
        sigma0: args.sigma0,
        shape,
        seed: args.seed,
        path: args.path,
        active_covariance: !args.passive,
        ..PlannerConfig::default()
    };
    let mut planner = Planner::new(&pb, cfg).map_err(|e| match e {
        Error::TooManyFreeCoordinates { max, .. } => format!(
            "--control-points {}: {e}; the mass has 3 (control points - 6) free coordinates, so at most {} control points per axis",
            args.control_points,
            max / 3 + 6
        )
        .into(),
        e => Box::<dyn std::error::Error>::from(e),
    })?;
    println!("scoring path: {}", planner.path());
    let mut rec = common::recorder(&args.out, args.no_log)?;
    if let Some(flag) = common::ctrl_c() {
        planner.set_interrupt(flag);
    }
    let plan = planner.optimise(&mut common::watch(
        args.iterations,
        pb.family(),
        rec.as_mut(),
        |y| [y[0], y[1], y[2]],
    )?)?;
    let limits = pb
        .symmetric_input_limits()
        .ok_or("the mass problem has symmetric input limits")?;
    let (plan, certification) = if args.certify || args.second_order {
        if gaussian {
            return Err("--certify is for the box uncertainty".into());
        }
        let cfg = mass::certify_config(args.seed, args.samples, args.path, args.second_order);
        let (certified, c) = certify(&pb, &plan, limits, shape, &cfg)?;
        common::print_certification(&c, "N");
        (certified, Some(c))
    } else {
        (plan, None)
    };

    // a Gaussian has no worst case: its chance tube and the 1-sigma ellipsoid
    let shapes: Vec<TubeShape> = if gaussian {
        vec![shape, TubeShape::Ellipsoid]
    } else {
        vec![
            TubeShape::Hyperbox,
            TubeShape::Superquadric { k: args.k },
            TubeShape::Ellipsoid,
        ]
    };
    let ev = pb.evaluate(&plan.reference, &shapes)?;
    if let Some(path) = &args.export {
        let labels = ExportLabels::cartesian(["x", "y", "z"]);
        let (r, period) = (&plan.reference, args.export_period);
        let samples = export::sample_evaluation(&pb, r, &ev, shape, period, labels)?;
        common::export_samples(path, samples, shape)?;
    }
    // the curvature the first-order tube leaves out (a second-order rollout, exact Hessians);
    // a Gaussian has no worst case
    let second = (!gaussian)
        .then(|| rollout_second_order(pb.system(), &plan.reference, pb.grid()))
        .transpose()?;
    let rep = montecarlo::validate_plan(
        &pb,
        &plan.reference,
        &ev,
        &MonteCarlo {
            samples: args.mc.unwrap_or(if gaussian {
                2000
            } else {
                mass::MONTE_CARLO_DRAWS
            }),
            seed: args.seed,
            shapes: shapes.to_vec(),
            tube_skip: pb.tube_skip(),
            keep: if args.no_log || gaussian { 0 } else { 10 },
            epsilon,
            chance_tube: gaussian.then_some(shape),
            second_order: second.as_ref().map(|s| s.input_quadratic(pb.uncertainty())),
            ..MonteCarlo::default()
        },
    )?;
    if gaussian {
        let planned = Planned {
            plan: &plan,
            ev: &ev,
            shapes: &shapes,
            shape,
            threads,
        };
        return report_gaussian(&args, &pb, &planned, &rep, rec);
    }
    let hb_margin = ev.margin_of(TubeShape::Hyperbox).unwrap_or(f64::NAN);
    println!(
        "3D mass: {} control points/axis, {:?}, ts = 5 ms, {} samples, +-25 %, |u| <= 16 N, constraint tube: {}",
        args.control_points,
        args.integrator,
        pb.grid().samples,
        match shape {
            TubeShape::Superquadric { k } => format!("superquadric k={k}"),
            s => s.name().to_string(),
        }
    );
    println!();
    println!(
        "{:<44} {:>14} {:>12} {:>6} {:>9} {:>9}",
        "method", "||PiWPi'||_F", "box margin N", "iters", "rollouts", "wall s"
    );
    println!(
        "{:<44} {:>14.7e} {:>12.4} {:>6} {:>9} {:>9.3}",
        format!(
            "this crate (sampling, {threads} threads){}",
            if plan.feasible { "" } else { " INFEASIBLE" }
        ),
        plan.score.objective,
        hb_margin,
        plan.iterations,
        plan.rollouts,
        plan.wall.as_secs_f64()
    );
    use mass::{PAPER_COST_HYPERBOX as C_HB, PAPER_COST_SUPERQUADRIC as C_SQ};
    use mass::{PAPER_ITERATIONS_HYPERBOX as I_HB, PAPER_ITERATIONS_SUPERQUADRIC as I_SQ};
    use mass::{PAPER_MARGIN_HYPERBOX as M_HB, PAPER_MARGIN_SUPERQUADRIC as M_SQ};
    for (label, cost, margin, iterations) in [
        ("paper: Ipopt, superquadric k=50", C_SQ, M_SQ, I_SQ),
        ("paper: Ipopt, hyperbox (no convergence)", C_HB, M_HB, I_HB),
    ] {
        println!("{label:<44} {cost:>14.7e} {margin:>12.4} {iterations:>6}");
    }
    println!(
        "{:<44} {:>14.7e} {:>12}",
        "certified optimum (convex solver, hyperbox)",
        mass::CERTIFIED_OPTIMUM_HYPERBOX,
        "0"
    );
    if args.integrator == Integrator::Euler && args.control_points == 9 {
        println!(
            "gap to the certified optimum: {:+.4} %   stop: {:?}",
            100.0 * (plan.score.objective / mass::CERTIFIED_OPTIMUM_HYPERBOX - 1.0),
            plan.stop
        );
    } else {
        println!(
            "(the certified optimum is for the paper's discretisation: Euler, 9 control points)   stop: {:?}",
            plan.stop
        );
    }
    if !plan.feasible {
        println!(
            "no reference met the exact constraint: least relative violation {:.4e}",
            plan.score.violation
        );
    }
    println!();
    print!("{}", rep.table("Monte Carlo (no saturation)", "N"));
    let so = second
        .as_ref()
        .ok_or("box mode has a second-order rollout")?
        .input_bound(pb.uncertainty(), limits)?;
    common::print_second_order(&so, "N");

    let run = PlanRun {
        shape,
        threads,
        integrator: args.integrator,
        seed: args.seed,
    };
    let summary = MassSummary {
        plan: PlanSummary::of(&plan, &ev, &shapes, run),
        control_points: args.control_points,
        montecarlo: &rep,
        seed: args.seed,
        second_order: Some(&so),
        certification: certification.as_ref(),
        gaussian: None,
    }
    .to_json();
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        record_plan(&mut r, &pb, &ev.trajectory, args.k)?;
        let (path, half) = mass::position_tube(&ev.trajectory, pb.uncertainty());
        r.scene(&ev.trajectory.t, &path, &half)?;
        record_montecarlo(&mut r, &ev.trajectory, &rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}

/// The table, summary and log of a Gaussian plan: the objective is `‖Π Σ Πᵀ‖_F` (the norm of
/// the linearised terminal covariance), the constraint a chance tube, and the paper's numbers
/// (for its box) do not apply.
fn report_gaussian(
    args: &Args,
    pb: &sensitivity_tubes::Problem<sensitivity_tubes::robots::point_mass::PointMass, 2>,
    planned: &Planned<'_>,
    rep: &montecarlo::Report,
    rec: Option<sensitivity_tubes::record::Recorder>,
) -> Result<(), Box<dyn std::error::Error>> {
    let Planned {
        plan,
        ev,
        shapes,
        shape,
        threads,
    } = *planned;
    let epsilon = 1.0 - args.confidence;
    let kind = match shape {
        _ if args.tube.is_some() => "given by --tube",
        _ if args.joint => "joint over the trajectory",
        _ => "per constraint",
    };
    println!(
        "3D mass: {} control points/axis, {:?}, ts = 5 ms, {} samples, Gaussian parameters sigma = {} % of nominal (independent), |u| <= 16 N",
        args.control_points,
        args.integrator,
        pb.grid().samples,
        100.0 * args.sigma
    );
    println!(
        "constraint tube: {shape} ({kind}; confidence {}, eps = {epsilon:.4})",
        args.confidence
    );
    println!();
    println!(
        "{:<44} {:>16} {:>15} {:>6} {:>9} {:>9}",
        "method", "||Pi S Pi'||_F", "chance margin N", "iters", "rollouts", "wall s"
    );
    println!(
        "{:<44} {:>16.7e} {:>15.4} {:>6} {:>9} {:>9.3}",
        format!(
            "this crate (sampling, {threads} threads){}",
            if plan.feasible { "" } else { " INFEASIBLE" }
        ),
        plan.score.objective,
        ev.margin_of(shape).unwrap_or(f64::NAN),
        plan.iterations,
        plan.rollouts,
        plan.wall.as_secs_f64()
    );
    println!("stop: {:?}", plan.stop);
    if !plan.feasible {
        println!(
            "no reference met the chance constraint: least relative violation {:.4e}",
            plan.score.violation
        );
    }
    println!();
    print!(
        "{}",
        rep.table("Monte Carlo (Gaussian draws, no saturation)", "N")
    );
    if let (true, Some(g)) = (args.joint && args.tube.is_none(), &rep.gaussian) {
        // the joint tube promises P(any violation) <= eps; per constraint it is conservative
        println!(
            "  joint tube: P(any limit exceeded) <= eps is {} ({:.4} against the upper 99 % binomial bound {:.4}); the rate at the most active constraint is expected far below eps",
            if g.any_violation_rate <= g.ci_high {
                "consistent"
            } else {
                "VIOLATED"
            },
            g.any_violation_rate,
            g.ci_high
        );
    }

    let run = PlanRun {
        shape,
        threads,
        integrator: args.integrator,
        seed: args.seed,
    };
    let summary = MassSummary {
        plan: PlanSummary::of(plan, ev, shapes, run),
        control_points: args.control_points,
        montecarlo: rep,
        seed: args.seed,
        second_order: None,
        certification: None,
        gaussian: Some(GaussianMass {
            uncertainty: pb.uncertainty(),
            sigma_relative: args.sigma,
            confidence: args.confidence,
            joint: args.joint,
            tube: kind,
        }),
    }
    .to_json();
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        // the plan and draw topics carry hyperbox/superquadric/ellipsoid tubes, which a
        // Gaussian does not have: only the iterations and the scene (with the chance tube)
        let (path, half) = sensitivity_tubes::task::position_tube(
            &ev.trajectory,
            pb.uncertainty(),
            [0, 1, 2],
            shape,
            0,
        );
        r.scene(&ev.trajectory.t, &path, &half)?;
        let done = r.finish()?;
        println!(
            "log: {} ({} messages; no /plan or /montecarlo topics for a Gaussian)",
            done.path.display(),
            done.total()
        );
    }
    Ok(())
}

/// A plan with its evaluation, the shapes it was evaluated on, the constraint tube and the
/// thread count: what the table and the summary report.
#[derive(Clone, Copy)]
struct Planned<'a> {
    plan: &'a PlanResult,
    ev: &'a Evaluation<2>,
    shapes: &'a [TubeShape],
    shape: TubeShape,
    threads: usize,
}
