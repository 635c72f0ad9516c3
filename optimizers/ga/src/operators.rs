//! The genetic operators, each a pure function of its inputs and an RNG: uniform sampling in the
//! bounds (initial population), tournament selection, scattered crossover and per-gene mutation.
//! Every output stays inside the [`SearchSpace`] (integer genes integral).

use gfsclik_optimizer::{SearchSpace, Variable};
use rand::Rng;

use crate::config::MutationOperator;

/// A value drawn uniformly in the variable's bounds: `[lower, upper]` for a real,
/// `lower..=upper` (each integer equally likely) for an integer.
pub(crate) fn sample_uniform<R: Rng>(variable: &Variable, rng: &mut R) -> f64 {
    match *variable {
        Variable::Real { lower, upper } => rng.gen_range(lower..=upper).clamp(lower, upper),
        Variable::Integer { lower, upper } => rng.gen_range(lower..=upper) as f64,
    }
}

/// A whole candidate drawn uniformly in the space.
pub(crate) fn sample_candidate<R: Rng>(space: &SearchSpace, rng: &mut R) -> Vec<f64> {
    space
        .variables()
        .iter()
        .map(|v| sample_uniform(v, rng))
        .collect()
}

/// Tournament selection: `size` contestants drawn uniformly with replacement from
/// `0..fitness.len()`; returns the index of the one with the lowest fitness, ties going to the
/// lowest index (so the result depends only on the draws and the fitness values).
pub(crate) fn tournament<R: Rng>(fitness: &[f64], size: usize, rng: &mut R) -> usize {
    let mut winner = rng.gen_range(0..fitness.len());
    for _ in 1..size {
        let challenger = rng.gen_range(0..fitness.len());
        let better = match fitness[challenger].total_cmp(&fitness[winner]) {
            std::cmp::Ordering::Less => true,
            std::cmp::Ordering::Equal => challenger < winner,
            std::cmp::Ordering::Greater => false,
        };
        if better {
            winner = challenger;
        }
    }
    winner
}

/// Scattered crossover (MATLAB's `crossoverscattered`): each gene comes from `parent1` or
/// `parent2` with probability ½ each. Both parents are in the space, so the child is too.
pub(crate) fn scattered_crossover<R: Rng>(
    parent1: &[f64],
    parent2: &[f64],
    rng: &mut R,
) -> Vec<f64> {
    parent1
        .iter()
        .zip(parent2)
        .map(|(&a, &b)| if rng.gen_bool(0.5) { a } else { b })
        .collect()
}

/// What one mutation does to a selected gene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Mutation {
    /// Probability that each gene is mutated.
    pub rate: f64,
    /// Operator for real genes (integer genes are always redrawn uniformly).
    pub operator: MutationOperator,
    /// Gaussian operator: standard deviation as a fraction of the gene's range, already shrunk
    /// for the current generation.
    pub relative_sigma: f64,
}

/// A mutation child: each gene of `parent`, independently with probability `rate`, is redrawn
/// uniformly in its bounds (integers: uniformly in `lower..=upper`, which may give the same
/// value back), or for real genes under [`MutationOperator::Gaussian`] perturbed by
/// `N(0, (relative_sigma · range)²)` and reflected into the bounds.
pub(crate) fn mutate<R: Rng>(
    parent: &[f64],
    space: &SearchSpace,
    mutation: &Mutation,
    rng: &mut R,
) -> Vec<f64> {
    parent
        .iter()
        .zip(space.variables())
        .map(|(&x, variable)| {
            if !rng.gen_bool(mutation.rate) {
                return x;
            }
            match (*variable, mutation.operator) {
                (Variable::Real { lower, upper }, MutationOperator::Gaussian) => {
                    let sigma = mutation.relative_sigma * (upper - lower);
                    reflect(x + sigma * standard_normal(rng), lower, upper)
                }
                _ => sample_uniform(variable, rng),
            }
        })
        .collect()
}

/// One standard normal draw (Box–Muller; `rand_distr` is not a dependency).
fn standard_normal<R: Rng>(rng: &mut R) -> f64 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1 = 1.0 - rng.gen::<f64>();
    let u2 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Fold `x` into `[lower, upper]` by mirroring at the bounds (a triangle wave, so any overshoot,
/// however large, lands inside). Reflection rather than clamping keeps the mutated density
/// continuous instead of putting a point mass on the bounds, where the genome's triangles
/// degenerate.
pub(crate) fn reflect(x: f64, lower: f64, upper: f64) -> f64 {
    let width = upper - lower;
    if !x.is_finite() {
        return lower;
    }
    let t = (x - lower).rem_euclid(2.0 * width);
    let folded = if t <= width { t } else { 2.0 * width - t };
    (lower + folded).clamp(lower, upper)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn mixed_space() -> SearchSpace {
        SearchSpace::new(vec![
            Variable::Real {
                lower: -1.0,
                upper: 0.5,
            },
            Variable::Integer { lower: 1, upper: 5 },
            Variable::Integer {
                lower: -3,
                upper: -3,
            },
            Variable::Real {
                lower: 0.0,
                upper: 1e-9,
            },
        ])
        .unwrap()
    }

    #[test]
    fn uniform_samples_cover_the_integer_range_and_stay_in_bounds() {
        let space = mixed_space();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut seen = [false; 5];
        for _ in 0..500 {
            let x = sample_candidate(&space, &mut rng);
            space.check(&x).unwrap();
            seen[x[1] as usize - 1] = true;
        }
        assert!(
            seen.iter().all(|&s| s),
            "every value of 1..=5 drawn: {seen:?}"
        );
    }

    #[test]
    fn mutation_stays_in_the_space_for_both_operators() {
        let space = mixed_space();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for operator in [MutationOperator::Uniform, MutationOperator::Gaussian] {
            let mutation = Mutation {
                rate: 1.0,
                operator,
                relative_sigma: 3.0,
            };
            for _ in 0..500 {
                let parent = sample_candidate(&space, &mut rng);
                let child = mutate(&parent, &space, &mutation, &mut rng);
                space.check(&child).unwrap();
            }
        }
    }

    #[test]
    fn zero_rate_mutation_is_the_identity() {
        let space = mixed_space();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let parent = sample_candidate(&space, &mut rng);
        let mutation = Mutation {
            rate: 0.0,
            operator: MutationOperator::Uniform,
            relative_sigma: 0.1,
        };
        assert_eq!(mutate(&parent, &space, &mutation, &mut rng), parent);
    }

    #[test]
    fn scattered_crossover_takes_each_gene_from_a_parent() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let p1 = vec![1.0; 64];
        let p2 = vec![2.0; 64];
        let child = scattered_crossover(&p1, &p2, &mut rng);
        let from_p1 = child.iter().filter(|&&g| g < 1.5).count();
        assert!(child.iter().all(|g| [1.0, 2.0].contains(g)));
        assert!(
            (16..=48).contains(&from_p1),
            "{from_p1} of 64 from parent 1"
        );
    }

    #[test]
    fn tournament_prefers_the_fitter_and_breaks_ties_by_index() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // Index 1 wins whenever it is drawn at least once: 1 − 0.75⁴ ≈ 68 % of tournaments.
        let fitness = [3.0, 1.0, 2.0, 1.0];
        let wins = (0..1000)
            .filter(|_| tournament(&fitness, 4, &mut rng) == 1)
            .count();
        // Index 3 ties with index 1 and loses to it whenever both are drawn.
        assert!(wins > 500, "{wins}");
        assert_eq!(tournament(&[0.0, 0.0], 64, &mut rng), 0);
    }

    #[test]
    fn reflect_folds_into_the_bounds() {
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(reflect(1.2, 0.0, 1.0), 0.8));
        assert!(close(reflect(-0.3, 0.0, 1.0), 0.3));
        assert!(close(reflect(2.5, 0.0, 1.0), 0.5));
        assert!(close(reflect(-7.25, -1.0, 1.0), 0.75));
        assert!(close(reflect(0.4, 0.0, 1.0), 0.4));
        assert!(close(reflect(f64::INFINITY, 0.0, 1.0), 0.0));
    }
}
