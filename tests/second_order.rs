//! The second-order rollout on hyper-dual numbers: its gradients are the first-order rollout's
//! (Π, Θ), its Hessians match central differences of Θ, Π and Π_ξ rolled out on duals at
//! perturbed plant parameters (the controller stays nominal, as in the true closed loop), and
//! it is the second-order Taylor expansion of the perturbed simulator. On the point mass, the
//! UR10e and the PID pendulum (controller state). Then, on the paper's plans, how much of the
//! Monte Carlo excess over the first-order hyperbox tube the curvature term explains
//! (`cargo test --test second_order -- --nocapture` prints it).

#![allow(clippy::needless_range_loop)]

mod common;

use common::{PidPendulum, pendulum_grid, pendulum_reference, rel_err};
use sensitivity_tubes::closed_loop::second_order::{SecondOrderTrajectory, rollout_second_order};
use sensitivity_tubes::closed_loop::{Outcome, Rollout, Workspace, simulate, simulate_perturbed};
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass::{self, RES_BOX, RES_SQ};
use sensitivity_tubes::paper::ur::ur10e_problem;
use sensitivity_tubes::{
    ClosedLoop, Dual, Grid, Integrator, Problem, Reference, TubeShape, Uncertainty, rollout,
};

/// The first-order sensitivity rows `(Π, Π_ξ, Θ, Π(t_f))` of the closed loop with the plant
/// at `p` (seeded as dual variables) and the controller on `p_n`.
type Rows<const NP: usize> = (
    Vec<[f64; NP]>,
    Vec<[f64; NP]>,
    Vec<[f64; NP]>,
    Vec<[f64; NP]>,
);

fn sensitivity_at<const NP: usize, Sys: ClosedLoop<NP>, R: Reference>(
    sys: &Sys,
    r: &R,
    grid: &Grid,
    p: [f64; NP],
) -> Rows<NP> {
    let seeded: [Dual<NP>; NP] = std::array::from_fn(|j| Dual::variable(p[j], j));
    let mut ws = Workspace::<Dual<NP>>::new(sys.dims());
    let (mut pi, mut pxi, mut th) = (vec![], vec![], vec![]);
    let out = simulate(sys, r, &seeded, grid, None, &mut ws, |s| {
        pi.extend(s.x.iter().map(|v| v.eps));
        pxi.extend(s.xi.iter().map(|v| v.eps));
        th.extend(s.u.iter().map(|v| v.eps));
        true
    });
    assert_eq!(out, Outcome::Completed);
    let fin = ws.state()[..sys.dims().nx].iter().map(|v| v.eps).collect();
    (pi, pxi, th, fin)
}

fn column<const NP: usize>(rows: &[[f64; NP]], k: usize) -> Vec<f64> {
    rows.iter().map(|r| r[k]).collect()
}

fn hessian_entries<const NP: usize>(h: &[[[f64; NP]; NP]], j: usize, k: usize) -> Vec<f64> {
    h.iter().map(|m| m[j][k]).collect()
}

/// Gradients equal to the first-order rollout (bit for bit: the same f64 operations), and
/// every Hessian entry against central differences of the dual sensitivity.
fn check<const NP: usize, Sys: ClosedLoop<NP>, R: Reference>(
    what: &str,
    sys: &Sys,
    r: &R,
    grid: &Grid,
) -> SecondOrderTrajectory<NP> {
    let so = rollout_second_order(sys, r, grid).unwrap();
    let tr = rollout(sys, r, grid).unwrap();
    assert_eq!(so.first_order(), tr, "{what}: first-order part");
    assert_eq!(so.len(), grid.samples);
    let pn = sys.nominal();
    for j in 0..NP {
        let h = 1e-4 * pn[j].abs().max(1.0);
        let step = |s: f64| {
            let mut p = pn;
            p[j] += s * h;
            sensitivity_at(sys, r, grid, p)
        };
        let (a, b) = (step(1.0), step(-1.0));
        let fd = |p: &[[f64; NP]], m: &[[f64; NP]], k: usize| -> Vec<f64> {
            column(p, k)
                .iter()
                .zip(column(m, k))
                .map(|(x, y)| (x - y) / (2.0 * h))
                .collect()
        };
        for k in 0..NP {
            let pairs = [
                ("x", &so.x_hessian, fd(&a.0, &b.0, k)),
                ("ξ", &so.xi_hessian, fd(&a.1, &b.1, k)),
                ("u", &so.u_hessian, fd(&a.2, &b.2, k)),
                ("x(t_f)", &so.x_final_hessian, fd(&a.3, &b.3, k)),
            ];
            for (name, hess, fd) in pairs {
                if hess.is_empty() {
                    continue;
                }
                let ad = hessian_entries(hess, j, k);
                let e = rel_err(&ad, &fd);
                assert!(
                    e <= 1e-5,
                    "{what}: ∂²{name}/∂p{j}∂p{k}: relative error {e:e} against central differences"
                );
            }
        }
    }
    // the Hessians are exercised: the input's curvature is not trivially zero
    let hmax = so
        .u_hessian
        .iter()
        .flatten()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(hmax > 1e-6, "{what}: ∂²u/∂p² is {hmax}");
    so
}

fn min_norm<Sys: ClosedLoop<NP>, const NP: usize>(
    pb: &Problem<Sys, NP>,
) -> impl Reference + use<Sys, NP> {
    pb.family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap()
}

#[test]
fn mass_second_order_matches_first_order_and_finite_differences() {
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let pb = mass::paper_problem(integ, 9).unwrap();
        check("mass", pb.system(), &min_norm(&pb), pb.grid());
    }
}

#[test]
fn ur10e_second_order_matches_first_order_and_finite_differences() {
    let pb = ur10e_problem(Integrator::Euler).unwrap();
    check("UR10e", pb.system(), &min_norm(&pb), pb.grid());
}

#[test]
fn pid_pendulum_second_order_matches_first_order_and_finite_differences() {
    let sys = PidPendulum::default();
    let r = pendulum_reference();
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let so = check("PID pendulum", &sys, &r, &pendulum_grid(integ));
        let hxi = so
            .xi_hessian
            .iter()
            .flatten()
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(hxi > 1e-6, "∂²ξ/∂p² must be exercised: {hxi}");
    }
}

/// Max over samples and inputs of the residual of the first- and of the second-order
/// expansion of the perturbed simulator at `p_n + δ`.
fn residuals<const NP: usize, Sys: ClosedLoop<NP>, R: Reference>(
    sys: &Sys,
    r: &R,
    grid: &Grid,
    so: &SecondOrderTrajectory<NP>,
    delta: [f64; NP],
) -> (f64, f64) {
    let pn = sys.nominal();
    let p: [f64; NP] = std::array::from_fn(|j| pn[j] + delta[j]);
    let mut ws = Workspace::new(sys.dims());
    let mut run = Rollout::default();
    let out = simulate_perturbed(sys, r, &p, grid, None, &mut ws, &mut run);
    let u = run.u;
    assert_eq!(out, Outcome::Completed);
    let (mut r1, mut r2) = (0.0f64, 0.0f64);
    for k in 0..u.len() {
        let lin: f64 = (0..NP).map(|j| so.theta[k][j] * delta[j]).sum();
        let quad: f64 = (0..NP)
            .map(|i| {
                (0..NP)
                    .map(|j| delta[i] * so.u_hessian[k][i][j] * delta[j])
                    .sum::<f64>()
            })
            .sum();
        let du = u[k] - so.u[k];
        r1 = r1.max((du - lin).abs());
        r2 = r2.max((du - lin - 0.5 * quad).abs());
    }
    (r1, r2)
}

#[test]
fn the_second_order_expansion_has_a_third_order_remainder() {
    // halving δ divides the first-order residual by about 4 and the second-order one by 8
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let r = min_norm(&pb);
    let so = rollout_second_order(pb.system(), &r, pb.grid()).unwrap();
    let d = pb.uncertainty().half_width().map(|v| 0.2 * v);
    let (a1, a2) = residuals(pb.system(), &r, pb.grid(), &so, d);
    let (b1, b2) = residuals(pb.system(), &r, pb.grid(), &so, d.map(|v| 0.5 * v));
    assert!(a2 < 0.2 * a1, "second order {a2:e} against first {a1:e}");
    assert!(
        (3.5..4.5).contains(&(a1 / b1)),
        "first-order ratio {}",
        a1 / b1
    );
    assert!(
        (7.0..9.0).contains(&(a2 / b2)),
        "second-order ratio {}",
        a2 / b2
    );
}

/// Where the Monte Carlo excess over the first-order hyperbox tube is largest, and how much
/// of it the curvature term `½ Σ|H_jk|Δ_jΔ_k` explains.
fn explained_excess<const NP: usize, Sys: ClosedLoop<NP>, R: Reference>(
    what: &str,
    pb: &Problem<Sys, NP>,
    r: &R,
    draws: usize,
) {
    let (sys, grid, unc): (&Sys, &Grid, &Uncertainty<NP>) =
        (pb.system(), pb.grid(), pb.uncertainty());
    let so = rollout_second_order(sys, r, grid).unwrap();
    let tr = so.first_order();
    let nu = sys.dims().nu;
    let skip = pb.tube_skip();
    let cfg = MonteCarlo {
        samples: draws,
        shapes: vec![TubeShape::Hyperbox],
        tube_skip: skip,
        keep: draws + (1 << NP),
        ..MonteCarlo::default()
    };
    let limits = pb.symmetric_input_limits().unwrap();
    let rep = montecarlo::validate(sys, r, grid, &tr, unc, limits, &cfg).unwrap();
    assert_eq!(rep.kept.len(), rep.draws);
    assert_eq!(rep.diverged, 0);
    // worst excess |u_draw − u_nom| − α₁ and worst excess over α₂
    let alpha1: Vec<f64> = tr
        .theta
        .iter()
        .map(|row| unc.radius(TubeShape::Hyperbox, row))
        .collect();
    let mut worst = (f64::NEG_INFINITY, 0, 0);
    let mut worst2 = f64::NEG_INFINITY;
    let mut outside1 = 0;
    let mut outside2 = 0;
    for (d, draw) in rep.kept.iter().enumerate() {
        let (mut out1, mut out2) = (false, false);
        for k in skip * nu..draw.u.len() {
            let dev = (draw.u[k] - tr.u[k]).abs();
            let ex = dev - alpha1[k];
            if ex > worst.0 {
                worst = (ex, d, k);
            }
            let ex2 = dev - so.input_radius(unc, k / nu, k % nu).total();
            worst2 = worst2.max(ex2);
            out1 |= ex > 0.0;
            out2 |= ex2 > 0.0;
        }
        outside1 += usize::from(out1);
        outside2 += usize::from(out2);
    }
    let (excess, d, k) = worst;
    let (i, c) = (k / nu, k % nu);
    // the campaign's own worst excess, in % of the tube's largest radius
    let scale = alpha1.iter().fold(0.0f64, |m, &v| m.max(v));
    let pct = rep.shapes[0].worst_excess_pct;
    assert!((100.0 * excess / scale - pct).abs() <= 1e-9 * pct.abs().max(1.0));
    let rad = so.input_radius(unc, i, c);
    assert_eq!(rad.linear, alpha1[k]);
    let draw = &rep.kept[d];
    let dp: [f64; NP] = std::array::from_fn(|j| draw.p[j] - unc.nominal()[j]);
    let du = draw.u[k] - tr.u[k];
    let lin: f64 = (0..NP).map(|j| tr.theta[k][j] * dp[j]).sum();
    let quad: f64 = 0.5
        * (0..NP)
            .map(|a| {
                (0..NP)
                    .map(|b| dp[a] * so.u_hessian[k][a][b] * dp[b])
                    .sum::<f64>()
            })
            .sum::<f64>();
    let vertex = d >= draws;
    println!(
        "{what}: {} draws ({} vertices); worst first-order excess at draw {d}{} (δp/Δ = {:?}), \
         sample {i} (t = {:.3} s), input {c}",
        rep.draws,
        rep.vertices,
        if vertex { " (a vertex)" } else { "" },
        dp.iter()
            .zip(unc.half_width())
            .map(|(a, b)| format!("{:+.3}", a / b))
            .collect::<Vec<_>>(),
        tr.t[i],
    );
    println!(
        "  |Δu| = {:.6e}, α₁ = {:.6e}, excess = {excess:.6e} ({pct:.3} % of max α₁ = {scale:.4e})",
        du.abs(),
        rad.linear
    );
    println!(
        "  ½Σ|H_jk|Δ_jΔ_k = {:.6e}: explains {:.3} of the excess (ratio); α₂ = {:.6e}",
        rad.quadratic,
        rad.quadratic / excess,
        rad.total()
    );
    println!(
        "  at that draw: Δu = {du:+.6e} = θᵀδp {lin:+.6e} + ½δpᵀHδp {quad:+.6e} + remainder \
         {:+.3e}; ½δpᵀHδp explains {:.3} of the excess, the remainder is {:.3} of it",
        du - lin - quad,
        quad.abs() / excess,
        (du - lin - quad).abs() / excess
    );
    println!(
        "  draws outside the first-order tube: {outside1}, outside α₂: {outside2}; worst \
         |Δu| − α₂ = {worst2:.4e} ({:.3} % of max α₁)",
        100.0 * worst2 / scale
    );
    assert!(rad.total() >= rad.linear);
}

#[test]
fn curvature_explains_the_monte_carlo_excess() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    explained_excess(
        "mass, authors' RES_SQ",
        &pb,
        &mass::paper_solution(&RES_SQ).unwrap(),
        500,
    );
    explained_excess(
        "mass, authors' RES_BOX",
        &pb,
        &mass::paper_solution(&RES_BOX).unwrap(),
        500,
    );
    explained_excess("mass, min-norm guess", &pb, &min_norm(&pb), 500);
    let pb = ur10e_problem(Integrator::Euler).unwrap();
    explained_excess("UR10e, min-norm guess", &pb, &min_norm(&pb), 500);
}
