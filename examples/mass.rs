//! Plan the paper's 3D-mass problem (Sec. IV-A) with exact hyperbox input tubes, then validate
//! the plan by Monte Carlo.
//!
//! `cargo run --release --example mass -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::planner::{Planner, PlannerConfig};
use sensitivity_tubes::problems::mass;
use sensitivity_tubes::record::{record_montecarlo, record_plan};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;
use std::time::Duration;

#[derive(Parser)]
#[command(about = "Robust planning of the paper's 3D mass (Sec. IV-A)")]
struct Args {
    /// Candidates per iteration K.
    #[arg(long, default_value_t = 64)]
    samples: usize,
    /// Iteration budget.
    #[arg(long, default_value_t = 600)]
    iterations: usize,
    /// Wall-time budget in seconds (0: none).
    #[arg(long, default_value_t = 0.0)]
    time_budget: f64,
    /// Seed of the planner and the Monte Carlo.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Tube used in the constraint: box, ellipsoid or superquadric:K.
    #[arg(long, default_value = "box")]
    tube: TubeShape,
    /// Order of the superquadric tube evaluated beside the box and the ellipsoid.
    #[arg(long, default_value_t = 50.0)]
    k: f64,
    /// Integrator: euler (the paper's discretisation) or rk4.
    #[arg(long, default_value = "euler")]
    integrator: Integrator,
    /// Control points per axis (9 = the paper's degree-8 polynomial; more: clamped B-spline).
    #[arg(long, default_value_t = 9)]
    control_points: usize,
    /// Monte Carlo draws (plus the 4 vertices).
    #[arg(long, default_value_t = 100)]
    mc: usize,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How candidates are scored (every path is exact; the plan's score is always re-checked
    /// on the generic path).
    #[arg(long, default_value = "auto")]
    path: Path,
    /// Initial exploration scale (m).
    #[arg(long, default_value_t = 0.3)]
    sigma0: f64,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mass.summary.json")]
    summary: String,
    /// MCAP log path (open it in Foxglove with examples/foxglove_layout.json).
    #[arg(long, default_value = "logs/mass.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
    /// Turn off the active covariance update (negative weights for the worse half).
    #[arg(long)]
    passive: bool,
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let threads = common::init_threads(args.threads)?;
    let shape = args.tube;
    let pb = mass::paper_problem(args.integrator, args.control_points)?;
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
    let mut planner = Planner::new(&pb, cfg)?;
    println!("scoring path: {}", planner.path());
    let mut rec = common::recorder(&args.out, args.no_log)?;
    let plan = common::optimise(&mut planner, &pb, args.iterations, rec.as_mut(), |y| {
        [y[0], y[1], y[2]]
    })?;

    let shapes = [
        TubeShape::Hyperbox,
        TubeShape::Superquadric { k: args.k },
        TubeShape::Ellipsoid,
    ];
    let ev = pb.evaluate(&plan.reference, &shapes)?;
    let rep = montecarlo::validate(
        pb.system(),
        &plan.reference,
        pb.grid(),
        &ev.trajectory,
        pb.uncertainty(),
        pb.symmetric_input_limits()
            .ok_or("the mass problem has symmetric input limits")?,
        &MonteCarlo {
            samples: args.mc,
            seed: args.seed,
            shapes: shapes.to_vec(),
            tube_skip: pb.tube_skip(),
            keep: if args.no_log { 0 } else { 10 },
            ..MonteCarlo::default()
        },
    )?;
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
    println!(
        "{:<44} {:>14.7e} {:>12.4} {:>6}",
        "paper: Ipopt, superquadric k=50", 3.5481972e-08, 3.625, 31
    );
    println!(
        "{:<44} {:>14.7e} {:>12.4} {:>6}",
        "paper: Ipopt, hyperbox (no convergence)", 4.9003804e-05, 5.1789, 10000
    );
    println!(
        "{:<44} {:>14.7e} {:>12}",
        "certified optimum (convex solver, hyperbox)", 3.4265917e-09, "0"
    );
    if args.integrator == Integrator::Euler && args.control_points == 9 {
        println!(
            "gap to the certified optimum: {:+.4} %   stop: {:?}",
            100.0 * (plan.score.objective / 3.4265917e-09 - 1.0),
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
    common::print_montecarlo("Monte Carlo (no saturation)", &rep, "N");

    let mut plan_json = common::plan_json(
        &plan,
        &ev,
        &shapes,
        shape,
        threads,
        args.integrator,
        args.seed,
    );
    plan_json["control_points_per_axis"] = json!(args.control_points);
    plan_json["coefficients_convention"] = json!(
        "per axis x, y, z: monomials in absolute time t in [0, 5] s, highest power first (null for B-splines with interior knots)"
    );
    let summary = json!({
        "plan": plan_json,
        "paper": {"ipopt_superquadric_k50": 3.5481972e-08, "ipopt_hyperbox": 4.9003804e-05, "certified_optimum_hyperbox": 3.4265917e-09},
        "montecarlo": common::montecarlo_json(&rep, args.seed, false),
    });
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
