//! Write a synthetic run (helix path, made-up tubes, optimisation progress, Monte Carlo draws
//! and a three-link arm) to an MCAP file, to try the recorder and the shipped Foxglove layout
//! `examples/foxglove_layout.json` without running the planner.
//!
//! `cargo run --example record_demo -- --out logs/record_demo.mcap`

use clap::Parser;
use glam::{DQuat, DVec3};
use sensitivity_tubes::record::{
    DrawTrace, IterationStats, PlanTrace, Recorder, TubeBounds, sim_ns,
};

#[derive(Parser)]
#[command(about = "Write a synthetic recording for Foxglove")]
struct Args {
    /// Output MCAP path.
    #[arg(long, default_value = "logs/record_demo.mcap")]
    out: String,
    /// Samples along the plan.
    #[arg(long, default_value_t = 201)]
    samples: usize,
}

/// Deterministic noise in [-1, 1] (no generator needed for a demo).
fn noise(a: usize, b: usize, c: usize) -> f64 {
    let mut h = (a as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F))
        .wrapping_add((c as u64).wrapping_mul(0x1656_67B1_9E37_79F9));
    h ^= h >> 33;
    h = h.wrapping_mul(0xFF51_AFD7_ED55_8CCD);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

const TF: f64 = 4.0;
const RADIUS: f64 = 1.0;
const OMEGA: f64 = std::f64::consts::PI;
const CLIMB: f64 = 0.25;
const MASS: f64 = 2.0;
const LIMIT: f64 = 16.0;

fn helix(t: f64) -> (DVec3, DVec3, DVec3) {
    let (s, c) = (OMEGA * t).sin_cos();
    let p = DVec3::new(RADIUS * c, RADIUS * s, 0.2 + CLIMB * t);
    let v = DVec3::new(-RADIUS * OMEGA * s, RADIUS * OMEGA * c, CLIMB);
    let a = DVec3::new(
        -RADIUS * OMEGA * OMEGA * c,
        -RADIUS * OMEGA * OMEGA * s,
        0.0,
    );
    (p, v, a)
}

/// Bounds `centre ± radius`, flattened.
fn bounds(centre: &[f64], radius: &[f64], scale: f64) -> (Vec<f64>, Vec<f64>) {
    let up = centre
        .iter()
        .zip(radius)
        .map(|(c, r)| c + scale * r)
        .collect();
    let lo = centre
        .iter()
        .zip(radius)
        .map(|(c, r)| c - scale * r)
        .collect();
    (up, lo)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let n = args.samples.max(2);
    let t: Vec<f64> = (0..n).map(|i| TF * i as f64 / (n - 1) as f64).collect();
    let (mut u, mut x, mut ru, mut rx, mut path, mut half) =
        (vec![], vec![], vec![], vec![], vec![], vec![]);
    for &ti in &t {
        let (p, v, a) = helix(ti);
        let f = MASS * (a + DVec3::new(0.0, 0.0, 9.81)) * 0.5;
        u.extend_from_slice(&f.to_array());
        x.extend_from_slice(&p.to_array());
        x.extend_from_slice(&v.to_array());
        let grow = ti / TF;
        ru.extend_from_slice(&[1.0 + 4.0 * grow, 1.0 + 3.0 * grow, 0.5 + 2.0 * grow]);
        let rp = [
            0.02 + 0.1 * grow.powf(1.5),
            0.02 + 0.08 * grow,
            0.01 + 0.05 * grow,
        ];
        rx.extend_from_slice(&rp);
        rx.extend_from_slice(&[0.05 + 0.2 * grow, 0.05 + 0.15 * grow, 0.02 + 0.1 * grow]);
        path.push(p.to_array());
        half.push(rp);
    }
    let (u_bu, u_bl) = bounds(&u, &ru, 1.0);
    let (u_qu, u_ql) = bounds(&u, &ru, 0.85);
    let (u_eu, u_el) = bounds(&u, &ru, 0.6);
    let (x_bu, x_bl) = bounds(&x, &rx, 1.0);
    let (x_qu, x_ql) = bounds(&x, &rx, 0.85);
    let (x_eu, x_el) = bounds(&x, &rx, 0.6);

    let mut rec = Recorder::create(&args.out)?;

    // Optimisation progress: 30 iterations, 16 candidate paths each, converging on the helix.
    let k = 16;
    let m = 60;
    for it in 0..30u64 {
        let spread = 0.6 * (-(it as f64) / 8.0).exp();
        let mut paths = Vec::with_capacity(k * m);
        let mut weights = Vec::with_capacity(k);
        for j in 0..k {
            let offset = DVec3::new(
                noise(it as usize, j, 0),
                noise(it as usize, j, 1),
                noise(it as usize, j, 2),
            ) * spread;
            for s in 0..m {
                let ts = TF * s as f64 / (m - 1) as f64;
                let bend = (std::f64::consts::PI * ts / TF).sin();
                paths.push((helix(ts).0 + offset * bend).to_array());
            }
            weights.push((-offset.length_squared() / (spread * spread + 1e-9)).exp());
        }
        let stats = IterationStats {
            iteration: it,
            rollouts: 1024,
            best_cost: 1.0 + 200.0 * (-(it as f64) / 4.0).exp(),
            mean_cost: 3.0 + 500.0 * (-(it as f64) / 5.0).exp(),
            max_violation: (4.0 - it as f64 * 0.3).max(0.0),
            feasible_fraction: (it as f64 / 20.0).min(1.0),
            ess: 20.0 + 10.0 * it as f64,
            temperature: 1.0,
            sigma: spread,
            elapsed_s: 0.05 * (it + 1) as f64,
        };
        rec.iteration(&stats, &paths, m, &weights)?;
    }

    rec.plan(&PlanTrace {
        t: &t,
        nu: 3,
        u: &u,
        u_tubes: TubeBounds {
            box_upper: &u_bu,
            box_lower: &u_bl,
            sq_upper: &u_qu,
            sq_lower: &u_ql,
            ell_upper: &u_eu,
            ell_lower: &u_el,
        },
        limit: &[LIMIT; 3],
        nx: 6,
        x: &x,
        x_tubes: TubeBounds {
            box_upper: &x_bu,
            box_lower: &x_bl,
            sq_upper: &x_qu,
            sq_lower: &x_ql,
            ell_upper: &x_eu,
            ell_lower: &x_el,
        },
    })?;
    rec.scene(&t, &path, &half)?;

    // A three-link arm whose tip follows the helix (elbow on the bisector, lifted).
    let links: Vec<Vec<(DVec3, DQuat)>> = path
        .iter()
        .map(|p| {
            let base = DVec3::ZERO;
            let shoulder = DVec3::new(0.0, 0.0, 0.5);
            let tip = DVec3::from_array(*p);
            let elbow = 0.5 * (shoulder + tip) + DVec3::new(0.0, 0.0, 0.4);
            let pts = [base, shoulder, elbow, tip];
            (0..pts.len())
                .map(|i| {
                    let dir = if i + 1 < pts.len() {
                        pts[i + 1] - pts[i]
                    } else {
                        pts[i] - pts[i - 1]
                    };
                    (pts[i], DQuat::from_rotation_arc(DVec3::Z, dir.normalize()))
                })
                .collect()
        })
        .collect();
    rec.arm(&t, &links, 0.04)?;

    // Monte Carlo: five perturbed draws, each a fraction of the box tube away from nominal.
    for d in 0..5u64 {
        let frac = 0.3 + 0.2 * d as f64;
        let mut ud = Vec::with_capacity(u.len());
        let (mut lb, mut lq, mut le) = (vec![], vec![], vec![]);
        for i in 0..n {
            let phase = (2.0 * t[i] + d as f64).sin();
            let (mut b, mut q, mut e) = (false, false, false);
            for j in 0..3 {
                let dev = frac * phase * ru[3 * i + j];
                ud.push(u[3 * i + j] + dev);
                b |= dev.abs() > ru[3 * i + j];
                q |= dev.abs() > 0.85 * ru[3 * i + j];
                e |= dev.abs() > 0.6 * ru[3 * i + j];
            }
            lb.push(b);
            lq.push(q);
            le.push(e);
        }
        rec.montecarlo(&DrawTrace {
            draw: d,
            t: &t,
            nu: 3,
            u: &ud,
            nx: 6,
            x: &x,
            left_box: &lb,
            left_sq: &lq,
            left_ell: &le,
        })?;
    }

    let summary = rec.finish()?;
    println!(
        "wrote {} ({} messages, sim clock starts at {} ns)",
        summary.path.display(),
        summary.total(),
        sim_ns(0.0)
    );
    for (topic, count) in &summary.counts {
        println!("{topic:<24} {count:>6}");
    }
    Ok(())
}
