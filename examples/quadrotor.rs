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
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo, Report};
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary};
use sensitivity_tubes::record::{record_montecarlo, record_plan};
use sensitivity_tubes::robots::quadrotor::{self, Forest, QuadrotorParams};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{ClosedLoop, Evaluation, Integrator, TubeShape};
use serde_json::json;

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

/// The two margins of a rollout (negative: violated): thrust (hyperbox tube against
/// `[f_min, f_max]`) and trees (signed distance of the position tube to the nearest tree,
/// less the clearance).
fn margins(pb: &quadrotor::ForestProblem, ev: &Evaluation<7>) -> (f64, f64) {
    let trees = pb.task().obstacles().next().expect("the forest has trees");
    let distance = trees.margin(
        &ev.trajectory,
        pb.uncertainty(),
        TubeShape::Hyperbox,
        pb.tube_skip(),
    );
    (
        ev.margin_of(TubeShape::Hyperbox).unwrap_or(f64::NAN),
        distance - trees.clearance,
    )
}

/// The Monte Carlo summary of the keys.
fn mc_json(rep: &Report, saturated: bool, seed: u64) -> serde_json::Value {
    let mut v = rep.to_json(seed, saturated);
    v["samples"] = json!(rep.draws - rep.vertices);
    v["draws"] = json!(rep.draws);
    v["max_thrust"] = json!(rep.max_u);
    v["min_thrust"] = json!(rep.min_u);
    v["obstacle_hits"] = json!(rep.obstacle_hits);
    v["worst_penetration"] = json!(rep.worst_penetration);
    v["min_obstacle_distance"] = json!(rep.min_obstacle_distance);
    v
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
    let (thrust_guess, clear_guess) = margins(&pb, &ev_guess);
    let (thrust_plan, clear_plan) = margins(&pb, &ev);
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
    let tr = &ev.trajectory;
    let drift = (0..tr.len())
        .map(|i| {
            let q = &tr.x_at(i)[6..10];
            ((q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt() - 1.0).abs()
        })
        .fold(0.0f64, f64::max);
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

    let sys = pb.system();
    let gains = sys.gains;
    let mut plan_json = PlanSummary::of(
        &plan,
        &ev,
        &shapes,
        PlanRun {
            shape: TubeShape::Hyperbox,
            threads,
            integrator: Integrator::Rk4,
            seed: args.seed,
        },
    )
    .to_json();
    plan_json["obstacle_margin"] = json!(clear_plan);
    plan_json["coefficients_convention"] = json!(format!(
        "per flat output x, y, z, yaw: monomials in absolute time t in [0, {}] s, highest power first",
        args.tf
    ));
    let mut mc_no_sat = mc_json(&rep, false, args.seed);
    mc_no_sat["saturated_run"] = mc_json(&rep_sat, true, args.seed);
    let hw = pb.uncertainty().half_width();
    let summary = json!({
        "model": {
            "mass": sys.nominal.mass,
            "inertia": sys.nominal.inertia,
            "arm_length": sys.nominal.arm_length,
            "c_tau_f": sys.nominal.c_tau_f,
            "gains": {"k_x": gains.kx, "k_v": gains.kv, "k_R": gains.kr, "k_Omega": gains.kw},
            "attitude": "unit quaternion (w, x, y, z), body to world; R = R_h(q)/|q|^2",
            "attitude_drift": drift,
            "integrator": "rk4",
            "dt": forest.ts,
            "tf": forest.tf,
            "gravity": quadrotor::GRAVITY,
            "desired_rates": quadrotor::DESIRED_RATES,
            "start": forest.start,
            "goal": forest.goal,
        },
        "parameters": quadrotor::PARAMETER_NAMES
            .iter()
            .zip(sys.nominal())
            .zip(hw)
            .map(|((name, nominal), delta)| json!({"name": name, "nominal": nominal, "delta": delta}))
            .collect::<Vec<_>>(),
        "rotor_limits": forest.rotor_limits,
        "altitude_limits": forest.altitude,
        "clearance": forest.clearance,
        "obstacles": forest.obstacles.iter().map(|o| o.to_json()).collect::<Vec<_>>(),
        "plan": {
            "feasible": plan.feasible,
            "cost": ev.cost,
            "hyperbox_margin": thrust_plan,
            "obstacle_margin": clear_plan,
            "obstacle_margin_convention": "min over time and trees of the signed distance between the position tube (hyperbox) and the tree, less the clearance",
            "coefficients": plan.reference.to_monomials(),
            "rollouts": plan.rollouts,
            "wall_s": plan.wall.as_secs_f64(),
            "details": plan_json,
        },
        "initial_guess": {
            "cost": ev_guess.cost,
            "hyperbox_margin": thrust_guess,
            "obstacle_margin": clear_guess,
            "feasible": ev_guess.violation == 0.0,
        },
        "montecarlo": mc_no_sat,
        "certification": certification.as_ref().map(|c| c.to_json()),
    });
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        record_plan(&mut r, &pb, &ev.trajectory, 50.0)?;
        // the path with its position tube and the vehicle along it
        sys.draw(&mut r, &ev.trajectory, pb.uncertainty())?;
        record_montecarlo(&mut r, &ev.trajectory, &rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}
