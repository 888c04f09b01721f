//! The receding-horizon loop and its harness, checked against the full-horizon rollout they
//! cut into pieces.

use sensitivity_tubes::eval::harness::{self, Disturbance, HarnessConfig, Mode, PlantSet};
use sensitivity_tubes::online::{
    self, Constraints, CycleStart, MpcSettings, Schedule, StartAt, cycle_problem,
};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::planner::PlannerConfig;
use sensitivity_tubes::{Integrator, Reference, TubeShape, rollout};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-12)
}

#[test]
fn a_started_rollout_is_the_tail_of_the_full_one_and_carries_its_sensitivity() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let reference = mass::paper_solution(&mass::RES_SQ).unwrap();
    let full = rollout(pb.system(), &reference, pb.grid()).unwrap();
    let k = 400; // t = 2 s
    let t0 = pb.grid().time(k);
    let schedule = Schedule::new(reference.clone());
    let x0 = full.x_at(k).to_vec();
    // carried sensitivity: the same Π from t0 on
    let pi0: Vec<f64> = full.pi_at(k).iter().flatten().copied().collect();
    let cp = cycle_problem(
        &pb,
        Constraints::Tube,
        &schedule,
        CycleStart {
            t_switch: t0,
            t_end: 5.0,
            x0: &x0,
            xi0: &[],
            pi0,
        },
    )
    .unwrap();
    let tail = reference.tail(t0).unwrap();
    let free = cp.family().free_of(&tail).unwrap();
    let curve = cp.family().curve(&free).unwrap();
    let part = rollout(cp.system(), &curve, cp.grid()).unwrap();
    assert_eq!(part.len(), full.len() - k);
    for i in 0..part.len() {
        for (a, b) in part.x_at(i).iter().zip(full.x_at(k + i)) {
            assert!(
                (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                "x at {i}: {a} vs {b}"
            );
        }
        for (ra, rb) in part.pi_at(i).iter().zip(full.pi_at(k + i)) {
            for (a, b) in ra.iter().zip(rb) {
                assert!(
                    (a - b).abs() < 1e-9 * (1.0 + b.abs()),
                    "Π at {i}: {a} vs {b}"
                );
            }
        }
    }
    // Π = 0 at the switch (the default): the states are the same, Π starts from zero
    let cp0 = cycle_problem(
        &pb,
        Constraints::Tube,
        &schedule,
        CycleStart {
            t_switch: t0,
            t_end: 5.0,
            x0: &x0,
            xi0: &[],
            pi0: Vec::new(),
        },
    )
    .unwrap();
    let part0 = rollout(cp0.system(), &curve, cp0.grid()).unwrap();
    assert!(part0.pi_at(0).iter().flatten().all(|v| *v == 0.0));
    for (a, b) in part0.x.iter().zip(&part.x) {
        assert!(rel(*a, *b) < 1e-12);
    }
}

#[test]
fn a_cycle_continues_the_reference_in_force() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let reference = mass::paper_solution(&mass::RES_BOX).unwrap();
    let mut schedule = Schedule::new(reference.clone());
    let t0 = 1.25;
    let cp = cycle_problem(
        &pb,
        Constraints::Tube,
        &schedule,
        CycleStart {
            t_switch: t0,
            t_end: 5.0,
            x0: &[0.0; 6],
            xi0: &[],
            pi0: Vec::new(),
        },
    )
    .unwrap();
    let tail = reference.tail(t0).unwrap();
    let curve = cp
        .family()
        .curve(&cp.family().free_of(&tail).unwrap())
        .unwrap();
    // the warm start is the old reference on the remaining interval, exactly
    let (mut a, mut b) = ([0.0; 3], [0.0; 3]);
    let (mut da, mut db, mut dda, mut ddb) = ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
    for s in [0.0, 0.3, 1.7, 3.75] {
        curve.eval(s, &mut a, &mut da, &mut dda);
        reference.eval(t0 + s, &mut b, &mut db, &mut ddb);
        for j in 0..3 {
            assert!((a[j] - b[j]).abs() < 1e-9, "y at {s}");
            assert!((da[j] - db[j]).abs() < 1e-8, "dy at {s}");
            assert!((dda[j] - ddb[j]).abs() < 1e-7, "ddy at {s}");
        }
    }
    // the schedule switches to it without a jump in y, dy or ddy
    schedule.push(t0, curve).unwrap();
    let e = 1e-9;
    schedule.eval(t0 - e, &mut a, &mut da, &mut dda);
    schedule.eval(t0, &mut b, &mut db, &mut ddb);
    for j in 0..3 {
        assert!((a[j] - b[j]).abs() < 1e-6 && (da[j] - db[j]).abs() < 1e-6);
        assert!((dda[j] - ddb[j]).abs() < 1e-6);
    }
    assert!(schedule.push(0.0, reference.clone()).is_err());
    // a window [1, 2.5] rejoins the reference in force at its end: the piece over it is the
    // old curve there, exactly, and so are both ends of the window's family
    let mut sched = Schedule::new(reference.clone());
    let w = cycle_problem(
        &pb,
        Constraints::Tube,
        &sched,
        CycleStart {
            t_switch: 1.0,
            t_end: 2.5,
            x0: &[0.0; 6],
            xi0: &[],
            pi0: Vec::new(),
        },
    )
    .unwrap();
    assert!((w.grid().tf - 1.5).abs() < 1e-12);
    let piece = sched.piece(1.0, 2.5, pb.family().basis()).unwrap();
    let wc = w
        .family()
        .curve(&w.family().free_of(&piece).unwrap())
        .unwrap();
    for s in [0.0, 0.4, 1.1, 1.5] {
        wc.eval(s, &mut a, &mut da, &mut dda);
        reference.eval(1.0 + s, &mut b, &mut db, &mut ddb);
        for j in 0..3 {
            assert!(
                (a[j] - b[j]).abs() < 1e-9 && (da[j] - db[j]).abs() < 1e-8,
                "window at {s}"
            );
        }
    }
    let rest = sched.piece(2.5, 5.0, pb.family().basis()).unwrap();
    sched.push(1.0, wc).unwrap();
    sched.push(2.5, rest).unwrap();
    assert_eq!(sched.segments().len(), 3);
    // a piece across two segments is interpolated (here exactly: both are the same degree-8
    // polynomial)
    let across = sched.piece(2.0, 3.0, pb.family().basis()).unwrap();
    across.eval(0.7, &mut a, &mut da, &mut dda);
    reference.eval(2.7, &mut b, &mut db, &mut ddb);
    assert!((a[0] - b[0]).abs() < 1e-9, "{} vs {}", a[0], b[0]);
    // a new segment replaces those after it
    sched.push(2.0, reference.tail(2.0).unwrap()).unwrap();
    assert_eq!(sched.segments().len(), 3);
}

#[test]
fn the_nominal_mode_has_no_tube() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let nominal = online::nominal_problem(&pb).unwrap();
    let reference = mass::paper_solution(&mass::RES_SQ).unwrap();
    let ev = nominal
        .evaluate(&reference, &[TubeShape::Hyperbox])
        .unwrap();
    let peak = ev.trajectory.u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert_eq!(ev.max_abs_u_plus_radius(TubeShape::Hyperbox), peak);
    let robust = pb.evaluate(&reference, &[TubeShape::Hyperbox]).unwrap();
    assert!(robust.max_abs_u_plus_radius(TubeShape::Hyperbox) > peak);
}

#[test]
fn the_harness_is_deterministic_for_any_number_of_plant_threads() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let initial = mass::paper_solution(&mass::RES_SQ).unwrap();
    let plants = PlantSet::uniform(&pb, 2, 7).unwrap();
    assert_eq!(plants.len(), 2 + 4);
    let mut cfg = HarnessConfig {
        controller: MpcSettings {
            period: 1.0,
            planner: PlannerConfig {
                samples: 16,
                max_iterations: 2,
                sigma0: 0.05,
                ..PlannerConfig::default()
            },
            min_horizon: 1.0,
            window: None,
            constraints: Constraints::Tube,
            carry_sensitivity: false,
            back_off: vec![],
            back_off_lower: vec![],
            goal_states: vec![0, 1, 2],
            goal_weight: 0.0,
            guard_switch: false,
            deadline: None,
        },
        obstacles: vec![],
        disturbance: Disturbance {
            pulse: Some((1.5, 0.2, vec![0.0, 0.0, 2.0])),
            step: None,
            rate: None,
        },
        saturate: false,
        plant_threads: 1,
        keep_plans: false,
    };
    let one = harness::run_plants(&pb, Mode::Tube, &initial, &plants, &cfg, 3).unwrap();
    cfg.plant_threads = 2;
    let two = harness::run_plants(&pb, Mode::Tube, &initial, &plants, &cfg, 3).unwrap();
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.parameters, b.parameters);
        assert_eq!(a.u, b.u);
        assert_eq!(a.x, b.x);
        assert_eq!(a.cycles.len(), 4);
        for (c, d) in a.cycles.iter().zip(&b.cycles) {
            assert_eq!(
                (c.cost, c.feasible, c.rollouts),
                (d.cost, d.feasible, d.rollouts)
            );
        }
    }
    assert!(one[2].vertex && !one[1].vertex);
    let s = harness::summarise(&one, &cfg.controller, 0.0);
    assert_eq!(s.plants, 6);
    assert_eq!(s.cycles, 24);
    assert!(s.final_error.1 < 1e-2);
    // the offline mode replans never
    let off = harness::run_plants(&pb, Mode::Offline, &initial, &plants, &cfg, 3).unwrap();
    assert!(off.iter().all(|o| o.cycles.is_empty()));
    // a period that is not a multiple of the grid step is refused
    cfg.controller.period = 0.0123;
    assert!(harness::run_plants(&pb, Mode::Tube, &initial, &plants, &cfg, 3).is_err());
}

#[test]
fn start_at_forwards_the_inner_system() {
    use sensitivity_tubes::ClosedLoop;
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let s = StartAt {
        inner: *pb.system(),
        t0: 2.0,
        x0: vec![1.0; 6],
        xi0: vec![],
        pi0: vec![],
    };
    assert_eq!(s.dims(), pb.system().dims());
    assert!(s.affine_in_reference());
    assert!(sensitivity_tubes::closed_loop::has_hand_tangent(&s));
    let (mut x0, mut xi0) = (vec![0.0; 6], vec![]);
    s.initial_state(&mut x0, &mut xi0);
    assert_eq!(x0, vec![1.0; 6]);
}

/// `pulse_back_off` against brute force: the full closed loop of the harness, once with a
/// one-step force on z and once without, gives the response `g_k` of `u_z` to one step of
/// force; the worst pulse of `n` steps then changes `u_z` by the largest sum of `n`
/// consecutive `|g_k|`, and a constant pulse by no more.
#[test]
fn the_pulse_back_off_is_the_worst_response_of_the_full_closed_loop() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let reference = mass::paper_solution(&mass::RES_SQ).unwrap();
    let ts = pb.grid().ts;
    let p = [7.5, 6.25]; // a vertex of the paper's box
    let cfg = |pulse: Option<(f64, f64, Vec<f64>)>| HarnessConfig {
        controller: MpcSettings {
            period: 1.0,
            planner: PlannerConfig::default(),
            min_horizon: 1.0,
            window: None,
            constraints: Constraints::Tube,
            carry_sensitivity: false,
            back_off: vec![],
            back_off_lower: vec![],
            goal_states: vec![0, 1, 2],
            goal_weight: 0.0,
            guard_switch: false,
            deadline: None,
        },
        obstacles: vec![],
        disturbance: Disturbance {
            pulse,
            step: None,
            rate: None,
        },
        saturate: false,
        plant_threads: 1,
        keep_plans: false,
    };
    let run =
        |pulse| harness::run_plant(&pb, Mode::Offline, &reference, p, &cfg(pulse), 0).unwrap();
    let free = run(None);
    let start = 0.5 - 0.25 * ts;
    let one = run(Some((start, ts, vec![0.0, 0.0, 1.0])));
    let g: Vec<f64> = one
        .u
        .chunks(3)
        .zip(free.u.chunks(3))
        .map(|(a, b)| (a[2] - b[2]).abs())
        .collect();
    let n = 40; // 0.2 s
    let brute = g
        .windows(n)
        .map(|w| w.iter().sum::<f64>())
        .fold(0.0, f64::max);
    // the parameter set shrunk to the vertex
    let unc = sensitivity_tubes::Uncertainty::boxed(p, [1e-12, 1e-12]).unwrap();
    let bound =
        mass::pulse_back_off(pb.system(), &unc, 2.0, Some(n as f64 * ts), pb.grid()).unwrap();
    assert!(rel(bound, 2.0 * brute) < 1e-6, "{bound} vs {}", 2.0 * brute);
    // a constant 2 N pulse of 0.2 s stays within it and uses most of it
    let pulsed = run(Some((start, n as f64 * ts, vec![0.0, 0.0, 2.0])));
    let worst = pulsed
        .u
        .chunks(3)
        .zip(free.u.chunks(3))
        .map(|(a, b)| (a[2] - b[2]).abs())
        .fold(0.0, f64::max);
    assert!(
        worst <= bound * (1.0 + 1e-9) && worst > 0.5 * bound,
        "{worst} vs {bound}"
    );
    // over the whole box the bound is at least the vertex's, and it refuses bad input
    let boxed =
        mass::pulse_back_off(pb.system(), pb.uncertainty(), 2.0, Some(0.2), pb.grid()).unwrap();
    assert!(boxed >= bound * (1.0 - 1e-9));
    assert!(mass::pulse_back_off(pb.system(), pb.uncertainty(), -1.0, None, pb.grid()).is_err());
    assert!(
        mass::pulse_back_off(
            pb.system(),
            pb.uncertainty(),
            1.0,
            Some(f64::NAN),
            pb.grid()
        )
        .is_err()
    );
}

/// An input back-off moves the limits inwards, and refuses one that closes them, a negative
/// one and one of the wrong length.
#[test]
fn an_input_back_off_moves_the_limits_inwards() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let tight = pb.with_input_back_off(&[0.5, 0.0, 2.0]).unwrap();
    assert_eq!(tight.symmetric_input_limits().unwrap(), &[15.5, 16.0, 14.0]);
    assert!(pb.with_input_back_off(&[0.0, 0.0, 16.0]).is_err());
    assert!(pb.with_input_back_off(&[0.0, -1.0, 0.0]).is_err());
    assert!(pb.with_input_back_off(&[0.0; 2]).is_err());
}

/// Two cycles of a fixed 1.5 s window from different measured states, sensitivities and
/// boundaries: the second cycle's affine model rebased from the first scores as one built
/// afresh, and a rebase onto a problem the columns do not fit is refused.
#[test]
fn a_rebased_affine_model_scores_as_a_fresh_one() {
    use sensitivity_tubes::scoring::{AffineModel, Path, Score, Scorer};
    use sensitivity_tubes::task::Goal;
    use sensitivity_tubes::{ClosedLoop, Error, Uncertainty};
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let reference = mass::paper_solution(&mass::RES_BOX).unwrap();
    let schedule = Schedule::new(reference.clone());
    let full = rollout(pb.system(), &reference, pb.grid()).unwrap();
    let goal = |cp: sensitivity_tubes::Problem<StartAt<_>, 2>| {
        let target = cp.family().boundaries().1.y.clone();
        cp.to_builder()
            .term(Goal {
                states: vec![0, 1, 2],
                target,
                weight: 1.0,
            })
            .build()
            .unwrap()
    };
    let cycle = |k: usize, dx: f64| {
        let t0 = pb.grid().time(k);
        let mut x0 = full.x_at(k).to_vec();
        x0[2] += dx;
        let pi0: Vec<f64> = full.pi_at(k).iter().flatten().copied().collect();
        goal(
            cycle_problem(
                &pb,
                Constraints::Tube,
                &schedule,
                CycleStart {
                    t_switch: t0,
                    t_end: t0 + 1.5,
                    x0: &x0,
                    xi0: &[],
                    pi0,
                },
            )
            .unwrap(),
        )
    };
    let (first, second) = (cycle(200, 0.0), cycle(300, 0.01));
    let m1 = AffineModel::new(&first).unwrap();
    // the rebase that `Scorer::reusing` scores with (it builds afresh only when this fails)
    assert!(m1.rebase(&second).is_ok());
    let rebased = Scorer::reusing(&second, Path::Affine, Some(&m1)).unwrap();
    let fresh = Scorer::new(&second, Path::Affine).unwrap();
    let n = second.family().n_free();
    let base = second.family().min_norm_guess().unwrap();
    let cand: Vec<f64> = (0..24)
        .flat_map(|c| {
            base.iter()
                .enumerate()
                .map(move |(j, v)| v + 0.2 * (((c * 5 + j * 3) % 7) as f64 - 3.0) / 3.0)
                .collect::<Vec<_>>()
        })
        .collect();
    let mut a = vec![Score::DIVERGED; cand.len() / n];
    let mut b = a.clone();
    rebased
        .score_batch(TubeShape::Hyperbox, 1e3, &cand, &mut a)
        .unwrap();
    fresh
        .score_batch(TubeShape::Hyperbox, 1e3, &cand, &mut b)
        .unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert!(rel(x.objective, y.objective) < 1e-10, "{x:?} vs {y:?}");
        assert!(
            (x.violation - y.violation).abs() <= 1e-10 * y.violation.max(1e-3),
            "{x:?} vs {y:?}"
        );
    }
    assert!(b.iter().any(|s| s.violation > 0.0) || b.iter().all(|s| s.feasible()));
    // a shorter window: other sizes
    let t0 = pb.grid().time(300);
    let short = cycle_problem(
        &pb,
        Constraints::Tube,
        &schedule,
        CycleStart {
            t_switch: t0,
            t_end: t0 + 1.0,
            x0: full.x_at(300),
            xi0: &[],
            pi0: vec![],
        },
    )
    .unwrap();
    assert!(matches!(
        m1.rebase(&goal(short)),
        Err(Error::DimensionMismatch { .. })
    ));
    // another parameter box: the same sizes, but the tube columns no longer fit
    let narrow = second
        .to_builder()
        .uncertainty(Uncertainty::relative(pb.system().nominal(), 0.1).unwrap())
        .build()
        .unwrap();
    assert!(matches!(m1.rebase(&narrow), Err(Error::NotAffine { .. })));
}

/// The controller on its own, as a robot calls it: bad measurements are refused with typed
/// errors, and no cycle starts once less than the minimum horizon remains.
#[test]
fn the_controller_refuses_bad_measurements_and_stops_near_the_end() {
    use sensitivity_tubes::Error;
    use sensitivity_tubes::online::Mpc;
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let initial = mass::paper_solution(&mass::RES_SQ).unwrap();
    let settings = MpcSettings {
        period: 0.1,
        planner: MpcSettings::cycle_planner(8, 1, 0.05),
        min_horizon: 1.0,
        window: Some(1.5),
        constraints: Constraints::Tube,
        carry_sensitivity: true,
        back_off: vec![],
        back_off_lower: vec![],
        goal_states: vec![0, 1, 2],
        goal_weight: 1.0,
        guard_switch: true,
        deadline: None,
    };
    let mut mpc = Mpc::new(&pb, settings.clone(), &initial, 0).unwrap();
    let x = vec![0.0; 6];
    assert!(matches!(
        mpc.replan(0.0, &x[..5], &[]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        mpc.replan(0.0012, &x, &[]),
        Err(Error::OutOfRange { .. })
    ));
    // carrying the sensitivity, cycles run every period from t = 0
    assert!(matches!(
        mpc.replan(0.5, &x, &[]),
        Err(Error::OutOfRange { .. })
    ));
    assert_eq!(mpc.cycles(), 0);
    // less than min_horizon after the switch: nothing to plan
    let mut late = Mpc::new(
        &pb,
        MpcSettings {
            carry_sensitivity: false,
            ..settings.clone()
        },
        &initial,
        0,
    )
    .unwrap();
    let tf = pb.grid().tf;
    assert!(late.replan(tf - 1.0, &x, &[]).unwrap().is_none());
    assert_eq!(late.reference().segments().len(), 1);
    // settings the problem refuses
    let bad = |s: MpcSettings| Mpc::new(&pb, s, &initial, 0).is_err();
    assert!(bad(MpcSettings {
        period: 0.0123,
        ..settings.clone()
    }));
    assert!(bad(MpcSettings {
        goal_states: vec![0, 1, 9],
        ..settings.clone()
    }));
    assert!(bad(MpcSettings {
        goal_weight: -1.0,
        ..settings.clone()
    }));
    for d in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(bad(MpcSettings {
            deadline: Some(d),
            ..settings.clone()
        }));
    }
}

/// Deadline mode: a cycle with no time left keeps the reference in force without planning
/// (and says so), one with time plans as many iterations as fit, with no iteration cap.
#[test]
fn a_cycle_in_deadline_mode_plans_while_there_is_time_and_else_keeps_the_reference() {
    use sensitivity_tubes::online::Mpc;
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let initial = mass::paper_solution(&mass::RES_SQ).unwrap();
    let settings = |deadline: f64| MpcSettings {
        period: 0.1,
        planner: MpcSettings::cycle_planner(16, 0, 0.05),
        min_horizon: 1.0,
        window: Some(1.5),
        constraints: Constraints::Tube,
        carry_sensitivity: false,
        back_off: vec![],
        back_off_lower: vec![],
        goal_states: vec![0, 1, 2],
        goal_weight: 1.0,
        guard_switch: true,
        deadline: Some(deadline),
    };
    let x = vec![0.0; 6];
    let mut none = Mpc::new(&pb, settings(1e-9), &initial, 0).unwrap();
    let c = none.replan(0.5, &x, &[]).unwrap().unwrap();
    assert_eq!(c.stats.rollouts, 0);
    assert!(c.stats.kept_previous && !c.stats.feasible);
    assert!(c.stats.deadline_missed);
    assert_eq!(none.reference().segments().len(), 1);
    // a second is many iterations of 16 candidates (an iteration cap of 0: none)
    let mut some = Mpc::new(&pb, settings(1.0), &initial, 0).unwrap();
    let c = some.replan(0.5, &x, &[]).unwrap().unwrap();
    assert!(c.stats.rollouts > 16, "{}", c.stats.rollouts);
}
