//! Online robust MPPI on the quadrotor of the `quadrotor` example (the forest, the rotor
//! bounds, the parameter box), with a wind gust that no planner knows: a horizontal force
//! pulse in the middle of the flight. Three ways side by side on the same true plants: the
//! offline robust plan without replanning, online MPPI with nominal constraints, online MPPI
//! with hyperbox tubes.
//!
//! `cargo run --release --example mpc_quadrotor -- --help`; open `logs/mpc_quadrotor.mcap` in
//! Foxglove with the layout `examples/foxglove/mpc_quadrotor.json`.

mod common;

use clap::Parser;
use sensitivity_tubes::eval::harness::{Comparison, PlantSet, offline_plans};
use sensitivity_tubes::record::online::MpcDrawing;
use sensitivity_tubes::robots::quadrotor::{self, Forest, POSITION, QuadrotorParams};
use sensitivity_tubes::task::position_tube;
use sensitivity_tubes::{ClosedLoop, Trajectory, TubeShape};
use serde_json::json;

#[derive(Parser)]
#[command(about = "Online robust MPPI on the quadrotor through the forest, with a wind gust")]
struct Args {
    /// Replanning period T_r (s), a multiple of the 10 ms grid.
    #[arg(long, default_value_t = 0.05)]
    period: f64,
    /// Planning window (s): each cycle re-plans this much and rejoins the reference in force
    /// at its end.
    #[arg(long, default_value_t = 0.3)]
    window: f64,
    /// Candidates per iteration of each cycle.
    #[arg(long, default_value_t = 64)]
    samples: usize,
    /// Iterations per cycle (the budget is samples × iterations rollouts).
    #[arg(long, default_value_t = 8)]
    iterations: usize,
    /// Exploration scale of each cycle around the warm start (m, rad for yaw).
    #[arg(long, default_value_t = 0.05)]
    sigma: f64,
    /// True plants drawn uniformly in the parameter box; the 32 vertices with the three
    /// inertias at the same end of their interval are added.
    #[arg(long, default_value_t = 100)]
    plants: usize,
    /// The gust: horizontal force (N) along x and y.
    #[arg(long, num_args = 2, default_values_t = [0.0, 3.0])]
    gust: Vec<f64>,
    /// The gust's start and duration (s).
    #[arg(long, num_args = 2, default_values_t = [2.5, 0.5])]
    gust_at: Vec<f64>,
    /// Offline plans: iterations of 64 candidates (robust and nominal).
    #[arg(long, default_value_t = 600)]
    offline_iterations: usize,
    /// First-order tubes only: no certification of the offline robust plan, no back-off of
    /// the tube cycles' bounds for the tube's linearisation error.
    #[arg(long)]
    first_order: bool,
    /// No replanning once less than this remains of the flight (s).
    #[arg(long, default_value_t = 0.3)]
    min_horizon: f64,
    /// MCAP log path (one plant, the first of the vertices, through the three modes).
    #[arg(long, default_value = "logs/mpc_quadrotor.mcap")]
    out: String,
    #[command(flatten)]
    online: common::OnlineArgs,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mpc_quadrotor.summary.json")]
    summary: String,
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let threads = common::init_threads(args.online.threads)?;
    let (&[gx, gy], &[g_on, g_len]) = (args.gust.as_slice(), args.gust_at.as_slice()) else {
        return Err("--gust needs F_x F_y and --gust-at start duration".into());
    };
    let forest = Forest::default();
    let nominal = QuadrotorParams::default();
    let unc = quadrotor::parameter_box(&nominal, 0.2, 0.2, 0.2, 0.01)?;
    let pb = quadrotor::forest_problem(&forest, unc)?;
    let [f_min, f_max] = forest.rotor_limits;

    // the robust offline plan certified against the tube's linearisation error (the tube
    // cycles' back-off is its tightening, per side), and the nominal one
    let plans = offline_plans(
        &pb,
        &[0.0; 4],
        !args.first_order,
        args.offline_iterations,
        args.online.seed,
    )?;
    common::print_offline(&plans, "N");

    let cycle = common::CycleArgs {
        period: args.period,
        window: args.window,
        samples: args.samples,
        iterations: args.iterations,
        sigma: args.sigma,
        min_horizon: args.min_horizon,
    };
    let mut cfg = args
        .online
        .config::<7>(&cycle, POSITION.to_vec(), plans.back_off.clone());
    cfg.obstacles = pb.task().obstacles().cloned().collect();
    // a certification tightens each side of a rotor's bounds by its own excess
    cfg.controller.back_off_lower = plans.back_off_lower.clone();
    // the gust as the acceleration F / m_n of the velocity states
    let mut rate = vec![0.0; pb.system().dims().nx];
    (rate[3], rate[4]) = (gx / nominal.mass, gy / nominal.mass);
    cfg.disturbance.rate = Some((g_on, g_len, rate));
    let mut plants = PlantSet::uniform(&pb, args.plants, args.online.seed)?;
    // of the 128 vertices, the 32 whose inertias are all at one end
    let (mut parameters, mut vertex) = (Vec::new(), Vec::new());
    let (pn, hw) = (pb.system().nominal(), *pb.uncertainty().half_width());
    for (p, v) in plants.parameters.iter().zip(&plants.vertex) {
        let side = |j: usize| p[j] > pn[j];
        if !v || (side(1) == side(2) && side(2) == side(3)) {
            parameters.push(*p);
            vertex.push(*v);
        }
    }
    (plants.parameters, plants.vertex) = (parameters, vertex);
    let mut rec = args.online.recorder(&args.out)?;
    let comparison = Comparison {
        problem: &pb,
        plans: &plans,
        plants: &plants,
        config: &cfg,
        seed: args.online.seed,
        shown: rec.is_some().then_some(args.plants),
    };
    let (limits, lower) = (vec![f_max; 4], vec![f_min; 4]);
    let unc = pb.uncertainty();
    let drawing = MpcDrawing {
        limits: &limits,
        limits_lower: Some(&lower),
        point3d: &|x: &[f64]| [x[0], x[1], x[2]],
        tube3d: &|tr: &Trajectory<7>| position_tube(tr, unc, POSITION, TubeShape::Hyperbox, 0),
    };
    let rows = common::run_and_record(&comparison, rec.as_mut(), &drawing)?;
    println!();
    println!(
        "quadrotor, +-20 % mass, inertias and c_tau_f, +-1 cm centre of mass, thrust in [{f_min}, {f_max}] N, gust ({gx}, {gy}) N over [{g_on}, {}) s, T_r = {} s, window {} s, {} plants ({} vertices)",
        g_on + g_len,
        args.period,
        args.window,
        plants.len(),
        plants.vertex.iter().filter(|v| **v).count()
    );
    common::print_modes(&rows, "N");
    let extra = json!({
        "rotor_limits": forest.rotor_limits,
        "gust": {"force_n": [gx, gy], "start_s": g_on, "duration_s": g_len,
                 "applied_as": "acceleration F / m_n on the velocity states"},
        "plants_vertices": "the 32 vertices whose three inertias are at the same end",
        "half_widths": hw,
        "offline_plan": {"cost": plans.robust.score.objective, "feasible": plans.robust.feasible},
        "back_off": plans.back_off,
        "back_off_lower": plans.back_off_lower,
    });
    let summary = args
        .online
        .summary(&cycle, f_max, threads, &plans, &rows.to_json(), extra);
    common::write_summary(&args.summary, &summary)?;
    println!("summary: {}", args.summary);
    args.online.finish(rec)
}
