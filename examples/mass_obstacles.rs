//! The paper's 3D mass (±25 % mass and damping, `|u_i| + α_i ≤ 16 N`) from its start to its
//! goal past two spheres that block the straight line, with the whole **position tube** (the
//! box `p ± α` of the hyperbox radii of the position states) kept clear of them. The min-norm
//! guess flies straight through both; the plan goes around, and a Monte Carlo over the
//! parameter box reports how close the perturbed runs come.
//!
//! `cargo run --release --example mass_obstacles -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary};
use sensitivity_tubes::record::{record_montecarlo, record_plan};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;

#[derive(Parser)]
#[command(about = "The paper's 3D mass past two spherical obstacles, position tube clear")]
struct Args {
    /// Candidates per iteration K.
    #[arg(long, default_value_t = 64)]
    samples: usize,
    /// Iteration budget.
    #[arg(long, default_value_t = 800)]
    iterations: usize,
    /// Seed of the planner and the Monte Carlo.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Radius of both spheres (m); they sit at 1/3 and 2/3 of the straight line.
    #[arg(long, default_value_t = 0.6)]
    radius: f64,
    /// Control points per axis (9: the paper's degree-8 polynomial).
    #[arg(long, default_value_t = 9)]
    control_points: usize,
    /// Initial exploration scale (m).
    #[arg(long, default_value_t = 0.3)]
    sigma0: f64,
    /// Monte Carlo draws (plus the 4 vertices).
    #[arg(long, default_value_t = 1000)]
    mc: usize,
    /// How candidates are scored (auto: the fastest path that supports obstacles).
    #[arg(long, default_value = "auto")]
    path: Path,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mass_obstacles.summary.json")]
    summary: String,
    /// MCAP log path.
    #[arg(long, default_value = "logs/mass_obstacles.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let threads = common::init_threads(args.threads)?;
    let obstacles = mass::blocking_spheres(args.radius);
    // the paper's problem (kernel objective, 16 N input tube) plus the obstacle constraint
    let pb = mass::paper_problem(Integrator::Euler, args.control_points)?
        .to_builder()
        .term(obstacles.clone())
        .build()?;
    let (plan, rec) = common::plan_watched(
        &pb,
        PlannerConfig {
            samples: args.samples,
            max_iterations: args.iterations,
            sigma0: args.sigma0,
            seed: args.seed,
            path: args.path,
            ..PlannerConfig::default()
        },
        &args.out,
        args.no_log,
        |y| [y[0], y[1], y[2]],
    )?;

    let shapes = [
        TubeShape::Hyperbox,
        TubeShape::Superquadric { k: 50.0 },
        TubeShape::Ellipsoid,
    ];
    let guess = pb.family().curve(&pb.family().min_norm_guess()?)?;
    let (skip, unc) = (pb.tube_skip(), pb.uncertainty());
    let clearance = |ev: &sensitivity_tubes::Evaluation<2>| {
        obstacles.margin(&ev.trajectory, unc, TubeShape::Hyperbox, skip)
    };
    let ev_guess = pb.evaluate(&guess, &shapes)?;
    let ev = pb.evaluate(&plan.reference, &shapes)?;
    let rep = montecarlo::validate_plan(
        &pb,
        &plan.reference,
        &ev,
        &MonteCarlo {
            samples: args.mc,
            seed: args.seed,
            shapes: shapes.to_vec(),
            tube_skip: skip,
            keep: if args.no_log { 0 } else { 10 },
            obstacles: vec![obstacles.clone()],
            ..MonteCarlo::default()
        },
    )?;
    let hb = |e: &sensitivity_tubes::Evaluation<2>| e.margin_of(TubeShape::Hyperbox);
    println!(
        "3D mass, +-25 %, |u| + alpha <= 16 N, two spheres of radius {} m on the straight line",
        args.radius
    );
    println!();
    println!(
        "{:<26} {:>14} {:>15} {:>14} {:>9}",
        "reference", "||PiWPi'||_F", "obstacle m (*)", "box margin N", "feasible"
    );
    for (name, e, feasible) in [
        ("min-norm guess", &ev_guess, ev_guess.violation == 0.0),
        ("plan", &ev, plan.feasible),
    ] {
        println!(
            "{:<26} {:>14.7e} {:>15.4} {:>14.4} {:>9}",
            name,
            e.cost,
            clearance(e),
            hb(e).unwrap_or(f64::NAN),
            feasible
        );
    }
    println!(
        "(*) min over time and obstacles of the signed distance between the position tube and the sphere (negative: overlap)"
    );
    println!(
        "planning: {} iterations, {} rollouts, {:.2} s, stop {:?}",
        plan.iterations,
        plan.rollouts,
        plan.wall.as_secs_f64(),
        plan.stop
    );
    println!();
    print!("{}", rep.table("Monte Carlo (no saturation)", "N"));
    // a perturbed run closer to an obstacle than the tube allows is linearisation error
    let inside_tube = (clearance(&ev) - rep.min_obstacle_distance).max(0.0);
    println!(
        "  obstacles: {} of {} draws hit one, deepest penetration {:.3e} m; closest approach of any draw {:+.4} m against the tube's {:+.4} m (linearisation error: {:.3e} m)",
        rep.obstacle_hits,
        rep.draws,
        rep.worst_penetration,
        rep.min_obstacle_distance,
        clearance(&ev),
        inside_tube
    );

    let mut plan_json = PlanSummary::of(
        &plan,
        &ev,
        &shapes,
        PlanRun {
            shape: TubeShape::Hyperbox,
            threads,
            integrator: Integrator::Euler,
            seed: args.seed,
        },
    )
    .to_json();
    plan_json["obstacle_margin"] = json!(clearance(&ev));
    plan_json["coefficients_convention"] = json!(
        "per axis x, y, z: monomials in absolute time t in [0, 5] s, highest power first (null for B-splines with interior knots)"
    );
    let mut mc = rep.to_json(args.seed, false);
    mc["obstacle_hits"] = json!(rep.obstacle_hits);
    mc["worst_penetration"] = json!(rep.worst_penetration);
    mc["min_obstacle_distance"] = json!(rep.min_obstacle_distance);
    mc["linearisation_error_m"] = json!(inside_tube);
    let spheres: Vec<_> = obstacles.obstacles.iter().map(|o| o.to_json()).collect();
    let summary = json!({
        "obstacles": spheres,
        "guess": {
            "cost": ev_guess.cost,
            "obstacle_margin": clearance(&ev_guess),
            "hyperbox_margin": hb(&ev_guess),
            "coefficients": guess.to_monomials(),
        },
        "plan": plan_json,
        "montecarlo": mc,
    });
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        // the plan, and the task's obstacles on /scene/obstacles
        record_plan(&mut r, &pb, &ev.trajectory, 50.0)?;
        let (path, half) = mass::position_tube(&ev.trajectory, unc);
        r.scene(&ev.trajectory.t, &path, &half)?;
        record_montecarlo(&mut r, &ev.trajectory, &rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}
