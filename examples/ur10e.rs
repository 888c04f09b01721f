//! Robust planning of the paper's arm motion (Sec. IV-B) on the real UR10e (read from the
//! crate's `data/ur10e.urdf`) or on the authors' UR5e point-mass model, with exact hyperbox
//! torque tubes, validated by Monte Carlo with and without input saturation. The general
//! version, for any URDF and other uncertain parameters, is the `arm` example.
//!
//! `cargo run --release --example ur10e -- --help`

mod common;

use clap::Parser;
use sensitivity_tubes::dynamic::AnyProblem;
use sensitivity_tubes::eval::certify::Certification;
use sensitivity_tubes::eval::certify::CertifyConfig;
use sensitivity_tubes::eval::montecarlo::MonteCarlo;
use sensitivity_tubes::paper::ur::{self as paper, UR_SUPERQUADRIC_ORDER};
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::rbd::urdf;
use sensitivity_tubes::rbd::{self as arm_model, Model as ArmModel};
use sensitivity_tubes::record::export::ExportLabels;
use sensitivity_tubes::record::export::{self, Format};
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary};
use sensitivity_tubes::robots::serial_arm::link_masses;
use sensitivity_tubes::robots::ur;
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;
use std::time::Duration;

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum Model {
    /// The real UR10e (UR-published masses, CoMs and inertia tensors).
    Ur10e,
    /// The authors' UR5e point-mass model (reproduces the paper's 23 Nm).
    Ur5ePaper,
}

#[derive(Parser)]
#[command(about = "Robust planning of the paper's UR arm motion (Sec. IV-B)")]
struct Args {
    /// Robot model.
    #[arg(long, value_enum, default_value_t = Model::Ur10e)]
    model: Model,
    /// Uniform torque limit in Nm (default: the paper's rule 0.92 floor(max |u| + alpha_Q(k=10))
    /// at the initial guess).
    #[arg(long)]
    limit: Option<f64>,
    /// Per-joint torque limits in Nm, comma separated (6 values).
    #[arg(long, value_delimiter = ',')]
    limits: Option<Vec<f64>>,
    /// Minimise the worst-case torque bound max(|u| + alpha_B) instead (actuator sizing).
    #[arg(long)]
    min_bound: bool,
    /// Candidates per iteration K.
    #[arg(long, default_value_t = 32)]
    samples: usize,
    /// Iteration budget (warm-up and paper grid together).
    #[arg(long, default_value_t = 1300)]
    iterations: usize,
    /// Rollout budget: stop at N rollouts (the iterations are N / --samples, rounded down, at
    /// least one; overrides --iterations). The default, 1300 x 32, is 41,600.
    #[arg(long)]
    budget: Option<usize>,
    /// Coarse-to-fine: the first --warmup iterations score candidates on a time grid this many
    /// times coarser than the paper's (1: off, the default; 2, 4, 5, 8, 10 divide the
    /// horizon); the rest, and the plan, on the paper's grid. Measured in docs/history.md: it helps
    /// the UR10e a little and hurts the UR5e-paper.
    #[arg(long, default_value_t = 1)]
    coarse: usize,
    /// Iterations on the coarse grid (at most --iterations).
    #[arg(long, default_value_t = 200)]
    warmup: usize,
    /// Turn off the active covariance update (negative weights for the worse half).
    #[arg(long)]
    passive: bool,
    /// Restart the search from the initial guess when the current run's best has improved by
    /// less than 0.1 % over this many iterations (0: never).
    #[arg(long, default_value_t = 80)]
    restart_window: usize,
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
    #[arg(long, default_value_t = UR_SUPERQUADRIC_ORDER)]
    k: f64,
    /// Integrator: euler (the paper's discretisation) or rk4.
    #[arg(long, default_value = "euler")]
    integrator: Integrator,
    /// Monte Carlo draws (plus the 64 vertices).
    #[arg(long, default_value_t = 500)]
    mc: usize,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// How candidates are scored (every path is exact; the plan's score is always re-checked
    /// on the generic path).
    #[arg(long, default_value = "auto")]
    path: Path,
    /// Initial exploration scale in rad (default 0.5, or 1.0 with --min-bound: the minimax
    /// problem needs a wider first search; measured in docs/history.md).
    #[arg(long)]
    sigma0: Option<f64>,
    /// After planning, certify the plan: simulate the true closed loop at the box's vertices
    /// and 1,000 draws, tighten the limits where they are exceeded and re-plan, until a fresh
    /// validation set (1,000 other draws and the vertices) shows no excess.
    #[arg(long)]
    certify: bool,
    /// With --certify: tighten with the second-order tube (exact Hessians, a bound over the
    /// whole box) instead of the excess measured on the draws.
    #[arg(long)]
    second_order: bool,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/ur10e.summary.json")]
    summary: String,
    /// MCAP log path (open it in Foxglove with the layout examples/foxglove/arm.json).
    #[arg(long, default_value = "logs/ur10e.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
    /// Write the plan as executed by the controller to this `.csv` or `.json` file: per
    /// sample t, the joints' q, qd, qdd of the reference, the torque u and its tube u -+ alpha
    /// under --tube.
    #[arg(long)]
    export: Option<String>,
    /// With --export: the sampling period in seconds, a whole multiple of the 5 ms control
    /// step that divides the horizon [default: 5 ms].
    #[arg(long)]
    export_period: Option<f64>,
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    if let Some(path) = &args.export {
        Format::of(path).map_err(|e| format!("--export {path}: {e}"))?;
    }
    let threads = common::init_threads(args.threads)?;
    let shape = args.tube;
    let (pb, name, best) = match args.model {
        Model::Ur10e => {
            let urdf = concat!(env!("CARGO_MANIFEST_DIR"), "/data/ur10e.urdf");
            let model = urdf::load_chain(urdf, None, None)?;
            let pb = problem(model, ur::UR10E_EFFORT, args.integrator)?;
            (pb, "ur10e", paper::UR10E_BEST_KNOWN)
        }
        Model::Ur5ePaper => {
            let model = ArmModel::from_dh(&ur::ur5e_paper())?;
            let pb = problem(model, ur::UR5E_EFFORT, args.integrator)?;
            (pb, "ur5e-paper", paper::UR5E_PAPER_BEST_KNOWN)
        }
    };
    let (best_known, best_bound, gravity_floor) = (best.cost, best.min_bound, best.gravity_floor);
    // the paper's rule at the min-norm guess
    let guess = pb.min_norm_guess()?;
    let sq10 = TubeShape::Superquadric {
        k: UR_SUPERQUADRIC_ORDER,
    };
    let g = pb.evaluate(&guess, &[sq10, TubeShape::Hyperbox])?;
    let peak_sq = g.max_abs_u_plus_radius(sq10);
    let rule = paper::paper_torque_limit(peak_sq);
    let limits = match (&args.limits, args.limit) {
        (Some(l), _) if l.len() != 6 => {
            return Err(format!("--limits needs 6 values (one per joint), got {}", l.len()).into());
        }
        (Some(l), _) => l.clone(),
        (None, Some(l)) => vec![l; 6],
        (None, None) => vec![rule; 6],
    };
    // the paper's task with these limits (what the plan is checked against), and the one
    // planned: the same, or for --min-bound the tube peak without limits
    let check = pb.with_input_limits(&limits)?;
    let pb = if args.min_bound {
        check.minimising_tube_peak()?
    } else {
        check.clone()
    };
    println!(
        "{name}: Euler/RK4 = {:?}, ts = 5 ms, {} samples, masses +-20 %, Kp = 100, Kd = 10",
        args.integrator,
        pb.grid().samples
    );
    println!(
        "initial guess: ||PiWPi'||_2 = {:.7}, max(|u| + alpha_Q(k=10)) = {:.4} Nm -> paper rule 0.92 floor(.) = {:.2} Nm",
        g.cost(),
        peak_sq,
        rule
    );
    if args.min_bound {
        println!("objective: worst-case torque bound max_t,j (|u_j| + alpha_B,j) (no limit)");
    } else {
        println!("torque limits: {:?} Nm", limits);
    }
    let iterations = match args.budget {
        Some(0) => return Err("--budget must be at least 1 rollout".into()),
        Some(n) => (n / args.samples.max(1)).max(1),
        None => args.iterations,
    };
    let cfg = PlannerConfig {
        samples: args.samples,
        max_iterations: iterations,
        time_budget: (args.time_budget > 0.0).then(|| Duration::from_secs_f64(args.time_budget)),
        sigma0: args
            .sigma0
            .unwrap_or(if args.min_bound { 1.0 } else { 0.5 }),
        shape,
        seed: args.seed,
        path: args.path,
        active_covariance: !args.passive,
        restart_window: args.restart_window,
        ..PlannerConfig::default()
    };
    let coarse = pb.coarsened(args.coarse.max(1))?;
    let warmup = if args.coarse > 1 {
        args.warmup.min(iterations)
    } else {
        0
    };
    if warmup > 0 {
        println!(
            "coarse-to-fine: {warmup} iterations on a {}-sample grid (ts = {} ms), then the paper's",
            coarse.grid().samples,
            coarse.grid().ts * 1e3
        );
    }
    if args.export.is_some() {
        export::period_stride(pb.grid(), args.export_period)
            .map_err(|e| format!("--export-period: {e}"))?;
    }
    let mut planner = pb.planner_with_warmup(&coarse, warmup, cfg)?;
    println!("scoring path: {}", planner.path());
    let mut rec = common::recorder(&args.out, args.no_log)?;
    let (model, family) = (pb.arm()?.model, pb.family());
    if let Some(flag) = common::ctrl_c() {
        planner.set_interrupt(flag);
    }
    let plan = planner.optimise(&mut common::watch(iterations, family, rec.as_mut(), |q| {
        arm_model::tip_pose(model, &q[..6]).translation
    })?)?;

    let shapes = [
        TubeShape::Hyperbox,
        TubeShape::Superquadric { k: args.k },
        TubeShape::Ellipsoid,
    ];
    let (plan, certification) = if args.certify || args.second_order {
        if args.min_bound {
            return Err("--certify needs torque limits (not --min-bound)".into());
        }
        let cfg = CertifyConfig {
            seed: args.seed,
            second_order: args.second_order,
            ..CertifyConfig::default()
        };
        let (certified, c) = check.certify(&plan, &limits, shape, &cfg)?;
        common::print_certification(&c, "Nm");
        (certified, Some(c))
    } else {
        (plan, None)
    };
    let ev = check.evaluate(&plan.reference, &shapes)?;
    if let Some(path) = &args.export {
        let labels = ExportLabels::for_arm(check.arm()?.model);
        let (r, period) = (&plan.reference, args.export_period);
        common::export_samples(path, check.sample(r, &ev, shape, period, labels)?, shape)?;
    }
    let hb_margin = ev.margin_of(TubeShape::Hyperbox).unwrap_or(f64::NAN);
    let bound = ev.max_abs_u_plus_radius(TubeShape::Hyperbox);
    println!();
    if args.min_bound {
        println!(
            "{:<40} {:>14} {:>14} {:>6} {:>9} {:>8}",
            "method", "bound Nm", "||PiWPi'||_2", "iters", "rollouts", "wall s"
        );
        println!(
            "{:<40} {:>14.4} {:>14.7} {:>6} {:>9} {:>8.2}",
            format!("this crate (sampling, {threads} threads)"),
            bound,
            ev.cost(),
            plan.iterations,
            plan.rollouts,
            plan.wall.as_secs_f64()
        );
        println!(
            "{:<40} {:>14.2}",
            "best known (independent tools)", best_bound
        );
        println!(
            "{:<40} {:>14.3}",
            "lower bound: elbow gravity at q0", gravity_floor
        );
    } else {
        println!(
            "{:<40} {:>14} {:>13} {:>6} {:>9} {:>8}",
            "method", "||PiWPi'||_2", "box margin Nm", "iters", "rollouts", "wall s"
        );
        println!(
            "{:<40} {:>14.7} {:>13.4} {:>6} {:>9} {:>8.2}",
            format!(
                "this crate (sampling, {threads} threads){}",
                if plan.feasible { "" } else { " INFEASIBLE" }
            ),
            ev.cost(),
            hb_margin,
            plan.iterations,
            plan.rollouts,
            plan.wall.as_secs_f64()
        );
        println!(
            "{:<40} {:>14.7}",
            "best known (independent tools)", best_known
        );
        println!("{:<40} {:>14.7}", "min-norm initial guess", g.cost());
        if !plan.feasible {
            println!(
                "INFEASIBLE: no reference met the exact hyperbox torque tube; least violation {:.4} Nm ({:.3e} relative)",
                -hb_margin, plan.score.violation
            );
        }
    }
    println!("stop: {:?}", plan.stop);

    let mc_limits = if args.min_bound {
        vec![bound; 6]
    } else {
        limits.clone()
    };
    // the curvature the first-order tube leaves out (a second-order rollout, exact Hessians)
    let second = pb.second_order(&plan.reference, &mc_limits)?;
    let (so, quadratic) = (second.bound, second.quadratic);
    let mc = |saturate| {
        pb.validate(
            &plan.reference,
            &ev,
            &mc_limits,
            &MonteCarlo {
                samples: args.mc,
                seed: args.seed,
                saturate,
                shapes: shapes.to_vec(),
                keep: if args.no_log || saturate { 0 } else { 10 },
                second_order: Some(quadratic.clone()),
                ..MonteCarlo::default()
            },
        )
    };
    let rep = mc(false)?;
    let rep_sat = mc(true)?;
    println!();
    print!("{}", rep.table("Monte Carlo, no saturation", "Nm"));
    common::print_second_order(&so, "Nm");
    print!(
        "{}",
        &rep_sat.table("Monte Carlo, inputs saturated at the limit", "Nm")
    );

    let mut plan_json = PlanSummary::new(
        &plan,
        ev.cost(),
        |s| ev.margin_of(s),
        &shapes,
        PlanRun {
            shape,
            threads,
            integrator: args.integrator,
            seed: args.seed,
        },
    )
    .to_json();
    plan_json["min_bound"] = json!(if args.min_bound { Some(bound) } else { None });
    plan_json["max_abs_u_plus_alpha_box"] = json!(bound);
    plan_json["coefficients_convention"] =
        json!("per joint 1..6: monomials in absolute time t in [0, 1] s, highest power first");
    let summary = json!({
        "model": name,
        "limit": mc_limits,
        "paper_rule_limit": rule,
        "initial_guess": {"cost": g.cost(), "max_abs_u_plus_alpha_q10": peak_sq},
        "plan": plan_json,
        "best_known": {"cost": best_known, "min_bound": best_bound, "gravity_floor": gravity_floor},
        "montecarlo": rep.to_json(args.seed, false),
        "montecarlo_saturated": rep_sat.to_json(args.seed, true),
        "certification": certification.as_ref().map(Certification::to_json),
        "second_order": so.to_json(),
    });
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        check.record_plan(&mut r, &ev, args.k)?;
        pb.record_montecarlo(&mut r, &ev, &rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}

/// The paper's arm problem (link masses ±20 %, Kp = 100, Kd = 10, the motion of
/// [`paper`]) on `model` with torque limits `limits`.
fn problem(
    model: ArmModel,
    limits: [f64; 6],
    integrator: Integrator,
) -> Result<AnyProblem, sensitivity_tubes::Error> {
    let masses = link_masses(&model, paper::UR_MASS_UNCERTAINTY);
    let motion = paper::paper_motion(integrator);
    AnyProblem::arm_point_to_point(model, None, &masses, &motion, Some(&limits))
}
