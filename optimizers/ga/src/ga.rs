//! [`Ga`]: the generation loop as an ask/tell state machine.
//!
//! `ask` for generation 1 samples the initial population; `ask` for generation `g ≥ 2` breeds the
//! non-elite children from the population told for generation `g − 1`; `tell` assembles the new
//! population (elites first, then crossover children, then mutation children) and updates the
//! statistics. All draws of generation `g` come from stream `g` of a ChaCha8 generator seeded
//! with the run seed, so a batch depends only on the seed and the fitness values told so far.

use gfsclik_optimizer::{CreateError, Optimizer, SearchSpace};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::GaConfig;
use crate::operators::{mutate, sample_candidate, scattered_crossover, tournament, Mutation};

/// One evaluated member of a population.
#[derive(Debug, Clone, PartialEq)]
pub struct Individual {
    /// The candidate, one value per search-space variable.
    pub genes: Vec<f64>,
    /// Its fitness (lower is better).
    pub fitness: f64,
}

/// The paper's genetic algorithm (Table 2), MATLAB-style reproduction; see the crate docs.
#[derive(Debug, Clone)]
pub struct Ga {
    space: SearchSpace,
    config: GaConfig,
    seed: u64,
    /// Generations told so far (0 before the initial population is told).
    generation: usize,
    /// The population told for `generation`, in breeding order (elites, crossover, mutation).
    population: Vec<Individual>,
    /// The elites carried into the batch that was asked and not yet told.
    pending_elites: Vec<Individual>,
    /// The batch that was asked and not yet told.
    pending: Option<Vec<Vec<f64>>>,
    best: Option<Individual>,
    evaluations: usize,
}

impl Ga {
    /// Build a GA from an already validated configuration.
    ///
    /// # Errors
    /// [`CreateError::Config`] if `config` fails [`GaConfig::validate`].
    pub fn with_config(
        space: &SearchSpace,
        seed: u64,
        config: GaConfig,
    ) -> Result<Self, CreateError> {
        config.validate().map_err(CreateError::Config)?;
        Ok(Self {
            space: space.clone(),
            config,
            seed,
            generation: 0,
            population: Vec::new(),
            pending_elites: Vec::new(),
            pending: None,
            best: None,
            evaluations: 0,
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &GaConfig {
        &self.config
    }

    /// Generations told so far: 0 at the start, `config().generations` when finished.
    pub fn generation(&self) -> usize {
        self.generation
    }

    /// The population of the last told generation (elites first), empty before the first tell.
    pub fn population(&self) -> &[Individual] {
        &self.population
    }

    /// The best individual evaluated so far (lowest fitness; the earliest one on ties).
    pub fn best(&self) -> Option<&Individual> {
        self.best.as_ref()
    }

    /// Candidates told so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// Whether the configured number of generations has been told.
    pub fn is_finished(&self) -> bool {
        self.generation >= self.config.generations
    }

    /// The generator of generation `g`: stream `g` of ChaCha8 seeded with the run seed.
    fn rng_for(&self, g: usize) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(g as u64);
        rng
    }

    /// The elites and the children of generation `g ≥ 2`, bred from the current population.
    fn breed(&self, g: usize) -> (Vec<Individual>, Vec<Vec<f64>>) {
        let mut rng = self.rng_for(g);
        let fitness: Vec<f64> = self.population.iter().map(|i| i.fitness).collect();

        let mut ranking: Vec<usize> = (0..self.population.len()).collect();
        ranking.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]).then(a.cmp(&b)));
        let elites = ranking[..self.config.elite_count()]
            .iter()
            .map(|&i| self.population[i].clone())
            .collect();

        let size = self.config.tournament_size;
        let mut children = Vec::with_capacity(self.config.children_per_generation());
        for _ in 0..self.config.crossover_count() {
            let p1 = tournament(&fitness, size, &mut rng);
            let p2 = tournament(&fitness, size, &mut rng);
            children.push(scattered_crossover(
                &self.population[p1].genes,
                &self.population[p2].genes,
                &mut rng,
            ));
        }
        let shrink = self.config.mutation_shrink * (g - 1) as f64 / self.config.generations as f64;
        let mutation = Mutation {
            rate: self.config.mutation_rate,
            operator: self.config.mutation,
            relative_sigma: self.config.mutation_scale * (1.0 - shrink),
        };
        for _ in 0..self.config.mutation_count() {
            let parent = tournament(&fitness, size, &mut rng);
            children.push(mutate(
                &self.population[parent].genes,
                &self.space,
                &mutation,
                &mut rng,
            ));
        }
        (elites, children)
    }
}

impl Optimizer for Ga {
    fn new(space: &SearchSpace, seed: u64, config_json: &str) -> Result<Self, CreateError> {
        Self::with_config(space, seed, GaConfig::from_json(config_json)?)
    }

    fn default_config_json() -> String {
        serde_json::to_string(&GaConfig::default()).expect("GaConfig serializes to JSON")
    }

    fn ask(&mut self) -> Result<Vec<Vec<f64>>, String> {
        if let Some(pending) = &self.pending {
            return Err(format!(
                "ask called while the batch of {} candidates of generation {} awaits tell",
                pending.len(),
                self.generation + 1
            ));
        }
        if self.is_finished() {
            return Ok(Vec::new());
        }
        let g = self.generation + 1;
        let (elites, children) = if g == 1 {
            let mut rng = self.rng_for(g);
            let initial = (0..self.config.population_size)
                .map(|_| sample_candidate(&self.space, &mut rng))
                .collect();
            (Vec::new(), initial)
        } else {
            self.breed(g)
        };
        self.pending_elites = elites;
        self.pending = Some(children.clone());
        Ok(children)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), String> {
        let Some(batch) = self.pending.take() else {
            return Err("tell called without a pending ask".to_string());
        };
        if fitness.len() != batch.len() {
            let message = format!(
                "tell got {} fitness values, expected {} (one per candidate of the last ask)",
                fitness.len(),
                batch.len()
            );
            self.pending = Some(batch);
            return Err(message);
        }
        if let Some((i, f)) = fitness.iter().enumerate().find(|(_, f)| !f.is_finite()) {
            let message = format!("fitness {i} = {f} is invalid: expected a finite number");
            self.pending = Some(batch);
            return Err(message);
        }
        let mut population = std::mem::take(&mut self.pending_elites);
        population.extend(
            batch
                .into_iter()
                .zip(fitness)
                .map(|(genes, &fitness)| Individual { genes, fitness }),
        );
        for individual in &population[population.len() - fitness.len()..] {
            if self
                .best
                .as_ref()
                .is_none_or(|b| individual.fitness < b.fitness)
            {
                self.best = Some(individual.clone());
            }
        }
        self.population = population;
        self.evaluations += fitness.len();
        self.generation += 1;
        Ok(())
    }

    /// `{"generation", "evaluations", "best_fitness", "generation_best_fitness",
    /// "mean_fitness"}`: generations and candidates told so far, the best fitness of the run, and
    /// the best and mean fitness of the last told population (elites included); `null` before
    /// the first tell.
    fn status_json(&self) -> String {
        let fitness = self.population.iter().map(|i| i.fitness);
        let generation_best = fitness.clone().min_by(f64::total_cmp);
        let mean = (!self.population.is_empty())
            .then(|| fitness.sum::<f64>() / self.population.len() as f64);
        serde_json::json!({
            "generation": self.generation,
            "evaluations": self.evaluations,
            "best_fitness": self.best.as_ref().map(|b| b.fitness),
            "generation_best_fitness": generation_best,
            "mean_fitness": mean,
        })
        .to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gfsclik_optimizer::Variable;

    /// 6 reals in [−5, 5] and 6 integers in 1..=5 (the genome's rule range).
    fn mixed_space() -> SearchSpace {
        let mut variables = vec![
            Variable::Real {
                lower: -5.0,
                upper: 5.0
            };
            6
        ];
        variables.extend([Variable::Integer { lower: 1, upper: 5 }; 6]);
        SearchSpace::new(variables).unwrap()
    }

    /// Minimum 0 at reals = 1.3, integers = 4.
    fn mixed_sphere(x: &[f64]) -> f64 {
        x[..6].iter().map(|r| (r - 1.3).powi(2)).sum::<f64>()
            + x[6..].iter().map(|k| (k - 4.0).powi(2)).sum::<f64>()
    }

    /// Every batch of a whole run, as bit patterns.
    fn run(mut ga: Ga, f: impl Fn(&[f64]) -> f64) -> (Ga, Vec<Vec<Vec<u64>>>) {
        let mut batches = Vec::new();
        loop {
            let batch = ga.ask().unwrap();
            if batch.is_empty() {
                return (ga, batches);
            }
            let fitness: Vec<f64> = batch.iter().map(|x| f(x)).collect();
            ga.tell(&fitness).unwrap();
            batches.push(
                batch
                    .iter()
                    .map(|x| x.iter().map(|g| g.to_bits()).collect())
                    .collect(),
            );
        }
    }

    fn ga(seed: u64, config_json: &str) -> Ga {
        Ga::new(&mixed_space(), seed, config_json).unwrap()
    }

    #[test]
    fn default_run_has_the_documented_evaluation_count() {
        let (mut ga, batches) = run(ga(1, ""), mixed_sphere);
        assert_eq!(batches.len(), 100);
        assert_eq!(batches[0].len(), 20);
        assert!(batches[1..].iter().all(|b| b.len() == 18));
        assert_eq!(ga.evaluations(), 1802);
        assert_eq!(ga.evaluations(), ga.config().total_evaluations());
        assert_eq!(ga.generation(), 100);
        assert!(ga.ask().unwrap().is_empty(), "stays finished");
        let status: serde_json::Value = serde_json::from_str(&ga.status_json()).unwrap();
        assert_eq!(status["generation"], 100);
        assert_eq!(status["evaluations"], 1802);
        assert!(status["best_fitness"].as_f64().is_some());
        assert!(status["mean_fitness"].as_f64().is_some());
    }

    #[test]
    fn every_candidate_is_in_the_space_for_both_mutation_operators() {
        let space = mixed_space();
        for config in [
            r#"{"generations": 30}"#,
            r#"{"generations": 30, "mutation": "gaussian", "mutation_scale": 2.0, "mutation_shrink": 1}"#,
            r#"{"generations": 30, "mutation_rate": 1.0, "crossover_fraction": 0.0}"#,
        ] {
            let mut ga = ga(2, config);
            while let Some(batch) = Some(ga.ask().unwrap()).filter(|b| !b.is_empty()) {
                for x in &batch {
                    space.check(x).unwrap_or_else(|e| panic!("{config}: {e}"));
                }
                let fitness: Vec<f64> = batch.iter().map(|x| mixed_sphere(x)).collect();
                ga.tell(&fitness).unwrap();
            }
        }
    }

    #[test]
    fn same_seed_same_batches_different_seed_different_batches() {
        let (_, a) = run(ga(7, ""), mixed_sphere);
        let (_, b) = run(ga(7, ""), mixed_sphere);
        let (_, c) = run(ga(8, ""), mixed_sphere);
        assert_eq!(a, b);
        assert_ne!(a[0], c[0]);
        assert_ne!(a.last(), c.last());
    }

    #[test]
    fn elites_are_carried_over_and_the_best_never_worsens() {
        let mut ga = ga(3, r#"{"generations": 40}"#);
        let mut previous_best = f64::INFINITY;
        let mut previous_elites: Vec<Individual> = Vec::new();
        loop {
            let batch = ga.ask().unwrap();
            if batch.is_empty() {
                break;
            }
            let fitness: Vec<f64> = batch.iter().map(|x| mixed_sphere(x)).collect();
            ga.tell(&fitness).unwrap();
            let population = ga.population();
            assert_eq!(population.len(), 20);
            assert_eq!(&population[..previous_elites.len()], &previous_elites[..]);
            let generation_best = population
                .iter()
                .map(|i| i.fitness)
                .fold(f64::INFINITY, f64::min);
            assert!(
                generation_best <= previous_best,
                "{generation_best} > {previous_best}"
            );
            assert!(ga.best().is_some_and(|b| b.fitness <= generation_best));
            previous_best = generation_best;
            let mut ranked = population.to_vec();
            ranked.sort_by(|a, b| a.fitness.total_cmp(&b.fitness));
            previous_elites = ranked[..2].to_vec();
        }
    }

    #[test]
    fn minimises_a_mixed_integer_problem_far_below_its_initial_population() {
        // 10 seeded runs with the defaults (1802 evaluations); at most 1 may fall short of a
        // best fitness below 15 % of the initial population's best (observed: 1–8 %) or of
        // beating uniform random search given the same 1802 evaluations.
        let space = mixed_space();
        let mut failures = Vec::new();
        for seed in 0..10 {
            let mut ga = ga(seed, "");
            let initial = ga.ask().unwrap();
            let fitness: Vec<f64> = initial.iter().map(|x| mixed_sphere(x)).collect();
            let initial_best = fitness.iter().copied().fold(f64::INFINITY, f64::min);
            ga.tell(&fitness).unwrap();
            let (ga, _) = run(ga, mixed_sphere);
            let best = ga.best().unwrap().fitness;
            let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
            let random_best = (0..ga.evaluations())
                .map(|_| mixed_sphere(&sample_candidate(&space, &mut rng)))
                .fold(f64::INFINITY, f64::min);
            if !(best < 0.15 * initial_best && best < random_best) {
                failures.push((seed, initial_best, random_best, best));
            }
        }
        assert!(failures.len() <= 1, "runs that fell short: {failures:?}");
    }

    #[test]
    fn protocol_errors_keep_the_pending_batch() {
        let mut ga = ga(4, "");
        assert!(ga
            .tell(&[1.0])
            .unwrap_err()
            .contains("without a pending ask"));
        let batch = ga.ask().unwrap();
        assert!(ga.ask().unwrap_err().contains("awaits tell"));
        assert!(ga.tell(&[1.0; 3]).unwrap_err().contains("expected 20"));
        let mut fitness = vec![1.0; 20];
        fitness[5] = f64::NAN;
        assert!(ga.tell(&fitness).unwrap_err().contains("fitness 5 = NaN"));
        let fitness: Vec<f64> = batch.iter().map(|x| mixed_sphere(x)).collect();
        ga.tell(&fitness).unwrap();
        assert_eq!(ga.generation(), 1);
    }

    #[test]
    fn status_before_any_tell_has_nulls() {
        let status: serde_json::Value = serde_json::from_str(&ga(5, "").status_json()).unwrap();
        assert_eq!(status["generation"], 0);
        assert!(status["best_fitness"].is_null() && status["mean_fitness"].is_null());
    }

    #[test]
    fn default_config_json_round_trips() {
        let json = Ga::default_config_json();
        assert_eq!(GaConfig::from_json(&json).unwrap(), GaConfig::default());
        assert!(matches!(
            Ga::new(&mixed_space(), 0, r#"{"tournament_size": 99}"#),
            Err(CreateError::Config(m)) if m.contains("tournament_size")
        ));
    }
}
