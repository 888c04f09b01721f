//! Online robust MPPI on the UR10e (`data/ur10e.urdf`): the paper's motion (joint 1 through
//! π/2 in 1 s, 5 ms grid) with the link masses ±20 % and an uncertain payload at the tool
//! flange, under torque limits set by the paper's rule on this problem (92 % of the peak
//! torque tube of the initial guess), tight enough that nominal constraints are not enough.
//! Three ways side by side on the same true plants: the offline robust plan without
//! replanning, online MPPI with nominal constraints, online MPPI with hyperbox tubes.
//!
//! `cargo run --release --example mpc_ur10e -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::mpc::{Disturbance, MpcConfig, PlantSet};
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::problems::arm::{PointToPoint, point_to_point};
use sensitivity_tubes::problems::ur::{self as paper, UR_Q0, UR_QF};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::systems::arm::{tip_pose, tip_tube};
use sensitivity_tubes::systems::arm_loop::{ArmLoop, Parameter, Payload};
use sensitivity_tubes::systems::urdf;
use sensitivity_tubes::{ClosedLoop, Integrator, Problem, TubeShape, Uncertainty};
use serde_json::json;

#[derive(Parser)]
#[command(about = "Online robust MPPI on the UR10e with uncertain link masses and payload")]
struct Args {
    /// Replanning period T_r (s), a multiple of the 5 ms grid.
    #[arg(long, default_value_t = 0.05)]
    period: f64,
    /// Planning window (s): each cycle re-plans this much and rejoins the reference in force
    /// at its end (0: the whole remaining motion, a shrinking horizon).
    #[arg(long, default_value_t = 0.5)]
    window: f64,
    /// Candidates per iteration of each cycle.
    #[arg(long, default_value_t = 64)]
    samples: usize,
    /// Iterations per cycle (the budget is samples × iterations rollouts).
    #[arg(long, default_value_t = 4)]
    iterations: usize,
    /// Exploration scale of each cycle around the warm start (rad).
    #[arg(long, default_value_t = 0.02)]
    sigma: f64,
    /// True plants drawn uniformly in the parameter box (its 128 vertices are added).
    #[arg(long, default_value_t = 100)]
    plants: usize,
    /// Nominal payload mass (kg) and its half-width (kg): 1 ± 1 kg is 0 to 2 kg.
    #[arg(long, num_args = 2, default_values_t = [1.0, 1.0])]
    payload: Vec<f64>,
    /// Torque limit (Nm, every joint); 0: the paper's rule on this problem.
    #[arg(long, default_value_t = 0.0)]
    limit: f64,
    /// Offline plans: iterations of 64 candidates (robust and nominal).
    #[arg(long, default_value_t = 600)]
    offline_iterations: usize,
    /// Plants run at once, each on one core with its own planner (1: one plant at a time,
    /// the planner on every core).
    #[arg(long, default_value_t = 1)]
    plant_threads: usize,
    /// First-order tubes only: no back-off of the limits for the tube's linearisation error
    /// (no certification).
    #[arg(long)]
    first_order: bool,
    /// No replanning once less than this remains of the motion (s). The last cycles' plans,
    /// with the sensitivity restarted at the measurement, ended the motion further off the
    /// goal than the reference in force (final error at most 0.24 rad with 0.15 s, 0.20 with
    /// 0.3 s; the offline plan 0.21).
    #[arg(long, default_value_t = 0.3)]
    min_horizon: f64,
    /// Start each cycle from the total sensitivity since t = 0 (nominal loop on the executed
    /// references) instead of from zero at the measured state.
    #[arg(long)]
    carry_sensitivity: bool,
    /// Weight of the cycles' terminal goal cost on the nominal rollout from the measured
    /// state, `w ‖y(t_e) − y_e‖²` beside the kernel (0: none).
    #[arg(long, default_value_t = 1.0)]
    goal_weight: f64,
    /// Take every cycle's best feasible plan, even when it is worse than the reference in
    /// force on the rest of the motion (no switch guard).
    #[arg(long)]
    unguarded: bool,
    /// Seed of the plans, the plants and the cycles.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// MCAP log path (one plant, the box's first vertex, through the three modes).
    #[arg(long, default_value = "logs/mpc_ur10e.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
    /// Also serve the log's topics live over the Foxglove WebSocket protocol on loopback
    /// while the example runs (build with `--features live`).
    #[arg(long)]
    live: bool,
    /// Port of the live view.
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Keep the live view up this long after the run (s).
    #[arg(long, default_value_t = 0.0)]
    live_hold: f64,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mpc_ur10e.summary.json")]
    summary: String,
}

type Ur = ArmLoop<6, 7>;

fn problem(args: &Args, limit: f64) -> Result<Problem<Ur, 7>, Box<dyn std::error::Error>> {
    let model = urdf::load_chain(
        concat!(env!("CARGO_MANIFEST_DIR"), "/data/ur10e.urdf"),
        None,
        None,
    )?;
    let [m, dm] = args.payload.as_slice() else {
        return Err("--payload needs two values: mass, half-width".into());
    };
    // a 10 cm cylinder of 4 cm radius on the flange, centre of mass 5 cm out
    let payload = Payload::solid_cylinder(*m, [0.0, 0.0, 0.05], 0.04, 0.1);
    let mut uncertain = [Parameter::PayloadMass; 7];
    for (i, p) in uncertain.iter_mut().take(6).enumerate() {
        *p = Parameter::LinkMass(i);
    }
    let system = ArmLoop::new(model, Some(payload), uncertain, UR_Q0)?;
    let nominal = system.nominal();
    let mut half = nominal.map(|v| v * paper::UR_MASS_UNCERTAINTY);
    half[6] = *dm;
    let motion = PointToPoint {
        q0: UR_Q0.to_vec(),
        qf: UR_QF.to_vec(),
        tf: paper::UR_TF,
        ts: 0.005,
        integrator: Integrator::Euler,
    };
    Ok(point_to_point(
        system,
        Uncertainty::boxed(nominal, half)?,
        &motion,
        Some(&[limit; 6]),
    )?)
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let threads = common::init_threads(args.threads)?;
    let limit = if args.limit > 0.0 {
        args.limit
    } else {
        // the paper's rule: 92 % of the floor of the peak of the hyperbox torque tube at the
        // min-norm guess
        let pb = problem(&args, 1e6)?;
        let guess = pb.family().curve(&pb.family().min_norm_guess()?)?;
        let ev = pb.evaluate(&guess, &[TubeShape::Hyperbox])?;
        paper::paper_torque_limit(ev.max_abs_u_plus_radius(TubeShape::Hyperbox))
    };
    let pb = problem(&args, limit)?;

    let plans = common::offline_plans(
        &pb,
        &[0.0; 6],
        !args.first_order,
        args.offline_iterations,
        args.seed,
        "Nm",
    )?;
    let (robust, nominal) = (&plans.robust, &plans.nominal);

    let cfg = MpcConfig {
        period: args.period,
        planner: PlannerConfig {
            samples: args.samples,
            max_iterations: args.iterations,
            sigma0: args.sigma,
            stall_iterations: 0,
            path: Path::Auto,
            recheck_all: false,
            ..PlannerConfig::default()
        },
        min_horizon: args.min_horizon,
        window: (args.window > 0.0).then_some(args.window),
        output_states: (0..6).collect(),
        obstacles: vec![],
        disturbance: Disturbance::default(),
        saturate: false,
        plant_threads: args.plant_threads,
        carry_sensitivity: args.carry_sensitivity,
        back_off: plans.back_off.clone(),
        goal_weight: args.goal_weight,
        guard_switch: !args.unguarded,
        keep_plans: false,
    };
    let plants = PlantSet::uniform(&pb, args.plants, args.seed)?;
    let mut rec = common::recorder(&args.out, args.no_log && !args.live)?;
    if args.live {
        common::serve_live(rec.as_mut().ok_or("--live needs the log")?, args.port)?;
    }
    let shown = args.plants; // the first vertex
    let limits = vec![limit; pb.system().dims().nu];
    let (rows, modes) = common::run_modes(
        &pb,
        robust,
        nominal,
        &plants,
        &cfg,
        args.seed,
        rec.as_mut(),
        shown,
        &limits,
        false,
        |x: &[f64]| {
            let q: [f64; 6] = std::array::from_fn(|j| x[j]);
            tip_pose(pb.system().model(), &q).translation
        },
        |tr: &sensitivity_tubes::Trajectory<7>| {
            tip_tube::<6, 7>(pb.system().model(), tr, pb.uncertainty())
        },
    )?;
    println!();
    println!(
        "UR10e, link masses +-20 %, payload {} +- {} kg, |tau| <= {limit:.2} Nm, T_r = {} s, {} plants",
        args.payload[0],
        args.payload[1],
        args.period,
        plants.len()
    );
    common::print_modes(&rows, "Nm", false);
    let summary = json!({
        "period_s": args.period,
        "limit": limit,
        "seed": args.seed,
        "threads": threads,
        "plant_threads": args.plant_threads,
        "window_s": if args.window > 0.0 { serde_json::json!(args.window) } else { serde_json::Value::Null },
        "min_horizon_s": args.min_horizon,
        "sensitivity_at_switch": if args.carry_sensitivity { "carried over" } else { "zero" },
        "payload_kg": {"nominal": args.payload[0], "half_width": args.payload[1]},
        "offline_plan": {"cost": robust.score.objective, "feasible": robust.feasible},
        "back_off": plans.back_off,
        "goal_weight": args.goal_weight,
        "guard_switch": !args.unguarded,
        "certification": plans.certification.as_ref().map(common::certification_json),
        "offline": modes["offline"],
        "nominal": modes["nominal"],
        "tube": modes["tube"],
    });
    common::write_summary(&args.summary, &summary)?;
    println!("summary: {}", args.summary);
    if args.live && args.live_hold > 0.0 {
        std::thread::sleep(std::time::Duration::from_secs_f64(args.live_hold));
    }
    if let Some(r) = rec.filter(|_| !args.no_log) {
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}
