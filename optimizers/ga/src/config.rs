//! [`GaConfig`]: the GA's hyperparameters (defaults = the paper's Table 2), their validation and
//! the population bookkeeping derived from them (elite, crossover and mutation counts).

use gfsclik_optimizer::limits::{check_count, MAX_BATCH};
use gfsclik_optimizer::CreateError;

/// Most generations a configuration may ask for (10⁸, the most episodes a study or `train` may
/// budget): a larger number could never run to its end.
pub const MAX_GENERATIONS: usize = 100_000_000;

/// Most contestants per tournament (64). Selection draws `tournament_size` contestants for each
/// parent, about 1.8 · population_size · tournament_size draws per generation with the default
/// fractions, inside the plugin's `ask`: at most ~7.5 M draws (~0.12 s on this machine's
/// cores) at the largest population, 65 536, against 65 536 episodes of evaluation. Without the
/// cap, `population_size = tournament_size = 65 536` spent 121 s per generation in selection
/// alone (tournament 4 096: 8 s). 64 contestants drawn with replacement already pick from the
/// top ~1.5 % of any population.
pub const MAX_TOURNAMENT_SIZE: usize = 64;
use serde::{Deserialize, Serialize};

/// How a mutation child's selected genes are changed. Integer genes are always redrawn uniformly
/// in `lower..=upper`, whatever the operator (see the crate docs for why).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MutationOperator {
    /// Redraw the gene uniformly in its bounds (MATLAB's `mutationuniform`, whose rate parameter
    /// is the paper's "mutation rate"). Default.
    #[default]
    Uniform,
    /// Add zero-mean Gaussian noise with standard deviation `σ_g = mutation_scale · (upper −
    /// lower) · (1 − mutation_shrink · (g − 1) / generations)` for a child of generation `g`, then
    /// reflect back into the bounds (in the spirit of MATLAB's `mutationgaussian`).
    Gaussian,
}

/// Hyperparameters of the genetic algorithm. Every field is optional in the JSON configuration;
/// a missing field takes its default, an unknown field is an error.
///
/// With the defaults a run evaluates `20 + 99 × 18 = 1802` candidates: the initial population
/// (generation 1) and 18 new children in each of generations 2…100 (the 2 elites are carried
/// over with their known fitness, never re-evaluated). See [`GaConfig::total_evaluations`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaConfig {
    /// Individuals per generation. Default 20 (Table 2). Valid: 2..=[`MAX_BATCH`] (65 536).
    pub population_size: usize,
    /// Number of generations, **counting the random initial population as generation 1**; the
    /// run finishes after generation `generations` has been told. Default 100 (Table 2).
    /// Valid: 1..=[`MAX_GENERATIONS`]. (MATLAB counts the initial population as generation 0; its
    /// `MaxGenerations = 100` corresponds to `generations = 101` here.)
    pub generations: usize,
    /// Contestants per tournament, drawn uniformly with replacement; the fittest wins, ties go to
    /// the lower population index. Default 4 (Table 2). Valid: 1..=min(population_size,
    /// [`MAX_TOURNAMENT_SIZE`]).
    pub tournament_size: usize,
    /// Fraction of the non-elite slots of each new generation filled by scattered-crossover
    /// children, `round(crossover_fraction · (population_size − elites))`; the rest are mutation
    /// children (MATLAB's `CrossoverFraction`; the paper's "probability of crossover").
    /// Default 0.8 (Table 2). Valid: [0, 1].
    pub crossover_fraction: f64,
    /// Probability that each gene of a mutation child is mutated (independently per gene).
    /// Default 0.3 (Table 2). Valid: [0, 1].
    pub mutation_rate: f64,
    /// Fraction of the population carried unchanged into the next generation, the elite count
    /// being `round(elite_fraction · population_size)` (half away from zero): 2 of 20 with the
    /// default 0.1 (Table 2). Valid: [0, 1], with an elite count below `population_size`.
    pub elite_fraction: f64,
    /// How the selected genes of a mutation child change. Default `"uniform"`.
    pub mutation: MutationOperator,
    /// Gaussian mutation only: standard deviation as a fraction of each real gene's range
    /// `upper − lower`, before shrinking. Default 0.1. Valid: (0, 10].
    pub mutation_scale: f64,
    /// Gaussian mutation only: how much the standard deviation shrinks linearly over the run,
    /// `σ_g = σ · (1 − mutation_shrink · (g − 1) / generations)`. Default 0 (constant σ); 1
    /// shrinks it to `σ / generations` in the last generation. Valid: [0, 1].
    pub mutation_shrink: f64,
}

impl Default for GaConfig {
    fn default() -> Self {
        Self {
            population_size: 20,
            generations: 100,
            tournament_size: 4,
            crossover_fraction: 0.8,
            mutation_rate: 0.3,
            elite_fraction: 0.1,
            mutation: MutationOperator::Uniform,
            mutation_scale: 0.1,
            mutation_shrink: 0.0,
        }
    }
}

impl GaConfig {
    /// Parse a JSON configuration (empty string: all defaults) and validate it.
    ///
    /// # Errors
    /// [`CreateError::Config`] naming the offending field, its value and the valid range.
    pub fn from_json(config_json: &str) -> Result<Self, CreateError> {
        let config: Self = parse_naming_field(config_json)?;
        config.validate().map_err(CreateError::Config)?;
        Ok(config)
    }

    /// Check every field against its documented range.
    ///
    /// # Errors
    /// A message naming the field, its value and the valid range.
    pub fn validate(&self) -> Result<(), String> {
        check_count("population_size", self.population_size, 2, MAX_BATCH)?;
        check_count("generations", self.generations, 1, MAX_GENERATIONS)?;
        let most = self.population_size.min(MAX_TOURNAMENT_SIZE);
        if !(1..=most).contains(&self.tournament_size) {
            let why = if most == self.population_size {
                "population_size".to_string()
            } else {
                format!("at most {MAX_TOURNAMENT_SIZE}: selection draws tournament_size contestants per parent, inside the plugin call, docs/LIMITS.md")
            };
            return Err(format!(
                "tournament_size = {} is invalid: expected an integer in 1..={most} ({why})",
                self.tournament_size
            ));
        }
        check_unit("crossover_fraction", self.crossover_fraction)?;
        check_unit("mutation_rate", self.mutation_rate)?;
        check_unit("elite_fraction", self.elite_fraction)?;
        if self.elite_count() >= self.population_size {
            return Err(format!(
                "elite_fraction = {} is invalid: it gives {} elites of a population of {}; \
                 expected a fraction in [0, 1] leaving at least one new child per generation",
                self.elite_fraction,
                self.elite_count(),
                self.population_size
            ));
        }
        if !(self.mutation_scale > 0.0 && self.mutation_scale <= 10.0) {
            return Err(format!(
                "mutation_scale = {} is invalid: expected a number in (0, 10]",
                self.mutation_scale
            ));
        }
        check_unit("mutation_shrink", self.mutation_shrink)?;
        Ok(())
    }

    /// Elites per generation: `round(elite_fraction · population_size)`, 2 with the defaults.
    pub fn elite_count(&self) -> usize {
        // Saturating cast; `validate` rejects a count that does not leave room for children.
        (self.elite_fraction * self.population_size as f64).round() as usize
    }

    /// Crossover children per generation after the first:
    /// `round(crossover_fraction · (population_size − elites))`, 14 with the defaults.
    pub fn crossover_count(&self) -> usize {
        let free = self.population_size.saturating_sub(self.elite_count());
        ((self.crossover_fraction * free as f64).round() as usize).min(free)
    }

    /// Mutation children per generation after the first: the remaining slots, 4 with the
    /// defaults.
    pub fn mutation_count(&self) -> usize {
        self.population_size
            .saturating_sub(self.elite_count())
            .saturating_sub(self.crossover_count())
    }

    /// Candidates evaluated per generation after the first (the elites are not re-evaluated):
    /// `population_size − elites`, 18 with the defaults.
    pub fn children_per_generation(&self) -> usize {
        self.crossover_count() + self.mutation_count()
    }

    /// Candidates evaluated in a whole run:
    /// `population_size + (generations − 1) · (population_size − elites)`, 1802 with the defaults.
    pub fn total_evaluations(&self) -> usize {
        self.population_size + self.generations.saturating_sub(1) * self.children_per_generation()
    }
}

fn check_unit(field: &str, value: f64) -> Result<(), String> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(format!(
            "{field} = {value} is invalid: expected a number in [0, 1]"
        ))
    }
}

/// [`gfsclik_optimizer::parse_config`], but a type error names its field: serde_json's message for
/// `{"population_size": -1}` says only "expected usize at line 1 column 22", so on failure each
/// field is parsed on its own to find the culprit.
fn parse_naming_field<T: serde::de::DeserializeOwned + Default>(
    config_json: &str,
) -> Result<T, CreateError> {
    let whole = gfsclik_optimizer::parse_config::<T>(config_json);
    let Err(CreateError::Config(message)) = &whole else {
        return whole;
    };
    if let Ok(serde_json::Value::Object(fields)) = serde_json::from_str(config_json) {
        for (name, value) in fields {
            let single = serde_json::Value::Object([(name.clone(), value)].into_iter().collect());
            if let Err(e) = serde_json::from_value::<T>(single) {
                return Err(CreateError::Config(format!("field `{name}`: {e}")));
            }
        }
    }
    Err(CreateError::Config(message.clone()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config_error(json: &str) -> String {
        match GaConfig::from_json(json) {
            Err(CreateError::Config(m)) => m,
            other => panic!("expected a config error for {json}, got {other:?}"),
        }
    }

    #[test]
    fn defaults_are_table_2() {
        let c = GaConfig::from_json("").unwrap();
        assert_eq!(c, GaConfig::default());
        assert_eq!(GaConfig::from_json("{}").unwrap(), c);
        assert_eq!(
            (c.elite_count(), c.crossover_count(), c.mutation_count()),
            (2, 14, 4)
        );
        assert_eq!(c.total_evaluations(), 1802);
        let json = serde_json::to_string(&c).unwrap();
        assert_eq!(GaConfig::from_json(&json).unwrap(), c);
    }

    #[test]
    fn rejects_out_of_range_fields_naming_them() {
        for (json, field, range) in [
            (
                r#"{"population_size": 1}"#,
                "population_size = 1",
                "2..=65536",
            ),
            (r#"{"generations": 0}"#, "generations = 0", "1..=100000000"),
            (r#"{"tournament_size": 0}"#, "tournament_size = 0", "1..=20"),
            (
                r#"{"tournament_size": 21}"#,
                "tournament_size = 21",
                "1..=20",
            ),
            (
                r#"{"population_size": 65536, "tournament_size": 65536}"#,
                "tournament_size = 65536",
                "1..=64 (at most 64",
            ),
            (
                r#"{"population_size": 65536, "tournament_size": 65}"#,
                "tournament_size = 65",
                "1..=64",
            ),
            (
                r#"{"crossover_fraction": 1.5}"#,
                "crossover_fraction = 1.5",
                "[0, 1]",
            ),
            (
                r#"{"mutation_rate": -0.1}"#,
                "mutation_rate = -0.1",
                "[0, 1]",
            ),
            (
                r#"{"elite_fraction": 1.2}"#,
                "elite_fraction = 1.2",
                "[0, 1]",
            ),
            (
                r#"{"elite_fraction": 0.98}"#,
                "elite_fraction = 0.98",
                "20 elites",
            ),
            (r#"{"mutation_scale": 0}"#, "mutation_scale = 0", "(0, 10]"),
            (r#"{"mutation_shrink": 2}"#, "mutation_shrink = 2", "[0, 1]"),
        ] {
            let m = config_error(json);
            assert!(m.contains(field) && m.contains(range), "{json}: {m}");
        }
    }

    #[test]
    fn rejects_malformed_json_naming_the_field() {
        let m = config_error(r#"{"population_size": -1}"#);
        assert!(m.contains("population_size"), "{m}");
        let m = config_error(r#"{"mutation_rate": 0.2, "mutation": "cauchy"}"#);
        assert!(m.contains("`mutation`") && m.contains("cauchy"), "{m}");
        let m = config_error(r#"{"populaton_size": 30}"#);
        assert!(m.contains("populaton_size"), "{m}");
        config_error("[1, 2]");
        config_error("{");
    }

    #[test]
    fn counts_follow_the_fractions() {
        let c = GaConfig {
            population_size: 7,
            generations: 3,
            elite_fraction: 0.0,
            crossover_fraction: 1.0,
            ..GaConfig::default()
        };
        c.validate().unwrap();
        assert_eq!(
            (c.elite_count(), c.crossover_count(), c.mutation_count()),
            (0, 7, 0)
        );
        assert_eq!(c.total_evaluations(), 21);
        let c = GaConfig {
            crossover_fraction: 0.0,
            ..GaConfig::default()
        };
        assert_eq!(
            (c.elite_count(), c.crossover_count(), c.mutation_count()),
            (2, 0, 18)
        );
    }
}
