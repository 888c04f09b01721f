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
use sensitivity_tubes::eval::certify::Certification;
use sensitivity_tubes::eval::certify::CertifyConfig;
use sensitivity_tubes::eval::montecarlo::MonteCarlo;
use sensitivity_tubes::paper::arm::{PointToPoint, default_start, quarter_turn};
use sensitivity_tubes::paper::ur::{UR_SUPERQUADRIC_ORDER, paper_torque_limit};
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::rbd::urdf;
use sensitivity_tubes::rbd::{self, Model};
use sensitivity_tubes::record::export::ExportLabels;
use sensitivity_tubes::record::summary::{PlanRun, PlanSummary};
use sensitivity_tubes::robots::serial_arm::{
    Parameter, Payload, UncertainChoice, joint_state_limits,
};
use sensitivity_tubes::scoring::Path;
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;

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
    #[arg(long, default_value_t = 32)]
    samples: usize,
    /// Iteration budget.
    #[arg(long, default_value_t = 1300)]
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
    #[arg(long, default_value_t = 500)]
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
    if !matches!(args.limit.as_str(), "rule" | "effort") {
        for x in args.limit.split(',') {
            let v = x.trim().parse::<f64>().map_err(|e| {
                format!("--limit: cannot read {x:?} as rule, effort or a torque in Nm: {e}")
            })?;
            check::positive("--limit (Nm)", v)?;
        }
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
    let names: Vec<String> = uncertain.iter().map(|c| c.0.name(&model)).collect();
    let deltas: Vec<f64> = uncertain.iter().map(|c| c.1).collect();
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
    plan(&args, &free, &motion, &names, &deltas)
}

/// The uncertain parameters the flags ask for (each half-width checked, naming its flag), in
/// the order of the sensitivity columns ([`UncertainChoice::parameters`]).
fn choices(
    args: &Args,
    model: &Model,
    payload: bool,
) -> Result<Vec<(Parameter, f64)>, Box<dyn std::error::Error>> {
    use sensitivity_tubes::check;
    let rel = parse_relative("--link-masses", &args.link_masses)?;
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
    let out = UncertainChoice {
        link_masses: rel,
        payload_mass: args.payload_mass_delta,
        payload_com: com_delta,
        viscous: *fv,
        coulomb: *fc,
        friction_per_joint: args.friction_per_joint,
    }
    .parameters(model, payload);
    if out.is_empty() {
        return Err(
            "no uncertain parameter: give --link-masses, --payload-*-delta or --friction-delta"
                .into(),
        );
    }
    Ok(out)
}

/// `20%` or `0.2`, finite and `>= 0`, read for `flag`.
fn parse_relative(flag: &'static str, s: &str) -> Result<f64, Box<dyn std::error::Error>> {
    let v = match s.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().map(|v| v / 100.0),
        None => s.trim().parse::<f64>(),
    }
    .map_err(|e| format!("{flag}: cannot read {s:?} as a fraction (20% or 0.2): {e}"))?;
    Ok(sensitivity_tubes::check::non_negative(flag, v)?)
}

fn plan(
    args: &Args,
    free: &AnyProblem,
    motion: &PointToPoint,
    names: &[String],
    deltas: &[f64],
) -> Result<(), Box<dyn std::error::Error>> {
    let threads = common::init_threads(args.threads)?;
    let n = free.dims().ny;
    let effort = free.arm()?.model.effort_limits();
    let nominal = free.nominal();

    // the guess and the limits
    let guess = free.min_norm_guess()?;
    let sq10 = TubeShape::Superquadric {
        k: UR_SUPERQUADRIC_ORDER,
    };
    let g = free.evaluate(&guess, &[sq10, TubeShape::Hyperbox])?;
    let peak_sq = g.max_abs_u_plus_radius(sq10);
    let rule = paper_torque_limit(peak_sq);
    let limits: Vec<f64> = match args.limit.as_str() {
        "rule" => effort.iter().map(|&e| rule.min(e)).collect(),
        "effort" => effort.clone(),
        s => {
            let v: Vec<f64> = s
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()?;
            match v.as_slice() {
                [l] => vec![*l; n],
                l if l.len() == n => l.to_vec(),
                l => return Err(format!("--limit needs 1 or {n} values, got {}", l.len()).into()),
            }
        }
    };
    if limits.iter().any(|l| !l.is_finite()) {
        return Err("the torque limits must be finite (the URDF has no effort limit for some joint: give --limit)".into());
    }
    let mut check = free.with_input_limits(&limits)?;
    if args.joint_limits {
        let (lower, upper) = joint_state_limits(free.arm()?.model);
        check = check.with_state_limits(lower, upper)?;
    }
    if args.export.is_some() {
        sensitivity_tubes::record::export::period_stride(check.grid(), args.export_period)
            .map_err(|e| format!("--export-period: {e}"))?;
    }
    let min_bound = match args.objective.as_str() {
        "kernel" => false,
        "min-bound" => true,
        o => return Err(format!("--objective is kernel or min-bound, got {o}").into()),
    };
    let pb = if min_bound {
        check.minimising_tube_peak()?
    } else {
        check.clone()
    };
    println!("uncertain: {}", names.join(", "));
    println!(
        "initial guess: ||PiWPi'||_2 = {:.7}, max(|u| + alpha_Q(k=10)) = {:.4} Nm -> paper rule {:.2} Nm",
        g.cost(),
        peak_sq,
        rule
    );
    println!("torque limits ({}): {:?} Nm", args.limit, limits);

    // plan
    let cfg = PlannerConfig {
        samples: args.samples,
        max_iterations: args.iterations,
        sigma0: args.sigma0.unwrap_or(if min_bound { 1.0 } else { 0.5 }),
        shape: TubeShape::Hyperbox,
        seed: args.seed,
        path: args.path,
        restart_window: 80,
        ..PlannerConfig::default()
    };
    let mut planner = pb.planner(cfg)?;
    println!("scoring path: {}", planner.path());
    let mut rec = common::recorder(&args.out, args.no_log)?;
    let model = pb.arm()?.model;
    let (family, tf) = (pb.family(), pb.grid().tf);
    if let Some(flag) = common::ctrl_c() {
        planner.set_interrupt(flag);
    }
    let plan = planner.optimise(&mut common::watch(
        args.iterations,
        family,
        rec.as_mut(),
        |q| rbd::tip_pose(model, &q[..n]).translation,
    )?)?;
    let shapes = [TubeShape::Hyperbox, sq10, TubeShape::Ellipsoid];
    let (plan, certification) = if args.certify {
        if min_bound {
            return Err("--certify needs torque limits (not --objective min-bound)".into());
        }
        let cfg = CertifyConfig {
            seed: args.seed,
            ..CertifyConfig::default()
        };
        let (certified, c) = check.certify(&plan, &limits, TubeShape::Hyperbox, &cfg)?;
        common::print_certification(&c, "Nm");
        (certified, Some(c))
    } else {
        (plan, None)
    };
    let ev = check.evaluate(&plan.reference, &shapes)?;
    if let Some(path) = &args.export {
        let labels = ExportLabels::for_arm(check.arm()?.model);
        let (r, shape, period) = (&plan.reference, TubeShape::Hyperbox, args.export_period);
        common::export_samples(path, check.sample(r, &ev, shape, period, labels)?, shape)?;
    }
    let hb_margin = ev.margin_of(TubeShape::Hyperbox).unwrap_or(f64::NAN);
    let bound = ev.max_abs_u_plus_radius(TubeShape::Hyperbox);
    println!();
    println!(
        "{:<32} {:>14} {:>13} {:>13} {:>9} {:>8}",
        "", "||PiWPi'||_2", "box margin Nm", "bound Nm", "rollouts", "wall s"
    );
    println!(
        "{:<32} {:>14.7} {:>13.4} {:>13.4}",
        "min-norm guess",
        g.cost(),
        g.margin_of(TubeShape::Hyperbox).unwrap_or(f64::NAN),
        g.max_abs_u_plus_radius(TubeShape::Hyperbox)
    );
    println!(
        "{:<32} {:>14.7} {:>13.4} {:>13.4} {:>9} {:>8.2}",
        format!(
            "plan ({threads} threads){}",
            if plan.feasible { "" } else { " INFEASIBLE" }
        ),
        ev.cost(),
        hb_margin,
        bound,
        plan.rollouts,
        plan.wall.as_secs_f64()
    );

    // Monte Carlo: random draws and, when there are at most 1,024, the box's vertices
    let mc_limits = if min_bound {
        vec![bound; n]
    } else {
        limits.clone()
    };
    let vertices = names.len() <= 10;
    // the curvature the first-order tube leaves out (a second-order rollout, exact Hessians)
    let second = pb.second_order(&plan.reference, &mc_limits)?;
    let rep = pb.validate(
        &plan.reference,
        &ev,
        &mc_limits,
        &MonteCarlo {
            samples: args.mc,
            vertices,
            seed: args.seed,
            shapes: shapes.to_vec(),
            keep: if args.no_log { 0 } else { 10 },
            second_order: Some(second.quadratic.clone()),
            ..MonteCarlo::default()
        },
    )?;
    let so = second.bound;
    println!();
    print!("{}", rep.table("Monte Carlo, no saturation", "Nm"));
    common::print_second_order(&so, "Nm");
    println!(
        "  max |u| per joint: {:?} Nm",
        rep.max_abs_u_per_input
            .iter()
            .map(|v| (v * 1e3).round() / 1e3)
            .collect::<Vec<_>>()
    );

    let mut plan_json = PlanSummary::new(
        &plan,
        ev.cost(),
        |s| ev.margin_of(s),
        &shapes,
        PlanRun {
            shape: TubeShape::Hyperbox,
            threads,
            integrator: args.integrator,
            seed: args.seed,
        },
    )
    .to_json();
    plan_json["min_bound"] = json!(min_bound.then_some(bound));
    plan_json["max_abs_u_plus_alpha_box"] = json!(bound);
    plan_json["coefficients_convention"] = json!(format!(
        "per joint 1..{n}: monomials in absolute time t in [0, {}] s, highest power first",
        tf
    ));
    let mut mc = rep.to_json(args.seed, false);
    mc["max_abs_u"] = json!(rep.max_abs_u_per_input);
    mc["max_abs_u_all"] = json!(rep.max_abs_u);
    let summary = json!({
        "model": {
            "urdf": args.urdf,
            "name": model.name(),
            "root": model.root(),
            "tip": model.tip(),
            "dof": n,
            "joints": model.joints().iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
            "armature": model.joints().iter().map(|j| j.armature).collect::<Vec<_>>(),
        },
        "payload": pb.arm()?.payload.map(|p| json!({
            "mass": p.mass, "com": p.com, "unit_inertia": p.unit_inertia,
            "shape": {"cylinder": {"radius": args.payload_cylinder[0], "height": args.payload_cylinder[1]}},
        })),
        "parameters": names.iter().zip(deltas).zip(&nominal).map(|((name, delta), nom)| json!({
            "name": name, "nominal": nom, "delta": delta,
        })).collect::<Vec<_>>(),
        "motion": {"q0": motion.q0, "qf": motion.qf, "tf": tf, "ts": args.ts},
        "limit": mc_limits,
        "limit_source": args.limit,
        "joint_limits": args.joint_limits,
        "effort_limits": effort.iter().map(|e| e.is_finite().then_some(*e)).collect::<Vec<_>>(),
        "paper_rule_limit": rule,
        "initial_guess": {
            "cost": g.cost(),
            "max_abs_u_plus_alpha_q10": peak_sq,
            "hyperbox_margin": g.margin_of(TubeShape::Hyperbox),
        },
        "plan": plan_json,
        "montecarlo": mc,
        "certification": certification.as_ref().map(Certification::to_json),
        "second_order": so.to_json(),
    });
    common::write_summary(&args.summary, &summary)?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(mut r) = rec {
        check.record_plan(&mut r, &ev, UR_SUPERQUADRIC_ORDER)?;
        pb.record_montecarlo(&mut r, &ev, &rep)?;
        let done = r.finish()?;
        println!("log: {} ({} messages)", done.path.display(), done.total());
    }
    Ok(())
}
