//! Cost of the pieces of one closed-loop control step, and of whole episodes.
//!
//! Run: `cargo bench -p gfsclik-env --bench step` (figures in docs/PERFORMANCE.md).

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use gfsclik_env::arm::{Dynamics, Pose};
use gfsclik_env::config::Config;
use gfsclik_env::control::{Clik, ConstantScheduler, FuzzyScheduler};
use gfsclik_env::episode::{self, Episode, PreparedScenario};
use gfsclik_env::genome::Genome;
use gfsclik_env::plant::{rk4_step, PlantState};
use gfsclik_env::scenario::ScenarioId;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_genome(seed: u64) -> Genome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x: Vec<f64> = (0..62).map(|_| rng.gen_range(-1.0..=1.0)).collect();
    Genome::from_normalized(&x).expect("valid normalized genome")
}

fn benches(c: &mut Criterion) {
    let cfg = Config::default();
    let arm = cfg.arm.clone();
    let q = Vector3::new(0.1311, -0.5174, 1.5273);
    let dq = Vector3::new(0.3, -0.2, 0.5);
    let tau = Vector3::new(3.0, 1.5, 0.3);
    let scenario = ScenarioId::Train.build(&cfg).expect("train");
    let prepared = PreparedScenario::new(&cfg, &scenario).expect("prepared");
    let genome = random_genome(1);

    c.bench_function("pose_three_sin_cos", |b| {
        b.iter(|| Pose::new(&arm, black_box(&q)))
    });
    // The same three angles with the standard library's separate sin and cos, for the ratio.
    c.bench_function("std_three_sin_cos", |b| {
        b.iter(|| {
            let q = black_box(&q);
            [q[0], q[0] + q[1], q[0] + q[1] + q[2]].map(f64::sin_cos)
        })
    });
    c.bench_function("ours_three_sin_cos", |b| {
        b.iter(|| {
            let q = black_box(&q);
            [q[0], q[0] + q[1], q[0] + q[1] + q[2]].map(gfsclik_env::arm::trig::sin_cos)
        })
    });
    c.bench_function("dynamics_evaluation", |b| {
        b.iter(|| {
            let pose = Pose::new(&arm, black_box(&q));
            Dynamics::new(&arm, &pose, black_box(&dq)).forward(black_box(&tau))
        })
    });
    let state = PlantState { q, dq };
    c.bench_function("rk4_step", |b| {
        b.iter(|| rk4_step(&arm, black_box(&state), black_box(&tau), 1e-3))
    });
    let clik = Clik::new(arm.clone(), cfg.controller.clone());
    let reference = *prepared.reference(100);
    c.bench_function("clik_step", |b| {
        b.iter(|| {
            let obs = clik.observe(black_box(&q), black_box(&dq), &reference);
            let ddq = clik
                .joint_acceleration(&obs, &q, &dq, &reference, black_box(1.1), black_box(0.9))
                .expect("regular");
            clik.torque(&obs, &ddq)
        })
    });
    let mut inputs = ChaCha8Rng::seed_from_u64(2);
    let points: Vec<(f64, f64)> = (0..1024)
        .map(|_| (inputs.gen_range(0.0..=1.0), inputs.gen_range(-1.0..=1.0)))
        .collect();
    let mut i = 0;
    c.bench_function("fuzzy_inference", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            let (e, edot) = points[i];
            genome.fis_kp().infer(black_box(e), black_box(edot))
        })
    });
    let mut scheduler = FuzzyScheduler::new(genome.clone(), 2.0);
    let mut ep = Episode::new(&prepared, false);
    c.bench_function("full_step_gfs", |b| {
        b.iter(|| {
            if ep.is_done() {
                ep = Episode::new(&prepared, false);
            }
            ep.step(&mut scheduler)
        })
    });
    let mut group = c.benchmark_group("episode");
    group.sample_size(30);
    group.bench_function("train_6s_gfs", |b| {
        b.iter(|| episode::run(&prepared, &mut scheduler, false).fitness)
    });
    group.bench_function("train_6s_clik", |b| {
        b.iter(|| episode::run(&prepared, &mut ConstantScheduler, false).fitness)
    });
    group.finish();
}

criterion_group!(step, benches);
criterion_main!(step);
