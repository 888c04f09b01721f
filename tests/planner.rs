//! The planner on the mass problem and on hostile problems.

mod common;

use sensitivity_tubes::closed_loop::{ClosedLoop, Dims, RefPoint};
use sensitivity_tubes::eval::montecarlo::{self, MonteCarlo};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::{self, IterationView, NoObserver, Planner, PlannerConfig};
use sensitivity_tubes::robots::point_mass::PointMass;
use sensitivity_tubes::scoring::{Path, Score, Scorer};
use sensitivity_tubes::task::{InputLimits, TerminalKernel};
use sensitivity_tubes::{Error, Integrator, KernelNorm, Problem, Scalar, TubeShape, Uncertainty};

fn small_cfg() -> PlannerConfig {
    PlannerConfig {
        samples: 32,
        max_iterations: 60,
        stall_iterations: 0,
        seed: 5,
        ..PlannerConfig::default()
    }
}

#[test]
fn lowers_the_mass_cost_a_hundredfold_and_ends_feasible() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let guess = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let g = pb.evaluate(&guess, &[TubeShape::Hyperbox]).unwrap();
    let mut p = Planner::new(&pb, small_cfg()).unwrap();
    let mut seen = 0;
    let mut obs = |v: &IterationView<'_>| {
        assert_eq!(v.candidates.len(), 32 * 9);
        let wsum: f64 = v.weights.iter().sum();
        assert!((wsum - 1.0).abs() < 1e-12);
        seen += 1;
    };
    let plan = p.optimise(&mut obs).unwrap();
    assert_eq!(seen, 60);
    assert!(plan.feasible);
    // independent re-evaluation of the returned plan with the exact hyperbox
    let ev = pb
        .evaluate(&plan.reference, &[TubeShape::Hyperbox])
        .unwrap();
    assert!(ev.margin_of(TubeShape::Hyperbox).unwrap() >= 0.0);
    assert!((ev.cost - plan.score.objective).abs() <= 1e-12 * ev.cost);
    assert!(ev.cost <= g.cost / 100.0, "{} vs guess {}", ev.cost, g.cost);
    assert_eq!(plan.rollouts, 60 * 32);
}

#[test]
fn same_seed_gives_a_bit_identical_plan_for_one_and_two_threads() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let cfg = PlannerConfig {
                    max_iterations: 15,
                    ..small_cfg()
                };
                Planner::new(&pb, cfg)
                    .unwrap()
                    .optimise(&mut NoObserver)
                    .unwrap()
            })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.free, b.free);
    assert_eq!(a.score, b.score);
    assert_eq!(
        a.history,
        b.history
            .iter()
            .map(|h| {
                let mut h = *h;
                h.elapsed_s = a.history[h.iteration].elapsed_s;
                h
            })
            .collect::<Vec<_>>()
    );
}

/// The point mass with a plant that blows up (NaN) whenever the reference's mid-course speed
/// is high: many candidates diverge.
struct Fragile(PointMass);
impl ClosedLoop<2> for Fragile {
    fn dims(&self) -> Dims {
        self.0.dims()
    }
    fn nominal(&self) -> [f64; 2] {
        self.0.nominal()
    }
    fn initial_state(&self, x0: &mut [f64], xi0: &mut [f64]) {
        self.0.initial_state(x0, xi0)
    }
    fn plant<S: Scalar>(&self, x: &[S], u: &[S], p: &[S; 2], dx: &mut [S]) {
        self.0.plant(x, u, p, dx);
        // a square root of a quantity that turns negative past 1.5 m/s in y
        let guard = (S::cst(2.25) - x[4] * x[4]).sqrt();
        dx[4] += guard * 0.0;
    }
    fn control<S: Scalar>(&self, t: f64, xi: &[S], x: &[S], r: &RefPoint<'_>, u: &mut [S]) {
        self.0.control(t, xi, x, r, u)
    }
}

#[test]
fn diverging_candidates_never_poison_the_plan() {
    let base = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let pb = Problem::builder(
        Fragile(*base.system()),
        base.uncertainty().clone(),
        *base.grid(),
        base.family().clone(),
    )
    .tube_skip(base.tube_skip())
    .term(TerminalKernel::new(KernelNorm::Frobenius))
    .term(base.input_limits().unwrap().clone())
    .build()
    .unwrap();
    let cfg = PlannerConfig {
        sigma0: 1.5,
        ..small_cfg()
    };
    let mut diverged = 0usize;
    let mut obs = |v: &IterationView<'_>| {
        for (s, w) in v.scores.iter().zip(v.weights) {
            if !s.cost.is_finite() {
                diverged += 1;
                assert_eq!(*w, 0.0, "a diverged rollout got weight");
            }
        }
    };
    let plan = Planner::new(&pb, cfg).unwrap().optimise(&mut obs).unwrap();
    assert!(diverged > 0, "the test must exercise divergence");
    assert!(plan.feasible);
    assert!(plan.score.objective.is_finite());
    assert!(plan.free.iter().all(|v| v.is_finite()));
    let ev = pb
        .evaluate(&plan.reference, &[TubeShape::Hyperbox])
        .unwrap();
    assert!(ev.margin_of(TubeShape::Hyperbox).unwrap() >= 0.0);
}

#[test]
fn an_impossible_limit_ends_infeasible_with_the_least_violation() {
    // reaching 3 m in 5 s needs more than 0.5 N of peak force on y for any reference
    let pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .to_builder()
        .set(InputLimits::symmetric(vec![16.0, 0.5, 16.0]).unwrap())
        .build()
        .unwrap();
    let plan = Planner::new(&pb, small_cfg())
        .unwrap()
        .optimise(&mut NoObserver)
        .unwrap();
    assert!(!plan.feasible);
    assert!(plan.score.violation > 0.0);
    let ev = pb
        .evaluate(&plan.reference, &[TubeShape::Hyperbox])
        .unwrap();
    let m = ev.margin_of(TubeShape::Hyperbox).unwrap();
    assert!(m < 0.0);
    // the reported violation is the one of the returned plan, recomputed from its tube
    let env = sensitivity_tubes::tube::Envelope::new(
        pb.uncertainty(),
        TubeShape::Hyperbox,
        &ev.trajectory.u,
        &ev.trajectory.theta,
        3,
        pb.tube_skip(),
    )
    .unwrap();
    let v: f64 = env
        .upper
        .iter()
        .zip(&env.lower)
        .enumerate()
        .map(|(i, (a, b))| {
            let lim = pb.symmetric_input_limits().unwrap()[i % 3];
            ((a.abs().max(b.abs()) - lim) / lim).max(0.0)
        })
        .sum();
    assert!(
        (plan.score.violation - v).abs() < 1e-9 * v,
        "{} vs {v}",
        plan.score.violation
    );
}

#[test]
fn bad_configuration_is_a_typed_error() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let bad = |cfg: PlannerConfig| Planner::new(&pb, cfg).err().unwrap();
    assert!(matches!(
        bad(PlannerConfig {
            samples: 0,
            ..small_cfg()
        }),
        Error::Zero { .. }
    ));
    assert!(matches!(
        bad(PlannerConfig {
            sigma0: f64::NAN,
            ..small_cfg()
        }),
        Error::OutOfRange { .. }
    ));
    assert!(matches!(
        bad(PlannerConfig {
            sigma0: 0.0,
            ..small_cfg()
        }),
        Error::OutOfRange { .. }
    ));
    assert!(matches!(
        bad(PlannerConfig {
            sigma0: -1.0,
            ..small_cfg()
        }),
        Error::OutOfRange { .. }
    ));
    assert!(matches!(
        bad(PlannerConfig {
            penalty: -1.0,
            ..small_cfg()
        }),
        Error::OutOfRange { .. }
    ));
    assert!(matches!(
        bad(PlannerConfig {
            max_iterations: 0,
            time_budget: None,
            ..small_cfg()
        }),
        Error::Zero { .. }
    ));
    assert!(matches!(
        bad(PlannerConfig {
            shape: TubeShape::Superquadric { k: 0.2 },
            ..small_cfg()
        }),
        Error::InvalidOrder { .. }
    ));
    // an impossible limit is refused where it is made
    assert!(matches!(
        InputLimits::symmetric(vec![16.0, 0.0, 16.0]),
        Err(Error::ImpossibleLimit { index: 1, .. })
    ));
}

#[test]
fn batch_evaluation_matches_single_evaluation() {
    let pb = mass::paper_problem(Integrator::Rk4, 9).unwrap();
    let g = pb.family().min_norm_guess().unwrap();
    let mut cands = Vec::new();
    for k in 0..10 {
        cands.extend(g.iter().map(|v| v + 0.05 * k as f64));
    }
    let mut scores = vec![
        Score {
            objective: 0.0,
            violation: 0.0,
            cost: 0.0
        };
        10
    ];
    Scorer::new(&pb, Path::Generic)
        .unwrap()
        .score_batch(TubeShape::Hyperbox, 1e3, &cands, &mut scores)
        .unwrap();
    for k in 0..10 {
        let r = pb.family().curve(&cands[k * 9..(k + 1) * 9]).unwrap();
        let ev = pb.evaluate(&r, &[TubeShape::Hyperbox]).unwrap();
        // tabulated basis vs direct evaluation: equal up to round-off in τ
        assert!((scores[k].objective - ev.cost).abs() <= 1e-10 * ev.cost);
        let m = ev.margin_of(TubeShape::Hyperbox).unwrap();
        assert_eq!(scores[k].violation == 0.0, m >= 0.0);
    }
}

/// A deadline in the past scores nothing (every candidate unscored, weight 0), none scores
/// all of them exactly as `score_batch`, on every path of the mass.
#[test]
fn scoring_until_a_deadline_stops_starting_candidates() {
    use std::time::{Duration, Instant};
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let g = pb.family().min_norm_guess().unwrap();
    let cands: Vec<f64> = (0..19)
        .flat_map(|k| g.iter().map(move |v| v + 0.01 * k as f64))
        .collect();
    for path in [Path::Generic, Path::Hand, Path::Lanes, Path::Affine] {
        let scorer = Scorer::new(&pb, path).unwrap();
        let mut all = vec![Score::DIVERGED; 19];
        scorer
            .score_batch(TubeShape::Hyperbox, 1e3, &cands, &mut all)
            .unwrap();
        let mut s = vec![Score::DIVERGED; 19];
        let n = scorer
            .score_batch_until(TubeShape::Hyperbox, 1e3, &cands, &mut s, None)
            .unwrap();
        assert_eq!((n, &s), (19, &all), "{path}");
        let past = Instant::now() - Duration::from_millis(1);
        let n = scorer
            .score_batch_until(TubeShape::Hyperbox, 1e3, &cands, &mut s, Some(past))
            .unwrap();
        assert_eq!(n, 0, "{path}");
        assert!(s.iter().all(|s| *s == Score::DIVERGED), "{path}");
    }
}

/// A time budget cuts the iteration in progress: the run ends soon after it (here, with 1 µs,
/// before or within the first iteration, depending on how fast the machine reaches it),
/// counting only the rollouts it made, with a plan.
#[test]
fn a_time_budget_cuts_the_iteration_in_progress() {
    use std::time::Duration;
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let mut p = Planner::new(
        &pb,
        PlannerConfig {
            samples: 256,
            max_iterations: 0,
            time_budget: Some(Duration::from_micros(1)),
            ..small_cfg()
        },
    )
    .unwrap();
    let plan = p.optimise(&mut NoObserver).unwrap();
    assert_eq!(plan.stop, planner::StopReason::Time);
    assert!(plan.iterations <= 1, "{}", plan.iterations);
    assert!(plan.rollouts < 256, "{}", plan.rollouts);
    // a deadline already past: no iteration at all, and still a (re-checked) plan
    let mut p = Planner::new(&pb, small_cfg()).unwrap();
    p.set_deadline(Some(std::time::Instant::now()));
    let plan = p.optimise(&mut NoObserver).unwrap();
    assert_eq!(
        (plan.stop, plan.iterations, plan.rollouts),
        (planner::StopReason::Time, 0, 0)
    );
    assert!(plan.score.objective.is_finite());
}

#[test]
fn an_interrupt_stops_at_the_next_iteration_with_the_best_plan_so_far() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let mut p = Planner::new(&pb, small_cfg()).unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    p.set_interrupt(flag.clone());
    let mut obs = |v: &IterationView<'_>| {
        if v.stats.iteration == 4 {
            flag.store(true, Ordering::Relaxed);
        }
    };
    let plan = p.optimise(&mut obs).unwrap();
    assert_eq!(plan.stop, planner::StopReason::Interrupted);
    assert_eq!(plan.iterations, 5);
    assert_eq!(plan.history.len(), 5);
    assert!(plan.score.objective.is_finite());
}

#[test]
fn a_coarse_warm_up_hands_over_its_search_and_the_plan_is_scored_on_the_fine_grid() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let coarse = pb.coarsened(4).unwrap();
    assert_eq!(coarse.grid().samples, 251);
    assert_eq!(coarse.tube_skip(), 1);
    let mut p = Planner::with_warmup(&pb, &coarse, 30, small_cfg()).unwrap();
    let mut phases = Vec::new();
    let plan = {
        let mut obs = |v: &IterationView<'_>| phases.push(v.stats.best_objective);
        p.optimise(&mut obs).unwrap()
    };
    assert_eq!(plan.iterations, 60);
    assert!(plan.feasible);
    // the returned plan is re-evaluated independently on the paper's grid
    let ev = pb
        .evaluate(&plan.reference, &[TubeShape::Hyperbox])
        .unwrap();
    assert!(ev.margin_of(TubeShape::Hyperbox).unwrap() >= 0.0);
    assert!((ev.cost - plan.score.objective).abs() <= 1e-12 * ev.cost);
    // the warm-up's best is forgotten at the switch (iteration 29 -> 30)
    assert!(phases[28].is_finite());
    assert!(phases[29].is_infinite() || phases[29] != phases[28]);
    // and the warm-up moved the search: better than 30 fine iterations alone
    let alone = Planner::new(
        &pb,
        PlannerConfig {
            max_iterations: 30,
            ..small_cfg()
        },
    )
    .unwrap()
    .optimise(&mut NoObserver)
    .unwrap();
    assert!(plan.score.objective < alone.score.objective);
    // typed errors
    assert!(matches!(pb.coarsened(0), Err(Error::Zero { .. })));
    assert!(matches!(
        pb.coarsened(3),
        Err(Error::StepDoesNotDivideHorizon { .. })
    ));
    let other = mass::paper_problem(Integrator::Euler, 12).unwrap();
    assert!(matches!(
        Planner::with_warmup(&pb, &other, 10, small_cfg()),
        Err(Error::DimensionMismatch { .. })
    ));
}

#[test]
fn the_ur10e_default_path_plan_is_bit_identical_for_one_and_two_threads() {
    let pb = sensitivity_tubes::paper::ur::ur10e_problem(Integrator::Euler).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let cfg = PlannerConfig {
                    samples: 8,
                    max_iterations: 6,
                    ..small_cfg()
                };
                let mut p = Planner::new(&pb, cfg).unwrap();
                // the hand tangent on batches of lanes
                assert_eq!(p.path(), Path::Lanes);
                p.optimise(&mut NoObserver).unwrap()
            })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.free, b.free);
    assert_eq!(a.score, b.score);
}

#[test]
fn active_covariance_reaches_the_certified_mass_optimum_with_fewer_rollouts() {
    // the certified optimum of issue 3 (independent tools): 3.4265917e-9
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let run = |active, seed| {
        let cfg = PlannerConfig {
            active_covariance: active,
            seed,
            ..PlannerConfig::default()
        };
        Planner::new(&pb, cfg)
            .unwrap()
            .optimise(&mut NoObserver)
            .unwrap()
    };
    let (mut active, mut passive) = (0, 0);
    for seed in [0, 1] {
        for (on, total) in [(true, &mut active), (false, &mut passive)] {
            let plan = run(on, seed);
            assert!(plan.feasible);
            assert!(
                (plan.score.objective - 3.4265917e-9).abs() <= 1e-7 * 3.4265917e-9,
                "active {on}, seed {seed}: {}",
                plan.score.objective
            );
            assert_eq!(plan.stop, planner::StopReason::Stalled);
            *total += plan.rollouts;
        }
    }
    assert!(
        active < passive,
        "active {active} vs passive {passive} rollouts"
    );
}

#[test]
fn a_restart_starts_again_at_the_initial_guess_and_keeps_the_best_plan() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let guess = pb.family().min_norm_guess().unwrap();
    let n = guess.len();
    let cfg = PlannerConfig {
        // restart whenever the run has a feasible best and 5 iterations have passed
        restart_window: 5,
        restart_tolerance: 1e9,
        ..small_cfg()
    };
    let mut p = Planner::new(&pb, cfg).unwrap();
    let (mut at_guess, mut best_seen) = (0, f64::INFINITY);
    let mut obs = |v: &IterationView<'_>| {
        // candidate 0 is the unperturbed mean of the search distribution
        if v.candidates[..n] == guess[..] {
            at_guess += 1;
        }
        for s in v.scores.iter().filter(|s| s.feasible()) {
            best_seen = best_seen.min(s.objective);
        }
    };
    let plan = p.optimise(&mut obs).unwrap();
    assert!(plan.restarts >= 2, "{} restarts", plan.restarts);
    assert_eq!(at_guess, 1 + plan.restarts);
    assert!(plan.feasible);
    // the plan is re-scored on the generic path: the same up to round-off
    assert!((plan.score.objective - best_seen).abs() <= 1e-12 * best_seen);
    let bad = PlannerConfig {
        restart_tolerance: -1.0,
        ..small_cfg()
    };
    assert!(matches!(
        Planner::new(&pb, bad),
        Err(Error::OutOfRange { .. })
    ));
}

/// The mass with Gaussian parameters, `σ = 10 %` of the nominal, independent.
fn gaussian_mass() -> Problem<PointMass, 2> {
    let g = Uncertainty::gaussian([10.0, 5.0], [[1.0, 0.0], [0.0, 0.25]]).unwrap();
    mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .to_builder()
        .uncertainty(g)
        .build()
        .unwrap()
}

#[test]
fn gaussian_monte_carlo_draws_have_the_mean_and_covariance() {
    // a coarse grid keeps the kept draws small
    let pb = gaussian_mass().coarsened(20).unwrap();
    let r = pb
        .family()
        .curve(&pb.family().min_norm_guess().unwrap())
        .unwrap();
    let ev = pb.evaluate(&r, &[]).unwrap();
    let n = 4000;
    let rep = montecarlo::validate(
        pb.system(),
        &r,
        pb.grid(),
        &ev.trajectory,
        pb.uncertainty(),
        pb.symmetric_input_limits().unwrap(),
        &MonteCarlo {
            samples: n,
            shapes: vec![TubeShape::Ellipsoid],
            keep: n,
            seed: 3,
            ..MonteCarlo::default()
        },
    )
    .unwrap();
    assert_eq!((rep.draws, rep.vertices, rep.kept.len()), (n, 0, n));
    assert!(
        rep.shapes[0].paper_invalid.is_nan(),
        "no hyperbox, no paper rule"
    );
    let (mean, var) = ([10.0, 5.0], [1.0, 0.25]);
    let nf = n as f64;
    let m: [f64; 2] = std::array::from_fn(|j| rep.kept.iter().map(|d| d.p[j]).sum::<f64>() / nf);
    let c = |i: usize, j: usize| {
        rep.kept
            .iter()
            .map(|d| (d.p[i] - m[i]) * (d.p[j] - m[j]))
            .sum::<f64>()
            / (nf - 1.0)
    };
    for j in 0..2 {
        // 5 standard errors of the mean and of the variance (σ² √(2/n))
        assert!(
            (m[j] - mean[j]).abs() < 5.0 * (var[j] / nf).sqrt(),
            "mean {j}"
        );
        assert!(
            (c(j, j) - var[j]).abs() < 5.0 * var[j] * (2.0 / nf).sqrt(),
            "var {j}"
        );
    }
    assert!(
        c(0, 1).abs() < 5.0 * (var[0] * var[1] / nf).sqrt(),
        "independent"
    );
    // the chance-constraint part: the per-constraint tube of ε = 0.05 by default
    let g = rep.gaussian.unwrap();
    assert_eq!(g.target_rate, 0.05);
    assert!((g.z - 1.6448536269514722).abs() < 1e-13);
    let (lo, hi) = montecarlo::binomial_interval(n as u64, 0.05, 0.99).unwrap();
    assert_eq!((g.ci_low, g.ci_high), (lo as f64 / nf, hi as f64 / nf));
    assert!(g.ci_low < 0.05 && 0.05 < g.ci_high);
    assert_eq!(g.empirical_rate, g.violations as f64 / nf);
    assert!(g.any_violation_rate >= g.empirical_rate);
    // a box uncertainty has no Gaussian part
    let bx = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .coarsened(20)
        .unwrap();
    let ev = bx.evaluate(&r, &[]).unwrap();
    let rep = montecarlo::validate(
        bx.system(),
        &r,
        bx.grid(),
        &ev.trajectory,
        bx.uncertainty(),
        bx.symmetric_input_limits().unwrap(),
        &MonteCarlo {
            samples: 10,
            ..MonteCarlo::default()
        },
    )
    .unwrap();
    assert!(rep.gaussian.is_none() && rep.vertices == 4);
}

#[test]
fn binomial_interval_matches_a_direct_sum() {
    // Binomial(200, 0.05): smallest k with F(k) ≥ 0.005 and with F(k) ≥ 0.995
    let (n, p) = (200u64, 0.05f64);
    let mut cdf = Vec::new();
    let mut acc = 0.0;
    let mut pk = (1.0 - p).powi(n as i32);
    for k in 0..=n {
        acc += pk;
        cdf.push(acc);
        pk *= (n - k) as f64 / (k + 1) as f64 * p / (1.0 - p);
    }
    let first = |q: f64| cdf.iter().position(|&f| f >= q).unwrap() as u64;
    assert_eq!(
        montecarlo::binomial_interval(n, p, 0.99).unwrap(),
        (first(0.005), first(0.995))
    );
    assert!(matches!(
        montecarlo::binomial_interval(0, p, 0.99),
        Err(Error::Zero { .. })
    ));
    assert!(matches!(
        montecarlo::binomial_interval(n, 1.0, 0.99),
        Err(Error::OutOfRange { .. })
    ));
}

#[test]
fn a_gaussian_plan_is_constrained_by_its_chance_tube() {
    let pb = gaussian_mass();
    // the worst-case default shape of the planner is refused for a Gaussian
    assert!(matches!(
        Planner::new(&pb, small_cfg()).err().unwrap(),
        Error::Unsupported { .. }
    ));
    let chance = TubeShape::chance(0.05).unwrap();
    let plan = Planner::new(
        &pb,
        PlannerConfig {
            shape: chance,
            ..small_cfg()
        },
    )
    .unwrap()
    .optimise(&mut NoObserver)
    .unwrap();
    assert!(plan.feasible);
    let ev = pb.evaluate(&plan.reference, &[chance]).unwrap();
    assert!(ev.margin_of(chance).unwrap() >= 0.0);
    assert!((ev.cost - plan.score.objective).abs() <= 1e-12 * ev.cost);
    let limits = pb.symmetric_input_limits().unwrap();
    let rep = montecarlo::validate(
        pb.system(),
        &plan.reference,
        pb.grid(),
        &ev.trajectory,
        pb.uncertainty(),
        limits,
        &MonteCarlo {
            samples: 400,
            shapes: vec![chance],
            tube_skip: pb.tube_skip(),
            chance_tube: Some(chance),
            ..MonteCarlo::default()
        },
    )
    .unwrap();
    let g = rep.gaussian.unwrap();
    // the most active constraint is the one of the nominal plan with the least margin
    let th = &ev.trajectory.theta[g.active_sample * 3 + g.active_input];
    let u = ev.trajectory.u[g.active_sample * 3 + g.active_input];
    let sigma = pb.uncertainty().radius(TubeShape::Ellipsoid, th);
    assert!((g.active_sigma - sigma).abs() <= 1e-15 * sigma);
    let m = limits[g.active_input] - (u.abs() + g.z * sigma);
    assert_eq!(g.active_margin, m);
    assert!((m - ev.margin_of(chance).unwrap()).abs() < 1e-12);
    assert!(
        g.predicted_rate <= 0.05 + 1e-9,
        "feasible: at most ε predicted"
    );
    // 400 draws: the count is within 5 standard deviations of the linearised prediction
    let sd = (g.predicted_rate * (1.0 - g.predicted_rate) / 400.0).sqrt();
    assert!(
        (g.empirical_rate - g.predicted_rate).abs() <= 5.0 * sd + 2.5e-3,
        "{} vs predicted {}",
        g.empirical_rate,
        g.predicted_rate
    );
}
