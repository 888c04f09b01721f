//! Every fast scoring path against the generic AD path (the oracle): Π, Θ, the tube radii and
//! the score agree to 1e-12 relative, on the mass, the UR10e, the spring chain and a system
//! without the docs/DESIGN.md §9.5 structure (the PID pendulum, for which the fast paths refuse);
//! and every kind of task term (each built-in and a user's) on every path that scores it, with
//! one example per kind required by an exhaustive match (`examples`).

#![allow(clippy::needless_range_loop)]

mod common;

use common::{PidPendulum, candidates, pendulum_grid, pendulum_reference, rel_err};
use sensitivity_tubes::closed_loop::{Tangent, rollout_with};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::paper::ur::ur10e_problem;
use sensitivity_tubes::rbd::dh::{
    ChainData, forward_dynamics, forward_dynamics_mass_derivative, mass_regressor, rnea,
};
use sensitivity_tubes::robots::spring_chain;
use sensitivity_tubes::robots::ur::ur10e;
use sensitivity_tubes::scoring::{AffineModel, Path, Score, Scorer};
use sensitivity_tubes::task::{
    Channels, Effort, Goal, InputLimits, Obstacle, Obstacles, Smoothness, StateLimits, TermKind,
    TerminalKernel, TerminalView, TubePeak, ViaPoint, at_end, per_sample,
};
use sensitivity_tubes::{
    Boundary, ClosedLoop, CurveFamily, Dual, Error, Integrator, KernelNorm, Problem, Real,
    SplineBasis, TaskTerm, Trajectory, TubeShape, Uncertainty, rollout,
};

const TOL: f64 = 1e-12;

fn scores<Sys: ClosedLoop<NP>, const NP: usize>(
    pb: &Problem<Sys, NP>,
    path: Path,
    shape: TubeShape,
    cands: &[f64],
) -> Vec<Score> {
    let scorer = Scorer::new(pb, path).unwrap();
    assert_eq!(scorer.path(), path);
    let mut s = vec![Score::DIVERGED; cands.len() / pb.family().n_free()];
    scorer.score_batch(shape, 1e3, cands, &mut s).unwrap();
    s
}

/// Set uniform limits at the median hyperbox peak `max (|u| + α)` of the candidates (by the
/// generic path), so that about half of them are feasible.
fn median_limits<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    pb: &mut Problem<Sys, NP>,
    c: &[f64],
) {
    median_limits_for(pb, c, TubeShape::Hyperbox)
}

/// [`median_limits`] for the peak `max (|u| + α)` of tube `shape`.
fn median_limits_for<Sys: ClosedLoop<NP> + Clone, const NP: usize>(
    pb: &mut Problem<Sys, NP>,
    c: &[f64],
    shape: TubeShape,
) {
    let mut peaks: Vec<f64> = c
        .chunks(pb.family().n_free())
        .map(|f| {
            let e = pb
                .evaluate(&pb.family().curve(f).unwrap(), &[shape])
                .unwrap();
            e.max_abs_u_plus_radius(shape)
        })
        .collect();
    peaks.sort_by(f64::total_cmp);
    let nu = pb.system().dims().nu;
    // midway between two peaks, so no candidate sits on the limit itself
    let h = peaks.len() / 2;
    let limits = InputLimits::symmetric(vec![0.5 * (peaks[h - 1] + peaks[h]); nu]).unwrap();
    *pb = pb.to_builder().set(limits).build().unwrap();
}

/// Scores agree: the objective to `TOL` relative; the violation, a dimensionless sum of up to
/// `N n_u` relative excesses `(|u| + α − u_max)₊/u_max`, each a difference of numbers of order
/// 1, to `TOL` per term; the cost `ln J + μ v` accordingly; feasibility identical.
fn assert_scores_agree(a: &[Score], b: &[Score], terms: usize, what: &str) {
    let vtol = TOL * terms as f64;
    let mut infeasible = 0;
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x.objective - y.objective).abs() <= TOL * y.objective.abs(),
            "{what} candidate {i}: objective {} vs {}",
            x.objective,
            y.objective
        );
        assert!(
            (x.violation - y.violation).abs() <= vtol,
            "{what} candidate {i}: violation {} vs {}",
            x.violation,
            y.violation
        );
        assert_eq!(x.feasible(), y.feasible(), "{what} candidate {i}");
        assert!(
            (x.cost - y.cost).abs() <= TOL * y.objective.ln().abs() + 1e3 * vtol,
            "{what} candidate {i}: cost {} vs {}",
            x.cost,
            y.cost
        );
        infeasible += usize::from(!y.feasible());
    }
    // the candidate set exercises the penalty, not only the objective
    assert!(
        infeasible > 0 && infeasible < a.len(),
        "{what}: {infeasible} of {} infeasible",
        a.len()
    );
}

fn flat(rows: &[[f64; 2]]) -> Vec<f64> {
    rows.iter().flatten().copied().collect()
}

fn assert_trajectories_agree<const NP: usize>(a: &Trajectory<NP>, b: &Trajectory<NP>) {
    let f = |r: &[[f64; NP]]| r.iter().flatten().copied().collect::<Vec<f64>>();
    assert!(rel_err(&a.x, &b.x) <= TOL, "x {}", rel_err(&a.x, &b.x));
    assert!(rel_err(&a.u, &b.u) <= TOL, "u {}", rel_err(&a.u, &b.u));
    let (pa, pb) = (f(&a.pi), f(&b.pi));
    assert!(rel_err(&pa, &pb) <= TOL, "Pi {}", rel_err(&pa, &pb));
    let (ta, tb) = (f(&a.theta), f(&b.theta));
    assert!(rel_err(&ta, &tb) <= TOL, "Theta {}", rel_err(&ta, &tb));
    let (fa, fb) = (f(&a.pi_final), f(&b.pi_final));
    assert!(rel_err(&fa, &fb) <= TOL, "Pi(tf) {}", rel_err(&fa, &fb));
}

#[test]
fn hand_tangent_of_the_mass_equals_ad() {
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let pb = mass::paper_problem(integ, 9).unwrap();
        let r = mass::paper_solution(&mass::RES_SQ).unwrap();
        let ad = rollout(pb.system(), &r, pb.grid()).unwrap();
        let hand = rollout_with(pb.system(), &r, pb.grid(), Tangent::Hand).unwrap();
        assert_trajectories_agree(&hand, &ad);
        let mut pb = pb;
        let c = candidates(&pb, 24, 0.6, 1);
        median_limits(&mut pb, &c);
        let terms = 3 * pb.grid().samples;
        for shape in [TubeShape::Hyperbox, TubeShape::Ellipsoid] {
            let g = scores(&pb, Path::Generic, shape, &c);
            let h = scores(&pb, Path::Hand, shape, &c);
            assert_scores_agree(&h, &g, terms, "mass hand");
            // the batched hand tangent does each lane's arithmetic exactly as one at a time
            assert_eq!(scores(&pb, Path::Lanes, shape, &c), h, "mass lanes");
        }
    }
}

#[test]
fn hand_tangent_of_the_ur10e_equals_ad() {
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let mut pb = ur10e_problem(integ).unwrap();
        let c = candidates(&pb, 12, 0.4, 2);
        median_limits(&mut pb, &c);
        let free = &c[..pb.family().n_free()];
        let r = pb.family().curve(free).unwrap();
        let ad = rollout(pb.system(), &r, pb.grid()).unwrap();
        let hand = rollout_with(pb.system(), &r, pb.grid(), Tangent::Hand).unwrap();
        assert_trajectories_agree(&hand, &ad);
        let g = scores(&pb, Path::Generic, TubeShape::Hyperbox, &c);
        let h = scores(&pb, Path::Hand, TubeShape::Hyperbox, &c);
        assert_scores_agree(&h, &g, 6 * pb.grid().samples, "ur hand");
        // 12 candidates: full batches of lanes (2 or 4) and, with 5 per batch, a partial one
        let l = scores(&pb, Path::Lanes, TubeShape::Hyperbox, &c);
        assert_scores_agree(&l, &g, 6 * pb.grid().samples, "ur lanes");
        assert_eq!(l, h, "ur lanes bit for bit");
    }
}

#[test]
fn a_diverging_lane_scores_as_diverged_and_leaves_its_batch_alone() {
    let mut pb = ur10e_problem(Integrator::Euler).unwrap();
    let n = pb.family().n_free();
    let mut c = candidates(&pb, 10, 0.4, 5);
    median_limits(&mut pb, &c);
    c[2 * n + 1] = 1e200; // finite, but the rollout overflows
    c[6 * n + 4] = f64::NAN;
    let l = scores(&pb, Path::Lanes, TubeShape::Hyperbox, &c);
    let g = scores(&pb, Path::Generic, TubeShape::Hyperbox, &c);
    let h = scores(&pb, Path::Hand, TubeShape::Hyperbox, &c);
    for (i, ((x, y), z)) in l.iter().zip(&g).zip(&h).enumerate() {
        if i == 2 || i == 6 {
            assert_eq!(*x, Score::DIVERGED, "candidate {i}");
            assert_eq!(*y, Score::DIVERGED, "candidate {i}");
        } else {
            assert!(x.cost.is_finite(), "candidate {i}");
            assert_eq!(x, z, "candidate {i}");
            assert!((x.objective - y.objective).abs() <= TOL * y.objective);
        }
    }
}

#[test]
fn mass_regressor_and_acceleration_derivative_equal_ad() {
    let model = ur10e();
    let masses = model.masses::<6>().unwrap();
    let q = [0.3, -1.7, 1.9, -1.2, -1.4, 0.5];
    let qd = [0.8, -0.3, 0.6, 1.1, -0.9, 0.4];
    let qdd = [1.5, -2.0, 0.7, 3.0, -1.0, 2.2];
    let y = mass_regressor(&model, &mut ChainData::new(), &q, &qd, &qdd);
    // AD oracle: RNEA with the masses as dual variables
    let md: [Dual<6>; 6] = std::array::from_fn(|j| Dual::variable(masses[j], j));
    let c = |a: &[f64; 6]| a.map(Dual::<6>::cst);
    let tau = rnea(
        &model,
        &mut ChainData::new(),
        &c(&q),
        &c(&qd),
        &c(&qdd),
        &md,
    );
    let scale = y.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..6 {
        for j in 0..6 {
            assert!(
                (y[i][j] - tau[i].eps[j]).abs() <= TOL * scale,
                "Y[{i}][{j}]"
            );
        }
    }
    // ∂q̈/∂m at the forward dynamics' own acceleration
    let tau0 = rnea(&model, &mut ChainData::new(), &q, &qd, &qdd, &masses);
    let acc = forward_dynamics(
        &model,
        &mut ChainData::new(),
        &c(&q),
        &c(&qd),
        &c(&tau0),
        &md,
    );
    let d = forward_dynamics_mass_derivative(&model, &mut ChainData::new(), &q, &qd, &qdd, &masses)
        .unwrap();
    let scale = d.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..6 {
        for j in 0..6 {
            assert!(
                (d[i][j] - acc[i].eps[j]).abs() <= 1e-10 * scale,
                "dqdd/dm[{i}][{j}]"
            );
        }
    }
}

#[test]
fn superposition_equals_ad_on_the_mass() {
    for integ in [Integrator::Euler, Integrator::Rk4] {
        let mut pb = mass::paper_problem(integ, 9).unwrap();
        let c = candidates(&pb, 37, 0.6, 3); // not a multiple of the lane count
        median_limits(&mut pb, &c);
        let terms = 3 * pb.grid().samples;
        for shape in [TubeShape::Hyperbox, TubeShape::superquadric(50.0).unwrap()] {
            let g = scores(&pb, Path::Generic, shape, &c);
            let a = scores(&pb, Path::Affine, shape, &c);
            assert_scores_agree(&a, &g, terms, "mass affine");
        }
        // the input tube itself: u_i and the scaled rows a = W^½ Θᵀ e_c at every sample
        let model = AffineModel::new(&pb).unwrap();
        let free = &c[..pb.family().n_free()];
        let (rows, term) = model.outputs(free);
        let tr = rollout(pb.system(), &pb.family().curve(free).unwrap(), pb.grid()).unwrap();
        let hw = pb.uncertainty().half_width();
        let u: Vec<f64> = rows.iter().step_by(3).copied().collect();
        let a: Vec<f64> = tr
            .theta
            .iter()
            .flat_map(|t| [t[0] * hw[0], t[1] * hw[1]])
            .collect();
        let a_hat: Vec<f64> = rows
            .chunks(3)
            .flat_map(|r| [r[1], r[2]])
            .collect::<Vec<_>>();
        assert!(rel_err(&u, &tr.u) <= TOL);
        assert!(rel_err(&a_hat, &a) <= TOL, "{}", rel_err(&a_hat, &a));
        assert!(rel_err(&term, &flat(&tr.pi_final)) <= TOL);
    }
}

#[test]
fn superposition_equals_ad_on_a_coupled_chain_and_with_state_limits() {
    let mut pb = spring_chain::problem::<4>(Integrator::Euler, 0.005, 1.0).unwrap();
    let c = candidates(&pb, 16, 0.5, 4);
    median_limits(&mut pb, &c);
    let g = scores(&pb, Path::Generic, TubeShape::Hyperbox, &c);
    let a = scores(&pb, Path::Affine, TubeShape::Hyperbox, &c);
    assert_scores_agree(&a, &g, 4 * pb.grid().samples, "chain");
    // state limits and the tube-peak objective on the mass
    let mut pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .to_builder()
        .retain(|t| !matches!(t, TaskTerm::Kernel(_)))
        .term(TubePeak)
        .build()
        .unwrap();
    let c = candidates(&pb, 16, 0.6, 5);
    median_limits(&mut pb, &c);
    let limits: Vec<f64> = pb
        .symmetric_input_limits()
        .unwrap()
        .iter()
        .map(|l| l * 1.2)
        .collect();
    let pb = pb
        .to_builder()
        .set(InputLimits::symmetric(limits).unwrap())
        .term(
            StateLimits::symmetric(vec![f64::INFINITY, 3.1, f64::INFINITY, 1.2, 1.2, 1.2]).unwrap(),
        )
        .build()
        .unwrap();
    let g = scores(&pb, Path::Generic, TubeShape::Hyperbox, &c);
    let a = scores(&pb, Path::Affine, TubeShape::Hyperbox, &c);
    assert_scores_agree(&a, &g, 6 * pb.grid().samples, "peak");
}

#[test]
fn superposition_equals_ad_for_a_zonotope() {
    let mut pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .to_builder()
        .uncertainty(
            Uncertainty::zonotope([10.0, 5.0], vec![[2.0, 0.5], [-1.0, 1.0], [0.5, 0.2]]).unwrap(),
        )
        .set(TerminalKernel::new(KernelNorm::Spectral))
        .build()
        .unwrap();
    let c = candidates(&pb, 16, 0.6, 6);
    median_limits(&mut pb, &c);
    for shape in [TubeShape::Hyperbox, TubeShape::Ellipsoid] {
        let g = scores(&pb, Path::Generic, shape, &c);
        let a = scores(&pb, Path::Affine, shape, &c);
        assert_scores_agree(&a, &g, 3 * pb.grid().samples, "zonotope");
    }
}

#[test]
fn every_path_scores_the_chance_tubes_of_a_gaussian() {
    // correlated mass and friction, σ = 10 % of the nominal
    let gauss = Uncertainty::gaussian([10.0, 5.0], [[1.0, 0.2], [0.2, 0.25]]).unwrap();
    let mut pb = mass::paper_problem(Integrator::Euler, 9)
        .unwrap()
        .to_builder()
        .uncertainty(gauss)
        .build()
        .unwrap();
    let c = candidates(&pb, 19, 0.6, 7); // not a multiple of the lane count
    let terms = 3 * pb.grid().samples;
    for shape in [
        TubeShape::chance(0.05).unwrap(),
        TubeShape::chance_joint(0.05, 2).unwrap(),
        TubeShape::Ellipsoid,
    ] {
        median_limits_for(&mut pb, &c, shape);
        let g = scores(&pb, Path::Generic, shape, &c);
        let h = scores(&pb, Path::Hand, shape, &c);
        assert_scores_agree(&h, &g, terms, "gaussian hand");
        assert_eq!(scores(&pb, Path::Lanes, shape, &c), h, "gaussian lanes");
        let a = scores(&pb, Path::Affine, shape, &c);
        assert_scores_agree(&a, &g, terms, "gaussian affine");
    }
    // a worst-case tube of a Gaussian is refused on every path, and a chance tube of a box
    let box_pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    for path in [Path::Generic, Path::Hand, Path::Lanes, Path::Affine] {
        let mut s = vec![Score::DIVERGED; 19];
        for (pb, shape) in [
            (&pb, TubeShape::Hyperbox),
            (&pb, TubeShape::Superquadric { k: 50.0 }),
            (&box_pb, TubeShape::chance(0.05).unwrap()),
        ] {
            let r = Scorer::new(pb, path)
                .unwrap()
                .score_batch(shape, 1e3, &c, &mut s);
            assert!(
                matches!(r, Err(Error::Unsupported { .. })),
                "{path} {shape}"
            );
        }
    }
}

#[test]
fn fast_paths_refuse_systems_without_their_structure() {
    // the PID pendulum: nonlinear plant, integral state, no hand tangent
    let r = pendulum_reference();
    let grid = pendulum_grid(Integrator::Euler);
    let fam = CurveFamily::new(
        SplineBasis::new(8, 9).unwrap(),
        2.0,
        &Boundary::rest(&[0.0]),
        &Boundary::rest(&[1.2]),
    )
    .unwrap();
    let sys = PidPendulum::default();
    let pb = Problem::builder(
        sys,
        Uncertainty::relative(sys.nominal(), 0.2).unwrap(),
        grid,
        fam,
    )
    .term(TerminalKernel::new(KernelNorm::Frobenius))
    .term(InputLimits::symmetric(vec![40.0]).unwrap())
    .build()
    .unwrap();
    assert!(matches!(
        AffineModel::new(&pb),
        Err(Error::NotAffine { deviation }) if deviation > 1e-6
    ));
    assert!(matches!(
        rollout_with(pb.system(), &r, &grid, Tangent::Hand),
        Err(Error::Unsupported { .. })
    ));
    for path in [Path::Hand, Path::Lanes] {
        assert!(matches!(
            Scorer::new(&pb, path),
            Err(Error::Unsupported { .. })
        ));
    }
    assert_eq!(Scorer::new(&pb, Path::Auto).unwrap().path(), Path::Generic);
    // the UR10e is not affine in the reference: refused, and Auto picks its hand tangent on
    // lanes
    let ur = ur10e_problem(Integrator::Euler).unwrap();
    assert!(matches!(
        AffineModel::new(&ur),
        Err(Error::NotAffine { .. })
    ));
    assert_eq!(Scorer::new(&ur, Path::Auto).unwrap().path(), Path::Lanes);
    let m = mass::paper_problem(Integrator::Euler, 9).unwrap();
    assert_eq!(Scorer::new(&m, Path::Auto).unwrap().path(), Path::Affine);
}

#[test]
fn a_non_finite_candidate_scores_as_diverged_and_leaves_its_block_alone() {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let n = pb.family().n_free();
    let mut c = candidates(&pb, 8, 0.3, 7);
    c[3 * n + 2] = f64::NAN;
    c[5 * n] = f64::INFINITY;
    let a = scores(&pb, Path::Affine, TubeShape::Hyperbox, &c);
    let g = scores(&pb, Path::Generic, TubeShape::Hyperbox, &c);
    for (i, (x, y)) in a.iter().zip(&g).enumerate() {
        if i == 3 || i == 5 {
            assert_eq!(*x, Score::DIVERGED);
            assert_eq!(*y, Score::DIVERGED);
        } else {
            assert!(x.cost.is_finite());
            assert!((x.objective - y.objective).abs() <= TOL * y.objective);
        }
    }
}

/// Examples of every kind of task term on the mass (3 inputs, 6 states), each with whether the
/// affine path scores it. The match is exhaustive: a new kind of term does not compile here
/// until it has examples, which
/// [`every_kind_of_term_scores_alike_on_every_path_that_scores_it`] then checks.
fn examples(kind: TermKind) -> Vec<(TaskTerm<2>, bool)> {
    let obstacles = |obstacles| Obstacles::new([0, 1, 2], obstacles);
    let sphere = |center, radius| Obstacle::Sphere { center, radius };
    match kind {
        TermKind::Kernel => vec![
            (TerminalKernel::new(KernelNorm::Frobenius).into(), true),
            (
                TerminalKernel {
                    norm: KernelNorm::Spectral,
                    weight: 0.5,
                    states: None,
                }
                .into(),
                true,
            ),
        ],
        TermKind::TubePeak => vec![(TubePeak.into(), true)],
        TermKind::InputLimits => vec![
            (
                InputLimits::symmetric(vec![14.0, 15.0, 16.0])
                    .unwrap()
                    .into(),
                true,
            ),
            (
                InputLimits::new(vec![-10.0, -16.0, -12.0], vec![16.0, 14.0, 16.0])
                    .unwrap()
                    .into(),
                false,
            ),
        ],
        TermKind::StateLimits => vec![
            (
                StateLimits::symmetric(vec![1.2, 3.1, 1.1, 1.0, 1.5, 0.6])
                    .unwrap()
                    .into(),
                true,
            ),
            (
                StateLimits::new(
                    vec![-0.1, -0.2, -1.1, -1.0, -1.5, -0.6],
                    vec![1.2, 3.1, 0.1, f64::INFINITY, 1.5, 0.6],
                )
                .unwrap()
                .into(),
                false,
            ),
        ],
        TermKind::Obstacles => vec![
            (
                obstacles(vec![
                    sphere([0.33, 1.0, -0.33], 0.3),
                    Obstacle::Aabb {
                        min: [0.5, 1.8, -0.9],
                        max: [0.9, 2.2, -0.5],
                    },
                ])
                .into(),
                true,
            ),
            (
                Obstacles {
                    clearance: 0.05,
                    ..obstacles(vec![
                        sphere([0.67, 2.0, -0.67], 0.2),
                        sphere([3.0, 0.0, 2.0], 0.5),
                    ])
                }
                .into(),
                true,
            ),
        ],
        TermKind::Goal => vec![(
            Goal {
                states: vec![0, 1],
                target: vec![1.0, 3.0],
                weight: 2.0,
            }
            .into(),
            true,
        )],
        TermKind::ViaPoint => vec![(
            ViaPoint {
                time: 2.5,
                states: vec![0, 2],
                target: vec![0.5, -0.2],
                weight: 1.0,
            }
            .into(),
            false,
        )],
        TermKind::Effort => vec![(Effort { weight: 1e-3 }.into(), true)],
        TermKind::Smoothness => vec![(Smoothness { weight: 1e-2 }.into(), false)],
        TermKind::Custom => vec![
            (
                TaskTerm::custom(per_sample("floor", Channels::states([2]), |s| {
                    (0.0, (s.x_radius[2] - s.x[2] - 1.05).max(0.0))
                })),
                false,
            ),
            (
                TaskTerm::custom(at_end("end speed", |v: &TerminalView<'_, 2>| {
                    (v.x[3] * v.x[3] + v.x[4] * v.x[4], 0.0)
                })),
                false,
            ),
        ],
    }
}

/// Scores of `pb` by a scorer made for `path`, and the path it used with its fallback reason.
fn scores_by<Sys: ClosedLoop<NP>, const NP: usize>(
    pb: &Problem<Sys, NP>,
    path: Path,
    shape: TubeShape,
    cands: &[f64],
) -> (Vec<Score>, Path, Option<String>) {
    let scorer = Scorer::new(pb, path).unwrap();
    let mut s = vec![Score::DIVERGED; cands.len() / pb.family().n_free()];
    scorer.score_batch(shape, 1e3, cands, &mut s).unwrap();
    (s, scorer.path(), scorer.fallback().map(str::to_owned))
}

/// Every kind of term ([`TermKind::ALL`], by the examples of [`examples`]) beside the paper's
/// task with limits at the candidates' median peak, on every path that scores it, against the
/// generic (AD) path, under the hyperbox and a superquadric: the hand path to 1e-12, lanes bit
/// for bit as hand, the affine path to 1e-12 exactly where the example says it scores the term
/// (and elsewhere it falls back to lanes, naming the term), and the user's way,
/// `Problem::evaluate` (a stored rollout on the directly evaluated basis), to 1e-9. Every
/// generic score is finite: a term that reads a state or previous input its line of the term
/// table does not name reads NaN there.
#[test]
fn every_kind_of_term_scores_alike_on_every_path_that_scores_it() {
    let mut base = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let c = candidates(&base, 13, 0.6, 8); // not a multiple of either lane count
    median_limits(&mut base, &c);
    let n = base.family().n_free();
    let samples = base.grid().samples as f64;
    let close = |a: f64, b: f64, scale: f64, tol: f64| (a - b).abs() <= tol * (a.abs() + scale);
    let mut checked = 0;
    for &kind in TermKind::ALL {
        let examples = examples(kind);
        assert!(!examples.is_empty(), "{kind:?} has no example");
        for (term, affine) in examples {
            assert_eq!(term.kind(), kind);
            let what = format!("{kind:?} {term:?}");
            let pb = base.to_builder().set(term.clone()).build().unwrap();
            for shape in [TubeShape::Hyperbox, TubeShape::superquadric(50.0).unwrap()] {
                let (g, _, _) = scores_by(&pb, Path::Generic, shape, &c);
                assert!(g.iter().all(|s| s.cost.is_finite()), "{what}: {g:?}");
                let agree = |x: &[Score], path: &str| {
                    for (i, (x, y)) in x.iter().zip(&g).enumerate() {
                        assert!(
                            close(x.objective, y.objective, 0.0, TOL)
                                && close(x.violation, y.violation, samples, TOL)
                                && x.feasible() == y.feasible(),
                            "{what} {shape} {path} candidate {i}: {x:?} vs {y:?}"
                        );
                    }
                };
                let (h, _, _) = scores_by(&pb, Path::Hand, shape, &c);
                agree(&h, "hand");
                let (l, _, _) = scores_by(&pb, Path::Lanes, shape, &c);
                assert_eq!(l, h, "{what} {shape}: lanes bit for bit as hand");
                let (a, used, fallback) = scores_by(&pb, Path::Affine, shape, &c);
                if affine {
                    assert_eq!((used, &fallback), (Path::Affine, &None), "{what}");
                    agree(&a, "affine");
                } else {
                    assert_eq!(used, Path::Lanes, "{what}");
                    let why = fallback.unwrap_or_default();
                    assert!(why.contains(term.name()), "{what}: {why}");
                    assert_eq!(a, l, "{what} {shape}: the fallback is lanes");
                }
                for (i, free) in c.chunks(n).enumerate().take(3) {
                    let curve = pb.family().curve(free).unwrap();
                    let ev = pb.evaluate(&curve, &[shape]).unwrap();
                    assert!(
                        close(ev.cost, g[i].objective, 0.0, 1e-9)
                            && close(ev.violation, g[i].violation, 1.0, 1e-9),
                        "{what} {shape} Problem::evaluate candidate {i}: {} {} vs {:?}",
                        ev.cost,
                        ev.violation,
                        g[i]
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 2 * TermKind::ALL.len());
}
