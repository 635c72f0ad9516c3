//! The paper's evaluation protocol: plain CLIK against a GFS on one scenario, and on the whole
//! Monte Carlo set (how often the GFS has the lower effort, and the lower RMSE).

use crate::objective::Objective;
use crate::progress::Progress;
use anyhow::Result;
use gfsclik_env::config::Config;
use gfsclik_env::episode::EpisodeResult;
use gfsclik_env::genome::Genome;
use gfsclik_env::scenario::ScenarioId;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Mutex;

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

/// The numbers of one run that the Monte Carlo study keeps.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Metrics {
    /// Effort ∫τᵀτ dt.
    pub effort: f64,
    /// RMSE (m).
    pub rmse: f64,
    /// Fitness J.
    pub fitness: f64,
    /// Whether a joint left its limits.
    pub joint_limit_violated: bool,
    /// Whether the position or velocity limit was exceeded, or the run diverged.
    pub tracking_limit_exceeded: bool,
}

impl From<&EpisodeResult> for Metrics {
    fn from(r: &EpisodeResult) -> Self {
        Self {
            effort: r.effort,
            rmse: r.rmse,
            fitness: r.fitness,
            joint_limit_violated: r.joint_limit_violated,
            tracking_limit_exceeded: r.position_violation_time_s.is_some()
                || r.velocity_violation_time_s.is_some()
                || r.divergence.is_some(),
        }
    }
}

/// One Monte Carlo trajectory under both controllers.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct MonteCarloRun {
    /// Index (scenario `mc:<index>`).
    pub index: usize,
    /// Plain CLIK.
    pub clik: Metrics,
    /// GFS-CLIK.
    pub gfs: Metrics,
}

/// The Monte Carlo study.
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

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs every Monte Carlo trajectory under both controllers, in parallel.
pub fn monte_carlo(cfg: &Config, genome: &Genome, progress: bool) -> Result<MonteCarloSummary> {
    let count = cfg.monte_carlo.count;
    let bar = Mutex::new((Progress::new("monte carlo", count as u64, progress), 0u64));
    let runs = (0..count)
        .into_par_iter()
        .map(|index| {
            let c = compare(cfg, genome, &ScenarioId::MonteCarlo(index), false)?;
            if let Ok(mut guard) = bar.lock() {
                let (p, done) = &mut *guard;
                *done += 1;
                p.update(*done, "trajectories");
            }
            Ok(MonteCarloRun {
                index,
                clik: Metrics::from(&c.clik),
                gfs: Metrics::from(&c.gfs),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if let Ok(mut guard) = bar.lock() {
        guard.0.finish(&format!("{count} trajectories"));
    }
    let n = |f: &dyn Fn(&MonteCarloRun) -> bool| runs.iter().filter(|r| f(r)).count();
    Ok(MonteCarloSummary {
        count,
        seed: cfg.monte_carlo.seed,
        effort_lower: n(&|r| r.gfs.effort < r.clik.effort),
        rmse_better: n(&|r| r.gfs.rmse < r.clik.rmse),
        fitness_better: n(&|r| r.gfs.fitness < r.clik.fitness),
        clik_joint_limit_violations: n(&|r| r.clik.joint_limit_violated),
        gfs_joint_limit_violations: n(&|r| r.gfs.joint_limit_violated),
        clik_tracking_violations: n(&|r| r.clik.tracking_limit_exceeded),
        gfs_tracking_violations: n(&|r| r.gfs.tracking_limit_exceeded),
        clik_median_effort: median(runs.iter().map(|r| r.clik.effort).collect()),
        gfs_median_effort: median(runs.iter().map(|r| r.gfs.effort).collect()),
        clik_median_rmse: median(runs.iter().map(|r| r.clik.rmse).collect()),
        gfs_median_rmse: median(runs.iter().map(|r| r.gfs.rmse).collect()),
        runs,
    })
}

/// How a joint-limit outcome reads in a table.
pub fn joint_text(r: &EpisodeResult) -> String {
    match &r.joint_limit {
        None => "none".to_string(),
        Some(v) => {
            let side = if v.angle_rad > v.limits_rad[1] {
                format!("> {}", crate::report::num(v.limits_rad[1]))
            } else {
                format!("< {}", crate::report::num(v.limits_rad[0]))
            };
            format!("θ{} {side} at {} s", v.joint, crate::report::num(v.time_s))
        }
    }
}
