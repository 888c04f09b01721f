//! The paper's 3D-mass problem (Sec. IV-A) on [`PointMass`], and the authors' published
//! solutions.
//!
//! Paper settings (docs/DESIGN.md §6): `p_n = (10, 5)`, ±25 %, `|u_i| ≤ 16 N`,
//! `z: 0 → (1, 3, −1)` in 5 s at rest at both ends, superquadric order 50, forward Euler with
//! `t_s = 5 ms`.

use crate::closed_loop::{ClosedLoop, Grid, Integrator};
use crate::error::Result;
use crate::eval::certify::CertifyConfig;
use crate::planner::PlannerConfig;
use crate::problem::Problem;
use crate::reference::{Boundary, CurveFamily, SplineBasis, SplineReference};
use crate::robots::point_mass::PointMass;
use crate::scoring::Path;
use crate::task::{InputLimits, Obstacle, Obstacles, TerminalKernel};
use crate::tube::{KernelNorm, Uncertainty};

/// Final position of the paper's mass problem.
pub const MASS_GOAL: [f64; 3] = [1.0, 3.0, -1.0];
/// Horizon of the paper's mass problem (s).
pub const MASS_TF: f64 = 5.0;

/// Candidates per iteration of the planner on this problem (the `mass` example's and the
/// Python package's default).
pub const PLANNER_SAMPLES: usize = 64;
/// Its iteration budget.
pub const PLANNER_ITERATIONS: usize = 600;
/// Its initial exploration scale `σ₀` (m).
pub const PLANNER_SIGMA0: f64 = 0.3;
/// Random draws of the Monte Carlo check (plus the box's 4 vertices).
pub const MONTE_CARLO_DRAWS: usize = 100;
/// Random draws of the Monte Carlo check under Gaussian parameters (a chance tube's rate
/// needs more of them than the box's worst case).
pub const MONTE_CARLO_DRAWS_GAUSSIAN: usize = 2000;

/// The certification of a plan on this problem (the `mass` example's `--certify` and the
/// Python package's `certify`): re-plans of 300 iterations of `samples` candidates from
/// `σ₀ = 0.05` m around the plan, scored on `path`, with `seed`; `second_order`: also tighten
/// by the second-order bound (DESIGN.md §7.1).
pub fn certify_config(seed: u64, samples: usize, path: Path, second_order: bool) -> CertifyConfig {
    CertifyConfig {
        seed,
        second_order,
        planner: PlannerConfig {
            samples,
            max_iterations: 300,
            sigma0: 0.05,
            path,
            ..PlannerConfig::default()
        },
        ..CertifyConfig::default()
    }
}

/// The paper's mass problem (Sec. IV-A, docs/DESIGN.md §6) with `n` control points per axis (clamped
/// degree-8 B-spline; `n = 9` is the paper's degree-8 polynomial as a Bézier curve): `p_n ± 25
/// %`, `t_s = 5 ms`, 16 N, `α = 0` on the first 3 samples, Frobenius objective.
pub fn paper_problem(integrator: Integrator, n: usize) -> Result<Problem<PointMass, 2>> {
    let system = PointMass::default();
    let family = CurveFamily::new(
        SplineBasis::new(8, n)?,
        MASS_TF,
        &Boundary::rest(&[0.0; 3]),
        &Boundary::rest(&MASS_GOAL),
    )?;
    Problem::builder(
        system,
        Uncertainty::relative(system.nominal(), 0.25)?,
        Grid::new(integrator, 0.005, MASS_TF)?,
        family,
    )
    .tube_skip(3)
    .term(TerminalKernel::new(KernelNorm::Frobenius))
    .term(InputLimits::symmetric(vec![16.0; 3])?)
    .build()
}

/// The authors' published solutions of the mass problem (their repository
/// `apupa/sensitivity_tubes`, recomputed with CasADi/Ipopt; `data/mass_paper_reference.json`):
/// monomial coefficients in absolute time `t ∈ [0, 5]` s, **descending** powers `t⁸ … t⁰`,
/// The paper's objective `‖Π W Πᵀ‖_F` of its superquadric (`k = 50`) solution [`RES_SQ`]
/// (Ipopt, Sec. IV-A).
pub const PAPER_COST_SUPERQUADRIC: f64 = 3.5481972e-08;
/// Its margin to the 16 N limits under the hyperbox tube (N).
pub const PAPER_MARGIN_SUPERQUADRIC: f64 = 3.625;
/// Ipopt's iterations for it.
pub const PAPER_ITERATIONS_SUPERQUADRIC: usize = 31;
/// The paper's objective of its hyperbox solution [`RES_BOX`] (Ipopt stopped at its iteration
/// limit without converging).
pub const PAPER_COST_HYPERBOX: f64 = 4.9003804e-05;
/// Its hyperbox margin (N).
pub const PAPER_MARGIN_HYPERBOX: f64 = 5.1789;
/// Ipopt's iterations for it (its limit).
pub const PAPER_ITERATIONS_HYPERBOX: usize = 10000;
/// The certified optimum of the hyperbox problem in the paper's discretisation (Euler,
/// 9 control points per axis), from a convex solver (docs/results.md); its margin is 0.
pub const CERTIFIED_OPTIMUM_HYPERBOX: f64 = 3.4265917e-09;

/// One reference the paper reports on the mass problem, to evaluate beside its published
/// numbers.
#[derive(Debug, Clone)]
pub struct PublishedCase {
    /// A key for a summary (`initial_guess`, `res_sq`, `res_box`).
    pub key: &'static str,
    /// A label for a table.
    pub label: &'static str,
    /// The reference.
    pub reference: SplineReference,
    /// The paper's objective for it (`None`: the paper gives none).
    pub paper_cost: Option<f64>,
}

/// The min-norm initial guess of `problem` and the authors' two published solutions
/// ([`RES_SQ`], [`RES_BOX`]) with their published objectives.
///
/// Errors: those of the guess and of [`paper_solution`].
pub fn published_cases(problem: &Problem<PointMass, 2>) -> Result<Vec<PublishedCase>> {
    let family = problem.family();
    Ok(vec![
        PublishedCase {
            key: "initial_guess",
            label: "min-norm initial guess",
            reference: family.curve(&family.min_norm_guess()?)?,
            paper_cost: None,
        },
        PublishedCase {
            key: "res_sq",
            label: "authors' superquadric k=50",
            reference: paper_solution(&RES_SQ)?,
            paper_cost: Some(PAPER_COST_SUPERQUADRIC),
        },
        PublishedCase {
            key: "res_box",
            label: "authors' hyperbox (Ipopt stalled)",
            reference: paper_solution(&RES_BOX)?,
            paper_cost: Some(PAPER_COST_HYPERBOX),
        },
    ])
}

/// Two spheres of `radius` (m) on the straight line from the start (the origin) to
/// [`MASS_GOAL`], at a third and two thirds of the way: obstacles the min-norm guess flies
/// through, on the position states `(0, 1, 2)`.
pub fn blocking_spheres(radius: f64) -> Obstacles {
    let g = MASS_GOAL;
    let on_line = |s: f64| Obstacle::Sphere {
        center: [s * g[0], s * g[1], s * g[2]],
        radius,
    };
    Obstacles::new([0, 1, 2], vec![on_line(1.0 / 3.0), on_line(2.0 / 3.0)])
}

/// The mass problem `problem` with independent Gaussian parameters instead of its box: mean
/// the nominal `p̄`, standard deviation `sigma · p̄_j` for each (diagonal covariance).
///
/// Errors: those of [`Uncertainty::gaussian`] (a `sigma` that makes a variance not positive
/// and finite) and of the builder.
pub fn with_gaussian_parameters(
    problem: &Problem<PointMass, 2>,
    sigma: f64,
) -> Result<Problem<PointMass, 2>> {
    let p = *problem.uncertainty().nominal();
    let sd = p.map(|v| sigma * v);
    let g = Uncertainty::gaussian(p, [[sd[0] * sd[0], 0.0], [0.0, sd[1] * sd[1]]])?;
    problem.to_builder().uncertainty(g).build()
}

/// rows x, y, z. `RES_SQ`: Ipopt with the superquadric `k = 50` (cost 3.5481972e-08).
pub const RES_SQ: [[f64; 9]; 3] = [
    [
        -0.00014171942856048,
        0.002951090445419543,
        -0.024575307236317845,
        0.10503532743243599,
        -0.244677240058793,
        0.27585810488708173,
        0.0,
        0.0,
        0.0,
    ],
    [
        -0.0004529154661695949,
        0.009232501439851768,
        -0.07450799119876605,
        0.3046489847157199,
        -0.6736803953956456,
        0.7347236908036163,
        0.0,
        0.0,
        0.0,
    ],
    [
        0.0001417194310700833,
        -0.0029510904995194084,
        0.024575307694723124,
        -0.10503532933053959,
        0.24467724386685635,
        -0.2758581078055626,
        0.0,
        0.0,
        0.0,
    ],
];

/// The authors' hyperbox point (Ipopt did not converge; cost 4.9003804e-05); layout as
/// [`RES_SQ`].
pub const RES_BOX: [[f64; 9]; 3] = [
    [
        7.050548890808538e-07,
        0.000305661637556174,
        -0.005475178707796013,
        0.037317116372163,
        -0.12236687594339375,
        0.17806198888640887,
        0.0,
        0.0,
        0.0,
    ],
    [
        -1.768916610591457e-05,
        0.0012492667304722764,
        -0.01810880162510039,
        0.11211347243805772,
        -0.34672932365320347,
        0.492896947987933,
        0.0,
        0.0,
        0.0,
    ],
    [
        -7.050548894875599e-07,
        -0.0003056616375480082,
        0.005475178707731682,
        -0.03731711637191455,
        0.12236687594292205,
        -0.17806198888605285,
        0.0,
        0.0,
        0.0,
    ],
];

/// A published solution as a reference curve.
pub fn paper_solution(coefficients: &[[f64; 9]; 3]) -> Result<SplineReference> {
    let c: Vec<Vec<f64>> = coefficients.iter().map(|r| r.to_vec()).collect();
    SplineReference::from_monomials(&c, MASS_TF)
}

/// The mass's position `z_i` and its hyperbox tube half-extents per axis along a rollout
/// (`α_B` of the position rows of `Π_i`), for drawing the path and its tube.
pub fn position_tube(
    traj: &crate::Trajectory<2>,
    uncertainty: &Uncertainty<2>,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    crate::task::position_tube(traj, uncertainty, [0, 1, 2], crate::TubeShape::Hyperbox, 0)
}

/// The largest change of any input `u_i` that a force disturbance `|d_i(t)| ≤ magnitude`,
/// acting for at most `duration` seconds (`None`: for ever) and unknown to the planner, can
/// cause on [`PointMass`] with parameters anywhere in `uncertainty`: the back-off of the
/// input limits that keeps them under such a disturbance
/// ([`MpcSettings::back_off`](crate::online::MpcSettings::back_off)).
///
/// Plant (47) and controller (48) are linear in the state, so the disturbance's effect adds
/// to the undisturbed closed loop exactly. Per axis its deviation `δ` obeys
/// `m δ̈ + (b − b_n + m_n K_d) δ̇ + m_n K_p δ = d` and changes the input by
/// `Δu = (b_n − m_n K_d) δ̇ − m_n K_p δ`. With `g_k` the response of `Δu` to a unit force over
/// one step of `grid` (its integrator, the force held over the step), the worst
/// disturbance of `n = duration / t_s` steps is `d = magnitude · sign(g)` on the `n` steps
/// that weigh most, so the bound is `magnitude · max_a Σ_{k=a}^{a+n−1} |g_k|` (the
/// peak-to-peak gain for `duration = None`). It is maximised over a 9 × 9 grid of `(m, b)` in
/// the box that bounds `uncertainty`.
///
/// Errors: [`Error::OutOfRange`](crate::Error::OutOfRange) for a negative or non-finite
/// magnitude or duration, or a response that has not decayed within 20 s;
/// [`Error::Unsupported`](crate::Error::Unsupported) for a Gaussian uncertainty.
pub fn pulse_back_off(
    system: &PointMass,
    uncertainty: &Uncertainty<2>,
    magnitude: f64,
    duration: Option<f64>,
    grid: &Grid,
) -> Result<f64> {
    use crate::error::Error;
    if !(magnitude.is_finite() && magnitude >= 0.0) {
        return Err(Error::OutOfRange {
            what: "disturbance magnitude (must be finite and non-negative)",
            value: magnitude,
        });
    }
    if let Some(d) = duration.filter(|d| !(d.is_finite() && *d >= 0.0)) {
        return Err(Error::OutOfRange {
            what: "disturbance duration (must be finite and non-negative)",
            value: d,
        });
    }
    let vertices = uncertainty.vertices();
    if vertices.is_empty() {
        return Err(Error::Unsupported {
            what: "a disturbance back-off over a Gaussian uncertainty (use a box or zonotope)",
        });
    }
    let bound = |j: usize| {
        vertices
            .iter()
            .map(|v| v[j])
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            })
    };
    let (mb, bb) = (bound(0), bound(1));
    let ts = grid.ts;
    let steps = (20.0 / ts).ceil() as usize;
    let window = duration.map_or(steps, |d| ((d / ts).ceil() as usize).clamp(1, steps));
    let (mn, bn, kp, kd) = (system.m_n, system.b_n, system.kp, system.kd);
    let mut worst = 0.0f64;
    let mut g = vec![0.0; steps];
    for a in 0..9 {
        for c in 0..9 {
            let m = mb.0 + (mb.1 - mb.0) * a as f64 / 8.0;
            let b = bb.0 + (bb.1 - bb.0) * c as f64 / 8.0;
            // (δ, δ̇)' = f(δ, δ̇, d)
            let f =
                |z: [f64; 2], d: f64| [z[1], (d - (b - bn + mn * kd) * z[1] - mn * kp * z[0]) / m];
            let step = |z: [f64; 2], d: f64| match grid.integrator {
                Integrator::Euler => {
                    let k = f(z, d);
                    [z[0] + ts * k[0], z[1] + ts * k[1]]
                }
                Integrator::Rk4 => {
                    let add = |z: [f64; 2], k: [f64; 2], h: f64| [z[0] + h * k[0], z[1] + h * k[1]];
                    let k1 = f(z, d);
                    let k2 = f(add(z, k1, 0.5 * ts), d);
                    let k3 = f(add(z, k2, 0.5 * ts), d);
                    let k4 = f(add(z, k3, ts), d);
                    [
                        z[0] + ts / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
                        z[1] + ts / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
                    ]
                }
            };
            let mut z = step([0.0; 2], 1.0);
            for gk in g.iter_mut() {
                *gk = ((bn - mn * kd) * z[1] - mn * kp * z[0]).abs();
                z = step(z, 0.0);
            }
            let total: f64 = g.iter().sum();
            let tail: f64 = g[steps - steps / 10..].iter().sum();
            if !(total.is_finite() && tail <= 1e-9 * total) {
                return Err(Error::OutOfRange {
                    what: "disturbance response: not decayed within 20 s at mass",
                    value: m,
                });
            }
            let mut s: f64 = g[..window].iter().sum();
            let mut best = s;
            for k in window..steps {
                s += g[k] - g[k - window];
                best = best.max(s);
            }
            worst = worst.max(best);
        }
    }
    Ok(magnitude * worst)
}
