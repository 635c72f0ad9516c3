//! # gfsclik-ga
//!
//! The genetic algorithm of "Improving Redundant Manipulator Control with Genetic Fuzzy Systems"
//! (Table 2) as an ask/tell [`Optimizer`](gfsclik_optimizer::Optimizer) over any mixed
//! real/integer [`SearchSpace`](gfsclik_optimizer::SearchSpace). It **minimises**.
//!
//! ## Algorithm (MATLAB-style "crossover *or* mutation" reproduction)
//!
//! Table 2 uses MATLAB `ga` vocabulary (tournament selection of size 4, scattered crossover,
//! crossover fraction, elite count), so we reproduce MATLAB's generation step:
//!
//! 1. **Generation 1** is `population_size` (20) candidates drawn uniformly in the bounds (reals
//!    uniform in `[lower, upper]`, integers uniform in `lower..=upper`), all evaluated.
//! 2. **Each later generation** keeps `E = round(elite_fraction · population_size)` elites (2 of
//!    20), the fittest of the previous population (ties: lower index), with their known fitness,
//!    *not* re-evaluated. Of the remaining `population_size − E` slots (18),
//!    `round(crossover_fraction · (population_size − E))` (14) are **crossover children** and the
//!    rest (4) **mutation children**; a child is one or the other, never both.
//!    - Crossover child: two parents chosen by separate tournaments, then *scattered crossover*:
//!      each gene from parent 1 or parent 2 with probability ½.
//!    - Mutation child: one parent chosen by tournament; each gene independently, with
//!      probability `mutation_rate` (0.3), is redrawn uniformly in its bounds (MATLAB's
//!      `mutationuniform`, the operator whose parameter is a per-gene "rate"). An optional
//!      Gaussian operator perturbs real genes by `N(0, σ_g²)`, `σ_g` a shrinking fraction of the
//!      range, reflected into the bounds.
//!    - Tournament: `tournament_size` (4) contestants drawn uniformly with replacement from the
//!      previous population; the lowest fitness wins, ties to the lower index.
//! 3. The run **finishes** (empty `ask`) after generation `generations` (100), the initial
//!    population counting as generation 1: `20 + 99 × 18 = 1802` evaluations with the defaults
//!    ([`GaConfig::total_evaluations`]).
//!
//! Every operator keeps candidates in the space: uniform draws and crossover cannot leave it,
//! integer genes are only ever redrawn from `lower..=upper`, and Gaussian real mutations are
//! reflected at the bounds. The generation `g` draws come from stream `g` of a ChaCha8 generator
//! seeded with the run seed, so a run depends only on the seed and the told fitness values.
//! `optimizers/ga/README.md` states the same semantics for `docs/REPRODUCTION.md`.
//!
//! ## Developer map
//!
//! - `config.rs`: [`GaConfig`] (defaults = Table 2), validation, the elite/crossover/mutation
//!   counts and the evaluation budget;
//! - `operators.rs`: uniform sampling, tournament selection, scattered crossover, mutation,
//!   reflection into bounds — pure functions of their inputs and an RNG;
//! - `ga.rs`: [`Ga`], the ask/tell state machine: initial population (`ask`, generation 1),
//!   breeding (`Ga::breed`), population assembly and statistics (`tell`), `status_json`.
//!
//! ```
//! use gfsclik_ga::Ga;
//! use gfsclik_optimizer::{Optimizer, SearchSpace, Variable};
//!
//! let space = SearchSpace::new(vec![
//!     Variable::Real { lower: -1.0, upper: 1.0 },
//!     Variable::Integer { lower: 1, upper: 5 },
//! ])
//! .unwrap();
//! let mut ga = Ga::new(&space, 42, r#"{"generations": 10}"#).unwrap();
//! loop {
//!     let batch = ga.ask().unwrap();
//!     if batch.is_empty() {
//!         break;
//!     }
//!     let fitness: Vec<f64> = batch.iter().map(|x| x[0] * x[0] + (x[1] - 2.0).abs()).collect();
//!     ga.tell(&fitness).unwrap();
//! }
//! assert_eq!(ga.evaluations(), 20 + 9 * 18);
//! assert!(ga.best().unwrap().fitness < 0.5);
//! ```

mod config;
mod ga;
mod operators;

pub use config::{GaConfig, MutationOperator};
pub use ga::{Ga, Individual};

gfsclik_optimizer::export_optimizer!(
    Ga,
    name = "ga",
    description = "The paper's genetic algorithm (Table 2): population 20, 100 generations, tournament 4, scattered crossover 0.8, uniform mutation 0.3, 2 elites; 1802 evaluations",
    entry_if_feature = "plugin"
);

#[cfg(test)]
mod tests {
    use gfsclik_optimizer::{Optimizer, Plugin, SearchSpace, Variable};

    /// The exported C table drives the very same GA: same batches as the Rust type, bit for bit.
    #[test]
    fn vtable_matches_the_rust_type() {
        let space = SearchSpace::new(vec![
            Variable::Real {
                lower: -1.0,
                upper: 1.0,
            },
            Variable::Integer { lower: 1, upper: 5 },
        ])
        .unwrap();
        let plugin = Plugin::bundled(super::optimizer_vtable()).unwrap();
        assert_eq!(plugin.name(), "ga");
        let config = r#"{"generations": 5}"#;
        let mut via_abi = plugin.create(&space, 9, config).unwrap();
        let mut direct = super::Ga::new(&space, 9, config).unwrap();
        let mut evaluations = 0;
        loop {
            let a = via_abi.ask().unwrap();
            let b = direct.ask().unwrap();
            let bits = |batch: &[Vec<f64>]| -> Vec<Vec<u64>> {
                batch
                    .iter()
                    .map(|x| x.iter().map(|g| g.to_bits()).collect())
                    .collect()
            };
            assert_eq!(bits(&a), bits(&b));
            if a.is_empty() {
                break;
            }
            let fitness: Vec<f64> = a.iter().map(|x| x[0].abs() + x[1]).collect();
            via_abi.tell(&fitness).unwrap();
            direct.tell(&fitness).unwrap();
            evaluations += a.len();
        }
        assert_eq!(evaluations, 20 + 4 * 18);
        assert_eq!(via_abi.status_json().unwrap()["evaluations"], 92);
        let err = plugin
            .create(&space, 0, r#"{"mutation_rate": 2}"#)
            .unwrap_err();
        assert!(err.to_string().contains("mutation_rate = 2"), "{err}");
    }
}
