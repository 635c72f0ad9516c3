//! The one comparison of the paper's protocol: a solution against plain CLIK on a set of
//! scenarios. On one scenario both episodes are kept whole ([`compare`]); on the Monte Carlo set
//! each trajectory keeps its [`EpisodeMetrics`], and [`wins`] counts where the solution is
//! strictly better, with its violations and medians. `gfsclik evaluate`, `gfsclik reproduce` and
//! every study evaluation go through here.

use crate::error::{bail, Result};
use crate::objective::Objective;
use crate::progress::Progress;
use crate::record::{EpisodeMetrics, MonteCarloWins};
use crate::stats::median;
use gfsclik_env::config::Config;
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};

/// Plain CLIK and GFS-CLIK on the same scenario.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Scenario id.
    pub scenario: String,
    /// Plain CLIK (hand-tuned gains).
    pub clik: EpisodeResult,
    /// GFS-CLIK (the genome's schedule).
    pub gfs: EpisodeResult,
}

/// Runs both controllers on `id`; traces are kept when `trace` is set (for figures).
pub fn compare(cfg: &Config, genome: &Genome, id: &ScenarioId, trace: bool) -> Result<Comparison> {
    let objective = Objective::new(cfg, id)?;
    Ok(Comparison {
        scenario: id.to_string(),
        clik: objective.run_clik(trace),
        gfs: objective.run_genome(genome, trace),
    })
}

/// `run` on Monte Carlo trajectories `0..count` of `cfg`, in parallel, results in index order
/// (each trajectory is prepared once and may be run by several controllers). `progress` sees
/// one `begin`/`finish` labelled `label` and an `advance` per trajectory.
pub fn over_monte_carlo<T: Send>(
    cfg: &Config,
    count: usize,
    label: &str,
    progress: &dyn Progress,
    run: impl Fn(&Objective) -> T + Sync,
) -> Result<Vec<T>> {
    progress.begin(label, count as u64);
    let done = AtomicU64::new(0);
    let out = (0..count)
        .into_par_iter()
        .map(|i| {
            let v = run(&Objective::new(cfg, &ScenarioId::MonteCarlo(i))?);
            let n = done.fetch_add(1, Ordering::SeqCst) + 1;
            progress.advance(n, "trajectories");
            Ok(v)
        })
        .collect::<Result<Vec<_>>>()?;
    progress.finish(&format!("{count} trajectories"));
    Ok(out)
}

/// One controller's counts over a set of trajectories.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tally {
    /// Trajectories on which a joint left its limits.
    pub joint_limit_violations: usize,
    /// Trajectories with a tracking violation or divergence.
    pub tracking_violations: usize,
    /// Median effort.
    pub median_effort: f64,
    /// Median RMSE (m).
    pub median_rmse: f64,
}

impl Tally {
    /// The tally of `runs` (None when there are none: a median of nothing is not a number).
    pub fn of(runs: &[EpisodeMetrics]) -> Option<Self> {
        let effort: Vec<f64> = runs.iter().map(|m| m.effort).collect();
        let rmse: Vec<f64> = runs.iter().map(|m| m.rmse).collect();
        Some(Self {
            joint_limit_violations: runs.iter().filter(|m| m.joint_limit_violated).count(),
            tracking_violations: runs.iter().filter(|m| m.tracking_limit_exceeded).count(),
            median_effort: median(&effort)?,
            median_rmse: median(&rmse)?,
        })
    }
}

/// A solution's wins over plain CLIK (strictly better, trajectory by trajectory; `gfs` and
/// `clik` in the same order), its violations and medians. `seed` is the set's generator seed.
///
/// # Errors
/// When the two sets differ in length or are empty.
pub fn wins(gfs: &[EpisodeMetrics], clik: &[EpisodeMetrics], seed: u64) -> Result<MonteCarloWins> {
    if gfs.len() != clik.len() {
        bail!(
            "{} solution results against {} plain-CLIK results: expected one of each per trajectory",
            gfs.len(),
            clik.len()
        );
    }
    let Some(tally) = Tally::of(gfs) else {
        bail!("no Monte Carlo trajectory to compare on: expected at least one");
    };
    let n = |f: &dyn Fn(&EpisodeMetrics, &EpisodeMetrics) -> bool| {
        gfs.iter().zip(clik).filter(|(g, c)| f(g, c)).count()
    };
    Ok(MonteCarloWins {
        count: gfs.len(),
        seed,
        effort_lower: n(&|g, c| g.effort < c.effort),
        rmse_better: n(&|g, c| g.rmse < c.rmse),
        fitness_better: n(&|g, c| g.fitness < c.fitness),
        joint_limit_violations: tally.joint_limit_violations,
        tracking_violations: tally.tracking_violations,
        median_effort: tally.median_effort,
        median_rmse: tally.median_rmse,
    })
}

/// One Monte Carlo trajectory under both controllers.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MonteCarloRun {
    /// Index (scenario `mc:<index>`).
    pub index: usize,
    /// Plain CLIK.
    pub clik: EpisodeMetrics,
    /// GFS-CLIK.
    pub gfs: EpisodeMetrics,
}

/// The Monte Carlo study of one genome, both controllers' side of it.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarloSummary {
    /// Number of trajectories.
    pub count: usize,
    /// Generator seed (`monte_carlo.seed`).
    pub seed: u64,
    /// Trajectories on which the GFS effort is strictly lower (paper: 200/200).
    pub effort_lower: usize,
    /// Trajectories on which the GFS RMSE is strictly lower (paper: 127/200).
    pub rmse_better: usize,
    /// Trajectories on which the GFS fitness J is strictly lower.
    pub fitness_better: usize,
    /// Joint-limit violations under plain CLIK.
    pub clik_joint_limit_violations: usize,
    /// Joint-limit violations under the GFS.
    pub gfs_joint_limit_violations: usize,
    /// Tracking-limit violations (or divergences) under plain CLIK.
    pub clik_tracking_violations: usize,
    /// Tracking-limit violations (or divergences) under the GFS.
    pub gfs_tracking_violations: usize,
    /// Median effort under plain CLIK.
    pub clik_median_effort: f64,
    /// Median effort under the GFS.
    pub gfs_median_effort: f64,
    /// Median RMSE under plain CLIK (m).
    pub clik_median_rmse: f64,
    /// Median RMSE under the GFS (m).
    pub gfs_median_rmse: f64,
    /// Every run, in index order.
    pub runs: Vec<MonteCarloRun>,
}

/// Runs every Monte Carlo trajectory of `cfg` under both controllers, in parallel.
pub fn monte_carlo(
    cfg: &Config,
    genome: &Genome,
    progress: &dyn Progress,
) -> Result<MonteCarloSummary> {
    let count = cfg.monte_carlo.count;
    let pairs = over_monte_carlo(cfg, count, "monte carlo", progress, |o| {
        (
            EpisodeMetrics::from(&o.run_clik(false)),
            EpisodeMetrics::from(&o.run_genome(genome, false)),
        )
    })?;
    let (clik, gfs): (Vec<_>, Vec<_>) = pairs.iter().copied().unzip();
    let seed = cfg.monte_carlo.seed;
    let g = wins(&gfs, &clik, seed)?;
    let c = wins(&clik, &gfs, seed)?;
    Ok(MonteCarloSummary {
        count,
        seed,
        effort_lower: g.effort_lower,
        rmse_better: g.rmse_better,
        fitness_better: g.fitness_better,
        clik_joint_limit_violations: c.joint_limit_violations,
        gfs_joint_limit_violations: g.joint_limit_violations,
        clik_tracking_violations: c.tracking_violations,
        gfs_tracking_violations: g.tracking_violations,
        clik_median_effort: c.median_effort,
        gfs_median_effort: g.median_effort,
        clik_median_rmse: c.median_rmse,
        gfs_median_rmse: g.median_rmse,
        runs: pairs
            .into_iter()
            .enumerate()
            .map(|(index, (clik, gfs))| MonteCarloRun { index, clik, gfs })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp)]
    use super::*;

    fn m(effort: f64, rmse: f64, joint: bool) -> EpisodeMetrics {
        EpisodeMetrics {
            fitness: effort,
            effort,
            rmse,
            joint_limit_violated: joint,
            tracking_limit_exceeded: false,
        }
    }

    #[test]
    fn wins_count_strict_improvements() {
        let gfs = [m(1.0, 0.2, true), m(2.0, 0.1, false), m(3.0, 0.3, false)];
        let clik = [m(2.0, 0.2, false), m(2.0, 0.2, false), m(1.0, 0.4, false)];
        let w = wins(&gfs, &clik, 7).unwrap();
        assert_eq!(
            (
                w.count,
                w.effort_lower,
                w.rmse_better,
                w.joint_limit_violations
            ),
            (3, 1, 2, 1)
        );
        assert_eq!((w.median_effort, w.median_rmse), (2.0, 0.2));
        assert!(wins(&gfs, &clik[..2], 7).is_err());
        assert!(wins(&[], &[], 7).is_err());
    }
}
