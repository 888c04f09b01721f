//! Monte Carlo validation of the sensitivity tubes (docs/DESIGN.md §7, paper Sec. IV).
//!
//! Parameters are drawn uniformly in the box (plus all its `2^{n_p}` vertices); each draw is
//! simulated in closed loop with the plant on the drawn `p` and the controller on `p_n`,
//! optionally with the inputs saturated at the actuator limits. Per tube shape the report
//! gives the fraction of draws that leave the input tube strictly, that leave it by more than
//! 2 % of the tube's maximum radius (over all inputs and samples), the paper's rule (Sec. IV-B: *invalid* when the draw
//! stays within the hyperbox tube up to 2 % — so its linearisation error is small — but
//! leaves the tested tube by more than 2 %), the worst excess in % of the maximum radius, and
//! how many draws exceed the actuator limits. With obstacles ([`MonteCarlo::obstacles`]) it
//! also counts the draws whose position enters an obstacle and the deepest penetration.
//!
//! For a Gaussian uncertainty ([`Uncertainty::gaussian`]) the draws are `p = p̄ + L z`,
//! `z ~ N(0, I)`, with no vertices (the support is unbounded), the paper's rule is not defined
//! (no hyperbox: [`ShapeStats::paper_invalid`] is NaN), and the report gains
//! [`Report::gaussian`], the test of the chance constraint ([`GaussianStats`]): at the plan's
//! most active constraint, the fraction of draws that violate it against the target risk `ε`
//! and the 99 % binomial interval of that fraction.
//!
//! Every draw `s` has its own generator seeded from `(seed, s)`, and results are reduced in
//! draw order, so the report is identical for any number of threads.

use crate::closed_loop::{
    ClosedLoop, Grid, Outcome, Rollout, Trajectory, Workspace, simulate_perturbed,
};
use crate::error::{Error, Result, check_len};
use crate::reference::Reference;
use crate::seed::mix;
use crate::task::{Bounds, Obstacles};
use crate::tube::{Envelope, TubeShape, Uncertainty};
use rand::SeedableRng;
use rand::distr::{Distribution, Uniform};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde_json::{Value, json};
use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, Normal};

/// Settings of a Monte Carlo campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct MonteCarlo {
    /// Uniform random draws in the box.
    pub samples: usize,
    /// Also simulate every vertex of the box.
    pub vertices: bool,
    /// Seed of the draws.
    pub seed: u64,
    /// Saturate the inputs at the limits in the perturbed simulations.
    pub saturate: bool,
    /// Tube shapes to test (the hyperbox is always evaluated for the paper's rule).
    pub shapes: Vec<TubeShape>,
    /// Samples at the start where the tube radius is 0 (paper: 3 for the mass); containment
    /// is not checked there (limits are).
    pub tube_skip: usize,
    /// How many perturbed trajectories to keep in the report (for plots and logs).
    pub keep: usize,
    /// Measure the 2 % tolerance and the excess against each input channel's own maximum
    /// radius instead of the tube's largest radius over all inputs (the paper's wording, "2 %
    /// of the maximum tube radius", admits both; per channel is stricter where one channel's
    /// tube is negligible).
    pub per_channel: bool,
    /// Obstacles to check every perturbed run against (its position as a point: the run is
    /// one realisation, its tube is zero); see [`Report::obstacle_hits`].
    pub obstacles: Vec<Obstacles>,
    /// Target risk `ε ∈ (0, 1)` of the chance constraint, for a Gaussian uncertainty only
    /// ([`Report::gaussian`]); default 0.05.
    pub epsilon: f64,
    /// The chance tube the plan was constrained with, which picks the plan's most active
    /// constraint ([`GaussianStats`]); `None`: the per-constraint tube of
    /// [`epsilon`](Self::epsilon), [`TubeShape::chance`]. Gaussian uncertainty only.
    pub chance_tube: Option<TubeShape>,
    /// The quadratic terms `q_{i,c} = ½ Σ_jk |H_jk| Δ_j Δ_k` of the inputs along the nominal
    /// plan (`N × n_u`, from [`crate::closed_loop::second_order::SecondOrderTrajectory::input_quadratic`]):
    /// when given, the draws are also checked against the second-order tube `α₁ + q` and the
    /// result is [`Report::second_order`]. Box or zonotope uncertainty only.
    pub second_order: Option<Vec<f64>>,
}

impl Default for MonteCarlo {
    /// 100 draws plus the vertices, seed 0, no saturation, hyperbox/superquadric(50)/ellipsoid.
    fn default() -> Self {
        Self {
            samples: 100,
            vertices: true,
            seed: 0,
            saturate: false,
            shapes: vec![
                TubeShape::Hyperbox,
                TubeShape::Superquadric { k: 50.0 },
                TubeShape::Ellipsoid,
            ],
            tube_skip: 0,
            keep: 0,
            per_channel: false,
            obstacles: Vec::new(),
            epsilon: 0.05,
            chance_tube: None,
            second_order: None,
        }
    }
}

/// The test of a chance constraint by Gaussian draws ([`Report::gaussian`]).
///
/// The statistic is taken at the plan's **most active constraint**: the (sample, input)
/// `(i*, c*)` with the smallest margin `u_max,c − (|u_c| + α_c)` of the nominal plan under the
/// chance tube `α = z σ` (the first such on ties; samples within `tube_skip` have `α = 0`).
/// There the per-constraint tube promises, for the linearised response, a violation
/// probability of at most `ε` (exactly `ε` for a tube that touches its limit, plus the
/// negligible opposite bound), so the number `K` of draws with `|u_{c*}(t_{i*})| > u_max,c*`
/// should be `Binomial(n, ε)`: the rate `K/n` is *as expected* when it lies in
/// `[ci_low, ci_high]`, the central 99 % interval of that binomial divided by `n`. A rate
/// above it means the linearisation (or the model of the deviation as Gaussian) is
/// optimistic at that constraint; below it, that the tube is conservative there (for
/// instance a joint tube, [`TubeShape::chance_joint`], whose per-constraint rate is far below
/// `ε`: its promise is about [`any_violation_rate`](Self::any_violation_rate)).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianStats {
    /// The target risk `ε`.
    pub target_rate: f64,
    /// `K/n`: the fraction of draws violating the most active constraint (diverged draws
    /// count as violating).
    pub empirical_rate: f64,
    /// The count `K`.
    pub violations: usize,
    /// Lower end of the 99 % two-sided binomial interval of `K ~ Binomial(n, ε)`, over `n`.
    pub ci_low: f64,
    /// Upper end of that interval, over `n`.
    pub ci_high: f64,
    /// Draws `n`.
    pub draws: usize,
    /// Fraction of draws with some `|u_c| > u_max,c` at any sample (the event the joint tube
    /// bounds by `ε`).
    pub any_violation_rate: f64,
    /// The linearised prediction of [`empirical_rate`](Self::empirical_rate):
    /// `P(|u + δu| > u_max)` at `(i*, c*)` for `δu ~ N(0, σ²)`,
    /// `Φ̄((u_max − u)/σ) + Φ((−u_max − u)/σ)` (≈ `ε` when the tube touches the limit).
    pub predicted_rate: f64,
    /// The `z` of the chance tube.
    pub z: f64,
    /// Sample `i*` of the most active constraint.
    pub active_sample: usize,
    /// Input `c*` of the most active constraint.
    pub active_input: usize,
    /// Its margin `u_max − (|u| + z σ)` on the nominal plan.
    pub active_margin: f64,
    /// `σ` there.
    pub active_sigma: f64,
}

impl GaussianStats {
    /// True when the empirical rate lies in the 99 % binomial interval of `ε`.
    pub fn as_expected(&self) -> bool {
        self.ci_low <= self.empirical_rate && self.empirical_rate <= self.ci_high
    }
}

/// The central interval `[k_lo, k_hi]` of a `Binomial(n, p)` count holding at least the
/// probability `level`: `k_lo` the smallest `k` with `P(K ≤ k) ≥ (1 − level)/2` and `k_hi` the
/// smallest with `P(K ≤ k) ≥ (1 + level)/2` (statrs' binomial CDF), so
/// `P(K < k_lo) < (1 − level)/2` and `P(K > k_hi) ≤ (1 − level)/2`.
///
/// Errors: [`Error::Zero`] for `n = 0`, [`Error::OutOfRange`] for `p` or `level` outside
/// `(0, 1)`.
pub fn binomial_interval(n: u64, p: f64, level: f64) -> Result<(u64, u64)> {
    if n == 0 {
        return Err(Error::Zero {
            what: "binomial trials",
        });
    }
    if !(p > 0.0 && p < 1.0) {
        return Err(Error::OutOfRange {
            what: "binomial probability (must be in (0, 1))",
            value: p,
        });
    }
    if !(level > 0.0 && level < 1.0) {
        return Err(Error::OutOfRange {
            what: "confidence level (must be in (0, 1))",
            value: level,
        });
    }
    let b = Binomial::new(p, n).map_err(|_| Error::OutOfRange {
        what: "binomial probability (must be in (0, 1))",
        value: p,
    })?;
    // smallest k with F(k) ≥ q, by bisection on the monotone CDF
    let quantile = |q: f64| {
        let (mut lo, mut hi) = (0u64, n);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if b.cdf(mid) >= q {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        lo
    };
    Ok((quantile(0.5 * (1.0 - level)), quantile(0.5 * (1.0 + level))))
}

/// Containment statistics of one tube shape.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeStats {
    /// The shape.
    pub shape: TubeShape,
    /// Fraction of draws with some input strictly outside the tube.
    pub outside_strict: f64,
    /// Fraction of draws with some input outside by more than 2 % of the tube's largest radius
    /// (over all inputs and samples).
    pub outside_2pct: f64,
    /// Paper's rule: fraction of draws within the hyperbox tube (2 % tolerance) that leave this
    /// tube by more than 2 % (NaN for a Gaussian uncertainty, which has no hyperbox).
    pub paper_invalid: f64,
    /// Worst excess `max(|Δu| − α)` over draws, samples and inputs, in % of the tube's largest
    /// radius (≤ 0 when every draw stays inside).
    pub worst_excess_pct: f64,
    /// Tube margin to the limits, `min(u_max − (|u| + α))`.
    pub margin: f64,
    /// Maximum radius per input over the rollout.
    pub max_radius: Vec<f64>,
}

/// One simulated draw kept for inspection.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Parameters of the plant (the problem's `NP` of them).
    pub p: Vec<f64>,
    /// States (`N × n_x`).
    pub x: Vec<f64>,
    /// Inputs (`N × n_u`).
    pub u: Vec<f64>,
    /// Per tested shape (in the order of [`MonteCarlo::shapes`]) and sample: did some input
    /// leave the tube by more than the 2 % tolerance there?
    pub left: Vec<Vec<bool>>,
}

/// Result of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// Draws simulated (random + vertices).
    pub draws: usize,
    /// Of which vertices.
    pub vertices: usize,
    /// Draws whose simulation diverged (counted as outside every tube and over the limits).
    pub diverged: usize,
    /// Largest `|u_i|` over all draws and samples.
    pub max_abs_u: f64,
    /// Largest `u_i` over all draws, samples and inputs (signed; `∞` when a draw diverged).
    pub max_u: f64,
    /// Smallest `u_i` over all draws, samples and inputs (signed; `−∞` when a draw diverged).
    pub min_u: f64,
    /// Largest `|u_i|` per input channel `i` (same draws and samples).
    pub max_abs_u_per_input: Vec<f64>,
    /// Largest `u_i − upper_i` per input channel `i` over all draws and samples (≤ 0 where
    /// the channel keeps its upper bound).
    pub upper_excess_per_input: Vec<f64>,
    /// Largest `lower_i − u_i` per input channel `i` over all draws and samples (≤ 0 where
    /// the channel keeps its lower bound).
    pub lower_excess_per_input: Vec<f64>,
    /// The peak `max_k |u_i(t_k)|` of every draw and input channel, row-major `draws × n_u`
    /// (random draws first, then the vertices; `∞` for a diverged draw).
    pub peaks: Vec<f64>,
    /// Draws with some input beyond its bounds (`|u_i| > u_max,i` for symmetric limits).
    pub limit_violations: usize,
    /// Largest excess `max(u_i − upper_i, lower_i − u_i)` (≤ 0 when none exceeds).
    pub worst_limit_excess: f64,
    /// Per shape, in the order given.
    pub shapes: Vec<ShapeStats>,
    /// The first [`MonteCarlo::keep`] draws.
    pub kept: Vec<Draw>,
    /// Draws whose position enters an obstacle of [`MonteCarlo::obstacles`] at some sample
    /// (signed distance below 0; a diverged draw counts as a hit).
    pub obstacle_hits: usize,
    /// Deepest penetration of any draw into any obstacle, `max(0, −min d)` (m).
    pub worst_penetration: f64,
    /// Smallest signed distance of any draw's position to any obstacle (`∞` without
    /// obstacles).
    pub min_obstacle_distance: f64,
    /// The chance-constraint test, for a Gaussian uncertainty (`None` otherwise).
    pub gaussian: Option<GaussianStats>,
    /// Containment in the second-order tube `α₁ + q` (labelled as the hyperbox), when
    /// [`MonteCarlo::second_order`] was given: how much of the first-order tube's excess the
    /// curvature explains.
    pub second_order: Option<ShapeStats>,
}

impl ShapeStats {
    /// The shape's statistics as JSON: `outside_strict`, `outside_2pct`, `worst_excess_pct`,
    /// `margin` and `max_radius`, plus `paper_invalid` when `paper` is set (the second-order
    /// tube has no paper rule).
    fn to_json(&self, paper: bool) -> Value {
        let mut v = json!({
            "outside_strict": self.outside_strict,
            "outside_2pct": self.outside_2pct,
            "worst_excess_pct": self.worst_excess_pct,
            "margin": self.margin,
            "max_radius": self.max_radius,
        });
        if paper {
            v["paper_invalid"] = json!(self.paper_invalid);
        }
        v
    }
}

impl GaussianStats {
    /// The chance-constraint test as JSON: the fields by name, `ci_level` (0.99),
    /// `as_expected` and the most active constraint under `active_constraint`.
    pub fn to_json(&self) -> Value {
        json!({
            "target_rate": self.target_rate,
            "empirical_rate": self.empirical_rate,
            "violations": self.violations,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "ci_level": 0.99,
            "as_expected": self.as_expected(),
            "draws": self.draws,
            "any_violation_rate": self.any_violation_rate,
            "predicted_rate": self.predicted_rate,
            "z": self.z,
            "active_constraint": {
                "sample": self.active_sample,
                "input": self.active_input,
                "margin": self.active_margin,
                "sigma": self.active_sigma,
            },
        })
    }
}

impl Report {
    /// The report as the examples' summaries write it (`"montecarlo"`): the counts and limit
    /// statistics, the campaign's `seed` and whether the inputs were `saturated` (neither is
    /// part of the report), one object per tested shape keyed by its
    /// [`name`](TubeShape::name) (with its `k` or `z`), `second_order_tube` and `gaussian`
    /// when present. The per-input maxima, the kept draws and the obstacle statistics are left
    /// out (a caller adds what it needs).
    pub fn to_json(&self, seed: u64, saturated: bool) -> Value {
        let mut mc = json!({
            "samples": self.draws,
            "vertices": self.vertices,
            "seed": seed,
            "saturated": saturated,
            "diverged": self.diverged,
            "max_abs_u": self.max_abs_u,
            "limit_violations": self.limit_violations,
            "worst_limit_excess": self.worst_limit_excess,
        });
        for st in &self.shapes {
            let mut v = st.to_json(true);
            match st.shape {
                TubeShape::Superquadric { k } => v["k"] = json!(k),
                TubeShape::Gaussian { z } => v["z"] = json!(z),
                _ => {}
            }
            mc[st.shape.name()] = v;
        }
        if let Some(st) = &self.second_order {
            mc["second_order_tube"] = st.to_json(false);
        }
        if let Some(g) = &self.gaussian {
            mc["gaussian"] = g.to_json();
        }
        mc
    }

    /// The report as a table for a terminal, headed by `title`, with inputs in `unit`: the
    /// draws and limit statistics, a row per tested shape (strictly outside, outside by more
    /// than 2 %, the paper's rule, worst excess, margin), the chance-constraint test for a
    /// Gaussian and the second-order box when present. Each line ends with a newline.
    pub fn table(&self, title: &str, unit: &str) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        // writing to a String cannot fail
        let _ = writeln!(
            s,
            "{title}: {} draws ({} vertices), {} diverged; max |u| = {:.4} {unit}, {} draws beyond the limit (worst excess {:+.4} {unit})",
            self.draws,
            self.vertices,
            self.diverged,
            self.max_abs_u,
            self.limit_violations,
            self.worst_limit_excess
        );
        let _ = writeln!(
            s,
            "  {:<14} {:>9} {:>9} {:>13} {:>14} {:>10}",
            "tube", "outside", ">2% out", "paper rule", "worst excess", "margin"
        );
        for st in &self.shapes {
            let name = match st.shape {
                TubeShape::Superquadric { k } => format!("superquad k={k}"),
                TubeShape::Gaussian { z } => format!("chance z={z:.3}"),
                s => s.name().to_string(),
            };
            let paper = if st.paper_invalid.is_nan() {
                "-".to_string()
            } else {
                format!("{:.1}%", 100.0 * st.paper_invalid)
            };
            let _ = writeln!(
                s,
                "  {:<14} {:>8.1}% {:>8.1}% {:>13} {:>13.2}% {:>10.4}",
                name,
                100.0 * st.outside_strict,
                100.0 * st.outside_2pct,
                paper,
                st.worst_excess_pct,
                st.margin
            );
        }
        if let Some(g) = &self.gaussian {
            let _ = writeln!(
                s,
                "  chance constraint, target eps = {:.4}: at the most active constraint (sample {}, input {}, sigma = {:.4} {unit}, margin {:+.2e} {unit})",
                g.target_rate, g.active_sample, g.active_input, g.active_sigma, g.active_margin
            );
            let _ = writeln!(
                s,
                "    {} of {} draws beyond the limit: empirical rate {:.4}, 99 % binomial interval of eps [{:.4}, {:.4}]: {}; linearised prediction {:.4}",
                g.violations,
                g.draws,
                g.empirical_rate,
                g.ci_low,
                g.ci_high,
                if g.as_expected() {
                    "as expected"
                } else {
                    "OUTSIDE"
                },
                g.predicted_rate
            );
            let _ = writeln!(
                s,
                "    any limit exceeded anywhere: {:.4} of the draws",
                g.any_violation_rate
            );
        }
        if let Some(st) = &self.second_order {
            let _ = writeln!(
                s,
                "  {:<14} {:>8.1}% {:>8.1}% {:>13} {:>13.2}% {:>10.4}",
                "2nd-order box",
                100.0 * st.outside_strict,
                100.0 * st.outside_2pct,
                "",
                st.worst_excess_pct,
                st.margin
            );
        }
        s
    }
}

/// [`validate`] the tubes of `evaluation`, the evaluation of `reference` on `problem`,
/// against the problem's own input limits (symmetric or not, [`validate_bounds`]): the
/// problem passed whole instead of its pieces.
///
/// Errors: the problem has no input limits ([`Error::Unsupported`]), and those of
/// [`validate`].
pub fn validate_plan<Sys, const NP: usize, R>(
    problem: &crate::problem::Problem<Sys, NP>,
    reference: &R,
    evaluation: &crate::problem::Evaluation<NP>,
    cfg: &MonteCarlo,
) -> Result<Report>
where
    Sys: ClosedLoop<NP>,
    R: Reference + ?Sized,
{
    let limits = problem.input_limits().ok_or(Error::Unsupported {
        what: "a Monte Carlo validation without input limits",
    })?;
    validate_bounds(
        problem.system(),
        reference,
        problem.grid(),
        &evaluation.trajectory,
        problem.uncertainty(),
        &limits.0,
        cfg,
    )
}

/// One tube shape's containment over a [`campaign`]: fractions over all draws of all
/// references.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignShape {
    /// The shape.
    pub shape: TubeShape,
    /// The paper's rule ([`ShapeStats::paper_invalid`]) over all draws.
    pub invalid: f64,
    /// Draws with some input strictly outside the tube.
    pub outside_strict: f64,
    /// Draws outside by more than the 2 % tolerance.
    pub outside_2pct: f64,
    /// The worst excess over every reference (% of the tube's largest radius).
    pub worst_excess_pct: f64,
    /// Per reference, its paper-rule fraction (for the spread).
    pub per_reference: Vec<f64>,
}

/// The containment campaign of the tubes over many references (the end of paper Sec. IV-B):
/// each reference validated on its own draws, the statistics pooled over all draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Campaign {
    /// Draws simulated in all.
    pub draws: usize,
    /// Of which diverged.
    pub diverged: usize,
    /// Draws with some `|u_i| > u_max,i`.
    pub limit_violations: usize,
    /// Largest `|u_i|` over every draw.
    pub max_abs_u: f64,
    /// Per shape of the campaign's [`MonteCarlo::shapes`], in order.
    pub shapes: Vec<CampaignShape>,
}

impl Campaign {
    /// The fraction of the draws within the hyperbox tube up to the 2 % tolerance (the draws
    /// the paper's rule judges), when the hyperbox was tested.
    pub fn within_hyperbox(&self) -> Option<f64> {
        self.shapes
            .iter()
            .find(|s| s.shape == TubeShape::Hyperbox)
            .map(|s| 1.0 - s.outside_2pct)
    }
}

/// Validate every reference `references[j]` of `problem` (each with its nominal rollout) by
/// [`validate`] with `cfg`, whose seed for reference `j` is `mix(cfg.seed, 1_000_000 + j)`
/// (streams apart from the references' own), and pool the results: each fraction weighted
/// by the reference's draws.
///
/// Errors: [`Error::Zero`] when no draw was made (no reference), and the errors of
/// [`validate_plan`].
pub fn campaign<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &crate::problem::Problem<Sys, NP>,
    references: &[crate::problem::RandomReference<NP>],
    cfg: &MonteCarlo,
) -> Result<Campaign> {
    let mut out = Campaign {
        draws: 0,
        diverged: 0,
        limit_violations: 0,
        max_abs_u: 0.0,
        shapes: cfg
            .shapes
            .iter()
            .map(|&shape| CampaignShape {
                shape,
                invalid: 0.0,
                outside_strict: 0.0,
                outside_2pct: 0.0,
                worst_excess_pct: f64::NEG_INFINITY,
                per_reference: Vec::new(),
            })
            .collect(),
    };
    for (j, r) in references.iter().enumerate() {
        let cfg = MonteCarlo {
            seed: mix(cfg.seed, 1_000_000 + j as u64),
            ..cfg.clone()
        };
        let rep = validate_plan(problem, &r.reference, &r.evaluation, &cfg)?;
        let n = rep.draws as f64;
        out.draws += rep.draws;
        out.diverged += rep.diverged;
        out.limit_violations += rep.limit_violations;
        out.max_abs_u = out.max_abs_u.max(rep.max_abs_u);
        for (a, st) in out.shapes.iter_mut().zip(&rep.shapes) {
            a.invalid += st.paper_invalid * n;
            a.outside_strict += st.outside_strict * n;
            a.outside_2pct += st.outside_2pct * n;
            a.worst_excess_pct = a.worst_excess_pct.max(st.worst_excess_pct);
            a.per_reference.push(st.paper_invalid);
        }
    }
    if out.draws == 0 {
        return Err(Error::Zero {
            what: "campaign draws",
        });
    }
    let total = out.draws as f64;
    for a in &mut out.shapes {
        a.invalid /= total;
        a.outside_strict /= total;
        a.outside_2pct /= total;
    }
    Ok(out)
}

struct DrawResult {
    diverged: bool,
    max_abs_u: f64,
    max_per_input: Vec<f64>,
    limit_excess: f64,
    /// per shape: (strict, 2pct, worst excess pct)
    per_shape: Vec<(bool, bool, f64)>,
    /// Per input, the largest excess over the upper and under the lower bound.
    above: Vec<f64>,
    below: Vec<f64>,
    /// Signed extremes of the inputs.
    max_u: f64,
    min_u: f64,
    hyper_ok: bool,
    kept: Option<Draw>,
    obstacle_distance: f64,
    /// `|u| > u_max` at the most active constraint (Gaussian only).
    active_violated: bool,
}

/// Draw `index` of the parameters from the stream `mix(seed, index)`: uniform in the box or
/// zonotope (`s ∈ [−1, 1]^{n_s}`), or `p̄ + L z`, `z ~ N(0, I)`, for a Gaussian. The Monte
/// Carlo's draws, and the true plants of [`crate::eval::harness::PlantSet`].
pub fn draw<const NP: usize>(unc: &Uncertainty<NP>, seed: u64, index: u64) -> [f64; NP] {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(mix(seed, index));
    let ns = unc.n_scaled();
    let c: Vec<f64> = if unc.is_gaussian() {
        (0..ns).map(|_| StandardNormal.sample(&mut rng)).collect()
    } else {
        let unit = Uniform::new_inclusive(-1.0, 1.0).expect("valid range");
        (0..ns).map(|_| unit.sample(&mut rng)).collect()
    };
    unc.point(&c)
}

/// Run the campaign around the nominal rollout `nominal` (with its sensitivity), against the
/// symmetric input limits `|u_i| ≤ limits_i` ([`validate_bounds`] with `−limits ≤ u ≤ limits`).
///
/// Errors: mismatched sizes, non-positive limits, no draws (a Gaussian needs
/// [`MonteCarlo::samples`] > 0: it has no vertices), shapes that do not fit the uncertainty
/// ([`Uncertainty::check_shape`]), for a Gaussian an `ε` outside `(0, 1)`
/// ([`Error::OutOfRange`]), an obstacle state out of range.
#[allow(clippy::too_many_arguments)]
pub fn validate<const NP: usize, Sys, R>(
    sys: &Sys,
    reference: &R,
    grid: &Grid,
    nominal: &Trajectory<NP>,
    unc: &Uncertainty<NP>,
    limits: &[f64],
    cfg: &MonteCarlo,
) -> Result<Report>
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
{
    check_len("input limits", sys.dims().nu, limits.len())?;
    let bounds = Bounds::symmetric(limits.to_vec())?;
    validate_bounds(sys, reference, grid, nominal, unc, &bounds, cfg)
}

/// Run the campaign around the nominal rollout `nominal` against the input bounds
/// `lower_i ≤ u_i ≤ upper_i` (one-sided limits such as a rotor's `[f_min, f_max]`): the
/// limit checks, the excess `max(u − upper, lower − u)` and the saturation use both sides.
///
/// Errors: as [`validate`].
#[allow(clippy::too_many_arguments)]
pub fn validate_bounds<const NP: usize, Sys, R>(
    sys: &Sys,
    reference: &R,
    grid: &Grid,
    nominal: &Trajectory<NP>,
    unc: &Uncertainty<NP>,
    bounds: &Bounds,
    cfg: &MonteCarlo,
) -> Result<Report>
where
    Sys: ClosedLoop<NP> + ?Sized,
    R: Reference + ?Sized,
{
    let dims = sys.dims();
    check_len("input limits", dims.nu, bounds.len())?;
    let (lower, upper) = (bounds.lower(), bounds.upper());
    check_len("nominal trajectory samples", grid.samples, nominal.len())?;
    let gaussian = unc.is_gaussian();
    if cfg.samples == 0 && (!cfg.vertices || gaussian) {
        return Err(Error::Zero {
            what: "Monte Carlo draws",
        });
    }
    let nu = dims.nu;
    let mut shapes = cfg.shapes.clone();
    for s in &shapes {
        unc.check_shape(*s)?;
    }
    // The hyperbox is needed for the paper's rule; evaluate it last if not requested. A
    // Gaussian has none (and no paper's rule).
    let hyper_idx = match shapes.iter().position(|s| *s == TubeShape::Hyperbox) {
        _ if gaussian => None,
        Some(i) => Some(i),
        None => {
            shapes.push(TubeShape::Hyperbox);
            Some(shapes.len() - 1)
        }
    };
    // the plan's most active constraint under its chance tube: (index into u, σ, margin)
    let active = if gaussian {
        if !(cfg.epsilon > 0.0 && cfg.epsilon < 1.0) {
            return Err(Error::OutOfRange {
                what: "Monte Carlo target risk epsilon (must be in (0, 1))",
                value: cfg.epsilon,
            });
        }
        let chance = match cfg.chance_tube {
            Some(t) => t,
            None => TubeShape::chance(cfg.epsilon)?,
        };
        unc.check_shape(chance)?;
        let mut best = (0, 0.0, f64::INFINITY);
        for (idx, (&u, th)) in nominal.u.iter().zip(&nominal.theta).enumerate() {
            let (sigma, radius) = if idx / nu < cfg.tube_skip {
                (0.0, 0.0)
            } else {
                (unc.radius(TubeShape::Ellipsoid, th), unc.radius(chance, th))
            };
            let margin = bounds.margin(idx % nu, u, radius);
            if margin < best.2 {
                best = (idx, sigma, margin);
            }
        }
        Some((best, chance))
    } else {
        None
    };
    let mut envs: Vec<Envelope> = shapes
        .iter()
        .map(|&s| Envelope::new(unc, s, &nominal.u, &nominal.theta, nu, cfg.tube_skip))
        .collect::<Result<_>>()?;
    // the second-order tube, after the shapes: the hyperbox radius plus the quadratic term
    let n_shapes = shapes.len();
    if let Some(q) = &cfg.second_order {
        let Some(h) = hyper_idx else {
            return Err(Error::Unsupported {
                what: "second-order tube of a Gaussian uncertainty",
            });
        };
        check_len("second-order quadratic terms", nominal.u.len(), q.len())?;
        let hb = &envs[h];
        let radius: Vec<f64> = hb
            .radius
            .iter()
            .zip(q)
            .enumerate()
            .map(|(idx, (r, q))| if idx / nu < cfg.tube_skip { *r } else { r + q })
            .collect();
        envs.push(Envelope {
            dim: nu,
            upper: nominal.u.iter().zip(&radius).map(|(u, r)| u + r).collect(),
            lower: nominal.u.iter().zip(&radius).map(|(u, r)| u - r).collect(),
            radius,
        });
    }
    let max_r: Vec<Vec<f64>> = envs
        .iter()
        .map(|e| (0..nu).map(|c| e.max_radius(c)).collect())
        .collect();
    // The tolerance and the excess are relative to the tube's largest radius over all inputs
    // and samples: a channel whose tube is negligible (e.g. a wrist joint whose torque hardly
    // depends on the masses) would otherwise turn round-off-sized second-order terms into
    // "excesses" of hundreds of percent.
    let scale: Vec<Vec<f64>> = max_r
        .iter()
        .map(|r| {
            if cfg.per_channel {
                r.clone()
            } else {
                vec![r.iter().fold(0.0f64, |m, &v| m.max(v)); nu]
            }
        })
        .collect();

    let vertices = if cfg.vertices { unc.vertices() } else { vec![] };
    let nv = vertices.len();
    let total = cfg.samples + nv;
    let active_idx = active.map(|((idx, _, _), _)| idx);
    let sat = cfg.saturate.then_some((lower, upper));
    for o in &cfg.obstacles {
        if let Some(&k) = o.position.iter().find(|&&k| k >= dims.nx) {
            return Err(Error::OutOfRange {
                what: "obstacle position state (must be below n_x)",
                value: k as f64,
            });
        }
    }

    let results: Vec<DrawResult> = (0..total)
        .into_par_iter()
        .map_init(
            || (Workspace::<f64>::new(dims), Rollout::default()),
            |(ws, run), s| {
                let p = if s < cfg.samples {
                    draw(unc, cfg.seed, s as u64)
                } else {
                    vertices[s - cfg.samples]
                };
                let out = simulate_perturbed(sys, reference, &p, grid, sat, ws, run);
                let (xs, us) = (&run.x, &run.u);
                let diverged = !matches!(out, Outcome::Completed);
                let mut max_abs_u = 0.0f64;
                let (mut max_u, mut min_u) = (f64::NEG_INFINITY, f64::INFINITY);
                let mut max_per_input = vec![0.0f64; nu];
                let mut above = vec![f64::NEG_INFINITY; nu];
                let mut below = vec![f64::NEG_INFINITY; nu];
                let mut limit_excess = f64::NEG_INFINITY;
                let mut per_shape = vec![(diverged, diverged, f64::NEG_INFINITY); envs.len()];
                let keep = s < cfg.keep;
                let n = grid.samples;
                let mut left = if keep {
                    vec![vec![diverged; n]; envs.len()]
                } else {
                    Vec::new()
                };
                if diverged {
                    max_abs_u = f64::INFINITY;
                    (max_u, min_u) = (f64::INFINITY, f64::NEG_INFINITY);
                    max_per_input.fill(f64::INFINITY);
                    above.fill(f64::INFINITY);
                    below.fill(f64::INFINITY);
                    limit_excess = f64::INFINITY;
                    for ps in per_shape.iter_mut() {
                        ps.2 = f64::INFINITY;
                    }
                } else {
                    for (idx, (&up, &un)) in us.iter().zip(&nominal.u).enumerate() {
                        let c = idx % nu;
                        max_abs_u = max_abs_u.max(up.abs());
                        (max_u, min_u) = (max_u.max(up), min_u.min(up));
                        max_per_input[c] = max_per_input[c].max(up.abs());
                        let (a, b) = (up - upper[c], lower[c] - up);
                        above[c] = above[c].max(a);
                        below[c] = below[c].max(b);
                        limit_excess = limit_excess.max(a.max(b));
                        if idx / nu < cfg.tube_skip {
                            // no tube is defined there (radius forced to 0 by convention)
                            continue;
                        }
                        let dev = (up - un).abs();
                        for (k, e) in envs.iter().enumerate() {
                            let ex = dev - e.radius[idx];
                            let ps = &mut per_shape[k];
                            let tol = 0.02 * scale[k][c];
                            if ex > 0.0 {
                                ps.0 = true;
                            }
                            if ex > tol {
                                ps.1 = true;
                                if keep {
                                    left[k][idx / nu] = true;
                                }
                            }
                            let pct = if scale[k][c] > 0.0 {
                                100.0 * ex / scale[k][c]
                            } else if ex > 0.0 {
                                f64::INFINITY
                            } else {
                                0.0
                            };
                            ps.2 = ps.2.max(pct);
                        }
                    }
                }
                let mut obstacle_distance = f64::INFINITY;
                if !cfg.obstacles.is_empty() {
                    if diverged {
                        obstacle_distance = f64::NEG_INFINITY;
                    } else {
                        for x in xs.chunks(dims.nx) {
                            for o in &cfg.obstacles {
                                let [a, b, c] = o.position;
                                let d = o.distance(&[x[a], x[b], x[c]], &[0.0; 3]);
                                obstacle_distance = obstacle_distance.min(d);
                            }
                        }
                    }
                }
                let hyper_ok = hyper_idx.is_some_and(|h| !per_shape[h].1);
                let active_violated = active_idx.is_some_and(|idx| {
                    diverged || us[idx] > upper[idx % nu] || us[idx] < lower[idx % nu]
                });
                left.truncate(n_shapes);
                let kept = keep.then(|| Draw {
                    p: p.to_vec(),
                    x: xs.clone(),
                    u: us.clone(),
                    left,
                });
                DrawResult {
                    diverged,
                    max_abs_u,
                    max_u,
                    min_u,
                    max_per_input,
                    above,
                    below,
                    limit_excess,
                    per_shape,
                    hyper_ok,
                    kept,
                    obstacle_distance,
                    active_violated,
                }
            },
        )
        .collect();

    let n = total as f64;
    let mut stats: Vec<ShapeStats> = shapes
        .iter()
        .copied()
        .chain(cfg.second_order.as_ref().map(|_| TubeShape::Hyperbox))
        .enumerate()
        .map(|(k, shape)| ShapeStats {
            shape,
            outside_strict: 0.0,
            outside_2pct: 0.0,
            paper_invalid: 0.0,
            worst_excess_pct: f64::NEG_INFINITY,
            margin: envs[k].margin_bounds(lower, upper),
            max_radius: max_r[k].clone(),
        })
        .collect();
    let mut report = Report {
        draws: total,
        vertices: nv,
        diverged: 0,
        max_abs_u: 0.0,
        max_u: f64::NEG_INFINITY,
        min_u: f64::INFINITY,
        max_abs_u_per_input: vec![0.0; nu],
        upper_excess_per_input: vec![f64::NEG_INFINITY; nu],
        lower_excess_per_input: vec![f64::NEG_INFINITY; nu],
        peaks: Vec::with_capacity(total * nu),
        limit_violations: 0,
        worst_limit_excess: f64::NEG_INFINITY,
        shapes: vec![],
        kept: vec![],
        obstacle_hits: 0,
        worst_penetration: 0.0,
        min_obstacle_distance: f64::INFINITY,
        gaussian: None,
        second_order: None,
    };
    let mut active_count = 0usize;
    for r in results {
        active_count += r.active_violated as usize;
        report.diverged += r.diverged as usize;
        report.max_abs_u = report.max_abs_u.max(r.max_abs_u);
        report.max_u = report.max_u.max(r.max_u);
        report.min_u = report.min_u.min(r.min_u);
        for (m, v) in report.max_abs_u_per_input.iter_mut().zip(&r.max_per_input) {
            *m = m.max(*v);
        }
        for (m, v) in report.upper_excess_per_input.iter_mut().zip(&r.above) {
            *m = m.max(*v);
        }
        for (m, v) in report.lower_excess_per_input.iter_mut().zip(&r.below) {
            *m = m.max(*v);
        }
        report.peaks.extend_from_slice(&r.max_per_input);
        report.worst_limit_excess = report.worst_limit_excess.max(r.limit_excess);
        report.limit_violations += (r.limit_excess > 0.0) as usize;
        for (st, ps) in stats.iter_mut().zip(&r.per_shape) {
            st.outside_strict += ps.0 as u8 as f64 / n;
            st.outside_2pct += ps.1 as u8 as f64 / n;
            st.paper_invalid += (r.hyper_ok && ps.1) as u8 as f64 / n;
            st.worst_excess_pct = st.worst_excess_pct.max(ps.2);
        }
        if let Some(d) = r.kept {
            report.kept.push(d);
        }
        report.obstacle_hits += (r.obstacle_distance < 0.0) as usize;
        report.min_obstacle_distance = report.min_obstacle_distance.min(r.obstacle_distance);
        if r.obstacle_distance.is_finite() {
            report.worst_penetration = report.worst_penetration.max(-r.obstacle_distance);
        }
    }
    if cfg.second_order.is_some() {
        report.second_order = stats.pop();
    }
    if hyper_idx.is_none() {
        for st in &mut stats {
            st.paper_invalid = f64::NAN;
        }
    } else if !cfg.shapes.contains(&TubeShape::Hyperbox) {
        stats.pop();
    }
    report.shapes = stats;
    if let Some(((idx, sigma, margin), chance)) = active {
        let eps = cfg.epsilon;
        let (lo, hi) = binomial_interval(total as u64, eps, 0.99)?;
        let (u, l, h) = (nominal.u[idx], lower[idx % nu], upper[idx % nu]);
        let predicted = if sigma > 0.0 {
            let phi = Normal::standard();
            phi.sf((h - u) / sigma) + phi.cdf((l - u) / sigma)
        } else {
            (u > h || u < l) as u8 as f64
        };
        report.gaussian = Some(GaussianStats {
            target_rate: eps,
            empirical_rate: active_count as f64 / n,
            violations: active_count,
            ci_low: lo as f64 / n,
            ci_high: hi as f64 / n,
            draws: total,
            any_violation_rate: report.limit_violations as f64 / n,
            predicted_rate: predicted,
            z: match chance {
                TubeShape::Gaussian { z } => z,
                _ => 1.0, // the ellipsoid: σ
            },
            active_sample: idx / nu,
            active_input: idx % nu,
            active_margin: margin,
            active_sigma: sigma,
        });
    }
    Ok(report)
}
