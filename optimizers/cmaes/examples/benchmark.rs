//! Evaluations to f < 1e-8 on the 10-D problems of `tests/quality.rs`, over 20 seeds: the
//! numbers compared with `scripts/pycma_reference.py` in the README.
//!
//! `cargo run --release -p gfsclik-cmaes --example benchmark`

use gfsclik_cmaes::Cmaes;
use gfsclik_optimizer::{Optimizer, SearchSpace};

const N: usize = 10;
const TARGET: f64 = 1e-8;
const MAX_EVALS: u64 = 100_000;

fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| (v - 1.0) * (v - 1.0)).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Evaluations (whole generations) until the best fitness is below the target, if ever.
fn evaluations_to_target(f: fn(&[f64]) -> f64, seed: u64) -> Option<u64> {
    let space = SearchSpace::uniform_real(N, -5.0, 5.0).expect("valid space");
    let mut opt = Cmaes::new(&space, seed, "").expect("default config");
    while opt.evaluations() < MAX_EVALS {
        let batch = opt.ask().expect("ask");
        if batch.is_empty() {
            return None;
        }
        let fitness: Vec<f64> = batch.iter().map(|x| f(x)).collect();
        opt.tell(&fitness).expect("tell");
        if fitness.iter().any(|v| *v < TARGET) {
            return Some(opt.evaluations());
        }
    }
    None
}

fn main() {
    println!("gfsclik-cmaes, n = {N}, seeds 1..20, target {TARGET:e}");
    for (name, f) in [
        ("sphere", sphere as fn(&[f64]) -> f64),
        ("rosenbrock", rosenbrock),
    ] {
        let mut ok: Vec<u64> = (1..=20)
            .filter_map(|s| evaluations_to_target(f, s))
            .collect();
        ok.sort_unstable();
        let median = match ok.len() {
            0 => f64::NAN,
            k if k % 2 == 1 => ok[k / 2] as f64,
            k => (ok[k / 2 - 1] + ok[k / 2]) as f64 / 2.0,
        };
        println!(
            "{name:<10} success {:>2}/20  median evals {median:>7.0}  min {:>6}  max {:>6}",
            ok.len(),
            ok.first().copied().unwrap_or(0),
            ok.last().copied().unwrap_or(0)
        );
    }
}
