//! Statistical quality test against pycma (see `scripts/pycma_reference.py` and the README).
//!
//! Problem: box [-5, 5]^10, default configuration (start at the centre x = 0, σ₀ = 0.3 of the
//! range, λ = 10, no restarts), target f < 1e-8. Ten seeded repeats per function, each with a
//! budget of 1.5 × pycma's median evaluations (pycma 4.6.0, `CMA_active=False`, bounds, 20
//! seeds); a bounded number of failures is allowed. The seeds are fixed, so the test is
//! deterministic; the bounds on failures are what a fresh set of seeds should also meet.

#![allow(clippy::unwrap_used)]

use gfsclik_cmaes::Cmaes;
use gfsclik_optimizer::{Optimizer, SearchSpace};

const N: usize = 10;
const TARGET: f64 = 1e-8;
const REPEATS: u64 = 10;
const BUDGET_FACTOR: f64 = 1.5;
/// pycma median evaluations to 1e-8 (`CMA_active=False`, bounds [0, 1] normalized).
const PYCMA_SPHERE: f64 = 1415.0;
const PYCMA_ROSENBROCK: f64 = 5990.0;

/// Shifted so that the default start (the centre) is not the optimum x* = (1, …, 1).
fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| (v - 1.0) * (v - 1.0)).sum()
}

fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Whether a run reaches the target within `budget` evaluations (whole generations).
fn reaches_target(f: fn(&[f64]) -> f64, seed: u64, budget: u64) -> bool {
    let space = SearchSpace::uniform_real(N, -5.0, 5.0).unwrap();
    let mut opt = Cmaes::new(&space, seed, "").unwrap();
    while opt.evaluations() < budget {
        let batch = opt.ask().unwrap();
        if batch.is_empty() {
            return false;
        }
        for x in &batch {
            space.check(x).unwrap();
        }
        let fitness: Vec<f64> = batch.iter().map(|x| f(x)).collect();
        opt.tell(&fitness).unwrap();
        if fitness.iter().any(|v| *v < TARGET) {
            return opt.evaluations() <= budget;
        }
    }
    false
}

fn failures(f: fn(&[f64]) -> f64, pycma_median: f64) -> u64 {
    let budget = (BUDGET_FACTOR * pycma_median) as u64;
    (0..REPEATS)
        .filter(|&seed| !reaches_target(f, 1000 + seed, budget))
        .count() as u64
}

#[test]
fn sphere_10d_within_pycma_budget() {
    let failed = failures(sphere, PYCMA_SPHERE);
    assert_eq!(failed, 0, "{failed}/{REPEATS} sphere runs missed 1e-8");
}

#[test]
fn rosenbrock_10d_within_pycma_budget() {
    // CMA-ES with λ = 10 sometimes converges to Rosenbrock's local minimum near x₁ = −1
    // (pycma: 0–5 of 20 seeds depending on the variant, ours 1 of 20 in the benchmark), hence
    // one allowed failure; these seeds have exactly one.
    let failed = failures(rosenbrock, PYCMA_ROSENBROCK);
    assert!(
        failed <= 1,
        "{failed}/{REPEATS} Rosenbrock runs missed 1e-8"
    );
}
