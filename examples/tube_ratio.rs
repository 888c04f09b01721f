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
use sensitivity_tubes::problem::{RandomReferenceConfig, random_references};
use sensitivity_tubes::tube::volume_ratio;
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

/// The `p`-quantile of sorted data by linear interpolation (R type 7).
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = p * (sorted.len() - 1) as f64;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

fn summarise(mut v: Vec<f64>) -> Option<Summary> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(Summary {
        min: v[0],
        q1: quantile(&v, 0.25),
        median: quantile(&v, 0.5),
        q3: quantile(&v, 0.75),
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

    let mut ratios: Vec<Vec<f64>> = vec![Vec::new(); ORDERS.len()];
    let mut skipped = 0usize;
    let mut nonmonotone = 0usize;
    for r in &refs.accepted {
        let theta = &r.evaluation.trajectory.theta;
        let alpha_b: Vec<f64> = theta
            .iter()
            .map(|row| pb.uncertainty().radius(TubeShape::Hyperbox, row))
            .collect();
        let cut = ZERO_RADIUS * alpha_b.iter().fold(0.0f64, |m, &v| m.max(v));
        for (row, &ab) in theta.iter().zip(&alpha_b) {
            if ab <= cut {
                skipped += 1;
                continue;
            }
            let mut prev = 0.0f64;
            for (k, s) in shapes.iter().enumerate() {
                let q = pb.uncertainty().radius(*s, row) / ab;
                if q < prev - 1e-12 {
                    nonmonotone += 1;
                }
                prev = q;
                ratios[k].push(q);
            }
        }
    }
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
    std::fs::write(
        &svg_path,
        box_plot_svg(
            &stats,
            &volumes,
            &format!(
                "Tube radius ratio r = {} of the {} input tubes ({} random references)",
                alpha_ratio(),
                args.model.name(),
                refs.accepted.len()
            ),
        ),
    )?;
    println!("wrote {csv_path}, {json_path}, {svg_path}");
    Ok(())
}

/// `α_Q / α_B` with SVG subscripts.
fn alpha_ratio() -> &'static str {
    r#"α<tspan font-size="70%" dy="4">Q</tspan><tspan dy="-4"> / α</tspan><tspan font-size="70%" dy="4">B</tspan><tspan dy="-4"></tspan>"#
}

/// A hand-written SVG box plot: one box per order (left axis, `r_α`; whiskers at min and
/// max), the volume ratio as a dotted line with markers (right axis).
fn box_plot_svg(stats: &[Summary], volumes: &[f64], title: &str) -> String {
    let (w, h) = (960.0, 600.0);
    let (x0, x1, y0, y1) = (100.0, 840.0, 80.0, 500.0);
    // Left axis: from a tenth below the smallest ratio to 1.
    let lo = (stats.iter().fold(1.0f64, |m, s| m.min(s.min)) * 10.0).floor() / 10.0;
    let lo = lo.clamp(0.0, 0.9);
    let yl = |v: f64| y1 - (v - lo) / (1.0 - lo) * (y1 - y0);
    let yr = |v: f64| y1 - v * (y1 - y0);
    let n = stats.len() as f64;
    let slot = (x1 - x0) / n;
    let xc = |i: usize| x0 + (i as f64 + 0.5) * slot;
    let blue = "#1f4e9c";
    let red = "#c0392b";
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Arial, sans-serif">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="40" text-anchor="middle" font-size="19" font-weight="bold">{}</text>"#,
        w / 2.0,
        title
    );
    // Grid and left ticks.
    let steps = ((1.0 - lo) / 0.1).round() as usize;
    for t in 0..=steps {
        let v = lo + t as f64 * 0.1;
        let y = yl(v);
        let _ = writeln!(
            s,
            r##"<line x1="{x0}" y1="{y:.1}" x2="{x1}" y2="{y:.1}" stroke="#dddddd"/>"##
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{:.1}" text-anchor="end" font-size="14" fill="{blue}">{v:.1}</text>"#,
            x0 - 8.0,
            y + 5.0
        );
    }
    // Right ticks (volume ratio 0..1).
    for t in 0..=5 {
        let v = t as f64 * 0.2;
        let y = yr(v);
        let _ = writeln!(
            s,
            r#"<line x1="{x1}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="{red}"/>"#,
            x1 + 5.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{:.1}" font-size="14" fill="{red}">{v:.1}</text>"#,
            x1 + 9.0,
            y + 5.0
        );
    }
    // Axes frame.
    let _ = writeln!(
        s,
        r#"<line x1="{x0}" y1="{y0}" x2="{x0}" y2="{y1}" stroke="{blue}" stroke-width="1.5"/>"#
    );
    let _ = writeln!(
        s,
        r#"<line x1="{x1}" y1="{y0}" x2="{x1}" y2="{y1}" stroke="{red}" stroke-width="1.5"/>"#
    );
    let _ = writeln!(
        s,
        r#"<line x1="{x0}" y1="{y1}" x2="{x1}" y2="{y1}" stroke="black" stroke-width="1.5"/>"#
    );
    let _ = writeln!(
        s,
        r##"<line x1="{x0}" y1="{y0}" x2="{x1}" y2="{y0}" stroke="#999999"/>"##
    );
    // Boxes.
    let bw = 0.45 * slot;
    for (i, (st, k)) in stats.iter().zip(ORDERS).enumerate() {
        let x = xc(i);
        let _ = writeln!(
            s,
            r#"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="black" stroke-dasharray="4,3"/>"#,
            yl(st.max),
            yl(st.q3)
        );
        let _ = writeln!(
            s,
            r#"<line x1="{x:.1}" y1="{:.1}" x2="{x:.1}" y2="{:.1}" stroke="black" stroke-dasharray="4,3"/>"#,
            yl(st.q1),
            yl(st.min)
        );
        for v in [st.min, st.max] {
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="black" stroke-width="1.5"/>"#,
                x - bw / 4.0,
                yl(v),
                x + bw / 4.0,
                yl(v)
            );
        }
        let _ = writeln!(
            s,
            r##"<rect x="{:.1}" y="{:.1}" width="{bw:.1}" height="{:.1}" fill="#cfe0f7" stroke="{blue}" stroke-width="1.5"/>"##,
            x - bw / 2.0,
            yl(st.q3),
            (yl(st.q1) - yl(st.q3)).max(0.5)
        );
        let _ = writeln!(
            s,
            r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{blue}" stroke-width="3"/>"#,
            x - bw / 2.0,
            yl(st.median),
            x + bw / 2.0,
            yl(st.median)
        );
        let _ = writeln!(
            s,
            r#"<text x="{x:.1}" y="{:.1}" text-anchor="middle" font-size="15">{k}</text>"#,
            y1 + 22.0
        );
    }
    // Volume ratio, dotted.
    let pts: Vec<String> = volumes
        .iter()
        .enumerate()
        .map(|(i, v)| format!("{:.1},{:.1}", xc(i), yr(*v)))
        .collect();
    let _ = writeln!(
        s,
        r#"<polyline points="{}" fill="none" stroke="{red}" stroke-width="2.5" stroke-dasharray="2,5" stroke-linecap="round"/>"#,
        pts.join(" ")
    );
    for (i, v) in volumes.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{red}"/>"#,
            xc(i),
            yr(*v)
        );
    }
    // Axis labels.
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle" font-size="16">superquadric order k</text>"#,
        (x0 + x1) / 2.0,
        y1 + 50.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(40,{}) rotate(-90)" text-anchor="middle" font-size="16" fill="{blue}">radius ratio r = {}</text>"#,
        (y0 + y1) / 2.0,
        alpha_ratio()
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate({},{}) rotate(90)" text-anchor="middle" font-size="16" fill="{red}">volume ratio V<tspan font-size="11" dy="4">Q</tspan><tspan dy="-4"> / V</tspan><tspan font-size="11" dy="4">B</tspan><tspan dy="-4"> (eq. 45)</tspan></text>"#,
        x1 + 62.0,
        (y0 + y1) / 2.0
    );
    // Legend.
    let (lx, ly) = (x0 + 450.0, y1 - 110.0);
    let _ = writeln!(
        s,
        r##"<rect x="{lx}" y="{ly}" width="270" height="92" fill="white" stroke="#999999"/>"##
    );
    let _ = writeln!(
        s,
        r##"<rect x="{}" y="{}" width="22" height="14" fill="#cfe0f7" stroke="{blue}"/>"##,
        lx + 12.0,
        ly + 12.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-size="13">r: box q1–q3, bar = median</text>"#,
        lx + 42.0,
        ly + 24.0
    );
    let _ = writeln!(
        s,
        r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="black" stroke-dasharray="4,3"/>"#,
        lx + 23.0,
        ly + 36.0,
        lx + 23.0,
        ly + 54.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-size="13">r: whiskers at min and max</text>"#,
        lx + 42.0,
        ly + 50.0
    );
    let _ = writeln!(
        s,
        r#"<line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{red}" stroke-width="2.5" stroke-dasharray="2,5" stroke-linecap="round"/>"#,
        lx + 10.0,
        ly + 74.0,
        lx + 36.0,
        ly + 74.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" font-size="13">volume ratio (right axis)</text>"#,
        lx + 42.0,
        ly + 78.0
    );
    s.push_str("</svg>\n");
    s
}
