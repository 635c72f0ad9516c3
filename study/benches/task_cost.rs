//! Cost of one evaluation on a task's set against the single-scenario objective, per episode:
//! a batch of genomes scored on the `paths` training set (N = 16, `TaskSet::fitness_of`) and
//! the same number of episodes as one batch of `Objective::fitness_batch` on `train`.
//!
//! Run: `cargo bench -p gfsclik-study --bench task_cost -- --quick` (figures in
//! docs/PERFORMANCE.md). Criterion reports time per batch; the episodes per second are
//! `EPISODES / time`, printed beside the simulated seconds per episode of both.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use gfsclik_env::config::Config;
use gfsclik_env::genome::{Genome, GENOME_LEN};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::task::{Split, TaskName, TaskSet};
use gfsclik_study::objective::Objective;

/// Genomes per task evaluation batch.
const GENOMES: usize = 4;

fn genome(k: usize) -> Genome {
    let x: Vec<f64> = (0..GENOME_LEN)
        .map(|i| (0.37 * (i + 1) as f64 + k as f64).sin() * 0.6)
        .collect();
    Genome::from_normalized(&x).expect("valid normalized genome")
}

fn benches(c: &mut Criterion) {
    let cfg = Config::default();
    let set = TaskSet::build(&cfg, TaskName::Paths, Split::Train).expect("paths train set");
    let n = set.len();
    let episodes = GENOMES * n;
    let genomes: Vec<Genome> = (0..GENOMES).map(genome).collect();
    let objective = Objective::new(&cfg, &ScenarioId::Train).expect("train objective");
    let batch: Vec<Vec<f64>> = (0..episodes)
        .map(|k| genomes[k % GENOMES].raw().to_vec())
        .collect();
    let set_s: f64 = set
        .instances
        .iter()
        .map(|i| i.prepared.scenario().trajectory.duration_s)
        .sum::<f64>()
        / n as f64;
    let train_s = ScenarioId::Train
        .build(&cfg)
        .expect("train")
        .trajectory
        .duration_s;
    println!(
        "{episodes} episodes per batch, {} threads; mean reference duration: paths/train \
         {set_s:.3} s, train {train_s:.3} s",
        rayon::current_num_threads()
    );
    let mut group = c.benchmark_group("task_cost");
    group.sample_size(10);
    group.throughput(Throughput::Elements(episodes as u64));
    group.bench_function(format!("paths_train_set_{GENOMES}x{n}"), |b| {
        b.iter(|| set.fitness_of(&genomes))
    });
    group.bench_function(format!("fitness_batch_train_{episodes}"), |b| {
        b.iter(|| objective.fitness_batch(&batch).expect("valid batch"))
    });
    group.finish();
}

criterion_group!(task_cost, benches);
criterion_main!(task_cost);
