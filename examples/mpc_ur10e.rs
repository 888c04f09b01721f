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
use sensitivity_tubes::eval::harness::{Comparison, PlantSet, offline_plans};
use sensitivity_tubes::paper::arm::{PointToPoint, point_to_point};
use sensitivity_tubes::paper::ur::{self as paper, UR_Q0, UR_QF};
use sensitivity_tubes::rbd::tip_pose;
use sensitivity_tubes::rbd::urdf;
use sensitivity_tubes::record::online::MpcDrawing;
use sensitivity_tubes::robots::serial_arm::tip_tube;
use sensitivity_tubes::robots::serial_arm::{ArmLoop, Parameter, Payload};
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
    /// MCAP log path (one plant, the box's first vertex, through the three modes).
    #[arg(long, default_value = "logs/mpc_ur10e.mcap")]
    out: String,
    #[command(flatten)]
    online: common::OnlineArgs,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/mpc_ur10e.summary.json")]
    summary: String,
}

type Ur = ArmLoop<7>;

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
    let system = ArmLoop::new(model, Some(payload), &uncertain, &UR_Q0)?;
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
    let threads = common::init_threads(args.online.threads)?;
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

    let plans = offline_plans(
        &pb,
        &[0.0; 6],
        !args.first_order,
        args.offline_iterations,
        args.online.seed,
    )?;
    common::print_offline(&plans, "Nm");
    let robust = &plans.robust;

    let cycle = common::CycleArgs {
        period: args.period,
        window: args.window,
        samples: args.samples,
        iterations: args.iterations,
        sigma: args.sigma,
        min_horizon: args.min_horizon,
    };
    let cfg = args
        .online
        .config::<7>(&cycle, (0..6).collect(), plans.back_off.clone());
    let plants = PlantSet::uniform(&pb, args.plants, args.online.seed)?;
    let mut rec = args.online.recorder(&args.out)?;
    let shown = args.plants; // the first vertex
    let limits = vec![limit; pb.system().dims().nu];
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
        point3d: &|x: &[f64]| tip_pose(pb.system().model(), &x[..6]).translation,
        tube3d: &|tr: &sensitivity_tubes::Trajectory<7>| {
            tip_tube(pb.system().model(), tr, pb.uncertainty())
        },
    };
    let rows = common::run_and_record(&comparison, rec.as_mut(), &drawing)?;
    println!();
    println!(
        "UR10e, link masses +-20 %, payload {} +- {} kg, |tau| <= {limit:.2} Nm, T_r = {} s, {} plants",
        args.payload[0],
        args.payload[1],
        args.period,
        plants.len()
    );
    common::print_modes(&rows, "Nm");
    let extra = json!({
        "payload_kg": {"nominal": args.payload[0], "half_width": args.payload[1]},
        "offline_plan": {"cost": robust.score.objective, "feasible": robust.feasible},
        "back_off": plans.back_off,
    });
    let summary = args
        .online
        .summary(&cycle, limit, threads, &plans, &rows.to_json(), extra);
    common::write_summary(&args.summary, &summary)?;
    println!("summary: {}", args.summary);
    args.online.finish(rec)
}
