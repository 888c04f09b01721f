//! Sensitivity-tube radii (paper eq. 8–10, with the errata of docs/DESIGN.md §2) and envelopes.
//!
//! For a direction `n` and a sensitivity matrix `Π` (or `Θ` for inputs), let
//! `a = W^½ Πᵀ n` (length `n_p`, `W = diag(Δp_max²)`, eq. 19). The worst-case linearised
//! deviation `max nᵀ Π Δp` over the parameter set is
//!
//! * hyperbox (eq. 8, Prop. 1): `α_B = ‖a‖₁`, attained at a vertex of the box;
//! * ellipsoid (eq. 9, 27): `α_E = ‖a‖₂`;
//! * superquadric of order `k ≥ 1`: `α_Q = ‖a‖_q` with `q = 2k/(2k−1)`, the Hölder dual of
//!   the `2k`-norm ball (eq. 30). The paper prints a `(2k−1)`-th root in eq. (10), (32), (43);
//!   its derivation (42) and the authors' code use the power `(2k−1)/(2k)`, which is what makes
//!   `k = 1` the ellipsoid and `k → ∞` the hyperbox (eq. 44). So `α_E ≤ α_Q ≤ α_B`.
//!
//! Beyond the paper, [`second_order_hyperbox_radius`] adds the curvature of the output:
//! with its Hessian `H` (from [`crate::closed_loop::second_order`]),
//! `α₂ = Σ_i |θ_i| Δ_i + ½ Σ_ij |H_ij| Δ_i Δ_j`, an upper bound of the worst case of the
//! second-order expansion over the box.
//!
//! Correlated uncertainty (the paper's future work): a zonotope `p = p_n + G s`, `‖s‖_∞ ≤ 1`,
//! gives `a = Gᵀ Πᵀ n`, and the same three norms; the box is `G = W^½`.
//!
//! Gaussian uncertainty ([`Uncertainty::gaussian`]): `p ~ N(p̄, Σ)` with `Σ = L Lᵀ`
//! (Cholesky), i.e. `p = p̄ + L z`, `z ~ N(0, I)`. The linearised deviation `θᵀ δp` of an output
//! with sensitivity row `θ = Πᵀ n` is Gaussian with standard deviation
//! `σ = √(θᵀ Σ θ) = ‖Lᵀ θ‖₂`; the crate stores `G = L`, so `a = Lᵀ θ` and the ellipsoid
//! radius `‖a‖₂` *is* `σ`. The support is unbounded, so there is no worst case: the tube of a
//! Gaussian is a **chance tube** [`TubeShape::Gaussian`] of radius `z σ`, with `z` from a
//! confidence ([`TubeShape::chance`], [`TubeShape::chance_joint`]). The hyperbox and
//! superquadric radii of `a = Lᵀθ` would be worst cases over `p̄ + L s`, `‖s‖_{2k} ≤ 1`, a set
//! that depends on the choice of the factor `L` and has no probabilistic meaning; they are
//! refused for a Gaussian ([`Uncertainty::check_shape`]), and the chance tube is refused for
//! the bounded sets.
//!
//! * **Per constraint** ([`TubeShape::chance`]): `z = Φ⁻¹(1 − ε)`. If `u + zσ ≤ u_max` then
//!   `P(u + θᵀδp > u_max) ≤ ε` for that one bound at that one sample (exactly `ε` when the
//!   tube touches the limit). For `|u| + zσ ≤ u_max` the two-sided event `|u + θᵀδp| > u_max`
//!   has probability at most `2ε`, and barely more than `ε` unless `|u| ≲ σ`.
//! * **Joint over the trajectory** ([`TubeShape::chance_joint`]): `z = √(χ²_{n_p}⁻¹(1 − ε))`.
//!   With probability `1 − ε` the whitened draw lies in the ball `‖z‖₂² ≤ χ²_{n_p}⁻¹(1 − ε)`,
//!   and there, by Cauchy–Schwarz, `|θᵀ δp| = |(Lᵀθ)ᵀ z| ≤ ‖Lᵀθ‖₂ ‖z‖₂ ≤ z σ` for **every**
//!   `θ`, i.e. every output, every sample, every input at once. So, for the linearised
//!   response, `P(any constraint of the trajectory violated) ≤ ε`. The bound is conservative:
//!   the ball event is sufficient, not necessary, for all constraints to hold.
//!
//! Both statements are about the linearisation `δu = Θ δp`; the Monte Carlo
//! ([`crate::eval::montecarlo`]) measures the rates of the nonlinear closed loop.

use crate::error::{Error, Result, check_finite, check_len};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

/// The shape of the parameter set used to turn a sensitivity into a tube radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TubeShape {
    /// The exact hyperbox (eq. 8): `‖a‖₁`, non-differentiable.
    Hyperbox,
    /// The inscribed ellipsoid (eq. 9): `‖a‖₂`.
    Ellipsoid,
    /// The superquadric of order `k ≥ 1` (corrected eq. 10): `‖a‖_{2k/(2k−1)}`.
    Superquadric {
        /// Order `k`.
        k: f64,
    },
    /// The chance tube of a Gaussian uncertainty ([`Uncertainty::gaussian`]): `z ‖a‖₂ = z σ`,
    /// `σ = √(θᵀΣθ)` the standard deviation of the linearised deviation (module docs). Only for
    /// a Gaussian uncertainty; build it from a confidence with [`TubeShape::chance`] (per
    /// constraint) or [`TubeShape::chance_joint`] (over the whole trajectory).
    Gaussian {
        /// Multiple `z > 0` of the standard deviation.
        z: f64,
    },
}

impl TubeShape {
    /// A superquadric of order `k`, checked (`k ≥ 1`, not NaN; `k = ∞` is the hyperbox).
    pub fn superquadric(k: f64) -> Result<Self> {
        if k.is_nan() || k < 1.0 {
            return Err(Error::InvalidOrder { k });
        }
        Ok(if k.is_infinite() {
            TubeShape::Hyperbox
        } else {
            TubeShape::Superquadric { k }
        })
    }
    /// The chance tube `z σ` of a Gaussian uncertainty, checked (`z` positive and finite).
    pub fn gaussian(z: f64) -> Result<Self> {
        let s = TubeShape::Gaussian { z };
        s.validate()?;
        Ok(s)
    }
    /// The per-constraint chance tube of risk `ε ∈ (0, ½)`: `z = Φ⁻¹(1 − ε)`, so that each
    /// bound at each sample is exceeded by the linearised response with probability at most
    /// `ε` (`ε = 0.05`: `z = 1.6448536…`; see the module docs for the two-sided case).
    ///
    /// Errors: [`Error::OutOfRange`] for `ε` outside `(0, ½)`.
    pub fn chance(epsilon: f64) -> Result<Self> {
        if !(epsilon > 0.0 && epsilon < 0.5) {
            return Err(Error::OutOfRange {
                what: "chance-constraint risk epsilon (must be in (0, 0.5))",
                value: epsilon,
            });
        }
        // Φ⁻¹(1 − ε) = −Φ⁻¹(ε), without the rounding of 1 − ε
        TubeShape::gaussian(-normal_quantile(epsilon)?)
    }
    /// The joint chance tube of risk `ε ∈ (0, 1)` for `n_p` Gaussian parameters:
    /// `z = √(χ²_{n_p}⁻¹(1 − ε))`. If the linearised tube of every constrained output holds,
    /// then `P(any constraint of the trajectory violated) ≤ ε` for the linearised response
    /// (every deviation is `θᵀ L z` and `‖z‖₂ ≤ z` with probability `1 − ε`; conservative, see
    /// the module docs). `n_p = 2`, `ε = 0.05`: `z = √(−2 ln 0.05) = 2.4477…`.
    ///
    /// Errors: [`Error::OutOfRange`] for `ε` outside `(0, 1)`, [`Error::Zero`] for `n_p = 0`.
    pub fn chance_joint(epsilon: f64, np: usize) -> Result<Self> {
        if !(epsilon > 0.0 && epsilon < 1.0) {
            return Err(Error::OutOfRange {
                what: "chance-constraint risk epsilon (must be in (0, 1))",
                value: epsilon,
            });
        }
        TubeShape::gaussian(chi_squared_upper(epsilon, np)?.sqrt())
    }
    /// Checks the order of a superquadric and the `z` of a chance tube.
    pub fn validate(&self) -> Result<()> {
        match *self {
            TubeShape::Superquadric { k } if k.is_nan() || k < 1.0 => {
                Err(Error::InvalidOrder { k })
            }
            TubeShape::Gaussian { z } if !(z.is_finite() && z > 0.0) => Err(Error::OutOfRange {
                what: "Gaussian tube multiple z (must be positive and finite)",
                value: z,
            }),
            _ => Ok(()),
        }
    }
    /// Short name: `hyperbox`, `ellipsoid`, `superquadric`, `gaussian`.
    pub fn name(&self) -> &'static str {
        match self {
            TubeShape::Hyperbox => "hyperbox",
            TubeShape::Ellipsoid => "ellipsoid",
            TubeShape::Superquadric { .. } => "superquadric",
            TubeShape::Gaussian { .. } => "gaussian",
        }
    }
    /// The radius `α` for the scaled vector `a` (see the module docs).
    #[inline]
    pub fn radius(&self, a: &[f64]) -> f64 {
        match *self {
            TubeShape::Hyperbox => hyperbox_radius(a),
            TubeShape::Ellipsoid => ellipsoid_radius(a),
            TubeShape::Superquadric { k } => superquadric_radius(a, k),
            TubeShape::Gaussian { z } => z * ellipsoid_radius(a),
        }
    }
}

/// The standard normal quantile `Φ⁻¹(p)`, `p ∈ (0, 1)` (statrs' `erfc⁻¹`, accurate to
/// round-off in both tails).
///
/// Errors: [`Error::OutOfRange`] for `p` outside `(0, 1)`.
pub fn normal_quantile(p: f64) -> Result<f64> {
    if !(p > 0.0 && p < 1.0) {
        return Err(Error::OutOfRange {
            what: "probability of a normal quantile (must be in (0, 1))",
            value: p,
        });
    }
    Ok(Normal::standard().inverse_cdf(p))
}

/// The chi-squared quantile `χ²_ν⁻¹(p)` with `ν` degrees of freedom, `p ∈ (0, 1)`.
///
/// statrs' regularised incomplete gamma function gives the CDF to round-off, but its generic
/// inversion (bisection) stops near `1e-10` relative; the result is polished by Newton steps
/// on that CDF (on the survival function in the upper half, where the CDF saturates), to
/// about `1e-15` relative.
///
/// Errors: [`Error::OutOfRange`] for `p` outside `(0, 1)`, [`Error::Zero`] for `ν = 0`.
pub fn chi_squared_quantile(p: f64, dof: usize) -> Result<f64> {
    if !(p > 0.0 && p < 1.0) {
        return Err(Error::OutOfRange {
            what: "probability of a chi-squared quantile (must be in (0, 1))",
            value: p,
        });
    }
    if p > 0.5 {
        chi_squared_upper(1.0 - p, dof)
    } else {
        chi_squared_solve(p, false, dof)
    }
}

/// `x` with `P(χ²_ν > x) = q`: the quantile of `1 − q` without the rounding of `1 − q` (for the
/// small risks of chance constraints).
fn chi_squared_upper(q: f64, dof: usize) -> Result<f64> {
    chi_squared_solve(q, true, dof)
}

fn chi_squared_solve(target: f64, upper: bool, dof: usize) -> Result<f64> {
    if dof == 0 {
        return Err(Error::Zero {
            what: "degrees of freedom of a chi-squared quantile",
        });
    }
    let c = ChiSquared::new(dof as f64).map_err(|_| Error::OutOfRange {
        what: "degrees of freedom of a chi-squared quantile",
        value: dof as f64,
    })?;
    use statrs::distribution::Continuous;
    let mut x = c.inverse_cdf(if upper { 1.0 - target } else { target });
    for _ in 0..20 {
        let pdf = c.pdf(x);
        if !(pdf > 0.0 && x.is_finite()) {
            break;
        }
        // F(x) = target (lower) or 1 − F(x) = target (upper)
        let step = if upper {
            (c.sf(x) - target) / pdf
        } else {
            (target - c.cdf(x)) / pdf
        };
        let next = (x + step).max(0.5 * x);
        let done = (next - x).abs() <= 1e-15 * x;
        x = next;
        if done {
            break;
        }
    }
    Ok(x)
}

/// Hyperbox radius `α_B = ‖a‖₁` (eq. 8).
#[inline]
pub fn hyperbox_radius(a: &[f64]) -> f64 {
    a.iter().map(|v| v.abs()).sum()
}

/// Ellipsoid radius `α_E = ‖a‖₂` (eq. 9), computed without overflow.
#[inline]
pub fn ellipsoid_radius(a: &[f64]) -> f64 {
    let m = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    m * a.iter().map(|v| (v / m) * (v / m)).sum::<f64>().sqrt()
}

/// Superquadric radius `α_Q = ‖a‖_q`, `q = 2k/(2k−1)` (corrected eq. 10/43), scaled by
/// `max|a_i|` so that `k = 1000` neither overflows nor underflows; `a = 0` gives 0.
/// `k = 1` is the ellipsoid; the caller guarantees `k ≥ 1` (see [`TubeShape::superquadric`]).
#[inline]
pub fn superquadric_radius(a: &[f64], k: f64) -> f64 {
    let m = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let q = 2.0 * k / (2.0 * k - 1.0);
    let s: f64 = a.iter().map(|v| (v.abs() / m).powf(q)).sum();
    m * s.powf(1.0 / q)
}

/// The second-order hyperbox radius `α₂ = α₁ + q` of one output, split into its two terms
/// (see [`second_order_hyperbox_radius`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderRadius {
    /// `α₁ = Σ_i |θ_i| Δ_i`: the first-order hyperbox radius (eq. 8), the exact maximum of the
    /// linear term `|θᵀδp|` over the box.
    pub linear: f64,
    /// `q = ½ Σ_ij |H_ij| Δ_i Δ_j`: an upper bound of the quadratic term `|½ δpᵀHδp|`.
    pub quadratic: f64,
}

impl SecondOrderRadius {
    /// `α₂ = α₁ + q`.
    #[inline]
    pub fn total(&self) -> f64 {
        self.linear + self.quadratic
    }
}

/// The second-order hyperbox radius of an output `y(p)` with gradient row `θ = ∂y/∂p` (a row
/// of `Θ` or `Π`, eq. 3–4) and Hessian `H = ∂²y/∂p²` at `p_n`, over the box `|δp_i| ≤ Δ_i`
/// (`half_width`, eq. 6).
///
/// Expanded to second order (the first-order term is the linearisation of eq. 7),
/// `δy = θᵀδp + ½ δpᵀHδp + O(|δp|³)`, and the radius is
///
/// ```text
/// α₂ = Σ_i |θ_i| Δ_i + ½ Σ_ij |H_ij| Δ_i Δ_j
/// ```
///
/// What it is and is not:
///
/// * it is an **upper bound** of `max |θᵀδp + ½ δpᵀHδp|` over the box (triangle inequality
///   and `|δp_i δp_j| ≤ Δ_i Δ_j`), not that maximum, which is an indefinite box-constrained
///   quadratic programme in general;
/// * the first term is the first-order hyperbox radius `α_B = ‖W^½θ‖₁` (eq. 8, Prop. 1),
///   exact for the linear part (attained at the vertex `δp = Δ ∘ sign θ`);
/// * the second term is the exact maximum of `|½ δpᵀHδp|` if and only if some vertex
///   `s ∈ {−1, 1}^{n_p}` makes every `s_i s_j H_ij` of one sign (for instance `H` diagonal with
///   entries of one sign, or `H = ±v vᵀ`); for a diagonal `H` with entries of both signs it is
///   strictly larger. The sum `α₂` is attained when moreover that vertex maximises the linear
///   part with the same sign: a diagonal `H` of one sign, at the vertex `±Δ ∘ sign θ`;
/// * it bounds the deviation of the true closed loop only up to the third-order remainder
///   `O(|δp|³)`.
///
/// Non-finite entries propagate (NaN or ∞).
pub fn second_order_hyperbox_radius<const NP: usize>(
    row: &[f64; NP],
    hessian: &[[f64; NP]; NP],
    half_width: &[f64; NP],
) -> SecondOrderRadius {
    let linear = (0..NP).map(|i| row[i].abs() * half_width[i]).sum();
    let mut quadratic = 0.0;
    for i in 0..NP {
        for j in 0..NP {
            quadratic += hessian[i][j].abs() * half_width[i] * half_width[j];
        }
    }
    SecondOrderRadius {
        linear,
        quadratic: 0.5 * quadratic,
    }
}

/// The uncertain parameters: a box `p_n ± Δp_max`, a zonotope `p_n + G s`, `‖s‖_∞ ≤ 1`, or a
/// Gaussian `N(p̄, Σ)`, `p = p̄ + L z`, `z ~ N(0, I)` (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Uncertainty<const NP: usize> {
    nominal: [f64; NP],
    /// Box: `Δp_max`; zonotope: `Σ_c |g_c|`; Gaussian: the marginal deviations `√Σ_ii`.
    half_width: [f64; NP],
    /// Zonotope generators as columns `g_c ∈ R^{NP}` (a Gaussian: the columns of `L`); `None`
    /// for the axis-aligned box.
    generators: Option<Vec<[f64; NP]>>,
    /// Symmetric square root `W^½` of `W = G Gᵀ` (diagonal `Δp_max` for a box, `Σ^½` for a
    /// Gaussian).
    sqrt_w: [[f64; NP]; NP],
    /// The covariance `Σ` of a Gaussian; `None` for the bounded sets.
    covariance: Option<[[f64; NP]; NP]>,
}

/// The symmetric square root of the symmetric positive semi-definite `w`.
fn symmetric_sqrt<const NP: usize>(w: [[f64; NP]; NP]) -> [[f64; NP]; NP] {
    let (l, v) = crate::linalg::symmetric_eigen(w);
    let mut s = [[0.0; NP]; NP];
    for i in 0..NP {
        for j in 0..NP {
            s[i][j] = (0..NP)
                .map(|k| v[i][k] * l[k].max(0.0).sqrt() * v[j][k])
                .sum();
        }
    }
    s
}

/// Matrix norm of the kernel `K_Π = Π W Πᵀ` (eq. 23) used as the planning objective (eq. 46).
/// See [`crate::task::TerminalKernel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelNorm {
    /// Frobenius norm `‖ΠWΠᵀ‖_F` (unsquared, as the authors' reported mass numbers).
    Frobenius,
    /// Spectral norm `‖ΠWΠᵀ‖₂` (largest eigenvalue), the arm's objective.
    Spectral,
}

impl<const NP: usize> Uncertainty<NP> {
    /// The box `p_n ± Δp_max` (eq. 6); every `Δp_max,i` must be positive and finite.
    pub fn boxed(nominal: [f64; NP], half_width: [f64; NP]) -> Result<Self> {
        check_finite("nominal parameters", &nominal)?;
        for (index, &value) in half_width.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::NonPositiveUncertainty { index, value });
            }
        }
        let mut sqrt_w = [[0.0; NP]; NP];
        for i in 0..NP {
            sqrt_w[i][i] = half_width[i];
        }
        Ok(Self {
            nominal,
            half_width,
            generators: None,
            sqrt_w,
            covariance: None,
        })
    }
    /// The box `p_n ± Δp_max` over the first `half_width.len()` of `NP` parameters, the others
    /// known (zero width): how a run-time number of uncertain parameters fills a compiled
    /// capacity `NP` ([`crate::dynamic::AnyProblem`]). The known parameters' columns
    /// of `Π` and `Θ` stay zero and add exactly `+0` to every radius and kernel norm, so the
    /// numbers are those of the unpadded box bit for bit; [`vertices`](Self::vertices) spans
    /// only the uncertain ones, and the Monte Carlo draws them from the same streams.
    ///
    /// Errors: more half-widths than `NP` ([`Error::DimensionMismatch`]), a half-width that is
    /// not finite and positive ([`Error::NonPositiveUncertainty`]), a non-finite nominal value.
    pub fn boxed_padded(nominal: [f64; NP], half_width: &[f64]) -> Result<Self> {
        if half_width.len() > NP {
            return Err(Error::DimensionMismatch {
                what: "uncertain parameters (more than the capacity)",
                expected: NP,
                got: half_width.len(),
            });
        }
        check_finite("nominal parameters", &nominal)?;
        let mut padded = [0.0; NP];
        for (index, &value) in half_width.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(Error::NonPositiveUncertainty { index, value });
            }
            padded[index] = value;
        }
        let mut sqrt_w = [[0.0; NP]; NP];
        for i in 0..NP {
            sqrt_w[i][i] = padded[i];
        }
        Ok(Self {
            nominal,
            half_width: padded,
            generators: None,
            sqrt_w,
            covariance: None,
        })
    }
    /// The number of parameters with a non-zero width (`NP` but for
    /// [`boxed_padded`](Self::boxed_padded)).
    pub fn n_uncertain(&self) -> usize {
        if self.generators.is_some() || self.covariance.is_some() {
            return NP;
        }
        self.half_width.iter().filter(|&&w| w != 0.0).count()
    }
    /// The box `p_n (1 ± r)`: a relative uncertainty `r > 0` on every (non-zero) parameter.
    pub fn relative(nominal: [f64; NP], r: f64) -> Result<Self> {
        if !(r.is_finite() && r > 0.0) {
            return Err(Error::NonPositiveUncertainty { index: 0, value: r });
        }
        Self::boxed(nominal, nominal.map(|p| (p * r).abs()))
    }
    /// A zonotope `p_n + G s`, `‖s‖_∞ ≤ 1`, from its generator columns (correlated
    /// uncertainty). Each generator must be finite and non-zero.
    pub fn zonotope(nominal: [f64; NP], generators: Vec<[f64; NP]>) -> Result<Self> {
        check_finite("nominal parameters", &nominal)?;
        if generators.is_empty() {
            return Err(Error::Zero {
                what: "number of zonotope generators",
            });
        }
        let mut half_width = [0.0; NP];
        for (index, g) in generators.iter().enumerate() {
            check_finite("zonotope generators", g)?;
            if g.iter().all(|v| *v == 0.0) {
                return Err(Error::NonPositiveUncertainty { index, value: 0.0 });
            }
            for (h, v) in half_width.iter_mut().zip(g) {
                *h += v.abs();
            }
        }
        let mut w = [[0.0; NP]; NP];
        for c in &generators {
            for i in 0..NP {
                for j in 0..NP {
                    w[i][j] += c[i] * c[j];
                }
            }
        }
        Ok(Self {
            nominal,
            half_width,
            generators: Some(generators),
            sqrt_w: symmetric_sqrt(w),
            covariance: None,
        })
    }
    /// A Gaussian `p ~ N(p̄, Σ)` from its mean `p̄` and covariance `Σ` (row-major), stored by
    /// its Cholesky factor `Σ = L Lᵀ` (`L` lower triangular, positive diagonal): draws are
    /// `p = p̄ + L z`, `z ~ N(0, I)` ([`point`](Self::point)), and the linearised deviation of
    /// an output with sensitivity row `θ` has standard deviation `σ = √(θᵀΣθ) = ‖Lᵀθ‖₂`, which
    /// is the [`TubeShape::Ellipsoid`] radius; [`TubeShape::Gaussian`] `{ z }` gives `z σ`.
    /// The kernel objective becomes `‖Π Σ Πᵀ‖`, the norm of the linearised covariance of the
    /// state.
    ///
    /// For a Gaussian: [`half_width`](Self::half_width) is the marginal standard deviation
    /// `√Σ_ii` (not a bound: the support is unbounded), [`vertices`](Self::vertices) is empty,
    /// and only the ellipsoid (`z = 1`) and chance tubes are admitted
    /// ([`check_shape`](Self::check_shape)).
    ///
    /// Errors: [`Error::NonFinite`] for a non-finite mean or covariance entry;
    /// [`Error::OutOfRange`] for a non-positive variance `Σ_ii`, an asymmetry
    /// `|Σ_ij − Σ_ji| > 1e-12 √(Σ_ii Σ_jj)` (the value given is the relative asymmetry), or a
    /// covariance that is not positive definite (the value given is the first non-positive
    /// Cholesky pivot). The symmetric part `(Σ + Σᵀ)/2` is the one stored.
    pub fn gaussian(mean: [f64; NP], covariance: [[f64; NP]; NP]) -> Result<Self> {
        check_finite("Gaussian mean", &mean)?;
        check_finite("Gaussian covariance", covariance.as_flattened())?;
        for i in 0..NP {
            if covariance[i][i] <= 0.0 {
                return Err(Error::OutOfRange {
                    what: "Gaussian variance (diagonal of the covariance, must be positive)",
                    value: covariance[i][i],
                });
            }
        }
        let mut sigma = covariance;
        for i in 0..NP {
            for j in 0..i {
                let (a, b) = (covariance[i][j], covariance[j][i]);
                let scale = (covariance[i][i] * covariance[j][j]).sqrt();
                let asym = (a - b).abs() / scale;
                if asym > 1e-12 {
                    return Err(Error::OutOfRange {
                        what: "covariance asymmetry |S_ij - S_ji| / sqrt(S_ii S_jj) (must be <= 1e-12)",
                        value: asym,
                    });
                }
                let m = 0.5 * (a + b);
                sigma[i][j] = m;
                sigma[j][i] = m;
            }
        }
        // Cholesky–Banachiewicz: L_jj = √(Σ_jj − Σ_{k<j} L_jk²), L_ij = (Σ_ij − Σ_k L_ik L_jk)/L_jj
        let mut l = [[0.0; NP]; NP];
        for j in 0..NP {
            let d = sigma[j][j] - (0..j).map(|k| l[j][k] * l[j][k]).sum::<f64>();
            if d.is_nan() || d <= 0.0 {
                return Err(Error::OutOfRange {
                    what: "Cholesky pivot of the covariance (must be positive: positive definite)",
                    value: d,
                });
            }
            l[j][j] = d.sqrt();
            for i in j + 1..NP {
                l[i][j] = (sigma[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>()) / l[j][j];
            }
        }
        let generators: Vec<[f64; NP]> =
            (0..NP).map(|c| std::array::from_fn(|i| l[i][c])).collect();
        Ok(Self {
            nominal: mean,
            half_width: std::array::from_fn(|i| sigma[i][i].sqrt()),
            generators: Some(generators),
            sqrt_w: symmetric_sqrt(sigma),
            covariance: Some(sigma),
        })
    }
    /// True for a Gaussian ([`Uncertainty::gaussian`]).
    pub fn is_gaussian(&self) -> bool {
        self.covariance.is_some()
    }
    /// The covariance `Σ` of a Gaussian (`None` for a box or zonotope).
    pub fn covariance(&self) -> Option<&[[f64; NP]; NP]> {
        self.covariance.as_ref()
    }
    /// The Cholesky factor `L` (`Σ = L Lᵀ`, lower triangular) of a Gaussian.
    pub fn cholesky(&self) -> Option<[[f64; NP]; NP]> {
        let g = self.generators.as_ref().filter(|_| self.is_gaussian())?;
        Some(std::array::from_fn(|i| std::array::from_fn(|c| g[c][i])))
    }
    /// Whether tubes of `shape` mean something for this uncertainty: the hyperbox and
    /// superquadric are worst cases over a bounded set, the chance tube
    /// [`TubeShape::Gaussian`] is a quantile of a Gaussian, and the ellipsoid is both (for a
    /// Gaussian: `σ`, the chance tube with `z = 1`). Also checks the shape itself.
    ///
    /// Errors: [`Error::Unsupported`] for a hyperbox or superquadric on a Gaussian and for a
    /// chance tube on a box or zonotope; [`TubeShape::validate`]'s errors.
    pub fn check_shape(&self, shape: TubeShape) -> Result<()> {
        shape.validate()?;
        match (self.is_gaussian(), shape) {
            (true, TubeShape::Hyperbox | TubeShape::Superquadric { .. }) => {
                Err(Error::Unsupported {
                    what: "a hyperbox or superquadric tube of a Gaussian uncertainty (unbounded: use a chance tube, TubeShape::Gaussian)",
                })
            }
            (false, TubeShape::Gaussian { .. }) => Err(Error::Unsupported {
                what: "a chance tube (TubeShape::Gaussian) of a box or zonotope (use Uncertainty::gaussian)",
            }),
            _ => Ok(()),
        }
    }
    /// The tube shape used when none is given: the hyperbox for a box or zonotope, the
    /// ellipsoid (`σ`) for a Gaussian.
    pub fn default_shape(&self) -> TubeShape {
        if self.is_gaussian() {
            TubeShape::Ellipsoid
        } else {
            TubeShape::Hyperbox
        }
    }
    /// Nominal parameters `p_n` (for a Gaussian, the mean `p̄`).
    pub fn nominal(&self) -> &[f64; NP] {
        &self.nominal
    }
    /// Half-widths of the bounding box (for a box, `Δp_max`). For a Gaussian, the marginal
    /// standard deviations `√Σ_ii`: a scale, not a bound.
    pub fn half_width(&self) -> &[f64; NP] {
        &self.half_width
    }
    /// `W = diag(Δp_max²)` for a box, `G Gᵀ` in general, `Σ` for a Gaussian (row-major
    /// `NP × NP`).
    pub fn weight(&self) -> [[f64; NP]; NP] {
        if let Some(c) = self.covariance {
            return c;
        }
        let mut w = [[0.0; NP]; NP];
        match &self.generators {
            None => {
                for i in 0..NP {
                    w[i][i] = self.half_width[i] * self.half_width[i];
                }
            }
            Some(g) => {
                for c in g {
                    for i in 0..NP {
                        for j in 0..NP {
                            w[i][j] += c[i] * c[j];
                        }
                    }
                }
            }
        }
        w
    }
    /// `‖Π W Πᵀ‖` for the sensitivity rows `pi` (`n_x` rows of `NP`), computed in the small
    /// `NP × NP` space: with `K = Πᵀ Π` and `B = W^½ K W^½`, `ΠWΠᵀ` and `B` share their
    /// non-zero eigenvalues, so `‖ΠWΠᵀ‖_F = ‖B‖_F` and `‖ΠWΠᵀ‖₂ = λ_max(B)`.
    pub fn kernel_norm<'a>(
        &self,
        norm: KernelNorm,
        pi: impl IntoIterator<Item = &'a [f64; NP]>,
    ) -> f64 {
        let mut k = [[0.0; NP]; NP];
        for row in pi {
            for i in 0..NP {
                for j in i..NP {
                    k[i][j] += row[i] * row[j];
                }
            }
        }
        for i in 0..NP {
            for j in 0..i {
                k[i][j] = k[j][i];
            }
        }
        let s = &self.sqrt_w;
        let mut ks = [[0.0; NP]; NP];
        for i in 0..NP {
            for j in 0..NP {
                ks[i][j] = (0..NP).map(|l| k[i][l] * s[l][j]).sum();
            }
        }
        let mut b = [[0.0; NP]; NP];
        for i in 0..NP {
            for j in 0..NP {
                b[i][j] = (0..NP).map(|l| s[i][l] * ks[l][j]).sum();
            }
        }
        match norm {
            KernelNorm::Frobenius => b.iter().flatten().map(|v| v * v).sum::<f64>().sqrt(),
            KernelNorm::Spectral => {
                if b.iter().flatten().any(|v| !v.is_finite()) {
                    return f64::NAN;
                }
                let (l, _) = crate::linalg::symmetric_eigen(b);
                l.iter().fold(0.0f64, |m, &v| m.max(v))
            }
        }
    }
    /// Number of entries of the scaled vector `a` (`NP` for a box and a Gaussian, the
    /// generator count for a zonotope).
    pub fn n_scaled(&self) -> usize {
        self.generators.as_ref().map_or(NP, |g| g.len())
    }
    /// The zonotope generators, if any (for a Gaussian, the columns of `L`).
    pub fn generators(&self) -> Option<&[[f64; NP]]> {
        self.generators.as_deref()
    }
    /// `a = Gᵀ (nᵀ Π)ᵀ` for one sensitivity row `nᵀΠ` (eq. 19: `a = W^½ Πᵀ n` for a box,
    /// `a = Lᵀ Πᵀ n` for a Gaussian).
    /// `out` must have [`Self::n_scaled`] entries.
    #[inline]
    pub fn scale_row(&self, row: &[f64; NP], out: &mut [f64]) {
        match &self.generators {
            None => {
                for j in 0..NP {
                    out[j] = row[j] * self.half_width[j];
                }
            }
            Some(g) => {
                for (o, c) in out.iter_mut().zip(g) {
                    *o = (0..NP).map(|j| row[j] * c[j]).sum();
                }
            }
        }
    }
    /// The half widths `Δp_max` of an axis-aligned box (`None` for a zonotope).
    pub(crate) fn box_half_widths(&self) -> Option<&[f64; NP]> {
        self.generators.is_none().then_some(&self.half_width)
    }
    /// The tube radius of shape `shape` for one sensitivity row `nᵀΠ`: `shape.radius(a)` of
    /// `a` = [`scale_row`](Self::scale_row). Unchecked (the hot loop): for a pair that
    /// [`check_shape`](Self::check_shape) refuses the number has no meaning.
    #[inline]
    pub fn radius(&self, shape: TubeShape, row: &[f64; NP]) -> f64 {
        match &self.generators {
            None => {
                let a: [f64; NP] = std::array::from_fn(|j| row[j] * self.half_width[j]);
                shape.radius(&a)
            }
            Some(g) => {
                let a: Vec<f64> = g
                    .iter()
                    .map(|c| (0..NP).map(|j| row[j] * c[j]).sum())
                    .collect();
                shape.radius(&a)
            }
        }
    }
    /// The second-order hyperbox radius of one output with gradient row `θ` and Hessian `H`
    /// over this parameter set: for the box, [`second_order_hyperbox_radius`] with `Δp_max`;
    /// for a zonotope `δp = G s`, `‖s‖_∞ ≤ 1`, the same bound in `s`,
    /// `α₂ = ‖Gᵀθ‖₁ + ½ Σ_cd |(GᵀHG)_cd|` (the box is `G = diag(Δp_max)`), with the same
    /// meaning: `α₁` exact for the linear part, the whole an upper bound of the quadratic
    /// model's worst case. A Gaussian has no worst case: both terms are NaN for it.
    pub fn second_order_radius(
        &self,
        row: &[f64; NP],
        hessian: &[[f64; NP]; NP],
    ) -> SecondOrderRadius {
        if self.is_gaussian() {
            return SecondOrderRadius {
                linear: f64::NAN,
                quadratic: f64::NAN,
            };
        }
        match &self.generators {
            None => second_order_hyperbox_radius(row, hessian, &self.half_width),
            Some(g) => {
                let linear = g
                    .iter()
                    .map(|c| (0..NP).map(|j| row[j] * c[j]).sum::<f64>().abs())
                    .sum();
                // H g_d for every generator, then g_cᵀ (H g_d)
                let hg: Vec<[f64; NP]> = g
                    .iter()
                    .map(|d| std::array::from_fn(|i| (0..NP).map(|j| hessian[i][j] * d[j]).sum()))
                    .collect();
                let mut quadratic = 0.0;
                for c in g {
                    for hd in &hg {
                        quadratic += (0..NP).map(|i| c[i] * hd[i]).sum::<f64>().abs();
                    }
                }
                SecondOrderRadius {
                    linear,
                    quadratic: 0.5 * quadratic,
                }
            }
        }
    }
    /// The tube radius along an arbitrary direction `n` of a sensitivity matrix `S` given as
    /// rows (`S = Π` or `Θ`): `α(nᵀS)`.
    ///
    /// Errors: those of [`check_shape`](Self::check_shape), a mismatched or non-finite
    /// direction.
    pub fn radius_along(&self, shape: TubeShape, n: &[f64], rows: &[[f64; NP]]) -> Result<f64> {
        check_len("direction", rows.len(), n.len())?;
        check_finite("direction", n)?;
        self.check_shape(shape)?;
        let mut r = [0.0; NP];
        for (ni, row) in n.iter().zip(rows) {
            for j in 0..NP {
                r[j] += ni * row[j];
            }
        }
        Ok(self.radius(shape, &r))
    }
    /// The `2^{NP}` vertices of the box (for a zonotope: of the bounding box of its
    /// generators' signs, i.e. `p_n + G s` for `s ∈ {−1, 1}^{n_g}` when `n_g ≤ 16`). A
    /// Gaussian has none (its support is unbounded): empty.
    pub fn vertices(&self) -> Vec<[f64; NP]> {
        if self.is_gaussian() {
            return Vec::new();
        }
        match &self.generators {
            None => {
                // one sign bit per uncertain parameter, in order (known ones stay nominal)
                let k = self.n_uncertain();
                (0..1usize << k)
                    .map(|m| {
                        std::array::from_fn(|j| {
                            if j >= k {
                                return self.nominal[j];
                            }
                            let s = if m >> j & 1 == 1 { 1.0 } else { -1.0 };
                            self.nominal[j] + s * self.half_width[j]
                        })
                    })
                    .collect()
            }
            Some(g) => {
                let ng = g.len().min(16);
                (0..1usize << ng)
                    .map(|m| {
                        let mut p = self.nominal;
                        for (c, gc) in g.iter().take(ng).enumerate() {
                            let s = if m >> c & 1 == 1 { 1.0 } else { -1.0 };
                            for j in 0..NP {
                                p[j] += s * gc[j];
                            }
                        }
                        p
                    })
                    .collect()
            }
        }
    }
    /// A parameter vector from coordinates `s` ([`n_scaled`](Self::n_scaled) of them): for a
    /// box `p_n + Δp ∘ s` and a zonotope `p_n + G s`, `s ∈ [−1, 1]^{n_g}` inside the set; for a
    /// Gaussian `p̄ + L s`, so `s ~ N(0, I)` draws `p ~ N(p̄, Σ)`.
    pub fn point(&self, s: &[f64]) -> [f64; NP] {
        match &self.generators {
            None => std::array::from_fn(|j| self.nominal[j] + s[j] * self.half_width[j]),
            Some(g) => {
                let mut p = self.nominal;
                for (sc, gc) in s.iter().zip(g) {
                    for j in 0..NP {
                        p[j] += sc * gc[j];
                    }
                }
                p
            }
        }
    }
}

/// Volume ratio of the order-`k` superquadric to the box in `n_p` dimensions (eq. 45):
/// `V_Q/V_B = Γ(1 + 1/(2k))^{n_p} / Γ(1 + n_p/(2k))`.
pub fn volume_ratio(np: usize, k: f64) -> Result<f64> {
    if k.is_nan() || k < 1.0 {
        return Err(Error::InvalidOrder { k });
    }
    if np == 0 {
        return Err(Error::Zero {
            what: "number of parameters",
        });
    }
    if k.is_infinite() {
        return Ok(1.0);
    }
    let n = np as f64;
    let l = n * libm::lgamma(1.0 + 1.0 / (2.0 * k)) - libm::lgamma(1.0 + n / (2.0 * k));
    Ok(l.exp())
}

/// The smallest order `k ≥ 1` whose superquadric covers at least the fraction `r ∈ (0, 1)` of
/// the box (inverse of eq. 45; the ratio increases with `k`). Real-valued; round up for an
/// integer order.
pub fn order_for_coverage(np: usize, r: f64) -> Result<f64> {
    if !(r > 0.0 && r < 1.0) {
        return Err(Error::OutOfRange {
            what: "coverage ratio (must be in (0, 1))",
            value: r,
        });
    }
    if volume_ratio(np, 1.0)? >= r {
        return Ok(1.0);
    }
    let (mut lo, mut hi) = (1.0f64, 2.0f64);
    while volume_ratio(np, hi)? < r {
        lo = hi;
        hi *= 2.0;
        if hi > 1e15 {
            return Err(Error::OutOfRange {
                what: "coverage ratio (too close to 1)",
                value: r,
            });
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if volume_ratio(np, mid)? >= r {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    Ok(hi)
}

/// Upper and lower envelopes `v ± α` of every component of a signal along a rollout.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    /// Components per sample.
    pub dim: usize,
    /// Radii `α_{i,c}` (`N × dim`).
    pub radius: Vec<f64>,
    /// `v + α`.
    pub upper: Vec<f64>,
    /// `v − α`.
    pub lower: Vec<f64>,
}

impl Envelope {
    /// The envelope of signal `values` (`N × dim`) with sensitivity rows `rows` (`N × dim`
    /// rows of `NP`), radius `α = radius(e_cᵀ S)` per component, zero on the first `skip`
    /// samples (the paper sets `α = 0` on the first 3 samples of the mass problem).
    ///
    /// Errors: those of [`Uncertainty::check_shape`], mismatched sizes.
    pub fn new<const NP: usize>(
        unc: &Uncertainty<NP>,
        shape: TubeShape,
        values: &[f64],
        rows: &[[f64; NP]],
        dim: usize,
        skip: usize,
    ) -> Result<Self> {
        unc.check_shape(shape)?;
        check_len("sensitivity rows", values.len(), rows.len())?;
        if dim == 0 || !values.len().is_multiple_of(dim) {
            return Err(Error::DimensionMismatch {
                what: "signal length (multiple of its dimension)",
                expected: dim,
                got: values.len(),
            });
        }
        let radius: Vec<f64> = rows
            .iter()
            .enumerate()
            .map(|(idx, r)| {
                if idx / dim < skip {
                    0.0
                } else {
                    unc.radius(shape, r)
                }
            })
            .collect();
        let upper = values.iter().zip(&radius).map(|(v, a)| v + a).collect();
        let lower = values.iter().zip(&radius).map(|(v, a)| v - a).collect();
        Ok(Self {
            dim,
            radius,
            upper,
            lower,
        })
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.radius.len() / self.dim
    }
    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.radius.is_empty()
    }
    /// Largest radius of component `c` over the rollout.
    pub fn max_radius(&self, c: usize) -> f64 {
        self.radius
            .iter()
            .skip(c)
            .step_by(self.dim)
            .fold(0.0, |m, &v| m.max(v))
    }
    /// `min over samples and components of (limit_c − max(|upper|, |lower|))`: the margin of
    /// the whole tube to symmetric limits `±limit_c` (negative when violated).
    pub fn margin(&self, limit: &[f64]) -> f64 {
        let mut m = f64::INFINITY;
        for (i, (u, l)) in self.upper.iter().zip(&self.lower).enumerate() {
            let c = i % self.dim;
            m = m.min(limit[c] - u.abs().max(l.abs()));
        }
        m
    }
    /// `min over samples and components of min(upper_c − (v + α), (v − α) − lower_c)`: the
    /// margin of the whole tube to interval bounds (negative when violated; equal to
    /// [`margin`](Self::margin) for `lower = −upper`).
    pub fn margin_bounds(&self, lower: &[f64], upper: &[f64]) -> f64 {
        let mut m = f64::INFINITY;
        for (i, (u, l)) in self.upper.iter().zip(&self.lower).enumerate() {
            let c = i % self.dim;
            m = m.min((upper[c] - u).min(l - lower[c]));
        }
        m
    }
}

impl std::str::FromStr for TubeShape {
    type Err = Error;
    /// `box` (or `hyperbox`), `ellipsoid`, `superquadric:K` with the order `K ≥ 1`
    /// (e.g. `superquadric:50`), or `gaussian:Z` with the multiple `Z > 0` of the standard
    /// deviation (e.g. `gaussian:1.6448536269514722`, see [`TubeShape::chance`]).
    fn from_str(s: &str) -> Result<Self> {
        const WHAT: &str = "tube shape (box, ellipsoid, superquadric:K or gaussian:Z)";
        match s {
            "box" | "hyperbox" => Ok(TubeShape::Hyperbox),
            "ellipsoid" => Ok(TubeShape::Ellipsoid),
            _ => {
                if let Some(k) = s.strip_prefix("superquadric:") {
                    k.parse::<f64>()
                        .map_err(|_| Error::Unsupported { what: WHAT })
                        .and_then(TubeShape::superquadric)
                } else if let Some(z) = s.strip_prefix("gaussian:") {
                    z.parse::<f64>()
                        .map_err(|_| Error::Unsupported { what: WHAT })
                        .and_then(TubeShape::gaussian)
                } else {
                    Err(Error::Unsupported { what: WHAT })
                }
            }
        }
    }
}

impl std::fmt::Display for TubeShape {
    /// The form [`FromStr`](std::str::FromStr) reads back: `hyperbox`, `ellipsoid`,
    /// `superquadric:K`, `gaussian:Z` (shortest round-trip decimals).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            TubeShape::Superquadric { k } => write!(f, "superquadric:{k}"),
            TubeShape::Gaussian { z } => write!(f, "gaussian:{z}"),
            s => f.write_str(s.name()),
        }
    }
}

impl std::str::FromStr for KernelNorm {
    type Err = Error;
    /// `frobenius` or `spectral`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "frobenius" => Ok(KernelNorm::Frobenius),
            "spectral" => Ok(KernelNorm::Spectral),
            _ => Err(Error::Unsupported {
                what: "kernel norm (frobenius or spectral)",
            }),
        }
    }
}

/// The ratios `r = α_s / α_B` of tube radii to the hyperbox radius over the sensitivity rows of
/// many references (the tube-ratio study, paper Sec. IV-B, Fig. 4): per shape, in order, the
/// ratio at every row whose `α_B` is not negligible.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RadiusRatios {
    /// Per shape, the ratios of every kept row (references in order, rows in order).
    pub ratios: Vec<Vec<f64>>,
    /// Rows skipped because their `α_B` was at most the negligible fraction of their
    /// reference's largest (the first sample, where `Θ_0 = 0`, and round-off).
    pub skipped: usize,
    /// Rows where a ratio decreased from one shape to the next by more than `10⁻¹²` (for
    /// superquadrics of increasing order the ratio can only grow: round-off).
    pub nonmonotone: usize,
}

/// The [`RadiusRatios`] of `shapes` under `uncertainty` over `references` (each its rows
/// `Θ_i`, one per sample and input): a row is skipped when its hyperbox radius is at most
/// `negligible` times the largest hyperbox radius of its reference.
pub fn radius_ratios<'a, const NP: usize>(
    uncertainty: &Uncertainty<NP>,
    references: impl IntoIterator<Item = &'a [[f64; NP]]>,
    shapes: &[TubeShape],
    negligible: f64,
) -> RadiusRatios {
    let mut out = RadiusRatios {
        ratios: vec![Vec::new(); shapes.len()],
        ..RadiusRatios::default()
    };
    for theta in references {
        let alpha_b: Vec<f64> = theta
            .iter()
            .map(|row| uncertainty.radius(TubeShape::Hyperbox, row))
            .collect();
        let cut = negligible * alpha_b.iter().fold(0.0f64, |m, &v| m.max(v));
        for (row, &ab) in theta.iter().zip(&alpha_b) {
            if ab <= cut {
                out.skipped += 1;
                continue;
            }
            let mut prev = 0.0f64;
            for (k, s) in shapes.iter().enumerate() {
                let q = uncertainty.radius(*s, row) / ab;
                if q < prev - 1e-12 {
                    out.nonmonotone += 1;
                }
                prev = q;
                out.ratios[k].push(q);
            }
        }
    }
    out
}
