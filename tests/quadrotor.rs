//! The quadrotor (`robots::quadrotor`): hover is an equilibrium, the sensitivity equals finite
//! differences of the simulator, the tracking error decays at hover and every vertex of the
//! default box settles, the hand tangent equals automatic differentiation and the lanes path
//! is bit-identical to it, and the forest's straight line is infeasible.

mod common;

use common::{candidates, rel_err};
use sensitivity_tubes::closed_loop::{
    Outcome, Rollout, Tangent, Workspace, rollout_with, simulate_perturbed,
};
use sensitivity_tubes::robots::quadrotor::{self, Forest, ForestProblem, QuadrotorParams};
use sensitivity_tubes::scoring::{Path, Score, Scorer};
use sensitivity_tubes::{ClosedLoop, Grid, Integrator, Reference, TubeShape, rollout};

fn problem(forest: Forest) -> ForestProblem {
    let unc = quadrotor::parameter_box(&QuadrotorParams::default(), 0.2, 0.2, 0.2, 0.01).unwrap();
    quadrotor::forest_problem(&forest, unc).unwrap()
}

/// A short flight (2 s, 1.5 m with a turn of the yaw) that the tests can afford in debug
/// builds.
fn short() -> ForestProblem {
    problem(Forest {
        tf: 2.0,
        goal: [1.5, 0.5, 1.8, 0.4],
        ..Forest::default()
    })
}

/// The reference held at its end value after `tf` (at rest: the curves are pinned to hover).
struct Held<R> {
    inner: R,
    tf: f64,
}

impl<R: Reference> Reference for Held<R> {
    fn ny(&self) -> usize {
        self.inner.ny()
    }
    fn eval(&self, t: f64, y: &mut [f64], dy: &mut [f64], ddy: &mut [f64]) {
        self.inner.eval(t.min(self.tf), y, dy, ddy);
        if t > self.tf {
            dy.fill(0.0);
            ddy.fill(0.0);
        }
    }
}

#[test]
fn hover_is_an_equilibrium_of_the_nominal_loop() {
    let start = [0.3, -0.2, 1.5, 0.7];
    let pb = problem(Forest {
        start,
        goal: start,
        tf: 1.0,
        ..Forest::default()
    });
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let tr = rollout(pb.system(), &r, pb.grid()).unwrap();
    let hover = pb.system().hover_thrust();
    for i in 0..tr.len() {
        for &u in tr.u_at(i) {
            assert!((u - hover).abs() < 1e-9, "thrust {u} at sample {i}");
        }
        let x = tr.x_at(i);
        for k in 0..3 {
            assert!((x[k] - start[k]).abs() < 1e-12);
            assert!(x[3 + k].abs() < 1e-12 && x[10 + k].abs() < 1e-12);
        }
    }
}

#[test]
fn sensitivity_matches_finite_differences() {
    let pb = short();
    let sys = pb.system();
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let tr = rollout(sys, &r, pb.grid()).unwrap();
    let hw = pb.uncertainty().half_width();
    let mut ws = Workspace::<f64>::new(sys.dims());
    let (mut a, mut b) = (Rollout::default(), Rollout::default());
    for j in 0..quadrotor::NP {
        let h = 1e-4 * hw[j];
        let (mut pp, mut pm) = (sys.nominal(), sys.nominal());
        pp[j] += h;
        pm[j] -= h;
        assert_eq!(
            simulate_perturbed(sys, &r, &pp, pb.grid(), None, &mut ws, &mut a),
            Outcome::Completed
        );
        assert_eq!(
            simulate_perturbed(sys, &r, &pm, pb.grid(), None, &mut ws, &mut b),
            Outcome::Completed
        );
        let fd = |p: &[f64], m: &[f64]| -> Vec<f64> {
            p.iter().zip(m).map(|(x, y)| (x - y) / (2.0 * h)).collect()
        };
        let (dx, du) = (fd(&a.x, &b.x), fd(&a.u, &b.u));
        let pi: Vec<f64> = tr.pi.iter().map(|row| row[j]).collect();
        let th: Vec<f64> = tr.theta.iter().map(|row| row[j]).collect();
        assert!(th.iter().any(|v| v.abs() > 1e-6), "Θ column {j} is zero");
        let (ex, eu) = (rel_err(&pi, &dx), rel_err(&th, &du));
        assert!(
            ex < 1e-5 && eu < 1e-5,
            "parameter {j}: relative errors Π {ex:.2e}, Θ {eu:.2e}"
        );
    }
}

#[test]
fn tracking_converges_at_hover_and_every_vertex_settles() {
    let pb = problem(Forest::default());
    let sys = pb.system();
    let tf = pb.grid().tf;
    let r = Held {
        inner: pb
            .family()
            .curve(&pb.family().min_norm_guess().unwrap())
            .unwrap(),
        tf,
    };
    // 4 s of hover after the flight
    let grid = Grid::new(Integrator::Rk4, 0.01, tf + 4.0).unwrap();
    let mut ws = Workspace::<f64>::new(sys.dims());
    let mut run = Rollout::default();
    let goal = Forest::default().goal;
    let error_at = |run: &Rollout, i: usize| {
        let x = &run.x[i * 13..i * 13 + 3];
        (0..3).map(|k| (x[k] - goal[k]).powi(2)).sum::<f64>().sqrt()
    };
    simulate_perturbed(sys, &r, &sys.nominal(), &grid, None, &mut ws, &mut run);
    let n = grid.samples;
    // the nominal flight tracks to within centimetres and settles at the goal
    let (mut y, mut dy, mut ddy) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    let flight_error = (0..pb.grid().samples)
        .map(|i| {
            r.eval(grid.time(i), &mut y, &mut dy, &mut ddy);
            let x = &run.x[i * 13..i * 13 + 3];
            (0..3).map(|k| (x[k] - y[k]).powi(2)).sum::<f64>().sqrt()
        })
        .fold(0.0f64, f64::max);
    assert!(
        flight_error < 0.1,
        "nominal tracking error {flight_error} m"
    );
    assert!(error_at(&run, n - 1) < 1e-4, "{}", error_at(&run, n - 1));
    // every vertex of the default box settles: no rate left, thrusts constant
    for v in pb.uncertainty().vertices() {
        assert_eq!(
            simulate_perturbed(sys, &r, &v, &grid, None, &mut ws, &mut run),
            Outcome::Completed
        );
        let x = &run.x[(n - 1) * 13..];
        let rates = (x[10].powi(2) + x[11].powi(2) + x[12].powi(2)).sqrt();
        let (u0, u1) = (&run.u[(n - 2) * 4..(n - 1) * 4], &run.u[(n - 1) * 4..]);
        let du = u0
            .iter()
            .zip(u1)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(
            rates < 1e-3 && du < 1e-3,
            "vertex {v:?}: |Ω| {rates}, Δu {du}"
        );
        // the offset left by the wrong model is the position loop's (Δm g / k_x and the
        // centre-of-mass moment), centimetres
        assert!(error_at(&run, n - 1) < 0.2, "vertex {v:?}");
    }
}

fn scores(pb: &ForestProblem, path: Path, cands: &[f64]) -> Vec<Score> {
    let scorer = Scorer::new(pb, path).unwrap();
    assert_eq!(scorer.path(), path);
    let mut s = vec![Score::DIVERGED; cands.len() / pb.family().n_free()];
    scorer
        .score_batch(TubeShape::Hyperbox, 1e3, cands, &mut s)
        .unwrap();
    s
}

#[test]
fn hand_tangent_equals_ad_and_lanes_equal_hand_bit_for_bit() {
    let pb = short();
    let c = candidates(&pb, 6, 0.3, 7);
    let r = pb.family().curve(&c[..pb.family().n_free()]).unwrap();
    let ad = rollout(pb.system(), &r, pb.grid()).unwrap();
    let hand = rollout_with(pb.system(), &r, pb.grid(), Tangent::Hand).unwrap();
    let f = |rows: &[[f64; 7]]| rows.iter().flatten().copied().collect::<Vec<f64>>();
    assert!(rel_err(&hand.x, &ad.x) <= 1e-12);
    assert!(rel_err(&hand.u, &ad.u) <= 1e-12);
    assert!(rel_err(&f(&hand.pi), &f(&ad.pi)) <= 1e-12);
    assert!(rel_err(&f(&hand.theta), &f(&ad.theta)) <= 1e-12);
    assert!(rel_err(&f(&hand.pi_final), &f(&ad.pi_final)) <= 1e-12);
    // 6 candidates: full batches of lanes and a partial one
    let g = scores(&pb, Path::Generic, &c);
    let h = scores(&pb, Path::Hand, &c);
    for (a, b) in h.iter().zip(&g) {
        assert!((a.objective - b.objective).abs() <= 1e-12 * b.objective.abs().max(1e-300));
        assert!((a.violation - b.violation).abs() <= 1e-9 * b.violation.abs().max(1.0));
    }
    assert_eq!(scores(&pb, Path::Lanes, &c), h, "lanes bit for bit");
    // the automatic choice is the lanes path
    assert_eq!(Scorer::new(&pb, Path::Auto).unwrap().path(), Path::Lanes);
}

#[test]
fn the_straight_line_through_the_forest_is_infeasible() {
    let pb = problem(Forest::default());
    let guess = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let ev = pb.evaluate(&guess, &[TubeShape::Hyperbox]).unwrap();
    let trees = pb.task().obstacles().next().unwrap();
    let clearance = trees.margin(&ev.trajectory, pb.uncertainty(), TubeShape::Hyperbox, 0);
    assert!(
        clearance < -0.2,
        "the guess passes {clearance} m from a tree"
    );
    assert!(ev.violation > 0.0);
}

#[test]
fn the_monte_carlo_counts_both_sides_of_the_rotor_bounds() {
    use sensitivity_tubes::eval::montecarlo::{MonteCarlo, validate_plan};
    // bounds about hover so tight that draws cross both
    let (lo, hi) = (10.3, 11.0);
    let pb = problem(Forest {
        tf: 2.0,
        goal: [1.5, 0.5, 1.8, 0.4],
        rotor_limits: [lo, hi],
        ..Forest::default()
    });
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let ev = pb.evaluate(&r, &[TubeShape::Hyperbox]).unwrap();
    for saturate in [false, true] {
        let mc = MonteCarlo {
            samples: 6,
            vertices: false,
            keep: 6,
            saturate,
            ..MonteCarlo::default()
        };
        let rep = validate_plan(&pb, &r, &ev, &mc).unwrap();
        // the same figures from the kept draws' inputs
        let (mut above, mut below) = ([f64::NEG_INFINITY; 4], [f64::NEG_INFINITY; 4]);
        let (mut max_u, mut min_u, mut beyond) = (f64::NEG_INFINITY, f64::INFINITY, 0);
        for d in &rep.kept {
            let mut out = false;
            for row in d.u.chunks(4) {
                for (c, &u) in row.iter().enumerate() {
                    above[c] = above[c].max(u - hi);
                    below[c] = below[c].max(lo - u);
                    (max_u, min_u) = (max_u.max(u), min_u.min(u));
                    out |= u > hi || u < lo;
                }
            }
            beyond += out as usize;
        }
        assert_eq!(rep.upper_excess_per_input, above.to_vec());
        assert_eq!(rep.lower_excess_per_input, below.to_vec());
        assert_eq!((rep.max_u, rep.min_u), (max_u, min_u));
        assert_eq!(rep.limit_violations, beyond);
        if !saturate {
            assert!(
                above.iter().chain(&below).all(|&e| e > 0.0),
                "{above:?} {below:?}"
            );
        }
        if saturate {
            assert!(
                lo <= min_u && max_u <= hi,
                "saturated inputs in [{min_u}, {max_u}]"
            );
        }
    }
}
