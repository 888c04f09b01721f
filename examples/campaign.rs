//! The containment campaign of the arm (end of paper Sec. IV-B): random references × uniform
//! parameter draws, and the fraction of perturbed inputs the ellipsoid, the superquadric
//! `k = 10` and the hyperbox input tubes fail to contain.
//!
//! `cargo run --release --example campaign -- --model ur10e --seed 0 --references 20 --samples 200`
//!
//! **References**: the same generator as the `tube_ratio` example (`problem::random_references`:
//! min-norm guess plus `N(0, σ²)`, `σ = 0.25 rad`, on the 18 free Bézier control points,
//! rejected on divergence or nominal torque above the rated effort). The authors' generator is
//! unpublished, so the population differs from theirs.
//!
//! **Draws**: per reference, `--samples` parameter vectors uniform in the mass box (±20 %, no
//! vertices), simulated in closed loop without saturation (plant on the draw, controller on
//! `p_n`), forward Euler 5 ms, 201 samples ([`montecarlo::validate`]).
//!
//! **The paper's 2 % rule**, as we implement it: a draw is *invalid* for a tube if it stays
//! within the hyperbox tube up to 2 % of the hyperbox tube's largest radius (so its
//! linearisation error is small) but leaves the tested tube, at some sample and input, by more
//! than 2 % of the tested tube's largest radius (over all joints and samples). The denominator is all
//! draws (all references × samples). For the hyperbox itself the rule gives 0 by construction;
//! its `outside_2pct` (draws leaving it by more than 2 %) measures the linearisation error.

mod common;

use clap::Parser;
use common::ModelArg;
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::problem::{RandomReferenceConfig, random_references};
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;

#[derive(Parser)]
#[command(about = "Containment campaign of the arm's input tubes (end of Sec. IV-B)")]
struct Args {
    /// Arm model.
    #[arg(long, value_enum, default_value_t = ModelArg::Ur10e)]
    model: ModelArg,
    /// Seed of the references (and, mixed with the reference index, of the draws).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of random references.
    #[arg(long, default_value_t = 20)]
    references: usize,
    /// Uniform parameter draws per reference.
    #[arg(long, default_value_t = 200)]
    samples: usize,
    /// Standard deviation of the perturbation of the free control points (rad).
    #[arg(long, default_value_t = 0.25)]
    sigma: f64,
    /// Measure the 2 % tolerance against each joint's own largest tube radius (stricter)
    /// instead of the tube's largest radius over all joints.
    #[arg(long)]
    per_channel: bool,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/campaign.summary.json")]
    summary: String,
}

/// Order of the superquadric tested (the paper's arm problem).
const K: f64 = 10.0;
fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    if args.samples == 0 {
        return Err("--samples must be positive".into());
    }
    let pb = args.model.problem(Integrator::Euler)?;
    let shapes = vec![
        TubeShape::Ellipsoid,
        TubeShape::superquadric(K)?,
        TubeShape::Hyperbox,
    ];
    let refs = random_references(
        &pb,
        &RandomReferenceConfig {
            sigma: args.sigma,
            ..RandomReferenceConfig::new(args.references, args.seed)
        },
    )?;
    let cfg = MonteCarlo {
        samples: args.samples,
        vertices: false,
        seed: args.seed,
        shapes: shapes.clone(),
        per_channel: args.per_channel,
        ..MonteCarlo::default()
    };
    let c = montecarlo::campaign(&pb, &refs.accepted, &cfg)?;
    let (draws, diverged, limit_violations, max_abs_u) =
        (c.draws, c.diverged, c.limit_violations, c.max_abs_u);
    let agg = &c.shapes;
    // Draws within the hyperbox tube (2 %): the population the rule actually judges.
    let hyper_ok = c
        .within_hyperbox()
        .ok_or("the campaign tests the hyperbox")?;

    println!(
        "{} x {} uniform draws in the +-20 % mass box = {} simulations",
        refs.describe(args.model.name(), args.seed, args.sigma),
        args.samples,
        draws
    );
    println!(
        "Euler 5 ms, 201 samples, no saturation; {diverged} draws diverged, {limit_violations} draws exceeded the rated torque (max |tau| {max_abs_u:.2} Nm)"
    );
    println!(
        "{:.1} % of the draws stay within the hyperbox tube (2 % tolerance)",
        100.0 * hyper_ok
    );
    println!();
    println!(
        "{:<16} {:>9} {:>11} {:>13} {:>10} {:>10} {:>13} {:>8}",
        "tube", "invalid", "paper", "inv | in box", "outside", ">2% out", "worst excess", "ref max"
    );
    let paper = ["61 %", "4 %", "-"];
    for ((shape, a), p) in shapes.iter().zip(agg).zip(paper) {
        let name = match shape {
            TubeShape::Superquadric { k } => format!("superquad k={k}"),
            s => s.name().to_string(),
        };
        let worst_ref = a.per_reference.iter().fold(0.0f64, |m, &v| m.max(v));
        println!(
            "{:<16} {:>8.1}% {:>11} {:>12.1}% {:>9.1}% {:>9.1}% {:>12.2}% {:>7.1}%",
            name,
            100.0 * a.invalid,
            p,
            if hyper_ok > 0.0 {
                100.0 * a.invalid / hyper_ok
            } else {
                f64::NAN
            },
            100.0 * a.outside_strict,
            100.0 * a.outside_2pct,
            a.worst_excess_pct,
            100.0 * worst_ref
        );
    }
    println!();
    println!(
        "invalid: the paper's 2 % rule over all draws; inv | in box: the same over the draws within the hyperbox tube; outside / >2% out: draws leaving the tube at all / by more than 2 % of the tube's largest radius; worst excess in % of that radius; ref max: the worst reference's invalid fraction."
    );
    println!(
        "paper: 20 trajectories x 200 draws, ellipsoid 61 % and superquadric k=10 4 % invalid; its trajectory generator is unpublished (ours: random perturbations of the min-norm guess), so only the ordering and the orders of magnitude are comparable. The hyperbox row is 0 by the rule's definition; its '>2% out' is the linearisation error."
    );

    let shape_json = |a: &montecarlo::CampaignShape| {
        json!({
            "invalid": a.invalid,
            "invalid_given_in_hyperbox": if hyper_ok > 0.0 { Some(a.invalid / hyper_ok) } else { None },
            "outside_strict": a.outside_strict,
            "outside_2pct": a.outside_2pct,
            "worst_excess_pct": a.worst_excess_pct,
            "invalid_per_reference": a.per_reference,
        })
    };
    let mut sq = shape_json(&agg[1]);
    sq["k"] = json!(K);
    common::write_summary(
        &args.summary,
        &json!({
            "model": args.model.name(),
            "seed": args.seed,
            "tolerance_scope": if args.per_channel { "per joint" } else { "whole tube" },
            "references": refs.accepted.len(),
            "samples_per_reference": args.samples,
            "draws": draws,
            "sigma_rad": args.sigma,
            "candidates": refs.candidates,
            "rejected_effort": refs.rejected_limits,
            "rejected_diverged": refs.rejected_diverged,
            "diverged": diverged,
            "limit_violations": limit_violations,
            "max_abs_u": max_abs_u,
            "within_hyperbox_2pct": hyper_ok,
            "rule": "invalid: within the hyperbox tube up to 2 % of its largest radius, but outside the tested tube by more than 2 % of the tested tube's largest radius (over all joints and samples); denominator = all draws",
            "paper": {"ellipsoid": 0.61, "superquadric": 0.04},
            "ellipsoid": shape_json(&agg[0]),
            "superquadric": sq,
            "hyperbox": shape_json(&agg[2]),
        }),
    )?;
    println!("summary: {}", args.summary);
    Ok(())
}
