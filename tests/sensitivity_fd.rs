//! Π and Θ from dual numbers against central finite differences of the f64 simulator.

mod common;

use common::{PidPendulum, pendulum_grid, pendulum_reference, rel_err};
use sensitivity_tubes::closed_loop::{Outcome, Rollout, Workspace, simulate, simulate_perturbed};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::{ClosedLoop, Grid, Integrator, Reference, rollout};

/// Finite-difference columns of x_i, ξ_i, u_i and the terminal state for one parameter.
type Columns = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// Central differences of x_i, ξ_i, u_i and the terminal state w.r.t. each parameter.
fn finite_differences<const NP: usize, Sys: ClosedLoop<NP>, R: Reference>(
    sys: &Sys,
    r: &R,
    grid: &Grid,
    rel_step: f64,
) -> Vec<Columns> {
    let d = sys.dims();
    let pn = sys.nominal();
    (0..NP)
        .map(|j| {
            let h = rel_step * pn[j].abs().max(1.0);
            let run = |s: f64| {
                let mut p = pn;
                p[j] += s * h;
                let mut ws = Workspace::<f64>::new(d);
                let (mut xs, mut xis, mut us) = (vec![], vec![], vec![]);
                let out = simulate(sys, r, &p, grid, None, &mut ws, |smp| {
                    xs.extend_from_slice(smp.x);
                    xis.extend_from_slice(smp.xi);
                    us.extend_from_slice(smp.u);
                    true
                });
                assert_eq!(out, Outcome::Completed);
                let fin = ws.state()[..d.nx].to_vec();
                (xs, xis, us, fin)
            };
            let (a, b) = (run(1.0), run(-1.0));
            let diff = |p: &[f64], m: &[f64]| -> Vec<f64> {
                p.iter().zip(m).map(|(x, y)| (x - y) / (2.0 * h)).collect()
            };
            (
                diff(&a.0, &b.0),
                diff(&a.1, &b.1),
                diff(&a.2, &b.2),
                diff(&a.3, &b.3),
            )
        })
        .collect()
}

fn check<const NP: usize, Sys: ClosedLoop<NP>, R: Reference>(sys: &Sys, r: &R, grid: &Grid) {
    let tr = rollout(sys, r, grid).unwrap();
    let fd = finite_differences(sys, r, grid, 1e-5);
    for (j, (dx, dxi, du, dfin)) in fd.iter().enumerate() {
        let pi: Vec<f64> = tr.pi.iter().map(|row| row[j]).collect();
        let pxi: Vec<f64> = tr.pi_xi.iter().map(|row| row[j]).collect();
        let th: Vec<f64> = tr.theta.iter().map(|row| row[j]).collect();
        let pf: Vec<f64> = tr.pi_final.iter().map(|row| row[j]).collect();
        assert!(
            pi.iter().any(|v| v.abs() > 1e-8),
            "Π column {j} is trivially zero"
        );
        let e = [
            rel_err(&pi, dx),
            if pxi.is_empty() {
                0.0
            } else {
                rel_err(&pxi, dxi)
            },
            rel_err(&th, du),
            rel_err(&pf, dfin),
        ];
        assert!(
            e.iter().all(|v| *v <= 1e-6),
            "parameter {j}: relative errors Π, Π_ξ, Θ, Π(t_f) = {e:?}"
        );
    }
}

#[test]
fn mass_sensitivity_matches_finite_differences_euler() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let r = pb
        .family()
        .curve(&[0.2, 0.9, -0.1, 1.5, 2.0, 3.3, -0.4, -0.8, -1.2])
        .unwrap();
    check(pb.system(), &r, pb.grid());
}

#[test]
fn mass_sensitivity_matches_finite_differences_rk4() {
    let pb = mass::paper_problem(Integrator::Rk4, 9).unwrap();
    let r = pb
        .family()
        .curve(&[0.2, 0.9, -0.1, 1.5, 2.0, 3.3, -0.4, -0.8, -1.2])
        .unwrap();
    check(pb.system(), &r, pb.grid());
}

#[test]
fn pid_pendulum_with_integrator_matches_finite_differences_both_integrators() {
    let sys = PidPendulum::default();
    let r = pendulum_reference();
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let grid = pendulum_grid(integ);
        let tr = rollout(&sys, &r, &grid).unwrap();
        assert!(
            tr.pi_xi.iter().any(|row| row[0].abs() > 1e-6),
            "Π_ξ must be exercised"
        );
        check(&sys, &r, &grid);
    }
}

#[test]
fn perturbed_simulation_at_nominal_equals_the_nominal_rollout() {
    let pb = mass::paper_problem(Integrator::Rk4, 9).unwrap();
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let tr = rollout(pb.system(), &r, pb.grid()).unwrap();
    let mut ws = Workspace::new(pb.system().dims());
    let mut run = Rollout::default();
    let nominal = pb.system().nominal();
    let out = simulate_perturbed(
        pb.system(),
        &r,
        &nominal,
        pb.grid(),
        None,
        &mut ws,
        &mut run,
    );
    assert_eq!(out, Outcome::Completed);
    assert_eq!(run.x, tr.x);
    assert_eq!(run.u, tr.u);
}

#[test]
fn paper_euler_ordering_reaches_one_step_past_tf() {
    // The paper's loop runs over all 1001 samples: 1001 updates, the last at t = 5 s.
    let g = Grid::new(Integrator::Euler, 0.005, 5.0).unwrap();
    assert_eq!(g.samples, 1001);
    assert_eq!(g.steps(), 1001);
    let g = Grid::new(Integrator::Rk4, 0.005, 5.0).unwrap();
    assert_eq!(g.steps(), 1000);
}

#[test]
fn spring_chain_sensitivity_matches_finite_differences() {
    use sensitivity_tubes::robots::spring_chain;
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let pb = spring_chain::problem::<4>(integ, 0.01, 1.0).unwrap();
        let free: Vec<f64> = (0..pb.family().n_free())
            .map(|j| 0.2 + 0.1 * (j % 5) as f64)
            .collect();
        let r = pb.family().curve(&free).unwrap();
        check(pb.system(), &r, pb.grid());
    }
}
