//! Headless speed test (the analogue of MuJoCo MPC's `testspeed`): scores batches of
//! candidates exactly as the planner does — closed loop + sensitivity + the hyperbox radius of
//! every input at every sample + penalty + objective — and prints rollouts per second, ns per
//! rollout step and per sensitivity column (per core), for one thread and for all threads.
//!
//! `cargo run --release --example throughput -- --system all --seconds 2 [--scaling]`
//!
//! Implementation paths (`scoring::Path`), every one a system supports: `generic`
//! (forward-mode AD through plant and controller), `hand` (the system's hand-written tangent,
//! docs/DESIGN.md §9.5), `lanes` (the hand tangent on a SIMD batch of candidates) and
//! `affine` (superposition, 8 candidates per SIMD register, for closed loops affine in the
//! reference); for the UR10e also `implicit` (generic, with the plant's forward dynamics
//! differentiated by the implicit-function theorem). Each arm system in the paper's
//! discretisation (Euler) and in RK4 (RK4 keys end in `_rk4`); the quadrotor in RK4 only, with
//! `lanes_over_generic`, the ratio of the two paths' rates in the same run.

mod common;

use clap::Parser;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use sensitivity_tubes::dynamic::{AnyProblem, AnyScorer};
use sensitivity_tubes::eval::stats::median;
use sensitivity_tubes::paper::arm::{PointToPoint, default_start, quarter_turn};
use sensitivity_tubes::paper::{mass, ur as paper};
use sensitivity_tubes::rbd::urdf;
use sensitivity_tubes::robots::serial_arm::{Parameter, Payload, link_masses};
use sensitivity_tubes::robots::{quadrotor, spring_chain};
use sensitivity_tubes::scoring::{Path, Score};
use sensitivity_tubes::task::InputLimits;
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::{Map, Value, json};
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
enum SystemArg {
    /// The 3D mass (1001 samples).
    Mass,
    /// The UR10e (201 samples).
    Ur10e,
    /// The quadrotor through the forest (RK4, 601 samples).
    Quadrotor,
    /// All three.
    All,
}

#[derive(Parser)]
#[command(about = "Rollouts per second as the planner scores them")]
struct Args {
    /// Which system.
    #[arg(long, value_enum, default_value_t = SystemArg::All)]
    system: SystemArg,
    /// Measuring time per configuration and thread count, in seconds.
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// Threads for the "all threads" measurement (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Candidates per batch.
    #[arg(long, default_value_t = 256)]
    batch: usize,
    /// Also measure how the cost scales with the horizon, the batch size K and the number of
    /// uncertain parameters (synthetic spring chain, n_p = 2 … 12).
    #[arg(long)]
    scaling: bool,
    /// Also measure arms read from these URDF files (repeat the flag; 6 or 7 joints), on the
    /// paper's UR motion (the Panda's ready pose and joint 1 turned by π/2 for 7 joints), Euler,
    /// torque limits 47.84 Nm: with the link masses ±20 % and with a 5 ± 5 kg payload whose
    /// centre of mass (0, 0, 5 cm in the tip frame) is uncertain by ±5 cm.
    #[arg(long)]
    urdf: Vec<String>,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/throughput.summary.json")]
    summary: String,
}

/// Every `--urdf` arm: link masses ±20 % and the payload case.
fn report_urdfs(args: &Args, all: usize) -> Result<Value, Box<dyn std::error::Error>> {
    let mut res = Map::new();
    for path in &args.urdf {
        let model = urdf::load_chain(path, None, None)?;
        let n = model.dof();
        let q0 = match n {
            6 | 7 => default_start(n),
            n => {
                return Err(format!(
                    "{path}: the speed test measures arms of 6 or 7 joints, not {n}"
                )
                .into());
            }
        };
        let payload = Some(Payload::solid_cylinder(5.0, [0.0, 0.0, 0.05], 0.05, 0.1));
        let pay = [
            (Parameter::PayloadMass, 5.0),
            (Parameter::PayloadCom(0), 0.05),
            (Parameter::PayloadCom(1), 0.05),
            (Parameter::PayloadCom(2), 0.05),
        ];
        let masses = link_masses(&model, 0.2);
        let mut m = Map::new();
        let mut m_pay = Map::new();
        let name = format!("{} masses", model.name());
        let name_p = format!("{} payload", model.name());
        // the paper's motion from q0 (joint 1 turned by π/2 in 1 s), at the sensitivity width
        // that the door picks
        let motion = PointToPoint {
            qf: quarter_turn(&q0),
            q0,
            tf: 1.0,
            ts: 0.005,
            integrator: Integrator::Euler,
        };
        let limits = vec![47.84; n];
        let arm = |payload, uncertain: &[(Parameter, f64)]| {
            AnyProblem::arm_point_to_point(
                model.clone(),
                payload,
                uncertain,
                &motion,
                Some(&limits),
            )
        };
        report_paths(&name, &arm(None, &masses)?, args, all, &mut m)?;
        report_paths(&name_p, &arm(payload, &pay)?, args, all, &mut m_pay)?;
        res.insert(
            path.clone(),
            json!({"masses": Value::Object(m), "payload": Value::Object(m_pay)}),
        );
    }
    Ok(Value::Object(res))
}

/// `batch` candidates around the min-norm guess (fixed seed) and a score buffer.
fn candidates(
    problem: &AnyProblem,
    batch: usize,
) -> Result<(Vec<f64>, Vec<Score>), Box<dyn std::error::Error>> {
    let guess = problem.family().min_norm_guess()?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.05)?;
    let cands: Vec<f64> = (0..batch)
        .flat_map(|_| {
            guess
                .iter()
                .map(|g| g + noise.sample(&mut rng))
                .collect::<Vec<_>>()
        })
        .collect();
    let score = Score {
        objective: 0.0,
        violation: 0.0,
        cost: 0.0,
    };
    Ok((cands, vec![score; batch]))
}

/// Rollouts per second of whole batches on `pool` for about `seconds` (at least one batch:
/// `seconds = 0` is a warm-up).
fn timed(
    pool: &rayon::ThreadPool,
    scorer: &AnyScorer<'_>,
    cands: &[f64],
    scores: &mut [Score],
    seconds: f64,
) -> Result<f64, sensitivity_tubes::Error> {
    pool.install(|| {
        let start = Instant::now();
        let mut rollouts = 0usize;
        loop {
            scorer.score_batch(TubeShape::Hyperbox, 1e3, cands, scores)?;
            rollouts += scores.len();
            if start.elapsed() >= Duration::from_secs_f64(seconds) {
                break;
            }
        }
        Ok(rollouts as f64 / start.elapsed().as_secs_f64())
    })
}

fn pool(threads: usize) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build()
}

/// Rollouts per second of `problem` on `path`, for each thread count of `threads` in turn,
/// `rounds` times, each measurement about `seconds / rounds` long (preparation — basis table,
/// affine model — once, as in the planner, then a warm-up batch per pool). Returns
/// `rates[round][pool]`.
fn measure_rounds(
    problem: &AnyProblem,
    path: Path,
    batch: usize,
    threads: &[usize],
    seconds: f64,
    rounds: usize,
) -> Result<Vec<Vec<f64>>, Box<dyn std::error::Error>> {
    let (cands, mut scores) = candidates(problem, batch)?;
    let scorer = problem.scorer(path)?;
    let pools = threads
        .iter()
        .map(|&t| pool(t))
        .collect::<Result<Vec<_>, _>>()?;
    for p in &pools {
        timed(p, &scorer, &cands, &mut scores, 0.0)?;
    }
    let slice = seconds / rounds as f64;
    let mut rates = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let round = pools
            .iter()
            .map(|p| timed(p, &scorer, &cands, &mut scores, slice))
            .collect::<Result<Vec<_>, _>>()?;
        rates.push(round);
    }
    Ok(rates)
}

/// Rollouts per second of `problem` on `path` with `threads` threads for about `seconds`.
fn measure(
    problem: &AnyProblem,
    path: Path,
    batch: usize,
    threads: usize,
    seconds: f64,
) -> Result<f64, Box<dyn std::error::Error>> {
    Ok(measure_rounds(problem, path, batch, &[threads], seconds, 1)?[0][0])
}

/// Rounds of the 1-thread / all-threads comparison: this VM's speed drifts within seconds, so
/// the two are measured alternately and the medians reported.
const ROUNDS: usize = 5;

/// 1 thread against `all` threads in [`ROUNDS`] alternating rounds: the median rates and the
/// median of the per-round speed-ups.
fn measure_pair(
    problem: &AnyProblem,
    path: Path,
    batch: usize,
    all: usize,
    seconds: f64,
) -> Result<(f64, f64, f64), Box<dyn std::error::Error>> {
    let rates = measure_rounds(problem, path, batch, &[1, all], seconds, ROUNDS)?;
    let col = |j: usize| rates.iter().map(|r| r[j]).collect::<Vec<_>>();
    let ratio: Vec<f64> = rates.iter().map(|r| r[1] / r[0]).collect();
    Ok((median(&col(0)), median(&col(1)), median(&ratio)))
}

/// Measure `problem` on every path it supports, 1 thread and all threads; one JSON object per
/// path, keyed `<path>` for Euler and `<path>_rk4` for RK4.
fn report_paths(
    name: &str,
    problem: &AnyProblem,
    args: &Args,
    all: usize,
    out: &mut Map<String, Value>,
) -> Result<(), Box<dyn std::error::Error>> {
    let suffix = match problem.grid().integrator {
        Integrator::Euler => "",
        Integrator::Rk4 => "_rk4",
    };
    for (key, path) in [
        ("generic", Path::Generic),
        ("hand", Path::Hand),
        ("lanes", Path::Lanes),
        ("affine", Path::Affine),
    ] {
        match problem.scorer(path) {
            // a path the problem's task does not fit falls back to another: not this path
            Ok(s) if s.path() != path => println!(
                "{name:<22} {key:<8} not applicable: the task falls back to {}",
                s.path()
            ),
            Ok(_) => {
                let v = report(name, key, path, problem, args, all)?;
                out.insert(format!("{key}{suffix}"), v);
            }
            Err(e) => println!("{name:<22} {key:<8} not applicable: {e}"),
        }
    }
    Ok(())
}

fn report(
    name: &str,
    key: &str,
    path: Path,
    problem: &AnyProblem,
    args: &Args,
    all: usize,
) -> Result<Value, Box<dyn std::error::Error>> {
    let (one, many, speedup) = measure_pair(problem, path, args.batch, all, args.seconds)?;
    let steps = problem.grid().steps() as f64;
    for (threads, rate) in [(1, one), (all, many)] {
        let ns_step = 1e9 * threads as f64 / (rate * steps);
        println!(
            "{:<22} {:<8} {:>3} thr {:>12.0} rollouts/s {:>10.1} ns/step/core {:>9.1} ns/column",
            name,
            key,
            threads,
            rate,
            ns_step,
            ns_step / problem.width() as f64
        );
    }
    println!(
        "{:<22} speed-up {all} threads / 1 thread: {:.2}x (median of {ROUNDS} alternating rounds)",
        "", speedup
    );
    Ok(json!({"threads_1": one, "threads_all": many, "speedup": speedup}))
}

/// One row of the n_p scaling table for the spring chain with `NP` masses.
fn chain_row<const NP: usize>(
    args: &Args,
    all: usize,
) -> Result<Value, Box<dyn std::error::Error>> {
    let pb = AnyProblem::new(spring_chain::problem::<NP>(Integrator::Euler, 0.005, 1.0)?);
    let one = measure(&pb, Path::Generic, args.batch, 1, args.seconds)?;
    let many = measure(&pb, Path::Generic, args.batch, all, args.seconds)?;
    let ns = 1e9 / (one * pb.grid().steps() as f64);
    let affine = measure(&pb, Path::Affine, args.batch, all, args.seconds)?;
    println!(
        "  n_p = {NP:>2}: generic {one:>9.0} rollouts/s 1 thread, {many:>9.0} {all} threads ({:.2}x), {ns:>8.0} ns/step, {:>6.1} ns/column; affine {affine:>9.0} {all} threads",
        many / one,
        ns / NP as f64
    );
    Ok(
        json!({"n_p": NP, "threads_1": one, "threads_all": many, "ns_per_step": ns, "affine_threads_all": affine}),
    )
}

/// Rollouts per second against horizon, batch size and number of parameters.
fn scaling(args: &Args, all: usize) -> Result<Value, Box<dyn std::error::Error>> {
    println!();
    println!("horizon (mass, Euler, 5 ms, {all} threads):");
    let mut horizon = Vec::new();
    for tf in [1.25, 2.5, 5.0, 10.0] {
        let pb = mass::paper_problem(Integrator::Euler, 9)?
            .to_builder()
            .grid(sensitivity_tubes::Grid::new(Integrator::Euler, 0.005, tf)?)
            .family(sensitivity_tubes::CurveFamily::new(
                sensitivity_tubes::SplineBasis::new(8, 9)?,
                tf,
                &sensitivity_tubes::Boundary::rest(&[0.0; 3]),
                &sensitivity_tubes::Boundary::rest(&mass::MASS_GOAL),
            )?)
            .build()?;
        let pb = AnyProblem::new(pb);
        let rate = measure(&pb, Path::Generic, args.batch, all, args.seconds)?;
        let affine = measure(&pb, Path::Affine, args.batch, all, args.seconds)?;
        println!(
            "  {:>5} samples: generic {rate:>9.0} rollouts/s, {:>7.1} ns/step; affine {affine:>9.0} rollouts/s",
            pb.grid().samples,
            1e9 * all as f64 / (rate * pb.grid().steps() as f64)
        );
        horizon.push(json!({"samples": pb.grid().samples, "rollouts_per_s": rate, "affine_rollouts_per_s": affine}));
    }
    println!("batch size K (mass, paper discretisation, {all} threads):");
    let pb = AnyProblem::new(mass::paper_problem(Integrator::Euler, 9)?);
    let mut batch = Vec::new();
    for k in [16, 64, 256, 1024] {
        let rate = measure(&pb, Path::Generic, k, all, args.seconds)?;
        let affine = measure(&pb, Path::Affine, k, all, args.seconds)?;
        println!("  K = {k:>4}: generic {rate:>9.0} rollouts/s, affine {affine:>9.0}");
        batch.push(json!({"k": k, "rollouts_per_s": rate, "affine_rollouts_per_s": affine}));
    }
    println!("uncertain parameters (spring chain, n_p masses, Euler 5 ms, 201 samples):");
    let chain = vec![
        chain_row::<2>(args, all)?,
        chain_row::<4>(args, all)?,
        chain_row::<6>(args, all)?,
        chain_row::<8>(args, all)?,
        chain_row::<10>(args, all)?,
        chain_row::<12>(args, all)?,
    ];
    Ok(json!({"horizon": horizon, "batch": batch, "n_p": chain}))
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    if !(args.seconds.is_finite() && args.seconds > 0.0) || args.batch == 0 {
        return Err("--seconds must be positive and --batch at least 1".into());
    }
    let all = if args.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        args.threads
    };
    let mut out = Map::new();
    let wants = |s: SystemArg| args.system == s || args.system == SystemArg::All;
    if wants(SystemArg::Mass) {
        let mut m = Map::new();
        for integ in [Integrator::Euler, Integrator::Rk4] {
            let pb = mass::paper_problem(integ, 9)?;
            let name = format!("mass {:?} {}", integ, pb.grid().samples);
            report_paths(&name, &AnyProblem::new(pb.clone()), &args, all, &mut m)?;
        }
        out.insert("mass".into(), Value::Object(m));
    }
    if wants(SystemArg::Ur10e) {
        let mut m = Map::new();
        for integ in [Integrator::Euler, Integrator::Rk4] {
            let pb = paper::ur10e_problem(integ)?
                .to_builder()
                .set(InputLimits::symmetric(vec![47.84; 6])?)
                .build()?;
            let name = format!("ur10e {:?} {}", integ, pb.grid().samples);
            report_paths(&name, &AnyProblem::new(pb.clone()), &args, all, &mut m)?;
            // the implicit-function forward dynamics on the generic path, for comparison
            let mut arm = pb.system().clone();
            arm.implicit_dynamics = true;
            let pb = pb.to_builder().system(arm).build()?;
            let key = if integ == Integrator::Euler {
                "implicit"
            } else {
                "implicit_rk4"
            };
            let v = report(
                &name,
                "implicit",
                Path::Generic,
                &AnyProblem::new(pb),
                &args,
                all,
            )?;
            m.insert(key.into(), v);
        }
        out.insert("ur10e".into(), Value::Object(m));
    }
    if wants(SystemArg::Quadrotor) {
        // the quadrotor example's problem: 7 parameters, four rotors, RK4 on 10 ms
        let forest = quadrotor::Forest::default();
        let unc =
            quadrotor::parameter_box(&quadrotor::QuadrotorParams::default(), 0.2, 0.2, 0.2, 0.01)?;
        let pb = quadrotor::forest_problem(&forest, unc)?;
        let name = format!("quadrotor Rk4 {}", pb.grid().samples);
        let mut m = Map::new();
        report_paths(&name, &AnyProblem::new(pb), &args, all, &mut m)?;
        if let (Some(g), Some(l)) = (m.get("generic_rk4"), m.get("lanes_rk4")) {
            let ratio =
                |k: &str| l[k].as_f64().unwrap_or(f64::NAN) / g[k].as_f64().unwrap_or(f64::NAN);
            println!(
                "{:<22} lanes / generic: {:.2}x on 1 thread, {:.2}x on {all}",
                "",
                ratio("threads_1"),
                ratio("threads_all")
            );
            m.insert(
                "lanes_over_generic".into(),
                json!({"threads_1": ratio("threads_1"), "threads_all": ratio("threads_all")}),
            );
        }
        out.insert("quadrotor".into(), Value::Object(m));
    }
    if !args.urdf.is_empty() {
        out.insert("urdf".into(), report_urdfs(&args, all)?);
    }
    if args.scaling {
        out.insert("scaling".into(), scaling(&args, all)?);
    }
    out.insert("threads_all".into(), json!(all));
    out.insert("batch".into(), json!(args.batch));
    common::write_summary(&args.summary, &Value::Object(out))?;
    println!("summary: {}", args.summary);
    Ok(())
}
