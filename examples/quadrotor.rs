//! A quadrotor (Lee, Leok and McClamroch's vehicle and geometric SE(3) controller) flies
//! through a forest of vertical cylinders that blocks the straight line, with every rotor's
//! thrust tube inside `[f_min, f_max]` and the whole position tube clear of every tree, under
//! uncertain mass, inertias, drag-to-thrust ratio and centre-of-mass offset. The plan is
//! validated by Monte Carlo over the box's vertices and random draws, with and without rotor
//! saturation, and optionally certified on fresh draws.
//!
//! `cargo run --release --example quadrotor -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::dynamic::Robot;
use sensitivity_tubes::eval::certify::{CertifyConfig, certify_bounds};
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary, QuadrotorSummary};
use sensitivity_tubes::record::{record_montecarlo, record_plan};
use sensitivity_tubes::robots::quadrotor::{self, Forest, QuadrotorParams};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Integrator, TubeShape};

#[derive(Parser)]
#[command(about = "A quadrotor through a forest, rotor-thrust and position tubes")]
struct Args {
    /// Candidates per iteration K.
    #[arg(long, default_value_t = 32)]
    samples: usize,
    /// Iteration budget.
    #[arg(long, default_value_t = 600)]
    iterations: usize,
    /// Seed of the planner and the Monte Carlo.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Flight time (s).
    #[arg(long, default_value_t = 6.0)]
    tf: f64,
    /// Lower rotor thrust bound f_min (N).
    #[arg(long, default_value_t = 1.0)]
    f_min: f64,
    /// Upper rotor thrust bound f_max (N).
    #[arg(long, default_value_t = 18.0)]
    f_max: f64,
    /// Distance the position tube keeps from every tree (m).
    #[arg(long, default_value_t = 0.01)]
    clearance: f64,
    /// Half-width of the mass, relative (`20%` or `0.2`).
    #[arg(long, default_value = "20%", value_parser = common::fraction)]
    mass: f64,
    /// Half-width of each principal inertia, relative (`20%` or `0.2`).
    #[arg(long, default_value = "20%", value_parser = common::fraction)]
    inertia: f64,
    /// Half-width of the drag-to-thrust ratio c_tau_f, relative (`20%` or `0.2`).
    #[arg(long, default_value = "20%", value_parser = common::fraction)]
    c_tau_f: f64,
    /// Half-width of each horizontal centre-of-mass offset (m).
    #[arg(long, default_value_t = 0.01)]
    com: f64,
    /// Initial exploration scale (m, rad for yaw).
    #[arg(long, default_value_t = 0.3)]
    sigma0: f64,
    /// Monte Carlo draws (plus the 2^7 = 128 vertices).
    #[arg(long, default_value_t = 500)]
    mc: usize,
    /// After planning, certify the plan on fresh draws (tightening the rotor bounds).
    #[arg(long)]
    certify: bool,
    /// How candidates are scored (auto: the fastest exact path).
    #[arg(long, default_value = "auto")]
    path: Path,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/quadrotor.summary.json")]
    summary: String,
    /// MCAP log path.
    #[arg(long, default_value = "logs/quadrotor.mcap")]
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
    let forest = Forest {
        tf: args.tf,
        rotor_limits: [args.f_min, args.f_max],
        clearance: args.clearance,
        ..Forest::default()
    };
    let nominal = QuadrotorParams::default();
    let unc = quadrotor::parameter_box(&nominal, args.mass, args.inertia, args.c_tau_f, args.com)?;
    let pb = quadrotor::forest_problem(&forest, unc)?;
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

    let bounds = pb.input_limits().expect("rotor limits").0.clone();
    let (plan, certification) = if args.certify {
        let cfg = CertifyConfig {
            seed: args.seed,
            planner: PlannerConfig {
                samples: args.samples,
                max_iterations: 600,
                sigma0: 0.1,
                seed: args.seed,
                path: args.path,
                ..PlannerConfig::default()
            },
            draws: 500,
            validation_draws: 1000,
            margin: 0.25,
            ..CertifyConfig::default()
        };
        let (certified, c) = certify_bounds(&pb, &plan, &bounds, TubeShape::Hyperbox, &cfg)?;
        common::print_certification(&c, "N");
        (certified, Some(c))
    } else {
        (plan, None)
    };

    let shapes = [
        TubeShape::Hyperbox,
        TubeShape::Superquadric { k: 50.0 },
        TubeShape::Ellipsoid,
    ];
    let guess = pb.family().curve(&pb.family().min_norm_guess()?)?;
    let ev_guess = pb.evaluate(&guess, &shapes)?;
    let ev = pb.evaluate(&plan.reference, &shapes)?;
    let (thrust_guess, clear_guess) = quadrotor::forest_margins(&pb, &ev_guess);
    let (thrust_plan, clear_plan) = quadrotor::forest_margins(&pb, &ev);
    let obstacles = pb.task().obstacles().next().expect("trees").clone();
    let mc = |saturate: bool, keep: usize| {
        montecarlo::validate_plan(
            &pb,
            &plan.reference,
            &ev,
            &MonteCarlo {
                samples: args.mc,
                seed: args.seed,
                saturate,
                shapes: shapes.to_vec(),
                keep,
                obstacles: vec![obstacles.clone()],
                ..MonteCarlo::default()
            },
        )
    };
    let rep = mc(false, if args.no_log { 0 } else { 10 })?;
    let rep_sat = mc(true, 0)?;

    println!(
        "quadrotor (Lee et al. 2010), +-{:.0} % mass, +-{:.0} % inertias, +-{:.0} % c_tau_f, +-{} m centre of mass; rotor thrust tubes in [{}, {}] N; {} trees kept {} m clear",
        100.0 * args.mass,
        100.0 * args.inertia,
        100.0 * args.c_tau_f,
        args.com,
        args.f_min,
        args.f_max,
        forest.obstacles.len(),
        args.clearance
    );
    println!();
    println!(
        "{:<16} {:>14} {:>16} {:>16} {:>9}",
        "reference", "kernel", "thrust margin N", "tree margin m", "feasible"
    );
    for (name, e, thrust, clear, feasible) in [
        (
            "straight guess",
            &ev_guess,
            thrust_guess,
            clear_guess,
            ev_guess.violation == 0.0,
        ),
        ("plan", &ev, thrust_plan, clear_plan, plan.feasible),
    ] {
        println!(
            "{:<16} {:>14.6e} {:>16.4} {:>16.4} {:>9}",
            name, e.cost, thrust, clear, feasible
        );
    }
    println!(
        "planning: {} iterations, {} rollouts, {:.2} s, stop {:?}",
        plan.iterations,
        plan.rollouts,
        plan.wall.as_secs_f64(),
        plan.stop
    );
    // the quaternion's norm along the plan: RK4 does not keep it at 1 (the rotation is taken
    // as R_h(q)/|q|^2, so this changes nothing computed)
    let drift = quadrotor::attitude_drift(&ev.trajectory);
    println!("attitude: max | |q| - 1 | along the plan {drift:.2e}");
    println!();
    for (title, r) in [
        ("Monte Carlo (no saturation)", &rep),
        ("Monte Carlo (rotors saturated at their bounds)", &rep_sat),
    ] {
        print!("{}", r.table(title, "N"));
        println!(
            "  thrust in [{:.3}, {:.3}] N, {} of {} draws beyond the bounds (worst excess {:+.4} N); {} hit a tree (deepest {:.2e} m), closest approach {:+.4} m",
            r.min_u,
            r.max_u,
            r.limit_violations,
            r.draws,
            r.worst_limit_excess,
            r.obstacle_hits,
            r.worst_penetration,
            r.min_obstacle_distance
        );
    }

    let summary = QuadrotorSummary {
        problem: &pb,
        forest: &forest,
        plan: PlanSummary::of(
            &plan,
            &ev,
            &shapes,
            PlanRun {
                shape: TubeShape::Hyperbox,
                threads,
                integrator: Integrator::Rk4,
                seed: args.seed,
            },
        ),
        evaluation: &ev,
        guess: &ev_guess,
        montecarlo: &rep,
        saturated: &rep_sat,
        seed: args.seed,
        certification: certification.as_ref(),
    }
    .to_json();
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        record_plan(&mut r, &pb, &ev.trajectory, 50.0)?;
        // the path with its position tube and the vehicle along it
        pb.system().draw(&mut r, &ev.trajectory, pb.uncertainty())?;
        record_montecarlo(&mut r, &ev.trajectory, &rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}
