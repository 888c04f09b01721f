//! Statistics of samples and of the closed-loop harness's runs: quantiles, the median, and
//! the summary of one mode over all plants ([`summarise`], [`ModeSummary`]).

use crate::eval::harness::PlantOutcome;
use crate::online::CycleStats;
use serde_json::{Value, json};

/// How a quantile picks from a sorted sample `s_0 ≤ … ≤ s_{n−1}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum QuantileRule {
    /// Nearest rank: `s_{k−1}` with `k = ⌈q n⌉` clamped to `[1, n]` (a member of the sample).
    NearestRank,
    /// Linear interpolation between closest ranks (R's type 7): with `h = q (n − 1)`,
    /// `s_⌊h⌋ + (h − ⌊h⌋)(s_{⌊h⌋+1} − s_⌊h⌋)`.
    Linear,
}

/// The `q`-quantile of `sorted` (ascending) under `rule`; NaN when empty.
pub fn quantile_sorted(sorted: &[f64], q: f64, rule: QuantileRule) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    match rule {
        QuantileRule::NearestRank => {
            let k = ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
            sorted[k]
        }
        QuantileRule::Linear => {
            let h = q * (n - 1) as f64;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// The `q`-quantile (nearest rank, [`QuantileRule::NearestRank`]) of `v` in any order; NaN
/// when empty.
pub fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    quantile_sorted(&s, q, QuantileRule::NearestRank)
}

/// The median of `v` in any order: its nearest-rank 0.5-quantile ([`quantile`]), the middle
/// value for an odd count and the lower middle one for an even count; NaN when empty.
pub fn median(v: &[f64]) -> f64 {
    quantile(v, 0.5)
}

/// Summary of one mode over all plants.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSummary {
    /// Plants run.
    pub plants: usize,
    /// Plants whose peak `|u|` exceeds the limit (without saturation).
    pub limit_violations: usize,
    /// Largest excess of any plant over its limit.
    pub worst_limit_excess: f64,
    /// The harness reported obstacle clearances (some plant's
    /// [`PlantOutcome::obstacle_distance`] is finite).
    pub obstacles: bool,
    /// Plants whose true position entered an obstacle.
    pub obstacle_hits: usize,
    /// Deepest penetration of any plant (m, ≥ 0).
    pub worst_penetration: f64,
    /// Median and largest final error.
    pub final_error: (f64, f64),
    /// Median and largest executed cost.
    pub cost: (f64, f64),
    /// Planning time per cycle over all plants (ms): p50, p99, max.
    pub cycle_ms: (f64, f64, f64),
    /// Median rollouts per cycle.
    pub rollouts_per_cycle: f64,
    /// Cycles in all.
    pub cycles: usize,
    /// Cycles whose planning time exceeded the period.
    pub deadline_misses: usize,
    /// Cycles that kept the previous reference (no feasible plan, or refused by the guard).
    pub kept_previous: usize,
    /// Of those, cycles whose feasible plan the guard refused
    /// ([`MpcSettings::guard_switch`](crate::online::MpcSettings::guard_switch)).
    pub guard_rejected: usize,
}

impl ModeSummary {
    /// The summary as JSON (one mode's entry in the online examples'
    /// `logs/mpc_*.summary.json`): every count and figure, the median and max pairs as
    /// `{"median", "max"}`, the cycle times as `{"p50", "p99", "max"}` (non-finite values,
    /// as without cycles, as `null`), and `obstacle_hits` and `worst_penetration` only when
    /// [`Self::obstacles`].
    pub fn to_json(&self) -> Value {
        let mut v = json!({
            "plants": self.plants,
            "limit_violations": self.limit_violations,
            "worst_limit_excess": self.worst_limit_excess,
            "final_error": {"median": self.final_error.0, "max": self.final_error.1},
            "cost": {"median": self.cost.0, "max": self.cost.1},
            "cycle_ms": {
                "p50": finite_or_null(self.cycle_ms.0),
                "p99": finite_or_null(self.cycle_ms.1),
                "max": finite_or_null(self.cycle_ms.2),
            },
            "rollouts_per_cycle": finite_or_null(self.rollouts_per_cycle),
            "cycles": self.cycles,
            "deadline_misses": self.deadline_misses,
            "kept_previous": self.kept_previous,
            "guard_rejected": self.guard_rejected,
        });
        if self.obstacles {
            v["obstacle_hits"] = json!(self.obstacle_hits);
            v["worst_penetration"] = json!(self.worst_penetration);
        }
        v
    }
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// Summarise `outcomes` (the limits of `tolerance` above: an excess at most `tolerance` is
/// not counted as a violation, 0 for the strict count; a cycle longer than `period` (s) is a
/// deadline miss).
pub fn summarise<const NP: usize>(
    outcomes: &[PlantOutcome<NP>],
    period: f64,
    tolerance: f64,
) -> ModeSummary {
    let cyc: Vec<&CycleStats> = outcomes.iter().flat_map(|o| &o.cycles).collect();
    let ms: Vec<f64> = cyc.iter().map(|c| c.planning_ms).collect();
    let fe: Vec<f64> = outcomes.iter().map(|o| o.final_error).collect();
    let cost: Vec<f64> = outcomes.iter().map(|o| o.cost).collect();
    let ro: Vec<f64> = cyc.iter().map(|c| c.rollouts as f64).collect();
    ModeSummary {
        plants: outcomes.len(),
        limit_violations: outcomes
            .iter()
            .filter(|o| o.limit_excess > tolerance)
            .count(),
        worst_limit_excess: outcomes.iter().map(|o| o.limit_excess).fold(0.0, f64::max),
        obstacles: outcomes.iter().any(|o| o.obstacle_distance.is_finite()),
        obstacle_hits: outcomes
            .iter()
            .filter(|o| o.obstacle_distance < 0.0)
            .count(),
        worst_penetration: outcomes
            .iter()
            .map(|o| (-o.obstacle_distance).max(0.0))
            .fold(0.0, f64::max),
        final_error: (median(&fe), fe.iter().copied().fold(0.0, f64::max)),
        cost: (median(&cost), cost.iter().copied().fold(0.0, f64::max)),
        cycle_ms: (
            median(&ms),
            quantile(&ms, 0.99),
            ms.iter().copied().fold(f64::NAN, f64::max),
        ),
        rollouts_per_cycle: median(&ro),
        cycles: cyc.len(),
        deadline_misses: ms.iter().filter(|&&m| m > period * 1e3).count(),
        kept_previous: cyc.iter().filter(|c| c.kept_previous).count(),
        guard_rejected: cyc.iter().filter(|c| c.guard_rejected).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_follow_their_rules() {
        let v = [4.0, 1.0, 3.0, 2.0];
        // nearest rank: ⌈q n⌉-th smallest
        assert_eq!(quantile(&v, 0.5), 2.0);
        assert_eq!(quantile(&v, 0.51), 3.0);
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(median(&v), 2.0);
        assert_eq!(median(&[5.0, 1.0, 3.0]), 3.0);
        assert!(quantile(&[], 0.5).is_nan() && median(&[]).is_nan());
        // linear: R's type 7
        let s = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&s, 0.5, QuantileRule::Linear), 2.5);
        assert_eq!(quantile_sorted(&s, 0.25, QuantileRule::Linear), 1.75);
        assert_eq!(quantile_sorted(&s, 1.0, QuantileRule::Linear), 4.0);
        assert_eq!(quantile_sorted(&[7.0], 0.3, QuantileRule::Linear), 7.0);
    }
}
