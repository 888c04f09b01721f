//! Certified plans: first-order tubes tightened until the true nonlinear closed loop keeps
//! the input limits on a fresh validation set.
//!
//! The tubes are first order (paper eq. 7): they assume the response is linear in the
//! parameters, and at the boundary of the box it is not quite. [`certify`] takes a plan made
//! with them and simulates the true closed loop (the plant at the drawn parameters, the
//! controller nominal) at every vertex of the box and at random draws. Where some input
//! exceeds its limit `u_max,i` by `e_i > 0`, the limit the planner sees becomes
//! `u_max,i − t_i`, with the tightening `t_i` grown by `(1 + margin) e_i`, and the plan is
//! re-planned warm-started from the current one. When a round's draws show no excess, a
//! **fresh** validation set (another seed, never used for tightening: the vertices and
//! [`CertifyConfig::validation_draws`] random draws) decides: no excess there, and the plan
//! is certified for that set; an excess, and tightening goes on with new draws and, at the
//! end, another fresh set. The result reports the rounds, the cost paid against the
//! first-order plan and the validation result.

use crate::closed_loop::ClosedLoop;
use crate::closed_loop::second_order::rollout_second_order;
use crate::error::{Error, Result};
use crate::eval::montecarlo::{MonteCarlo, Report, validate_bounds};
use crate::planner::{NoObserver, PlanResult, Planner, PlannerConfig};
use crate::problem::Problem;
use crate::seed::mix;
use crate::task::{Bounds, InputLimits};
use crate::tube::TubeShape;

/// Settings of [`certify`].
#[derive(Debug, Clone, PartialEq)]
pub struct CertifyConfig {
    /// Random draws of each tightening round (the box's vertices are always added).
    pub draws: usize,
    /// Random draws of each fresh validation set (plus the vertices).
    pub validation_draws: usize,
    /// Tighten by `(1 + margin)` times the excess found.
    pub margin: f64,
    /// Give up after this many re-plans.
    pub max_rounds: usize,
    /// Seed of the draws: round `r` uses `mix(seed, r)`, validation set `v` uses
    /// `mix(!seed, v)`, so the two never share a stream.
    pub seed: u64,
    /// The planner of the re-plans (warm-started from the current plan).
    pub planner: PlannerConfig,
    /// Tighten with the second-order tube instead of the measured excess: each round rolls
    /// the plan out on hyper-dual numbers ([`rollout_second_order`]) and tightens every input
    /// by the deficit of its second-order bound `|u| + α₁ + q` to the limit, until the bound
    /// holds everywhere (a bound over the whole box, up to third order, not a sample of it);
    /// the fresh validation set still decides. Box or zonotope uncertainty only.
    pub second_order: bool,
}

impl Default for CertifyConfig {
    /// 1,000 draws per round and per validation set, margin 0.5, 8 rounds, seed 0, re-plans
    /// of 400 iterations with exploration 0.05.
    fn default() -> Self {
        Self {
            draws: 1000,
            validation_draws: 1000,
            margin: 0.5,
            max_rounds: 8,
            seed: 0,
            planner: PlannerConfig {
                max_iterations: 400,
                sigma0: 0.05,
                ..PlannerConfig::default()
            },
            second_order: false,
        }
    }
}

/// What [`certify`] did and found.
#[derive(Debug, Clone, PartialEq)]
pub struct Certification {
    /// Re-plans made (0: the first-order plan passed as it was).
    pub rounds: usize,
    /// Fresh validation sets used (the last one decided).
    pub validation_sets: usize,
    /// Random draws of the deciding validation set.
    pub validation_draws: usize,
    /// Vertices in it.
    pub validation_vertices: usize,
    /// Draws of it with some `|u_i| > u_max,i` (0 for a certified plan).
    pub validation_violations: usize,
    /// Largest `|u_i| − u_max,i` over it (≤ 0 for a certified plan).
    pub validation_worst_excess: f64,
    /// Objective of the first-order plan.
    pub cost_first_order: f64,
    /// Objective of the certified plan (on the problem with the true limits).
    pub cost_certified: f64,
    /// Tightening `t_i` per input (the planner's limits were `u_max − t`): the larger of the
    /// two sides'.
    pub tightening: Vec<f64>,
    /// Tightening of each input's lower bound (equal to [`tightening`](Self::tightening) for
    /// symmetric limits).
    pub tightening_lower: Vec<f64>,
    /// Tightening of each input's upper bound (equal to [`tightening`](Self::tightening) for
    /// symmetric limits).
    pub tightening_upper: Vec<f64>,
    /// Whether the deciding validation set showed no excess.
    pub certified: bool,
}

impl Certification {
    /// The certification as the examples' summaries write it (`"certification"`): the fields
    /// by name and `cost_ratio`, the certified plan's objective over the first-order plan's.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "rounds": self.rounds,
            "validation_sets": self.validation_sets,
            "validation_draws": self.validation_draws,
            "validation_vertices": self.validation_vertices,
            "validation_violations": self.validation_violations,
            "validation_worst_excess": self.validation_worst_excess,
            "cost_first_order": self.cost_first_order,
            "cost_certified": self.cost_certified,
            "cost_ratio": self.cost_certified / self.cost_first_order,
            "tightening": self.tightening,
            "tightening_lower": self.tightening_lower,
            "tightening_upper": self.tightening_upper,
            "certified": self.certified,
        })
    }
}

/// Certify `plan`, made for `problem` (whose input limits `limits` are the true ones), as
/// the module docs say. `shape` is the tube the planner constrains.
///
/// Errors: the problem has no input limits of that size, a re-plan fails, or no round
/// passes within [`CertifyConfig::max_rounds`] ([`Error::Exhausted`]); the errors of the
/// Monte Carlo and the planner.
pub fn certify<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    plan: &PlanResult,
    limits: &[f64],
    shape: TubeShape,
    cfg: &CertifyConfig,
) -> Result<(PlanResult, Certification)> {
    let nu = problem.system().dims().nu;
    crate::error::check_len("input limits", nu, limits.len())?;
    certify_bounds(
        problem,
        plan,
        &Bounds::symmetric(limits.to_vec())?,
        shape,
        cfg,
    )
}

/// [`certify`] against input bounds `lower_i ≤ u_i ≤ upper_i` that need not be symmetric
/// (a rotor's `[f_min, f_max]`). Each side has its own tightening: an excess over the upper
/// bound moves only the upper bound inwards, one under the lower bound only the lower
/// ([`Bounds::tightened_sides`]); symmetric limits are tightened on both sides by the larger
/// of the two, so they stay symmetric. [`Certification::tightening`] reports, per input, the
/// larger of its two tightenings.
///
/// Errors: as [`certify`].
pub fn certify_bounds<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    plan: &PlanResult,
    limits: &Bounds,
    shape: TubeShape,
    cfg: &CertifyConfig,
) -> Result<(PlanResult, Certification)> {
    let nu = problem.system().dims().nu;
    crate::error::check_len("input limits", nu, limits.len())?;
    let symmetric = limits.symmetric_limits().is_some();
    let first = problem.evaluate(&plan.reference, &[shape])?;
    let mut current = plan.clone();
    // per input, the tightening of the lower and of the upper bound
    let (mut tight_lo, mut tight_hi) = (vec![0.0f64; nu], vec![0.0f64; nu]);
    // per input, the excess under the lower and over the upper bound of a report
    let sides = |rep: &Report| -> (Vec<f64>, Vec<f64>) {
        if symmetric {
            let e: Vec<f64> = rep
                .lower_excess_per_input
                .iter()
                .zip(&rep.upper_excess_per_input)
                .map(|(a, b)| a.max(*b))
                .collect();
            (e.clone(), e)
        } else {
            (
                rep.lower_excess_per_input.clone(),
                rep.upper_excess_per_input.clone(),
            )
        }
    };
    let mut rounds = 0;
    let mut sets = 0;
    let run = |p: &PlanResult, samples: usize, seed: u64| -> Result<Report> {
        let ev = problem.evaluate(&p.reference, &[shape])?;
        validate_bounds(
            problem.system(),
            &p.reference,
            problem.grid(),
            &ev.trajectory,
            problem.uncertainty(),
            limits,
            &MonteCarlo {
                samples,
                vertices: true,
                seed,
                shapes: vec![shape],
                keep: 0,
                ..MonteCarlo::default()
            },
        )
    };
    loop {
        let (below, above) = if cfg.second_order {
            second_order_deficit(problem, &current, limits, symmetric)?
        } else {
            sides(&run(&current, cfg.draws, mix(cfg.seed, rounds as u64))?)
        };
        let grow = |tight: &mut [f64], excess: &[f64]| {
            for (t, e) in tight.iter_mut().zip(excess) {
                if *e > 0.0 {
                    *t += (1.0 + cfg.margin) * e;
                }
            }
        };
        if below.iter().chain(&above).all(|&e| e <= 0.0) {
            // a fresh set decides
            let val = run(&current, cfg.validation_draws, mix(!cfg.seed, sets as u64))?;
            sets += 1;
            if val.limit_violations == 0 || rounds >= cfg.max_rounds {
                let ev = problem.evaluate(&current.reference, &[shape])?;
                let cert = Certification {
                    rounds,
                    validation_sets: sets,
                    validation_draws: val.draws - val.vertices,
                    validation_vertices: val.vertices,
                    validation_violations: val.limit_violations,
                    validation_worst_excess: val.worst_limit_excess,
                    cost_first_order: first.cost,
                    cost_certified: ev.cost,
                    tightening: tight_lo
                        .iter()
                        .zip(&tight_hi)
                        .map(|(a, b)| a.max(*b))
                        .collect(),
                    tightening_lower: tight_lo,
                    tightening_upper: tight_hi,
                    certified: val.limit_violations == 0,
                };
                return Ok((current, cert));
            }
            // the fresh set found what the rounds missed: tighten by its excess on the next
            // round's draws (the set itself is spent and never used again)
            let (below, above) = sides(&val);
            grow(&mut tight_lo, &below);
            grow(&mut tight_hi, &above);
        } else {
            grow(&mut tight_lo, &below);
            grow(&mut tight_hi, &above);
        }
        if rounds >= cfg.max_rounds {
            return Err(Error::Exhausted {
                what: "certification rounds without excess",
                found: 0,
                wanted: 1,
                attempts: rounds,
            });
        }
        rounds += 1;
        let bounds = limits.tightened_sides(&tight_lo, &tight_hi)?;
        current = replan(problem, &current, bounds, shape, cfg)?;
    }
}

/// Per input, how far the second-order bound `u ± (α₁ + q)` of the plan goes under the lower
/// and over the upper bound (≤ 0 where it holds), the larger of both for each side when
/// `symmetric`.
fn second_order_deficit<Sys: ClosedLoop<NP>, const NP: usize>(
    problem: &Problem<Sys, NP>,
    plan: &PlanResult,
    limits: &Bounds,
    symmetric: bool,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let unc = problem.uncertainty();
    if unc.is_gaussian() {
        return Err(Error::Unsupported {
            what: "second-order certification of a Gaussian uncertainty",
        });
    }
    let so = rollout_second_order(problem.system(), &plan.reference, problem.grid())?;
    let nu = limits.len();
    let (mut below, mut above) = (vec![f64::NEG_INFINITY; nu], vec![f64::NEG_INFINITY; nu]);
    for i in problem.tube_skip()..so.len() {
        for c in 0..nu {
            let r = so.input_radius(unc, i, c);
            let (u, a) = (so.u_at(i)[c], r.linear + r.quadratic);
            below[c] = below[c].max(limits.lower()[c] - (u - a));
            above[c] = above[c].max((u + a) - limits.upper()[c]);
        }
    }
    if symmetric {
        let e: Vec<f64> = below.iter().zip(&above).map(|(a, b)| a.max(*b)).collect();
        return Ok((e.clone(), e));
    }
    Ok((below, above))
}

/// Re-plan with the tightened `bounds`, warm-started from `current`.
fn replan<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    problem: &Problem<Sys, NP>,
    current: &PlanResult,
    bounds: Bounds,
    shape: TubeShape,
    cfg: &CertifyConfig,
) -> Result<PlanResult> {
    let pb = problem.to_builder().set(InputLimits(bounds)).build()?;
    let mut planner = Planner::new(
        &pb,
        PlannerConfig {
            shape,
            ..cfg.planner.clone()
        },
    )?;
    planner.reset(&current.free)?;
    let next = planner.optimise(&mut NoObserver)?;
    if !next.feasible {
        return Err(Error::Exhausted {
            what: "feasible re-plan under the tightened limits",
            found: 0,
            wanted: 1,
            attempts: 1,
        });
    }
    Ok(next)
}
