//! A solution against plain CLIK on a set of a benchmark task ([`gfsclik_env::task`]): its set
//! fitness (the mean J), the medians over the instances of its effort and RMSE ratios to plain
//! CLIK on the same instance, its win counts and its violations. `gfsclik evaluate --task`,
//! every study run on a task and `gfsclik.evaluate_task` go through [`evaluate_set`].

use crate::error::{bail, Result, StudyError};
use crate::record::EpisodeMetrics;
use crate::stats::median;
use gfsclik_env::config::Config;
use gfsclik_env::genome::Genome;
use gfsclik_env::task::{self, Split, TaskName, TaskSet};
use serde::{Deserialize, Serialize};

/// A solution on one set of a task, against plain CLIK on the same instances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetEvaluation {
    /// The task.
    pub task: TaskName,
    /// Which of its sets.
    pub split: Split,
    /// Instances.
    pub count: usize,
    /// The solution's set fitness: the mean over the instances of J.
    pub mean_fitness: f64,
    /// Plain CLIK's set fitness.
    pub clik_mean_fitness: f64,
    /// Median over the instances of effort / plain CLIK's effort.
    pub median_effort_ratio: f64,
    /// Median over the instances of RMSE / plain CLIK's RMSE.
    pub median_rmse_ratio: f64,
    /// Instances on which the solution's effort is strictly lower.
    pub effort_lower: usize,
    /// Instances on which the solution's RMSE is strictly lower.
    pub rmse_better: usize,
    /// Instances on which the solution's J is strictly lower.
    pub fitness_better: usize,
    /// Instances on which the solution incurred a penalty (a joint or tracking limit, the
    /// relative RMSE limit of `paths-accurate`, or a divergence).
    pub violations: usize,
    /// Instances on which plain CLIK incurred one.
    pub clik_violations: usize,
}

/// A solution's value of a metric over plain CLIK's on the same instance (1 when plain CLIK's
/// is 0: both perfect).
pub fn ratio(solution: f64, clik: f64) -> f64 {
    if clik > 0.0 {
        solution / clik
    } else {
        1.0
    }
}

/// Whether an episode incurred a penalty (a joint or tracking limit, the relative RMSE limit, or
/// a divergence).
pub fn violated(m: &EpisodeMetrics) -> bool {
    m.joint_limit_violated || m.tracking_limit_exceeded
}

/// The evaluation of a solution whose per-instance episodes are `solution` (in the set's
/// order; run here for a genome, by the runner for a policy).
///
/// # Errors
/// When `solution` does not hold one finite result per instance.
pub fn evaluate_set(set: &TaskSet, solution: &[EpisodeMetrics]) -> Result<SetEvaluation> {
    if solution.len() != set.len() {
        bail!(
            "{} results on {}/{}: expected one per instance ({})",
            solution.len(),
            set.task,
            set.split,
            set.len()
        );
    }
    for (m, inst) in solution.iter().zip(&set.instances) {
        m.check(&format!("instance `{}`", inst.prepared.scenario().name))?;
    }
    let clik: Vec<EpisodeMetrics> = set.instances.iter().map(|i| i.clik.into()).collect();
    let ratio = |f: fn(&EpisodeMetrics) -> f64| -> Vec<f64> {
        solution
            .iter()
            .zip(&clik)
            .map(|(g, c)| ratio(f(g), f(c)))
            .collect()
    };
    let count = |f: &dyn Fn(&EpisodeMetrics, &EpisodeMetrics) -> bool| {
        solution.iter().zip(&clik).filter(|(g, c)| f(g, c)).count()
    };
    let empty = || StudyError::invalid(format!("{}/{} has no instance", set.task, set.split));
    Ok(SetEvaluation {
        task: set.task,
        split: set.split,
        count: set.len(),
        mean_fitness: task::mean(&solution.iter().map(|m| m.fitness).collect::<Vec<_>>()),
        clik_mean_fitness: set.clik_fitness(),
        median_effort_ratio: median(&ratio(|m| m.effort)).ok_or_else(empty)?,
        median_rmse_ratio: median(&ratio(|m| m.rmse)).ok_or_else(empty)?,
        effort_lower: count(&|g, c| g.effort < c.effort),
        rmse_better: count(&|g, c| g.rmse < c.rmse),
        fitness_better: count(&|g, c| g.fitness < c.fitness),
        violations: solution.iter().filter(|m| violated(m)).count(),
        clik_violations: clik.iter().filter(|m| violated(m)).count(),
    })
}

/// A genome's episodes on every instance of `set` (in parallel, in order) and their evaluation.
pub fn evaluate_genome(
    set: &TaskSet,
    genome: &Genome,
) -> Result<(Vec<EpisodeMetrics>, SetEvaluation)> {
    evaluate_genome_until(set, genome, &std::sync::atomic::AtomicBool::new(false))
}

/// [`evaluate_genome`] that can be stopped: [`StudyError::Interrupted`](crate::StudyError)
/// within about one episode per worker thread after `stop` is raised.
pub fn evaluate_genome_until(
    set: &TaskSet,
    genome: &Genome,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<(Vec<EpisodeMetrics>, SetEvaluation)> {
    let runs: Vec<EpisodeMetrics> = set
        .run_genome_until(genome, false, stop)
        .ok_or(crate::StudyError::Interrupted)?
        .iter()
        .map(EpisodeMetrics::from)
        .collect();
    let eval = evaluate_set(set, &runs)?;
    Ok((runs, eval))
}

/// The hash of a task's definition under `cfg` (16 hex digits), kept in every record.
pub fn definition_hash(cfg: &Config, task: TaskName) -> Result<String> {
    let json = serde_json::to_string(&task::definition(cfg, task))?;
    Ok(crate::spec::fnv1a64(json.as_bytes()))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn cfg() -> Config {
        let mut cfg = Config::default();
        cfg.tasks.paths.sizes.train_count = 3;
        cfg.monte_carlo.count = 4;
        cfg
    }

    #[test]
    fn plain_clik_against_itself_ties_everywhere() {
        let cfg = cfg();
        let set = TaskSet::build(&cfg, TaskName::Paths, Split::Train).unwrap();
        let (runs, e) = evaluate_genome(&set, &Genome::neutral()).unwrap();
        assert_eq!(runs.len(), 3);
        assert!((e.mean_fitness / e.clik_mean_fitness - 1.0).abs() < 1e-9);
        assert!((e.median_effort_ratio - 1.0).abs() < 1e-9);
        assert!((e.median_rmse_ratio - 1.0).abs() < 1e-9);
        // Plain CLIK's own violations (the sets are not filtered on them) are matched.
        assert_eq!(e.violations, e.clik_violations);
        assert_eq!((e.effort_lower, e.rmse_better), (0, 0));
    }

    #[test]
    fn wrong_result_counts_are_refused() {
        let cfg = cfg();
        let set = TaskSet::build(&cfg, TaskName::Paper, Split::Heldout).unwrap();
        let err = evaluate_set(&set, &[]).unwrap_err().to_string();
        assert!(err.contains("0 results") && err.contains("(5)"), "{err}");
    }

    #[test]
    fn hashes_follow_the_definition() {
        let cfg = cfg();
        let h = definition_hash(&cfg, TaskName::Paths).unwrap();
        assert_eq!(h, definition_hash(&cfg, TaskName::Paths).unwrap());
        assert_ne!(h, definition_hash(&cfg, TaskName::Payload).unwrap());
        let mut other = cfg.clone();
        other.tasks.paths.sizes.heldout_count = 7;
        assert_ne!(h, definition_hash(&other, TaskName::Paths).unwrap());
    }
}
