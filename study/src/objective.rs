//! The fitness of eq. 15 as an optimizer objective: a raw 62-gene candidate → a GFS-CLIK episode
//! on one prepared scenario → J. Batches are evaluated in parallel with rayon; every episode is
//! independent and deterministic, so the fitness values do not depend on the thread count.

use crate::error::{Result, ResultExt};
use gfsclik_env::config::Config;
use gfsclik_env::control::{ConstantScheduler, FuzzyScheduler};
use gfsclik_env::episode::{self, EpisodeResult, PreparedScenario};
use gfsclik_env::genome::{gene_specs, GeneKind, Genome};
use gfsclik_env::scenario::{Scenario, ScenarioId};
use gfsclik_env::task::{set_fitness, set_fitness_until, TaskSet};
use gfsclik_optimizer::{SearchSpace, Variable};
use std::sync::atomic::AtomicBool;

/// The search space of the raw genome (Table 3 of the paper: 12 bounded reals, 50 integers in
/// 1…5), built from the core's gene specs so that the two can never disagree.
pub fn genome_space() -> Result<SearchSpace> {
    let vars = gene_specs()
        .into_iter()
        .map(|g| match g.kind {
            GeneKind::Real { lo, hi } => Variable::Real {
                lower: lo,
                upper: hi,
            },
            GeneKind::Integer { lo, hi } => Variable::Integer {
                lower: lo,
                upper: hi,
            },
        })
        .collect();
    SearchSpace::new(vars).context("the genome's search space is invalid (a bug)")
}

/// What genomes are scored on: one scenario, or a task's set (the mean J over its instances,
/// [`gfsclik_env::task::set_fitness`]), prepared once.
pub struct Objective {
    prepared: Vec<PreparedScenario>,
    gain_scale: f64,
}

impl Objective {
    /// Prepares scenario `id` under `cfg`.
    pub fn new(cfg: &Config, id: &ScenarioId) -> Result<Self> {
        let scenario = id.build(cfg)?;
        Self::from_scenario(cfg, &scenario)
    }

    /// Prepares an already built scenario under `cfg`.
    pub fn from_scenario(cfg: &Config, scenario: &Scenario) -> Result<Self> {
        let prepared = PreparedScenario::new(cfg, scenario)
            .with_context(|| format!("cannot prepare scenario `{}`", scenario.name))?;
        Ok(Self {
            prepared: vec![prepared],
            gain_scale: cfg.scheduler.gain_scale,
        })
    }

    /// The set fitness of a task's set: one evaluation costs `set.len()` episodes.
    pub fn for_set(cfg: &Config, set: &TaskSet) -> Self {
        Self {
            prepared: set.instances.iter().map(|i| i.prepared.clone()).collect(),
            gain_scale: cfg.scheduler.gain_scale,
        }
    }

    /// Closed-loop episodes per evaluation (1 for a scenario, N for an N-instance set).
    pub fn episodes_per_evaluation(&self) -> usize {
        self.prepared.len()
    }

    /// The GFS-CLIK episode of one genome on the first instance (the scenario of a scenario
    /// objective).
    pub fn run_genome(&self, genome: &Genome, record_trace: bool) -> EpisodeResult {
        let mut scheduler = FuzzyScheduler::new(genome.clone(), self.gain_scale);
        episode::run(&self.prepared[0], &mut scheduler, record_trace)
    }

    /// The plain-CLIK episode (hand-tuned gains) on the first instance.
    pub fn run_clik(&self, record_trace: bool) -> EpisodeResult {
        episode::run(&self.prepared[0], &mut ConstantScheduler, record_trace)
    }

    /// J of every raw candidate, in order, evaluated in parallel.
    ///
    /// # Errors
    /// If a candidate is not a valid raw genome (the message names the candidate and the gene).
    pub fn fitness_batch(&self, batch: &[Vec<f64>]) -> Result<Vec<f64>> {
        let genomes = batch
            .iter()
            .enumerate()
            .map(|(i, raw)| {
                Genome::from_raw(raw)
                    .with_context(|| format!("candidate {i} is not a valid genome"))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(self.fitness_of(&genomes))
    }

    /// J of every genome, in order, evaluated in parallel (already valid genomes: no error).
    pub fn fitness_of(&self, genomes: &[Genome]) -> Vec<f64> {
        set_fitness(
            self.prepared.len(),
            |i| &self.prepared[i],
            genomes,
            self.gain_scale,
        )
    }

    /// [`Self::fitness_of`], or `None` soon after `stop` is raised (within about one episode
    /// per worker thread: [`gfsclik_env::task::set_fitness_until`]).
    pub fn fitness_of_until(&self, genomes: &[Genome], stop: &AtomicBool) -> Option<Vec<f64>> {
        set_fitness_until(
            self.prepared.len(),
            |i| &self.prepared[i],
            genomes,
            self.gain_scale,
            stop,
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn space_matches_the_genome() {
        let space = genome_space().unwrap();
        assert_eq!(space.len(), gfsclik_env::genome::GENOME_LEN);
        space.check(Genome::neutral().raw()).unwrap();
        assert_eq!(
            space.variables().iter().filter(|v| v.is_integer()).count(),
            50
        );
    }

    #[test]
    fn neutral_genome_scores_like_plain_clik() {
        let obj = Objective::new(&Config::default(), &ScenarioId::Train).unwrap();
        let j = obj
            .fitness_batch(&[Genome::neutral().raw().to_vec()])
            .unwrap();
        let clik = obj.run_clik(false);
        assert!((j[0] - clik.fitness).abs() <= 1e-9 * clik.fitness);
    }
}
