//! Rollouts with sensitivity per second, on every scoring path (`scoring::Path`) a system
//! supports, and the per-step work of each path.
//!
//! * Mass, paper discretisation (Euler, 1001 samples): one stored rollout; one scored
//!   candidate on one thread per path (the lanes and affine paths score a block of 8 at once);
//!   a batch of 1024 on all threads per path; one planner iteration with K = 1024; one
//!   closed-loop right-hand side with its tangent (AD vs hand).
//!
//! Every score goes through the public `Scorer::score_batch`, which prepares each worker's
//! scratch from the scorer's once per call (a copy, as for the planner's batches).
//! * UR10e (Euler, 201 samples): one scored candidate on one thread and a batch of 256 on all
//!   threads per path; the per-step right-hand side (AD vs hand), and its pieces: the dual
//!   forward dynamics the hand path removes and the f64 `∂q̈/∂m = −M⁻¹Y` it uses instead.
//!
//! `cargo bench --bench rollouts`

use criterion::measurement::WallTime;
use criterion::{
    BatchSize, BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main,
};
use sensitivity_tubes::closed_loop::{RefPoint, seed_parameters};
use sensitivity_tubes::paper::mass;
use sensitivity_tubes::paper::ur as paper;
use sensitivity_tubes::planner::{NoObserver, Planner, PlannerConfig};
use sensitivity_tubes::rbd::dh::{ChainData, forward_dynamics, forward_dynamics_mass_derivative};
use sensitivity_tubes::robots::ur::ur10e;
use sensitivity_tubes::scoring::{Path, Score, Scorer};
use sensitivity_tubes::task::InputLimits;
use sensitivity_tubes::{
    ClosedLoop, Dual, Integrator, Problem, Real, Reference, TubeShape, rollout,
};
use std::hint::black_box;
use std::time::Duration;

/// `k` candidates near `guess` (small distinct offsets) and a score buffer for them.
fn batch(guess: &[f64], k: usize) -> (Vec<f64>, Vec<Score>) {
    let mut cands = Vec::with_capacity(k * guess.len());
    for i in 0..k {
        cands.extend(guess.iter().map(|v| v + 1e-3 * (i % 17) as f64));
    }
    (cands, vec![Score::DIVERGED; k])
}

/// Per path: one scored candidate on one thread (a block of 8 for the affine path), and a
/// batch of `k` on all threads, into group `g`.
fn score_benches<Sys: ClosedLoop<NP>, const NP: usize>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    pb: &Problem<Sys, NP>,
    guess: &[f64],
    k: usize,
) {
    for (name, path) in [
        ("generic", Path::Generic),
        ("hand", Path::Hand),
        ("lanes", Path::Lanes),
        ("affine", Path::Affine),
    ] {
        let Ok(scorer) = Scorer::new(pb, path) else {
            continue;
        };
        // one thread, through the same `Scorer::score_batch` as the batches: a block of 8 on
        // the paths that score blocks, one candidate on the others
        let (block, what) = if matches!(path, Path::Affine | Path::Lanes) {
            (8, "score_block8_1thread")
        } else {
            (1, "score_1thread")
        };
        let (cands, mut scores) = batch(guess, block);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        g.throughput(Throughput::Elements(block as u64));
        g.bench_function(format!("{name}/{what}"), |b| {
            b.iter(|| {
                one.install(|| {
                    scorer
                        .score_batch(TubeShape::Hyperbox, 1e3, black_box(&cands), &mut scores)
                        .unwrap()
                })
            })
        });
        let (cands, mut scores) = batch(guess, k);
        g.throughput(Throughput::Elements(k as u64));
        g.bench_function(format!("{name}/score_batch{k}_all_threads"), |b| {
            b.iter(|| {
                scorer
                    .score_batch(TubeShape::Hyperbox, 1e3, black_box(&cands), &mut scores)
                    .unwrap()
            })
        });
    }
}

/// The closed-loop right-hand side with its tangent at the reference's mid-point, by AD
/// (controller + plant on duals) and by hand.
fn step_benches<Sys: ClosedLoop<NP>, const NP: usize>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    pb: &Problem<Sys, NP>,
    guess: &[f64],
) {
    let d = pb.system().dims();
    let r = pb.family().curve(guess).unwrap();
    let (mut y, mut dy, mut ddy) = (vec![0.0; d.ny], vec![0.0; d.ny], vec![0.0; d.ny]);
    let t = 0.5 * pb.grid().tf;
    r.eval(t, &mut y, &mut dy, &mut ddy);
    let rp = RefPoint {
        y: &y,
        dy: &dy,
        ddy: &ddy,
    };
    // a state on the reference with non-trivial sensitivity rows
    let z: Vec<Dual<NP>> = (0..d.nx)
        .map(|i| {
            let v = if i < d.ny { y[i] } else { dy[i - d.ny] };
            Dual::new(v, std::array::from_fn(|j| 0.01 * (1 + i + j) as f64))
        })
        .collect();
    let p = seed_parameters(&pb.system().nominal());
    let (mut u, mut dz) = (vec![Dual::zero(); d.nu], vec![Dual::zero(); d.nx]);
    g.throughput(Throughput::Elements(1));
    g.bench_function("step_rhs/generic", |b| {
        b.iter(|| {
            pb.system().control(t, &[], black_box(&z), &rp, &mut u);
            pb.system().plant(&z, &u, &p, &mut dz);
            dz[d.nx - 1]
        })
    });
    if sensitivity_tubes::closed_loop::has_hand_tangent(pb.system()) {
        let mut scratch = sensitivity_tubes::closed_loop::TangentScratch::default();
        g.bench_function("step_rhs/hand", |b| {
            b.iter(|| {
                pb.system().closed_loop_tangent(
                    t,
                    black_box(&z),
                    &rp,
                    &mut u,
                    &mut dz,
                    &mut scratch,
                );
                dz[d.nx - 1]
            })
        });
    }
}

fn mass_rollouts(c: &mut Criterion) {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let guess = pb.family().min_norm_guess().unwrap();
    let reference = pb.family().curve(&guess).unwrap();
    let mut g = c.benchmark_group("mass_euler_1001");
    g.measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(1));
    g.bench_function("rollout_stored_1thread", |b| {
        b.iter(|| rollout(pb.system(), black_box(&reference), pb.grid()).unwrap())
    });
    step_benches(&mut g, &pb, &guess);
    g.sample_size(20);
    let k = 1024;
    score_benches(&mut g, &pb, &guess, k);
    g.bench_function("planner_iteration_k1024", |b| {
        b.iter_batched(
            || {
                Planner::new(
                    &pb,
                    PlannerConfig {
                        samples: k,
                        max_iterations: 1,
                        ..PlannerConfig::default()
                    },
                )
                .unwrap()
            },
            |mut p| p.step(&mut NoObserver).unwrap(),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn ur10e_rollouts(c: &mut Criterion) {
    let pb = paper::ur10e_problem(Integrator::Euler)
        .unwrap()
        .to_builder()
        .set(InputLimits::symmetric(vec![47.84; 6]).unwrap())
        .build()
        .unwrap();
    let guess = pb.family().min_norm_guess().unwrap();
    let mut g = c.benchmark_group("ur10e_euler_201");
    g.measurement_time(Duration::from_secs(3));
    step_benches(&mut g, &pb, &guess);
    // the pieces: what the hand path removes and what it adds
    let model = ur10e();
    let m = model.masses::<6>().unwrap();
    let q = [0.3, -1.7, 1.9, -1.2, -1.4, 0.5];
    let qd = [0.8, -0.3, 0.6, 1.1, -0.9, 0.4];
    let qdd = [1.5, -2.0, 0.7, 3.0, -1.0, 2.2];
    let dual = |a: &[f64; 6]| -> [Dual<6>; 6] {
        std::array::from_fn(|i| Dual::new(a[i], std::array::from_fn(|j| 0.01 * (i + j) as f64)))
    };
    let (qx, qdx, taux) = (
        dual(&q),
        dual(&qd),
        dual(&[10.0, -40.0, 12.0, 2.0, 1.0, 0.1]),
    );
    let pm = seed_parameters(&m);
    g.bench_function("piece/forward_dynamics_dual6", |b| {
        b.iter(|| {
            forward_dynamics(
                &model,
                &mut ChainData::new(),
                black_box(&qx),
                &qdx,
                &taux,
                &pm,
            )
        })
    });
    g.bench_function("piece/dqdd_dm_f64", |b| {
        b.iter(|| {
            forward_dynamics_mass_derivative(
                &model,
                &mut ChainData::new(),
                black_box(&q),
                &qd,
                &qdd,
                &m,
            )
        })
    });
    g.sample_size(20);
    score_benches(&mut g, &pb, &guess, 256);
    g.finish();
}

criterion_group!(benches, mass_rollouts, ur10e_rollouts);
criterion_main!(benches);
