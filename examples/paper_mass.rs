//! Evaluate the authors' two published solutions of the 3D-mass problem (Sec. IV-A) and the
//! min-norm initial guess: cost, margins to 16 N under each tube shape, maximum tube radius per
//! axis and the Monte Carlo containment statistics.
//!
//! `cargo run --release --example paper_mass -- --seed 0`

mod common;

use clap::Parser;
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::record::{record_montecarlo, record_plan};
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;

#[derive(Parser)]
#[command(about = "Reproduce the paper's 3D-mass numbers (Sec. IV-A)")]
struct Args {
    /// Seed of the Monte Carlo draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Monte Carlo draws (plus the 4 box vertices).
    #[arg(long, default_value_t = 100)]
    mc: usize,
    /// Summary JSON path.
    #[arg(long, default_value = "logs/paper_mass.summary.json")]
    summary: String,
    /// MCAP log of the authors' superquadric solution (plan, tubes, scene, Monte Carlo).
    #[arg(long, default_value = "logs/paper_mass.mcap")]
    out: String,
    /// Do not write the MCAP log.
    #[arg(long)]
    no_log: bool,
}

const SHAPES: [TubeShape; 3] = [
    TubeShape::Hyperbox,
    TubeShape::Superquadric { k: 50.0 },
    TubeShape::Ellipsoid,
];

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let pb = mass::paper_problem(Integrator::Euler, 9)?;
    let cases = mass::published_cases(&pb)?;
    let cfg = MonteCarlo {
        samples: args.mc,
        seed: args.seed,
        shapes: SHAPES.to_vec(),
        tube_skip: pb.tube_skip(),
        ..MonteCarlo::default()
    };
    let mut rec = common::recorder(&args.out, args.no_log)?;
    let mut summary = serde_json::Map::new();
    println!(
        "3D mass, Euler ts = 5 ms, 1001 samples, p_n = (10, 5) +-25 %, |u| <= 16 N; Monte Carlo: {} draws + 4 vertices, seed {}",
        args.mc, args.seed
    );
    println!();
    println!(
        "{:<34} {:>13} {:>13} | {:>8} {:>8} {:>8} | {:>24}",
        "reference",
        "cost ours",
        "cost paper",
        "m_box",
        "m_sq50",
        "m_ell",
        "max radius x/y/z (box)"
    );
    let mut mc_rows = Vec::new();
    for case in &cases {
        let (key, label, r, paper) = (case.key, case.label, &case.reference, case.paper_cost);
        let ev = pb.evaluate(r, &SHAPES)?;
        let rep = montecarlo::validate_plan(
            &pb,
            r,
            &ev,
            &MonteCarlo {
                keep: if key == "res_sq" && rec.is_some() {
                    10
                } else {
                    0
                },
                ..cfg.clone()
            },
        )?;
        if let (Some(r), "res_sq") = (rec.as_mut(), key) {
            record_plan(r, &pb, &ev.trajectory, 50.0)?;
            let (path, half) = mass::position_tube(&ev.trajectory, pb.uncertainty());
            r.scene(&ev.trajectory.t, &path, &half)?;
            record_montecarlo(r, &ev.trajectory, &rep)?;
        }
        let m = |s| ev.margin_of(s).unwrap_or(f64::NAN);
        let rb = ev.max_radius_of(TubeShape::Hyperbox).unwrap_or(&[]);
        println!(
            "{:<34} {:>13.7e} {:>13} | {:>8.4} {:>8.4} {:>8.4} | {:>7.4} {:>7.4} {:>7.4}",
            label,
            ev.cost,
            paper.map_or("-".to_string(), |p| format!("{p:.7e}")),
            m(SHAPES[0]),
            m(SHAPES[1]),
            m(SHAPES[2]),
            rb[0],
            rb[1],
            rb[2]
        );
        let mc = rep.to_json(args.seed, false);
        let mut radius = serde_json::Map::new();
        for (s, r) in &ev.max_radius {
            radius.insert(s.name().to_string(), json!(r));
        }
        summary.insert(
            key.to_string(),
            json!({
                "label": label,
                "cost": ev.cost,
                "paper_cost": paper,
                "margin": {
                    "hyperbox": m(SHAPES[0]),
                    "superquadric": m(SHAPES[1]),
                    "ellipsoid": m(SHAPES[2]),
                },
                "max_radius": radius,
                "max_abs_u_nominal": ev.max_abs_u,
                "montecarlo": mc,
            }),
        );
        mc_rows.push((label.to_string(), rep));
    }
    println!(
        "paper (res_sq): margins 3.6250 / 3.6365 / 3.9969 N; max radius (box) 1.0226 2.8875 1.0226"
    );
    println!();
    println!(
        "Monte Carlo (draws leaving the input tube; excess in % of the tube's largest radius)"
    );
    println!(
        "{:<34} {:>9} {:>7} | {:>22} | {:>22} | {:>22}",
        "reference",
        "max|u| N",
        "over16",
        "box strict/2%/worst%",
        "sq50 strict/2%/worst%",
        "ell strict/2%/worst%"
    );
    for (label, rep) in &mc_rows {
        let cell = |i: usize| {
            let s = &rep.shapes[i];
            format!(
                "{:>5.1}% {:>5.1}% {:>7.2}",
                100.0 * s.outside_strict,
                100.0 * s.outside_2pct,
                s.worst_excess_pct
            )
        };
        println!(
            "{:<34} {:>9.4} {:>7} | {:>22} | {:>22} | {:>22}",
            label,
            rep.max_abs_u,
            rep.limit_violations,
            cell(0),
            cell(1),
            cell(2)
        );
    }
    common::write_summary(&args.summary, &serde_json::Value::Object(summary))?;
    println!();
    println!("summary: {}", args.summary);
    if let Some(r) = rec {
        let done = r.finish()?;
        println!(
            "log (authors' superquadric solution): {} ({} messages)",
            done.path.display(),
            done.total()
        );
    }
    Ok(())
}
