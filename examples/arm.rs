//! Robust point-to-point planning for any serial arm described by a URDF, with the uncertain
//! parameters you choose (link masses, a payload's mass and centre of mass, joint friction),
//! exact hyperbox torque tubes, a Monte Carlo validation and a Foxglove log.
//!
//! ```text
//! cargo run --release --example arm -- --urdf data/ur10e.urdf
//! cargo run --release --example arm -- --urdf data/ur10e.urdf --link-masses 0 \
//!     --payload-mass 5 --payload-mass-delta 5 --payload-com 0,0,0.05 --payload-com-delta 0.05 \
//!     --limit effort
//! cargo run --release --example arm -- --urdf data/panda.urdf
//! ```
//!
//! Defaults: the paper's UR motion on a 6-joint arm (`[0, −3π/5, 3π/5, −π/2, −π/2, 0]` to the
//! same with joint 1 at `π/2`, 1 s), a Panda motion on a 7-joint arm (see `--q0`), link masses
//! ±20 %, the paper's torque-limit rule and the terminal kernel norm (paper eq. 46).

mod common;

use clap::Parser;
use sensitivity_tubes::dynamic::AnyProblem;
use sensitivity_tubes::dynamic::arm::{self, ArmObjective, ArmStudy, ArmSummary, TorqueLimit};
use sensitivity_tubes::eval::certify::CertifyConfig;
use sensitivity_tubes::paper::arm::{PointToPoint, default_start, quarter_turn};
use sensitivity_tubes::paper::ur::UR_SUPERQUADRIC_ORDER;
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::rbd::urdf;
use sensitivity_tubes::rbd::{self, Model};
use sensitivity_tubes::record::export::ExportLabels;
use sensitivity_tubes::record::summary::PlanRun;
use sensitivity_tubes::robots::serial_arm::{Parameter, Payload, UncertainChoice};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Error, Integrator, TubeShape};

#[derive(Parser)]
#[command(about = "Robust planning for a URDF arm under computed torque")]
struct Args {
    /// The URDF file.
    #[arg(long, default_value = "data/ur10e.urdf")]
    urdf: String,
    /// Root link (default: the URDF's root).
    #[arg(long)]
    root: Option<String>,
    /// Tip link (default: the only leaf below the root).
    #[arg(long)]
    tip: Option<String>,
    /// Start configuration, comma separated (rad or m; default: the paper's UR start for six
    /// joints, the Panda's ready pose for seven).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    q0: Option<Vec<f64>>,
    /// Goal configuration (default: the start with joint 1 turned by π/2).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    qf: Option<Vec<f64>>,
    /// Duration of the motion (s; default 1 s for six joints, the paper's, and 1.5 s for the
    /// seven-joint default motion, within the Panda's 2.175 rad/s).
    #[arg(long)]
    tf: Option<f64>,
    /// Time step (s).
    #[arg(long, default_value_t = 0.005)]
    ts: f64,
    /// Integrator: euler (the paper's) or rk4.
    #[arg(long, default_value = "euler")]
    integrator: Integrator,
    /// Relative uncertainty of every link mass, e.g. 20% or 0.2 (0: the masses are known).
    #[arg(long, default_value = "20%")]
    link_masses: String,
    /// Payload mass at the tip (kg; 0: no payload).
    #[arg(long, default_value_t = 0.0)]
    payload_mass: f64,
    /// Half-width of the payload mass's uncertainty (kg).
    #[arg(long, default_value_t = 0.0)]
    payload_mass_delta: f64,
    /// Payload centre of mass in the tip frame (m).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,0,0"
    )]
    payload_com: Vec<f64>,
    /// Half-width of the payload centre of mass's uncertainty per axis (m; one value or x,y,z).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    payload_com_delta: Vec<f64>,
    /// Payload shape: a solid cylinder along the tip's z of this radius and height (m).
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1")]
    payload_cylinder: Vec<f64>,
    /// Nominal joint friction on every joint: viscous (Nm s/rad),Coulomb (Nm) (default: the
    /// URDF's damping and friction).
    #[arg(long, value_delimiter = ',')]
    friction: Option<Vec<f64>>,
    /// Half-widths of the friction's uncertainty: viscous,Coulomb (0: known). Each is one
    /// offset common to every joint's coefficient (see --friction-per-joint).
    #[arg(long, value_delimiter = ',', default_value = "0,0")]
    friction_delta: Vec<f64>,
    /// With --friction-delta: one uncertain viscous and one Coulomb coefficient per joint, each
    /// free on its own (default: one offset common to every joint, two parameters in all).
    #[arg(long)]
    friction_per_joint: bool,
    /// Armature (reflected rotor inertia, kg m²) on every joint, or one value per joint.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    armature: Vec<f64>,
    /// Torque limits: `rule` (the paper's rule 0.92 floor(max |u| + alpha_Q(k=10)) at the
    /// guess, on every joint, but never above the joint's URDF effort limit), `effort` (the URDF's effort limits), a number (uniform, Nm) or one
    /// value per joint.
    #[arg(long, default_value = "rule")]
    limit: String,
    /// Objective: `kernel` (the terminal kernel norm ||Pi W Pi'||_2, paper eq. 46) or
    /// `min-bound` (the worst-case torque bound max(|u| + alpha_B), no limit).
    #[arg(long, default_value = "kernel")]
    objective: String,
    /// Also keep the position and velocity tubes within the URDF's joint limits (robust state
    /// constraints).
    #[arg(long)]
    joint_limits: bool,
    /// Candidates per iteration K.
    #[arg(long, default_value_t = arm::SAMPLES)]
    samples: usize,
    /// Iteration budget.
    #[arg(long, default_value_t = arm::ITERATIONS)]
    iterations: usize,
    /// Initial exploration scale (rad; default 0.5, 1.0 with min-bound).
    #[arg(long)]
    sigma0: Option<f64>,
    /// Seed of the planner and the Monte Carlo.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How candidates are scored (every path is exact).
    #[arg(long, default_value = "auto")]
    path: Path,
    /// Random Monte Carlo draws (plus the box's vertices when there are at most 1,024).
    #[arg(long, default_value_t = arm::MONTE_CARLO_DRAWS)]
    mc: usize,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// After planning, certify the plan: simulate the true closed loop at the box's vertices
    /// and 1,000 draws, tighten the limits where they are exceeded and re-plan, until a fresh
    /// validation set (1,000 other draws and the vertices) shows no excess.
    #[arg(long)]
    certify: bool,
    /// Write the plan as the controller executes it to this `.csv` or `.json` file: per sample
    /// t, the joints' q, qd, qdd of the reference, the torque u and its hyperbox tube u -+ alpha.
    #[arg(long)]
    export: Option<String>,
    /// With --export: sampling period (s), a whole multiple of --ts dividing the horizon
    /// [default: --ts].
    #[arg(long)]
    export_period: Option<f64>,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/arm.summary.json")]
    summary: String,
    /// MCAP log path.
    #[arg(long, default_value = "logs/arm.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    use sensitivity_tubes::check;
    let args = Args::parse();
    let mut model = urdf::load_chain(&args.urdf, args.root.as_deref(), args.tip.as_deref())?;
    let n = model.dof();
    if n > rbd::MAX_DOF {
        return Err(format!(
            "{}: the chain from {} to {} has {n} joints; at most {} are supported (choose a \
             shorter chain with --root/--tip)",
            args.urdf,
            model.root(),
            model.tip(),
            rbd::MAX_DOF
        )
        .into());
    }
    // every number typed is checked here, naming its flag (plan() reads the motion flags and
    // the limits)
    if let Some(q) = &args.q0 {
        check::all_finite("--q0 (rad or m)", q)?;
    }
    if let Some(q) = &args.qf {
        check::all_finite("--qf (rad or m)", q)?;
    }
    if let Some(tf) = args.tf {
        check::positive("--tf (s)", tf)?;
    }
    check::positive("--ts (s)", args.ts)?;
    if let Some(s) = args.sigma0 {
        check::positive("--sigma0 (rad)", s)?;
    }
    match TorqueLimit::parse(&args.limit).map_err(|e| format!("--limit: {e}"))? {
        TorqueLimit::Uniform(v) => _ = check::positive("--limit (Nm)", v)?,
        TorqueLimit::PerJoint(v) => {
            for x in v {
                check::positive("--limit (Nm)", x)?;
            }
        }
        _ => {}
    }
    if let Some(path) = &args.export {
        sensitivity_tubes::record::export::Format::of(path)
            .map_err(|e| format!("--export {path}: {e}"))?;
    }
    let armature = match args.armature.as_slice() {
        [a] => vec![*a; n],
        a if a.len() == n => a.to_vec(),
        a => return Err(format!("--armature needs 1 or {n} values, got {}", a.len()).into()),
    };
    for &a in &armature {
        check::non_negative("--armature (kg m^2)", a)?;
    }
    model = model.with_armature(&armature)?;
    if let Some(f) = &args.friction {
        let [b, c] = f.as_slice() else {
            return Err("--friction needs two values: viscous,Coulomb".into());
        };
        check::non_negative("--friction viscous (Nm s/rad)", *b)?;
        check::non_negative("--friction Coulomb (Nm)", *c)?;
        model = model.with_friction(&vec![*b; n], &vec![*c; n])?;
    }
    // the payload's shape and place are checked even without a payload: a typo is a typo
    check::non_negative("--payload-mass (kg)", args.payload_mass)?;
    check::half_width_within(
        "--payload-mass-delta (kg)",
        args.payload_mass_delta,
        "--payload-mass (kg)",
        args.payload_mass,
    )?;
    let [r, h] = args.payload_cylinder.as_slice() else {
        return Err("--payload-cylinder needs two values: radius,height".into());
    };
    check::positive("--payload-cylinder radius (m)", *r)?;
    check::positive("--payload-cylinder height (m)", *h)?;
    let [x, y, z] = args.payload_com.as_slice() else {
        return Err("--payload-com needs three values: x,y,z".into());
    };
    check::all_finite("--payload-com (m)", &args.payload_com)?;
    // a delta within the mass: a payload exactly when its mass is positive
    let payload = if args.payload_mass > 0.0 {
        Some(Payload::solid_cylinder(
            args.payload_mass,
            [*x, *y, *z],
            *r,
            *h,
        ))
    } else {
        None
    };
    let uncertain = choices(&args, &model, payload.is_some())?;
    println!(
        "{}: {} joints from {} to {}, {} uncertain parameters",
        model.name(),
        n,
        model.root(),
        model.tip(),
        uncertain.len()
    );
    // the default motion: the paper's UR motion (its first joints on a shorter chain), the
    // Panda's ready pose on seven joints; the goal: joint 1 turned by π/2
    let q0 = args.q0.clone().unwrap_or_else(|| default_start(n));
    let qf = args.qf.clone().unwrap_or_else(|| quarter_turn(&q0));
    if q0.len() != n || qf.len() != n {
        return Err(format!(
            "--q0 and --qf need {n} values each (the chain has {n} joints), got {} and {}",
            q0.len(),
            qf.len()
        )
        .into());
    }
    let tf = args.tf.unwrap_or(if n == 7 { 1.5 } else { 1.0 });
    let motion = PointToPoint {
        q0,
        qf,
        tf,
        ts: args.ts,
        integrator: args.integrator,
    };
    // the sensitivity's width is chosen at run time, inside the library (dynamic::AnyProblem)
    let free = AnyProblem::arm_point_to_point(model, payload, &uncertain, &motion, None)?;
    plan(&args, free, &motion)
}

/// The uncertain parameters the flags ask for (each half-width checked, naming its flag), in
/// the order of the sensitivity columns ([`UncertainChoice::parameters`]).
fn choices(
    args: &Args,
    model: &Model,
    payload: bool,
) -> Result<Vec<(Parameter, f64)>, Box<dyn std::error::Error>> {
    use sensitivity_tubes::check;
    let rel = common::fraction(&args.link_masses).map_err(|e| format!("--link-masses: {e}"))?;
    if let Err(e) = check::relative_half_width("--link-masses", rel) {
        // at 100 % or more a link's mass (and its moments) reaches zero or below at a vertex
        let body = model
            .bodies()
            .iter()
            .position(|b| b.mass > 0.0)
            .unwrap_or(0);
        let (link, mass) = (
            model.links().get(body).map_or("?", String::as_str),
            model.bodies().get(body).map_or(f64::NAN, |b| b.mass),
        );
        return Err(format!(
            "{e} ({}): the mass of body {body} ({link}, {mass} kg) would be {} kg at a vertex of the box",
            args.link_masses,
            (1.0 - rel) * mass
        )
        .into());
    }
    let com_delta = match args.payload_com_delta.as_slice() {
        [d] => [*d; 3],
        [x, y, z] => [*x, *y, *z],
        d => {
            return Err(format!("--payload-com-delta needs 1 or 3 values, got {}", d.len()).into());
        }
    };
    for &d in &com_delta {
        check::non_negative("--payload-com-delta (m)", d)?;
    }
    if !payload && com_delta.iter().any(|&d| d > 0.0) {
        return Err("--payload-com-delta needs a payload (--payload-mass)".into());
    }
    let [fv, fc] = args.friction_delta.as_slice() else {
        return Err("--friction-delta needs two values: viscous,Coulomb".into());
    };
    check::non_negative("--friction-delta viscous (Nm s/rad)", *fv)?;
    check::non_negative("--friction-delta Coulomb (Nm)", *fc)?;
    // friction cannot be negative at a vertex: the half-width within every joint's nominal
    for (j, joint) in model.joints().iter().enumerate() {
        for (what, delta, nominal) in [
            ("--friction-delta viscous (Nm s/rad)", *fv, joint.damping),
            ("--friction-delta Coulomb (Nm)", *fc, joint.friction),
        ] {
            if delta > 0.0 {
                check::half_width_within(what, delta, "the joint's nominal friction", nominal)
                    .map_err(|e| {
                        format!(
                            "{e} (joint {j}, {}; the nominal is --friction or the URDF's damping and friction)",
                            joint.name
                        )
                    })?;
            }
        }
    }
    UncertainChoice {
        link_masses: rel,
        payload_mass: args.payload_mass_delta,
        payload_com: com_delta,
        viscous: *fv,
        coulomb: *fc,
        friction_per_joint: args.friction_per_joint,
    }
    .checked_parameters(model, payload)
    .map_err(|e| match e {
        sensitivity_tubes::Error::Zero { .. } => {
            "no uncertain parameter: give --link-masses, --payload-*-delta or --friction-delta"
                .into()
        }
        e => e.into(),
    })
}

fn plan(
    args: &Args,
    free: AnyProblem,
    motion: &PointToPoint,
) -> Result<(), Box<dyn std::error::Error>> {
    let threads = common::init_threads(args.threads)?;
    let limit = TorqueLimit::parse(&args.limit).map_err(|e| format!("--limit: {e}"))?;
    let objective = match args.objective.as_str() {
        "kernel" => ArmObjective::Kernel,
        "min-bound" => ArmObjective::MinBound,
        o => return Err(format!("--objective is kernel or min-bound, got {o}").into()),
    };
    if args.certify && objective == ArmObjective::MinBound {
        return Err("--certify needs torque limits (not --objective min-bound)".into());
    }
    let study = ArmStudy::new(free, &limit, args.joint_limits, objective).map_err(|e| match e {
        Error::ImpossibleLimit { value, .. } if value.is_infinite() => {
            "the torque limits must be finite (the URDF has no effort limit for some joint: give --limit)".into()
        }
        Error::DimensionMismatch { expected, got, .. } => {
            format!("--limit needs 1 or {expected} values, got {got}")
        }
        e => e.to_string(),
    })?;
    if args.export.is_some() {
        sensitivity_tubes::record::export::period_stride(study.check.grid(), args.export_period)
            .map_err(|e| format!("--export-period: {e}"))?;
    }
    let (g, arm) = (&study.guess, study.check.arm()?);
    let names: Vec<String> = arm.uncertain.iter().map(|p| p.name(arm.model)).collect();
    println!("uncertain: {}", names.join(", "));
    println!(
        "initial guess: ||PiWPi'||_2 = {:.7}, max(|u| + alpha_Q(k=10)) = {:.4} Nm -> paper rule {:.2} Nm",
        g.cost, g.peak_superquadric, g.rule_limit
    );
    println!("torque limits ({}): {:?} Nm", args.limit, study.limits);

    // plan
    let d = study.planner_config();
    let cfg = PlannerConfig {
        samples: args.samples,
        max_iterations: args.iterations,
        sigma0: args.sigma0.unwrap_or(d.sigma0),
        seed: args.seed,
        path: args.path,
        ..d
    };
    let mut planner = study.problem.planner(cfg)?;
    println!("scoring path: {}", planner.path());
    let mut rec = common::recorder(&args.out, args.no_log)?;
    let (model, n) = (arm.model, arm.model.dof());
    if let Some(flag) = common::ctrl_c() {
        planner.set_interrupt(flag);
    }
    let plan = planner.optimise(&mut common::watch(
        args.iterations,
        study.problem.family(),
        rec.as_mut(),
        |q| rbd::tip_pose(model, &q[..n]).translation,
    )?)?;
    let (plan, certification) = if args.certify {
        let cfg = CertifyConfig {
            seed: args.seed,
            ..CertifyConfig::default()
        };
        let (certified, c) = study.certify(&plan, &cfg)?;
        common::print_certification(&c, "Nm");
        (certified, Some(c))
    } else {
        (plan, None)
    };
    let ev = study.evaluate(&plan)?;
    if let Some(path) = &args.export {
        let labels = ExportLabels::for_arm(model);
        let (r, shape, period) = (&plan.reference, TubeShape::Hyperbox, args.export_period);
        common::export_samples(
            path,
            study.check.sample(r, &ev, shape, period, labels)?,
            shape,
        )?;
    }
    println!();
    println!(
        "{:<32} {:>14} {:>13} {:>13} {:>9} {:>8}",
        "", "||PiWPi'||_2", "box margin Nm", "bound Nm", "rollouts", "wall s"
    );
    println!(
        "{:<32} {:>14.7} {:>13.4} {:>13.4}",
        "min-norm guess",
        g.cost,
        g.hyperbox_margin.unwrap_or(f64::NAN),
        g.hyperbox_bound
    );
    println!(
        "{:<32} {:>14.7} {:>13.4} {:>13.4} {:>9} {:>8.2}",
        format!(
            "plan ({threads} threads){}",
            if plan.feasible { "" } else { " INFEASIBLE" }
        ),
        ev.cost(),
        ev.margin_of(TubeShape::Hyperbox).unwrap_or(f64::NAN),
        ev.max_abs_u_plus_radius(TubeShape::Hyperbox),
        plan.rollouts,
        plan.wall.as_secs_f64()
    );

    // Monte Carlo: random draws and, when there are at most 1,024, the box's vertices
    let keep = if args.no_log { 0 } else { 10 };
    let check = study.validate(&plan, &ev, &study.monte_carlo(args.mc, args.seed, keep))?;
    let rep = &check.report;
    println!();
    print!("{}", rep.table("Monte Carlo, no saturation", "Nm"));
    common::print_second_order(&check.second_order, "Nm");
    println!(
        "  max |u| per joint: {:?} Nm",
        rep.max_abs_u_per_input
            .iter()
            .map(|v| (v * 1e3).round() / 1e3)
            .collect::<Vec<_>>()
    );
    let [radius, height] = args.payload_cylinder[..] else {
        return Err("--payload-cylinder needs two values: radius,height".into());
    };
    let summary = ArmSummary {
        study: &study,
        urdf: &args.urdf,
        payload_cylinder: Some([radius, height]),
        motion,
        limit_source: &args.limit,
        plan: &plan,
        evaluation: &ev,
        run: PlanRun {
            shape: TubeShape::Hyperbox,
            threads,
            integrator: args.integrator,
            seed: args.seed,
        },
        check: &check,
        certification: certification.as_ref(),
        seed: args.seed,
    };
    common::write_summary(&args.summary, &summary.to_json()?)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        study
            .check
            .record_plan(&mut r, &ev, UR_SUPERQUADRIC_ORDER)?;
        study.problem.record_montecarlo(&mut r, &ev, rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}
