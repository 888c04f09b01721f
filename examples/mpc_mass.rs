//! Online robust MPPI on the paper's 3D mass: from its start to its goal past two spheres
//! that block the straight line (the obstacle field of `mass_obstacles`), mass and damping
//! ±25 %, `|u_i| ≤ 16 N`, a lateral force pulse mid-motion. Every `T_r` the planner replans
//! the remaining motion from the measured state; the true plants (draws in the parameter box
//! and its vertices) run three ways side by side: the offline robust plan without
//! replanning, online MPPI with nominal constraints only, and online MPPI with the exact
//! hyperbox tubes.
//!
//! `cargo run --release --example mpc_mass -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::eval::harness::{
    Comparison, Disturbance, HarnessConfig, PlantSet, offline_plans,
};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::record::online::MpcDrawing;
use sensitivity_tubes::task::{Effort, Obstacle, Obstacles};
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;

#[derive(Parser)]
#[command(about = "Online robust MPPI on the 3D mass through an obstacle field, three ways")]
struct Args {
    /// Replanning period T_r (s), a multiple of the 5 ms grid.
    #[arg(long, default_value_t = 0.1)]
    period: f64,
    /// Planning window (s): each cycle re-plans this much and rejoins the reference in force
    /// at its end (0: the whole remaining motion, a shrinking horizon).
    #[arg(long, default_value_t = 1.5)]
    window: f64,
    /// Candidates per iteration of each cycle.
    #[arg(long, default_value_t = 128)]
    samples: usize,
    /// Iterations per cycle (the budget is samples × iterations rollouts).
    #[arg(long, default_value_t = 8)]
    iterations: usize,
    /// Exploration scale of each cycle around the warm start (m).
    #[arg(long, default_value_t = 0.05)]
    sigma: f64,
    /// True plants drawn uniformly in the parameter box (the 4 vertices are added).
    #[arg(long, default_value_t = 100)]
    plants: usize,
    /// Lateral force pulse (N, along z), 0 for none.
    #[arg(long, default_value_t = 2.0)]
    pulse: f64,
    /// When the pulse starts (s) and how long it lasts (s).
    #[arg(long, num_args = 2, default_values_t = [2.0, 0.2])]
    pulse_at: Vec<f64>,
    /// Radius of both spheres (m), at 1/3 and 2/3 of the straight line.
    #[arg(long, default_value_t = 0.6)]
    radius: f64,
    /// Weight of the running effort cost `w Σ t_s ‖u‖²` added to the paper's kernel objective
    /// (it pulls the path towards the straight line, against the obstacles; 0: none).
    #[arg(long, default_value_t = 0.0)]
    effort: f64,
    /// Offline plan: iterations of 64 candidates (robust and nominal).
    #[arg(long, default_value_t = 800)]
    offline_iterations: usize,
    /// First-order tubes only: no back-off of the limits for the pulse or for the tube's
    /// linearisation error (no certification).
    #[arg(long)]
    first_order: bool,
    /// No replanning once less than this remains of the motion (s): the tracking loop
    /// settles in about 4 / (ζ ω_n) = 0.8 s, and a reference changed later than that is not
    /// tracked by `t_f`.
    #[arg(long, default_value_t = 1.0)]
    min_horizon: f64,
    /// MCAP log path (one plant, the box's first vertex, through the three modes).
    #[arg(long, default_value = "logs/mpc_mass.mcap")]
    out: String,
    #[command(flatten)]
    online: common::OnlineArgs,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mpc_mass.summary.json")]
    summary: String,
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let threads = common::init_threads(args.online.threads)?;
    let g = mass::MASS_GOAL;
    let on_line = |s: f64| Obstacle::Sphere {
        center: [s * g[0], s * g[1], s * g[2]],
        radius: args.radius,
    };
    let obstacles = Obstacles::new([0, 1, 2], vec![on_line(1.0 / 3.0), on_line(2.0 / 3.0)]);
    let mut b = mass::paper_problem(Integrator::Euler, 9)?
        .to_builder()
        .term(obstacles.clone());
    if args.effort > 0.0 {
        b = b.term(Effort {
            weight: args.effort,
        });
    }
    let pb = b.build()?;
    let limit = pb.symmetric_input_limits().ok_or("input limits")?[0];

    // the planner knows a bound on the pulse (|d_z| <= pulse for at most its duration), not
    // when it comes: the robust plans keep the largest input change it can cause free on z
    let pulse_back_off = if args.first_order || args.pulse == 0.0 {
        0.0
    } else {
        mass::pulse_back_off(
            pb.system(),
            pb.uncertainty(),
            args.pulse.abs(),
            Some(args.pulse_at[1]),
            pb.grid(),
        )?
    };
    println!("pulse back-off on z: {pulse_back_off:.4} N");
    // the offline plans, robust and nominal, that every mode starts from
    let plans = offline_plans(
        &pb,
        &[0.0, 0.0, pulse_back_off],
        !args.first_order,
        args.offline_iterations,
        args.online.seed,
    )?;
    common::print_offline(&plans, "N");
    let robust = &plans.robust;

    let cycle = common::CycleArgs {
        period: args.period,
        window: args.window,
        samples: args.samples,
        iterations: args.iterations,
        sigma: args.sigma,
        min_horizon: args.min_horizon,
    };
    let cfg = HarnessConfig {
        obstacles: vec![obstacles.clone()],
        disturbance: Disturbance {
            pulse: (args.pulse != 0.0).then(|| {
                (
                    args.pulse_at[0],
                    args.pulse_at[1],
                    vec![0.0, 0.0, args.pulse],
                )
            }),
            step: None,
            rate: None,
        },
        ..args
            .online
            .config(&cycle, vec![0, 1, 2], plans.back_off.clone())
    };
    let plants = PlantSet::uniform(&pb, args.plants, args.online.seed)?;
    let mut rec = args.online.recorder(&args.out)?;
    let shown = args.plants; // the first vertex
    let limits = vec![limit; 3];
    let comparison = Comparison {
        problem: &pb,
        plans: &plans,
        plants: &plants,
        config: &cfg,
        seed: args.online.seed,
        shown: rec.is_some().then_some(shown),
    };
    let drawing = MpcDrawing {
        limits: &limits,
        limits_lower: None,
        point3d: &|x: &[f64]| [x[0], x[1], x[2]],
        tube3d: &|tr: &sensitivity_tubes::Trajectory<2>| mass::position_tube(tr, pb.uncertainty()),
    };
    let rows = common::run_and_record(&comparison, rec.as_mut(), &drawing)?;
    println!();
    println!(
        "3D mass, +-25 %, |u| <= {limit} N, two spheres r = {} m, pulse {} N at {:?} s, T_r = {} s, {} plants",
        args.radius,
        args.pulse,
        args.pulse_at,
        args.period,
        plants.len()
    );
    common::print_modes(&rows, "N");
    let extra = json!({
        "pulse": {"force_n": args.pulse, "start_s": args.pulse_at[0], "duration_s": args.pulse_at[1], "axis": "z"},
        "offline_plan": {"cost": robust.score.objective, "feasible": robust.feasible, "shape": TubeShape::Hyperbox.name()},
        "back_off": {"pulse_z": pulse_back_off, "total": plans.back_off},
    });
    let summary = args
        .online
        .summary(&cycle, limit, threads, &plans, &rows.to_json(), extra);
    common::write_summary(&args.summary, &summary)?;
    println!("summary: {}", args.summary);
    args.online.finish(rec)
}
