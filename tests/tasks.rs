//! The task layer: every built-in term scored on every fast path that supports it agrees
//! with the generic path; the obstacle distance agrees with brute force; a user's closure
//! term works like a built-in; the planner's step loop gives what optimise gives; a goal
//! scores as its closure bit for bit. (That the goal keeps the one-pass input fold, and that
//! the switch guard's score on the hand tangent is the AD one, are unit tests of the crate's
//! `scoring` module: both are internal.)

use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::{
    IterationView, NoObserver, Observer, PlanResult, Planner, PlannerConfig,
};
use sensitivity_tubes::scoring::{Path, Score, Scorer};
use sensitivity_tubes::task::{
    Channels, Effort, Goal, InputLimits, Obstacle, Obstacles, Smoothness, StateLimits, TaskTerm,
    TerminalView, TubePeak, ViaPoint, at_end, per_sample,
};
use sensitivity_tubes::{Integrator, Problem, TubeShape, robots::point_mass::PointMass};

fn candidates(pb: &Problem<PointMass, 2>, k: usize) -> Vec<f64> {
    let g = pb.family().min_norm_guess().unwrap();
    (0..k)
        .flat_map(|c| {
            g.iter()
                .enumerate()
                .map(move |(j, v)| v + 0.15 * (((c * 7 + j * 3) % 11) as f64 - 5.0) / 5.0)
                .collect::<Vec<_>>()
        })
        .collect()
}

fn scores(
    pb: &Problem<PointMass, 2>,
    path: Path,
    cand: &[f64],
    shape: TubeShape,
) -> (Vec<Score>, Path, bool) {
    let mut s = Scorer::new(pb, path).unwrap();
    // the affine path's broad phases centred away from its base point: scores do not move
    let n = pb.family().n_free();
    s.set_pivot(&cand[2 * n..3 * n]).unwrap();
    let mut out = vec![Score::DIVERGED; cand.len() / pb.family().n_free()];
    s.score_batch(shape, 1e3, cand, &mut out).unwrap();
    (out, s.path(), s.fallback().is_some())
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1e-300)
}

fn assert_agree(pb: &Problem<PointMass, 2>, path: Path, shape: TubeShape) -> (Path, bool) {
    let cand = candidates(pb, 19);
    let (generic, _, _) = scores(pb, Path::Generic, &cand, shape);
    let (fast, used, fell) = scores(pb, path, &cand, shape);
    for (g, f) in generic.iter().zip(&fast) {
        assert!(
            close(g.objective, f.objective),
            "{path:?}: objective {} vs {}",
            g.objective,
            f.objective
        );
        assert!(
            close(g.violation, f.violation),
            "{path:?}: violation {} vs {}",
            g.violation,
            f.violation
        );
    }
    // the candidates cover both feasible and infeasible cases
    assert!(generic.iter().any(|s| s.violation > 0.0));
    (used, fell)
}

#[test]
fn every_fast_path_agrees_with_generic_on_every_builtin_it_supports() {
    let base = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let spheres = Obstacles::new(
        [0, 1, 2],
        vec![
            Obstacle::Sphere {
                center: [0.33, 1.0, -0.33],
                radius: 0.3,
            },
            Obstacle::Aabb {
                min: [0.5, 1.8, -0.9],
                max: [0.9, 2.2, -0.5],
            },
        ],
    );
    // spheres only: the affine path's sample-level broad phase skips the samples far away
    let balls = Obstacles::new(
        [0, 1, 2],
        vec![
            Obstacle::Sphere {
                center: [0.33, 1.0, -0.33],
                radius: 0.3,
            },
            Obstacle::Sphere {
                center: [0.67, 2.0, -0.67],
                radius: 0.2,
            },
            Obstacle::Sphere {
                center: [3.0, 0.0, 2.0],
                radius: 0.5,
            },
        ],
    );
    let floor = per_sample("floor", Channels::states([2]), |s| {
        (0.0, (s.x_radius[2] - s.x[2] - 1.05).max(0.0))
    });
    let state_limits = StateLimits::symmetric(vec![1.2, 3.1, 1.1, 1.0, 1.5, 0.6]).unwrap();
    let goal = Goal {
        states: vec![0, 1],
        target: vec![1.0, 3.0],
        weight: 2.0,
    };
    // terms the affine path scores: it must agree exactly where it is used
    let affine_tasks: Vec<Vec<TaskTerm<2>>> = vec![
        vec![state_limits.clone().into()],
        vec![TubePeak.into()],
        vec![TubePeak.into(), state_limits.clone().into()],
        vec![spheres.clone().into()],
        vec![spheres.clone().into(), state_limits.clone().into()],
        vec![Effort { weight: 1e-3 }.into(), spheres.clone().into()],
        vec![balls.clone().into()],
        vec![balls.into(), state_limits.clone().into()],
        vec![goal.clone().into()],
        vec![
            goal.into(),
            Effort { weight: 1e-3 }.into(),
            spheres.clone().into(),
        ],
    ];
    for extra in affine_tasks {
        let mut b = base.to_builder();
        for t in extra {
            b = b.term(t);
        }
        let pb = b.build().unwrap();
        for path in [Path::Affine, Path::Hand, Path::Lanes] {
            let (used, fell) = assert_agree(&pb, path, TubeShape::Hyperbox);
            assert_eq!((used, fell), (path, false));
        }
        for path in [Path::Affine, Path::Lanes] {
            assert_agree(&pb, path, TubeShape::Superquadric { k: 50.0 });
        }
    }
    // terms only the rollout paths score: affine falls back (to lanes) and says why
    let rollout_tasks: Vec<TaskTerm<2>> = vec![
        ViaPoint {
            time: 2.5,
            states: vec![0, 2],
            target: vec![0.5, -0.2],
            weight: 1.0,
        }
        .into(),
        Smoothness { weight: 1e-2 }.into(),
        InputLimits::new(vec![-10.0, -16.0, -12.0], vec![16.0, 14.0, 16.0])
            .unwrap()
            .into(),
        TaskTerm::custom(floor),
    ];
    for t in rollout_tasks {
        let pb = base.to_builder().set(t.clone()).build().unwrap();
        for path in [Path::Hand, Path::Lanes] {
            assert_eq!(
                assert_agree(&pb, path, TubeShape::Hyperbox),
                (path, false),
                "{t:?}"
            );
        }
        assert_eq!(
            assert_agree(&pb, Path::Affine, TubeShape::Hyperbox),
            (Path::Lanes, true)
        );
        let auto = Scorer::new(&pb, Path::Auto).unwrap();
        assert_eq!(auto.path(), Path::Lanes);
        assert!(
            auto.fallback().unwrap().contains(t.name()),
            "{:?}",
            auto.fallback()
        );
    }
}

/// A goal beside the paper's input limits keeps the one-pass input fold (it adds nothing per
/// sample; the unit test `scoring::tally::tests` checks that the fold applies): the same
/// scores, bit for bit, as the same cost written as a user's terminal closure, which sends
/// every sample through the per-term tally.
#[test]
fn a_goal_keeps_the_input_fold_and_scores_as_its_closure() {
    let base = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let (states, target, weight) = (vec![0usize, 1], vec![1.0, 3.0], 2.0);
    let folded = base
        .to_builder()
        .term(Goal {
            states: states.clone(),
            target: target.clone(),
            weight,
        })
        .build()
        .unwrap();
    let closure = base
        .to_builder()
        .term(TaskTerm::custom(at_end(
            "goal as a closure",
            move |v: &TerminalView<'_, 2>| {
                let e: f64 = states
                    .iter()
                    .zip(&target)
                    .map(|(&s, g)| (v.x[s] - g) * (v.x[s] - g))
                    .sum();
                (weight * e, 0.0)
            },
        )))
        .build()
        .unwrap();
    let cand = candidates(&base, 19);
    for path in [Path::Generic, Path::Hand, Path::Lanes] {
        let (a, used, _) = scores(&folded, path, &cand, TubeShape::Hyperbox);
        let (b, _, _) = scores(&closure, path, &cand, TubeShape::Hyperbox);
        assert_eq!(used, path);
        for (a, b) in a.iter().zip(&b) {
            assert_eq!(a.objective.to_bits(), b.objective.to_bits(), "{path:?}");
            assert_eq!(a.violation.to_bits(), b.violation.to_bits(), "{path:?}");
        }
    }
}

/// Brute force: the distance from the sphere's centre to the nearest point of the box, over a
/// fine grid of the box (separated cases), and overlap by sampling (overlapping cases).
#[test]
fn obstacle_distance_matches_brute_force() {
    let cases = [
        ([0.0, 0.0, 0.0], [0.1, 0.2, 0.05]),
        ([0.4, -0.3, 0.2], [0.05, 0.05, 0.3]),
        ([1.0, 1.0, 1.0], [0.3, 0.01, 0.2]),
    ];
    let obstacles = [
        Obstacle::Sphere {
            center: [0.6, 0.2, -0.1],
            radius: 0.25,
        },
        Obstacle::Sphere {
            center: [0.1, 0.1, 0.0],
            radius: 0.05,
        },
        Obstacle::Aabb {
            min: [0.3, 0.5, -0.2],
            max: [0.8, 0.9, 0.4],
        },
        Obstacle::Aabb {
            min: [-0.05, -0.05, -0.05],
            max: [0.05, 0.05, 0.05],
        },
        Obstacle::Cylinder {
            center: [0.6, 0.2],
            radius: 0.25,
        },
        Obstacle::Cylinder {
            center: [0.1, 0.1],
            radius: 0.05,
        },
        Obstacle::Cylinder {
            center: [1.2, 1.05],
            radius: 0.1,
        },
    ];
    let n = 40;
    for (p, a) in cases {
        for o in obstacles {
            let d = o.signed_distance(&p, &a);
            // the broad phase never calls apart what is not
            for clearance in [0.0, 0.05] {
                if o.clearly_apart(&p, &a, clearance) {
                    assert!(d > clearance, "{o:?} at {p:?}: apart but d = {d}");
                }
            }
            // points of the box on a grid
            let mut best = f64::INFINITY;
            let mut inside = false;
            for i in 0..=n {
                for j in 0..=n {
                    for k in 0..=n {
                        let x = [
                            p[0] - a[0] + 2.0 * a[0] * i as f64 / n as f64,
                            p[1] - a[1] + 2.0 * a[1] * j as f64 / n as f64,
                            p[2] - a[2] + 2.0 * a[2] * k as f64 / n as f64,
                        ];
                        let dist = match o {
                            Obstacle::Sphere { center, radius } => {
                                let r: f64 = (0..3).map(|q| (x[q] - center[q]).powi(2)).sum();
                                r.sqrt() - radius
                            }
                            Obstacle::Cylinder { center, radius } => {
                                let r: f64 = (0..2).map(|q| (x[q] - center[q]).powi(2)).sum();
                                r.sqrt() - radius
                            }
                            Obstacle::Aabb { min, max } => (0..3)
                                .map(|q| (min[q] - x[q]).max(x[q] - max[q]).max(0.0).powi(2))
                                .sum::<f64>()
                                .sqrt(),
                        };
                        let hit = match o {
                            Obstacle::Sphere { .. } | Obstacle::Cylinder { .. } => dist < 0.0,
                            Obstacle::Aabb { min, max } => {
                                (0..3).all(|q| x[q] > min[q] && x[q] < max[q])
                            }
                        };
                        inside |= hit;
                        best = best.min(dist);
                    }
                }
            }
            if d > 1e-9 {
                assert!(!inside, "{o:?} at {p:?}: d = {d} but sampled overlap");
                let cell = 2.0 * a.iter().fold(0.0f64, |m, v| m.max(*v)) / n as f64;
                assert!(
                    (best - d).abs() <= cell,
                    "{o:?} at {p:?}: d = {d}, brute force {best}"
                );
            } else if d < -1e-9 {
                assert!(inside, "{o:?} at {p:?}: d = {d} but no sampled overlap");
            }
        }
    }
}

#[test]
fn a_step_loop_gives_what_optimise_gives_and_observers_are_told_the_end() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let cfg = PlannerConfig {
        max_iterations: 120,
        restart_window: 30,
        ..PlannerConfig::default()
    };
    struct Count(usize, usize);
    impl Observer for Count {
        fn observe(&mut self, _: &IterationView<'_>) -> sensitivity_tubes::Result<()> {
            self.0 += 1;
            Ok(())
        }
        fn finish(&mut self, _: &PlanResult) -> sensitivity_tubes::Result<()> {
            self.1 += 1;
            Ok(())
        }
    }
    let (mut a, mut b) = (Count(0, 0), Count(0, 0));
    let whole = Planner::new(&pb, cfg.clone())
        .unwrap()
        .optimise(&mut (&mut a, &mut b))
        .unwrap();
    assert_eq!(
        (a.0, a.1, b.0, b.1),
        (whole.iterations, 1, whole.iterations, 1)
    );
    let mut p = Planner::new(&pb, cfg).unwrap();
    let stop = loop {
        if let Some(s) = p.stop_reason() {
            break s;
        }
        p.step(&mut NoObserver).unwrap();
    };
    let stepped = p.result(stop).unwrap();
    assert_eq!(stepped.free, whole.free);
    assert_eq!(stepped.score, whole.score);
    assert_eq!(
        (stepped.iterations, stepped.restarts, stepped.stop),
        (whole.iterations, whole.restarts, whole.stop)
    );
}

#[test]
fn a_failing_observer_stops_the_run_with_its_error() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    struct Fail;
    impl Observer for Fail {
        fn observe(&mut self, v: &IterationView<'_>) -> sensitivity_tubes::Result<()> {
            if v.stats.iteration == 3 {
                return Err(sensitivity_tubes::Error::Unsupported { what: "test" });
            }
            Ok(())
        }
    }
    let mut p = Planner::new(&pb, PlannerConfig::default()).unwrap();
    let e = p.optimise(&mut Fail).unwrap_err();
    assert_eq!(e, sensitivity_tubes::Error::Unsupported { what: "test" });
}
