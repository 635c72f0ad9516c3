//! Optimizer overhead per generation on the genome's search space (12 reals, 50 integers),
//! directly through the Rust type and through the C vtable the host uses, against a trivial
//! fitness, to show what the optimizer costs next to the episodes it asks for (≈ 3.3 ms each).
//! Run: `cargo bench -p gfsclik-ga --bench overhead`.

#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion};
use gfsclik_ga::Ga;
use gfsclik_optimizer::{Optimizer, Plugin, SearchSpace, Variable};

fn genome_like_space() -> SearchSpace {
    let mut v = vec![
        Variable::Real {
            lower: 0.0,
            upper: 0.5
        };
        12
    ];
    v.extend(vec![Variable::Integer { lower: 1, upper: 5 }; 50]);
    SearchSpace::new(v).unwrap()
}

fn fitness(x: &[f64]) -> f64 {
    x.iter().map(|v| (v - 0.3) * (v - 0.3)).sum()
}

fn bench(c: &mut Criterion) {
    let space = genome_like_space();
    let mut group = c.benchmark_group("ga_generation");
    group.bench_function("direct", |b| {
        let mut ga = Ga::new(&space, 1, "").unwrap();
        b.iter(|| {
            let mut batch = ga.ask().unwrap();
            if batch.is_empty() {
                ga = Ga::new(&space, 1, "").unwrap();
                batch = ga.ask().unwrap();
            }
            let f: Vec<f64> = batch.iter().map(|x| fitness(x)).collect();
            ga.tell(&f).unwrap();
        });
    });
    let plugin = Plugin::bundled(gfsclik_ga::optimizer_vtable()).unwrap();
    group.bench_function("vtable", |b| {
        let mut ga = plugin.create(&space, 1, "").unwrap();
        b.iter(|| {
            let mut batch = ga.ask().unwrap();
            if batch.is_empty() {
                ga = plugin.create(&space, 1, "").unwrap();
                batch = ga.ask().unwrap();
            }
            let f: Vec<f64> = batch.iter().map(|x| fitness(x)).collect();
            ga.tell(&f).unwrap();
        });
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
