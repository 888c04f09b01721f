//! The tube-radius ratio study of the arm (paper Sec. IV-B, Fig. 4): how much of the exact
//! hyperbox radius `α_B` a superquadric of order `k` recovers, `r_α = α_Q(k)/α_B`, next to the
//! volume ratio of eq. (45).
//!
//! `cargo run --release --example tube_ratio -- --model ur10e --seed 0 --references 50`
//!
//! **References.** The authors' trajectory generator is unpublished; ours (shared with the
//! `campaign` example, `problem::random_references`) takes the min-norm initial guess of the
//! paper's problem (degree-8 Bézier per joint, from rest at `q0` to rest at `q_f` in 1 s) and
//! adds an independent Gaussian `N(0, σ²)`, `σ = 0.25 rad` (`--sigma`), to each of its 18 free
//! control points, so the boundary conditions hold by construction. A candidate is kept when its
//! nominal rollout does not diverge and its nominal torques stay within the model's rated
//! effort on every joint ("feasible-looking"); candidate `j` uses the random stream
//! `mix(seed, j)`.
//!
//! **Ratios.** Each reference is rolled out with its input sensitivity `Θ` (forward Euler,
//! `t_s` = 5 ms, 201 samples, link masses ±20 %). For every sample `i` and input direction
//! `e_c`, `a = W^½ Θ_iᵀ e_c` gives `α_B = ‖a‖₁` and `α_Q(k) = ‖a‖_{2k/(2k−1)}`; entries with
//! `α_B < 10⁻¹²·max α_B` of that reference are skipped: the first sample, where `Θ_0 = 0`,
//! and at the second sample joints 1, 5 and 6, whose radii are round-off (≤ 10⁻¹⁶ Nm).
//! For `k ∈ {1, 2, 3, 5, 10, 20, 50}` the example prints the five-number summary (min, q1,
//! median, q3, max; quartiles by linear interpolation of the sorted ratios) over all ratios of
//! all references, writes `logs/tube_ratio.csv`, `logs/tube_ratio.summary.json` and the box
//! plot `logs/tube_ratio.svg` (whiskers at min and max; dotted: volume ratio, right axis).

mod common;

use clap::Parser;
use common::ModelArg;
use sensitivity_tubes::eval::stats::{QuantileRule, quantile_sorted};
use sensitivity_tubes::problem::{RandomReferenceConfig, random_references};
use sensitivity_tubes::tube::{RadiusRatios, radius_ratios, volume_ratio};
use sensitivity_tubes::{Integrator, TubeShape};
use serde_json::json;
use std::fmt::Write as _;

#[derive(Parser)]
#[command(
    about = "Tube-radius ratio alpha_Q/alpha_B of the arm vs the superquadric order (Fig. 4)"
)]
struct Args {
    /// Arm model.
    #[arg(long, value_enum, default_value_t = ModelArg::Ur10e)]
    model: ModelArg,
    /// Seed of the random references.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Number of random references.
    #[arg(long, default_value_t = 50)]
    references: usize,
    /// Standard deviation of the perturbation of the free control points (rad).
    #[arg(long, default_value_t = 0.25)]
    sigma: f64,
    /// Output prefix: writes PREFIX.csv, PREFIX.summary.json and PREFIX.svg.
    #[arg(long, default_value = "logs/tube_ratio")]
    out: String,
}

/// Superquadric orders of the study (those of the paper's Fig. 4 range).
const ORDERS: [f64; 7] = [1.0, 2.0, 3.0, 5.0, 10.0, 20.0, 50.0];
/// Relative threshold below which `α_B` counts as zero.
const ZERO_RADIUS: f64 = 1e-12;

/// Five-number summary of a sample.
#[derive(Debug, Clone, Copy)]
struct Summary {
    min: f64,
    q1: f64,
    median: f64,
    q3: f64,
    max: f64,
    mean: f64,
}

fn summarise(mut v: Vec<f64>) -> Option<Summary> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(Summary {
        min: v[0],
        q1: quantile_sorted(&v, 0.25, QuantileRule::Linear),
        median: quantile_sorted(&v, 0.5, QuantileRule::Linear),
        q3: quantile_sorted(&v, 0.75, QuantileRule::Linear),
        max: v[v.len() - 1],
        mean: v.iter().sum::<f64>() / v.len() as f64,
    })
}

fn main() -> std::process::ExitCode {
    common::main_with(run)
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let pb = args.model.problem(Integrator::Euler)?;
    let shapes: Vec<TubeShape> = ORDERS
        .iter()
        .map(|&k| TubeShape::superquadric(k))
        .collect::<Result<_, _>>()?;
    let np = pb.uncertainty().nominal().len();
    let volumes: Vec<f64> = ORDERS
        .iter()
        .map(|&k| volume_ratio(np, k))
        .collect::<Result<_, _>>()?;

    let gen_cfg = RandomReferenceConfig {
        sigma: args.sigma,
        ..RandomReferenceConfig::new(args.references, args.seed)
    };
    let refs = random_references(&pb, &gen_cfg)?;

    let thetas = refs
        .accepted
        .iter()
        .map(|r| &r.evaluation.trajectory.theta[..]);
    let RadiusRatios {
        ratios,
        skipped,
        nonmonotone,
    } = radius_ratios(pb.uncertainty(), thetas, &shapes, ZERO_RADIUS);
    let per_k = ratios[0].len();
    let stats: Vec<Summary> = ratios
        .into_iter()
        .map(|v| summarise(v).ok_or("no non-zero hyperbox radius in any reference"))
        .collect::<Result<_, _>>()?;

    println!(
        "{}, Euler 5 ms, 201 samples, masses +-20 %",
        refs.describe(args.model.name(), args.seed, args.sigma)
    );
    println!(
        "r_alpha = alpha_Q(k)/alpha_B over {per_k} (sample, input) pairs per k ({skipped} with alpha_B ~ 0 skipped)"
    );
    println!();
    println!(
        "{:>4} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} | {:>12}",
        "k", "min", "q1", "median", "q3", "max", "mean", "V_Q/V_B (45)"
    );
    let mut csv = String::from("k,min,q1,median,q3,max,mean,volume_ratio,count\n");
    let mut kmap = serde_json::Map::new();
    for ((k, s), v) in ORDERS.iter().zip(&stats).zip(&volumes) {
        println!(
            "{:>4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} {:>8.4} | {:>12.4}",
            k, s.min, s.q1, s.median, s.q3, s.max, s.mean, v
        );
        writeln!(
            csv,
            "{k},{},{},{},{},{},{},{v},{per_k}",
            s.min, s.q1, s.median, s.q3, s.max, s.mean
        )?;
        kmap.insert(
            format!("{k}"),
            json!({
                "min": s.min, "q1": s.q1, "median": s.median, "q3": s.q3, "max": s.max,
                "mean": s.mean, "volume_ratio": v,
            }),
        );
    }
    let k1 = &stats[0];
    let k10 = &stats[ORDERS.iter().position(|&k| k == 10.0).unwrap_or(4)];
    println!();
    println!(
        "paper (Fig. 4): k = 1 underestimates alpha_B by about 50 % with < 10 % of the volume; ours: k = 1 median {:.3} (volume {:.3}), k = 10 median {:.3}",
        k1.median, volumes[0], k10.median
    );
    if nonmonotone > 0 {
        println!("warning: {nonmonotone} ratios decreased with k (round-off?)");
    }

    let csv_path = format!("{}.csv", args.out);
    let json_path = format!("{}.summary.json", args.out);
    let svg_path = format!("{}.svg", args.out);
    if let Some(dir) = std::path::Path::new(&csv_path).parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&csv_path, csv)?;
    common::write_summary(
        &json_path,
        &json!({
            "model": args.model.name(),
            "seed": args.seed,
            "references": refs.accepted.len(),
            "sigma_rad": args.sigma,
            "candidates": refs.candidates,
            "rejected_effort": refs.rejected_limits,
            "rejected_diverged": refs.rejected_diverged,
            "ratios_per_k": per_k,
            "skipped_zero_radius": skipped,
            "nonmonotone_in_k": nonmonotone,
            "integrator": "euler",
            "ts": pb.grid().ts,
            "samples": pb.grid().samples,
            "mass_uncertainty": 0.2,
            "k": kmap,
        }),
    )?;
    box_plot(
        &svg_path,
        &stats,
        &volumes,
        &format!(
            "Tube radius ratio r = α_Q / α_B of the {} input tubes ({} random references)",
            args.model.name(),
            refs.accepted.len()
        ),
    )?;
    println!("wrote {csv_path}, {json_path}, {svg_path}");
    Ok(())
}

/// The box plot, drawn with `plotters` into the SVG file `path`: one box per order (left
/// axis, `r_α`; box from q1 to q3, bar at the median, dashed whiskers to min and max), the
/// volume ratio as a dotted line with markers (right axis).
fn box_plot(
    path: &str,
    stats: &[Summary],
    volumes: &[f64],
    title: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::element::DashedPathElement;
    use plotters::prelude::*;

    let blue = RGBColor(0x1f, 0x4e, 0x9c);
    let light_blue = RGBColor(0xcf, 0xe0, 0xf7);
    let red = RGBColor(0xc0, 0x39, 0x2b);
    let grey = RGBColor(0x99, 0x99, 0x99);
    let grid = RGBColor(0xdd, 0xdd, 0xdd);

    // Left axis: from a tenth below the smallest ratio to 1, ticks every 0.1.
    let lo = (stats.iter().fold(1.0f64, |m, s| m.min(s.min)) * 10.0).floor() / 10.0;
    let lo = lo.clamp(0.0, 0.9);
    let steps = ((1.0 - lo) / 0.1).round() as usize;
    // One slot per order, centred on the integers 0..n (plotters puts the n ticks of a range
    // of width n on them).
    let n = stats.len();
    let x_range = -0.5..n as f64 - 0.5;
    let x_label = |x: &f64| {
        ORDERS
            .get(x.round() as usize)
            .map_or_else(String::new, |k| format!("{k}"))
    };
    let tick_label = |v: &f64| format!("{v:.1}");

    let root = SVGBackend::new(path, (960, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 19).into_font().style(FontStyle::Bold))
        .margin(20)
        .x_label_area_size(60)
        .y_label_area_size(70)
        .right_y_label_area_size(80)
        .build_cartesian_2d(x_range.clone(), lo..1.0)?
        .set_secondary_coord(x_range, 0.0..1.0);
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .y_labels(steps + 1)
        .bold_line_style(grid)
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK.stroke_width(2))
        .x_label_formatter(&x_label)
        .y_label_formatter(&tick_label)
        .x_label_style(("sans-serif", 15))
        .y_label_style(("sans-serif", 14).into_font().color(&blue))
        .x_desc("superquadric order k")
        .y_desc("radius ratio r = α_Q / α_B")
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    chart
        .configure_secondary_axes()
        .axis_style(red.stroke_width(2))
        .y_labels(6)
        .y_label_formatter(&tick_label)
        .label_style(("sans-serif", 14).into_font().color(&red))
        .y_desc("volume ratio V_Q / V_B (eq. 45)")
        .axis_desc_style(("sans-serif", 16).into_font().color(&red))
        .draw()?;

    // Boxes (q1..q3), outlined, with the median as a thick bar.
    let half = 0.45 / 2.0;
    chart
        .draw_series(stats.iter().enumerate().map(|(i, s)| {
            let x = i as f64;
            Rectangle::new([(x - half, s.q3), (x + half, s.q1)], light_blue.filled())
        }))?
        .label("r: box q1–q3, bar = median")
        .legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + Rectangle::new([(0, -7), (22, 7)], light_blue.filled())
                + Rectangle::new([(0, -7), (22, 7)], blue.stroke_width(1))
        });
    chart.draw_series(stats.iter().enumerate().map(|(i, s)| {
        let x = i as f64;
        Rectangle::new([(x - half, s.q3), (x + half, s.q1)], blue.stroke_width(2))
    }))?;
    chart.draw_series(stats.iter().enumerate().map(|(i, s)| {
        let x = i as f64;
        PathElement::new(
            [(x - half, s.median), (x + half, s.median)],
            blue.stroke_width(3),
        )
    }))?;
    // Whiskers: dashed from the box to min and max, capped.
    chart
        .draw_series(stats.iter().enumerate().flat_map(|(i, s)| {
            let x = i as f64;
            [
                DashedPathElement::new([(x, s.q3), (x, s.max)], 4, 3, BLACK),
                DashedPathElement::new([(x, s.q1), (x, s.min)], 4, 3, BLACK),
            ]
        }))?
        .label("r: whiskers at min and max")
        .legend(|(x, y)| DashedPathElement::new([(x + 11, y - 6), (x + 11, y + 6)], 3, 2, BLACK));
    chart.draw_series(stats.iter().enumerate().flat_map(|(i, s)| {
        let x = i as f64;
        [s.min, s.max].map(|v| {
            PathElement::new(
                [(x - half / 2.0, v), (x + half / 2.0, v)],
                BLACK.stroke_width(2),
            )
        })
    }))?;
    // Volume ratio on the right axis, dotted, with markers.
    chart
        .draw_secondary_series(std::iter::once(DashedPathElement::new(
            volumes.iter().enumerate().map(|(i, &v)| (i as f64, v)),
            2,
            5,
            red.stroke_width(3),
        )))?
        .label("volume ratio (right axis)")
        .legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + DashedPathElement::new([(0, 0), (26, 0)], 2, 5, red.stroke_width(3))
                + Circle::new((13, 0), 4, red.filled())
        });
    chart.draw_secondary_series(
        volumes
            .iter()
            .enumerate()
            .map(|(i, &v)| Circle::new((i as f64, v), 4, red.filled())),
    )?;

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .margin(20)
        .background_style(WHITE)
        .border_style(grey)
        .label_font(("sans-serif", 13))
        .draw()?;
    root.present()?;
    Ok(())
}
