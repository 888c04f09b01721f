//! Statistics of samples: quantiles, the median and the exact binomial interval of a rate
//! ([`clopper_pearson`]). The harness's summary of a mode over its plants
//! ([`crate::eval::harness::summarise`]) uses the first two.

use crate::error::{Error, Result};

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

/// The exact (Clopper–Pearson) two-sided interval `[p_lo, p_hi]` of confidence `confidence`
/// for a binomial rate, from `k` events in `n` trials: with `α = 1 − confidence`,
/// `p_lo = B⁻¹(α/2; k, n − k + 1)` (0 when `k = 0`) and `p_hi = B⁻¹(1 − α/2; k + 1, n − k)`
/// (1 when `k = n`), `B⁻¹` the inverse CDF of the Beta distribution. It covers the true rate
/// with probability at least `confidence`. For `k = 0` it is `[0, 1 − (α/2)^{1/n}]`: about
/// `3.7 / n` at 95 %, so a rate below `10⁻⁴` needs about 37,000 clean trials two-sided
/// (30,000 for the one-sided bound `1 − α^{1/n}`).
///
/// Errors: [`Error::InvalidValue`] for `n = 0`, `k > n` or a confidence outside `(0, 1)`.
pub fn clopper_pearson(k: u64, n: u64, confidence: f64) -> Result<(f64, f64)> {
    use statrs::distribution::{Beta, ContinuousCDF};
    crate::check::open_unit_interval("confidence", confidence)?;
    if n == 0 || k > n {
        return Err(Error::InvalidValue {
            what: "Clopper-Pearson events k",
            requirement: "0 <= k <= n with at least one trial n",
            value: k as f64,
        });
    }
    let half = (1.0 - confidence) / 2.0;
    let (kf, nf) = (k as f64, n as f64);
    let beta = |a: f64, b: f64, q: f64| {
        Beta::new(a, b)
            .map(|d| d.inverse_cdf(q))
            .map_err(|_| Error::InvalidValue {
                what: "Clopper-Pearson Beta parameter",
                requirement: "finite and > 0",
                value: a,
            })
    };
    // the ends at k = 0 and k = n in closed form (the rare-event case: statrs' Beta inverse
    // is good to about 1e-8 relative there, the closed form to rounding)
    let lo = match k {
        0 => 0.0,
        k if k == n => (half.ln() / nf).exp(),
        _ => beta(kf, nf - kf + 1.0, half)?,
    };
    let hi = match k {
        k if k == n => 1.0,
        0 => -(half.ln() / nf).exp_m1(),
        _ => beta(kf + 1.0, nf - kf, 1.0 - half)?,
    };
    Ok((lo, hi))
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

    #[test]
    fn clopper_pearson_meets_its_defining_equations() {
        // k = 0: the upper end p solves (1 - p)^n = a/2; k = n: the lower end p^n = a/2
        for n in [1u64, 7, 100, 30_000, 10_000_000] {
            let (lo, hi) = clopper_pearson(0, n, 0.95).unwrap();
            assert_eq!(lo, 0.0);
            let tail = (n as f64 * (-hi).ln_1p()).exp();
            assert!((tail - 0.025).abs() < 1e-12, "n {n}: {tail}");
            let (lo, hi) = clopper_pearson(n, n, 0.95).unwrap();
            // lo is within rounding of 1 for large n: n ulps of 1 in the exponent
            assert!((((n as f64) * lo.ln()).exp() - 0.025).abs() < 1e-9);
            assert_eq!(hi, 1.0);
        }
        // 30,000 clean draws: a rate below 1.23e-4 at 95 % two-sided (the one-sided 1e-4)
        let (_, hi) = clopper_pearson(0, 30_000, 0.95).unwrap();
        assert!((hi - 1.2296e-4).abs() < 1e-8, "{hi}");
        let (_, hi) = clopper_pearson(0, 1, 0.9).unwrap();
        assert!((hi - 0.95).abs() < 1e-12);
    }

    #[test]
    fn clopper_pearson_contains_the_rate_and_matches_a_bisection() {
        // the upper end p solves P(X <= k | n, p) = a/2: check by the binomial CDF
        use statrs::distribution::{Binomial, DiscreteCDF};
        let (k, n) = (12u64, 4_000u64);
        let (lo, hi) = clopper_pearson(k, n, 0.95).unwrap();
        let rate = k as f64 / n as f64;
        assert!(lo < rate && rate < hi);
        let upper = Binomial::new(hi, n).unwrap().cdf(k);
        let lower = 1.0 - Binomial::new(lo, n).unwrap().cdf(k - 1);
        assert!((upper - 0.025).abs() < 1e-9, "{upper}");
        assert!((lower - 0.025).abs() < 1e-9, "{lower}");
    }

    #[test]
    fn clopper_pearson_refuses_bad_counts() {
        assert!(clopper_pearson(3, 2, 0.95).is_err());
        assert!(clopper_pearson(0, 0, 0.95).is_err());
        assert!(clopper_pearson(0, 10, 1.0).is_err());
    }
}
