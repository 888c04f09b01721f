//! Rollouts with sensitivity per second on the paper's mass problem (Euler, 1001 samples):
//! one rollout single-threaded (stored trajectory, and the planner's scoring path), a batch
//! of 1024 candidates on all threads, and one planner iteration with K = 1024; and the UR10e
//! (Euler, 201 samples): one scored rollout single-threaded and a batch of 256 on all threads.
//!
//! `cargo bench --bench rollouts`

use criterion::measurement::WallTime;
use criterion::{
    BatchSize, BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main,
};
use sensitivity_tubes::planner::{self, NoObserver, Planner, PlannerConfig, Score, Scratch};
use sensitivity_tubes::systems::mass;
use sensitivity_tubes::systems::ur::UrProblem;
use sensitivity_tubes::{ClosedLoop, Integrator, Problem, TubeShape, rollout};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// `k` candidates near `guess` (small distinct offsets) and a score buffer for them.
fn batch(guess: &[f64], k: usize) -> (Vec<f64>, Vec<Score>) {
    let mut cands = Vec::with_capacity(k * guess.len());
    for i in 0..k {
        cands.extend(guess.iter().map(|v| v + 1e-3 * (i % 17) as f64));
    }
    let score = Score {
        objective: 0.0,
        violation: 0.0,
        cost: 0.0,
    };
    (cands, vec![score; k])
}

/// One scored rollout on one thread, and a batch of `k` on all threads, into group `g`.
fn score_benches<Sys: ClosedLoop<NP>, const NP: usize>(
    g: &mut BenchmarkGroup<'_, WallTime>,
    pb: &Problem<Sys, NP>,
    guess: &[f64],
    k: usize,
) {
    g.throughput(Throughput::Elements(1));
    let mut scratch = Scratch::new(pb).unwrap();
    g.bench_function("score_1thread", |b| {
        b.iter(|| planner::evaluate(pb, TubeShape::Hyperbox, 1e3, black_box(guess), &mut scratch))
    });
    let (cands, mut scores) = batch(guess, k);
    g.throughput(Throughput::Elements(k as u64));
    g.sample_size(10);
    g.bench_function(format!("score_batch{k}_all_threads"), |b| {
        b.iter(|| {
            planner::evaluate_batch(pb, TubeShape::Hyperbox, 1e3, black_box(&cands), &mut scores)
                .unwrap()
        })
    });
}

fn mass_rollouts(c: &mut Criterion) {
    let pb = mass::paper_problem(Integrator::Euler, 9).unwrap();
    let guess = pb.family.min_norm_guess().unwrap();
    let reference = pb.family.curve(&guess).unwrap();
    let mut g = c.benchmark_group("mass_euler_1001");
    g.measurement_time(Duration::from_secs(4));
    g.throughput(Throughput::Elements(1));
    g.bench_function("rollout_stored_1thread", |b| {
        b.iter(|| rollout(&pb.system, black_box(&reference), &pb.grid).unwrap())
    });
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
            |mut p| p.step(Instant::now(), &mut NoObserver).unwrap(),
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn ur10e_rollouts(c: &mut Criterion) {
    let mut pb = UrProblem::ur10e(Integrator::Euler).unwrap();
    pb.limits = vec![47.84; 6];
    let guess = pb.family.min_norm_guess().unwrap();
    let mut g = c.benchmark_group("ur10e_euler_201");
    g.measurement_time(Duration::from_secs(4));
    g.sample_size(20);
    score_benches(&mut g, &pb, &guess, 256);
    g.finish();
}

criterion_group!(benches, mass_rollouts, ur10e_rollouts);
criterion_main!(benches);
