//! The headroom of a task for constant gains, measured before any optimizer runs: plain CLIK
//! (the hand-tuned K_p⁰, K_d⁰), the **tuned constant gains** (the best constant multiplier pair
//! (m_p, m_d) on the task's training set, by mean J over a fixed grid: the baseline a control
//! engineer would pick) and the **per-instance oracle** (the best pair of the same grid on each
//! held-out instance by its own J: it sees the instance, so it bounds constant gains, it is not
//! an entry), side by side on the held-out sets (and `heldout-ood` where the task has one).
//!
//! The grid is m ∈ {2^(k/2) : k = −4 … 2} = {0.25, 0.354, 0.5, 0.707, 1, 1.414, 2} for each of
//! m_p and m_d (49 pairs, (1, 1) is plain CLIK; the same [0.25, 2] range as the gain scale of the
//! schedule env): on a 16-instance training set the tuning costs 49 × 16 = 784 episodes, under
//! the 2000 episodes of a board entry. Ties keep the first pair in grid order (m_p, then m_d,
//! ascending).
//!
//! Per held-out set, for plain CLIK, the tuned pair and the oracle: the mean J and its ratio to
//! plain CLIK's; the clean effort and RMSE ratios — geometric means over the instances on which
//! neither plain CLIK nor the candidate breaks a limit of the per-instance ratio to plain CLIK —;
//! and the violation rate (instances with a joint-limit or tracking-limit violation).

use crate::error::{Result, StudyError};
use gfsclik_env::config::Config;
use gfsclik_env::control::{GainScheduler, Gains, ScheduleInput};
use gfsclik_env::episode::{self, EpisodeSummary};
use gfsclik_env::task::{Instance, Split, TaskName, TaskSet};
use rayon::prelude::*;
use serde::Serialize;

/// The multipliers of the grid, for m_p and for m_d.
pub const GRID: [f64; 7] = [
    0.25,
    std::f64::consts::FRAC_1_SQRT_2 * 0.5,
    0.5,
    std::f64::consts::FRAC_1_SQRT_2,
    1.0,
    std::f64::consts::SQRT_2,
    2.0,
];

/// Every (m_p, m_d) pair of the grid, m_p major.
pub fn pairs() -> Vec<[f64; 2]> {
    GRID.iter()
        .flat_map(|&p| GRID.iter().map(move |&d| [p, d]))
        .collect()
}

/// Constant gain multipliers for a whole episode.
struct Fixed(Gains);

impl GainScheduler for Fixed {
    fn gains(&mut self, _input: &ScheduleInput) -> Gains {
        self.0
    }
}

/// Plain CLIK, the tuned pair or the oracle on one held-out set.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The pair (`None` for the oracle, whose pair differs per instance).
    pub pair: Option<[f64; 2]>,
    /// Mean J over the set.
    pub mean_fitness: f64,
    /// Mean J / plain CLIK's.
    pub fitness_ratio: f64,
    /// Geometric mean of effort / plain CLIK's over the clean instances (`None` without one).
    pub clean_effort_ratio: Option<f64>,
    /// Geometric mean of RMSE / plain CLIK's over the clean instances (`None` without one).
    pub clean_rmse_ratio: Option<f64>,
    /// Instances on which neither this nor plain CLIK breaks a limit.
    pub clean: usize,
    /// Instances with a violation.
    pub violations: usize,
    /// violations / instances.
    pub violation_rate: f64,
}

/// The three rows on one held-out set.
#[derive(Debug, Clone, Serialize)]
pub struct SetHeadroom {
    /// `heldout` or `heldout-ood`.
    pub split: Split,
    /// Instances measured (the first ones of the set).
    pub count: usize,
    /// Plain CLIK.
    pub clik: Row,
    /// The tuned constant pair.
    pub tuned: Row,
    /// The per-instance oracle.
    pub oracle: Row,
}

/// The headroom of one task.
#[derive(Debug, Clone, Serialize)]
pub struct Headroom {
    /// The task.
    pub task: TaskName,
    /// The grid of multipliers (for m_p and m_d).
    pub grid: Vec<f64>,
    /// The pair with the lowest mean J on the training set.
    pub tuned_pair: [f64; 2],
    /// Its mean J on the training set, and plain CLIK's.
    pub train_fitness: [f64; 2],
    /// Episodes spent tuning (pairs × training instances).
    pub tuning_episodes: usize,
    /// The held-out sets.
    pub sets: Vec<SetHeadroom>,
}

fn violated(s: &EpisodeSummary) -> bool {
    s.joint_limit_violated || s.tracking_limit_exceeded
}

/// Every pair's summary on every instance: `out[pair][instance]` (in parallel; the values do
/// not depend on the thread count).
fn grid_runs(instances: &[Instance]) -> Vec<Vec<EpisodeSummary>> {
    let pairs = pairs();
    let n = instances.len();
    let flat: Vec<EpisodeSummary> = (0..pairs.len() * n)
        .into_par_iter()
        .map(|k| {
            let [p, d] = pairs[k / n];
            let mut s = Fixed(Gains {
                kp_scale: p,
                kd_scale: d,
            });
            episode::run(&instances[k % n].prepared, &mut s, false).summary()
        })
        .collect();
    flat.chunks(n).map(<[EpisodeSummary]>::to_vec).collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n as f64
}

fn row(pair: Option<[f64; 2]>, runs: &[EpisodeSummary], clik: &[EpisodeSummary]) -> Row {
    let clean: Vec<(&EpisodeSummary, &EpisodeSummary)> = runs
        .iter()
        .zip(clik)
        .filter(|(r, c)| !violated(r) && !violated(c))
        .collect();
    let geo = |f: fn(&EpisodeSummary) -> f64| {
        (!clean.is_empty()).then(|| mean(clean.iter().map(|(r, c)| (f(r) / f(c)).ln())).exp())
    };
    let mean_fitness = mean(runs.iter().map(|r| r.fitness));
    let violations = runs.iter().filter(|r| violated(r)).count();
    Row {
        pair,
        mean_fitness,
        fitness_ratio: mean_fitness / mean(clik.iter().map(|c| c.fitness)),
        clean_effort_ratio: geo(|s| s.effort),
        clean_rmse_ratio: geo(|s| s.rmse),
        clean: clean.len(),
        violations,
        violation_rate: violations as f64 / runs.len() as f64,
    }
}

/// The index of the lowest value (the first of equal ones).
fn argmin(v: impl Iterator<Item = f64>) -> usize {
    v.enumerate()
        .fold(
            (0, f64::INFINITY),
            |(bi, bv), (i, x)| {
                if x < bv {
                    (i, x)
                } else {
                    (bi, bv)
                }
            },
        )
        .0
}

/// Measures the headroom of `task` under `cfg`: tunes on the whole training set, scores on the
/// first `max_instances` (all when `None`) of each held-out set.
pub fn measure(cfg: &Config, task: TaskName, max_instances: Option<usize>) -> Result<Headroom> {
    if max_instances == Some(0) {
        return Err(StudyError::invalid(
            "headroom instances: 0 (expected at least 1)".to_string(),
        ));
    }
    let pairs = pairs();
    let train = TaskSet::build(cfg, task, Split::Train)?;
    let runs = grid_runs(&train.instances);
    let train_j: Vec<f64> = runs
        .iter()
        .map(|r| mean(r.iter().map(|s| s.fitness)))
        .collect();
    let best = argmin(train_j.iter().copied());
    let tuned_pair = pairs[best];
    let mut sets = Vec::new();
    for &split in task.splits().iter().filter(|s| **s != Split::Train) {
        let set = TaskSet::build(cfg, task, split)?;
        let n = max_instances.map_or(set.len(), |m| m.min(set.len()));
        let instances = &set.instances[..n];
        let runs = grid_runs(instances);
        let clik: Vec<EpisodeSummary> = instances.iter().map(|i| i.clik).collect();
        let oracle: Vec<EpisodeSummary> = (0..n)
            .map(|i| runs[argmin(runs.iter().map(|r| r[i].fitness))][i])
            .collect();
        sets.push(SetHeadroom {
            split,
            count: n,
            clik: row(Some([1.0, 1.0]), &clik, &clik),
            tuned: row(Some(tuned_pair), &runs[best], &clik),
            oracle: row(None, &oracle, &clik),
        });
    }
    Ok(Headroom {
        task,
        grid: GRID.to_vec(),
        tuned_pair,
        train_fitness: [train_j[best], train.clik_fitness()],
        tuning_episodes: pairs.len() * train.len(),
        sets,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp)]
    use super::*;

    #[test]
    fn the_grid_holds_plain_clik_and_the_oracle_bounds_the_tuned_pair() {
        assert_eq!(pairs().len(), 49);
        assert!(pairs().contains(&[1.0, 1.0]));
        let mut cfg = Config::default();
        cfg.tasks.saturated.sizes.train_count = 2;
        cfg.tasks.saturated.sizes.heldout_count = 2;
        let h = measure(&cfg, TaskName::Saturated, None).unwrap();
        assert_eq!(h.tuning_episodes, 98);
        assert!(h.train_fitness[0] <= h.train_fitness[1]);
        assert_eq!(h.sets.len(), 2);
        for s in &h.sets {
            assert_eq!(s.clik.fitness_ratio, 1.0);
            let unit = (s.clik.clean > 0).then_some(1.0);
            assert_eq!(s.clik.clean_effort_ratio, unit);
            assert_eq!(s.clik.clean_rmse_ratio, unit);
            // The oracle picks the best pair per instance: no worse than any one pair.
            assert!(s.oracle.mean_fitness <= s.tuned.mean_fitness);
            assert!(s.oracle.mean_fitness <= s.clik.mean_fitness);
        }
        // Plain CLIK in the grid is the instance's own baseline, bit for bit.
        let set = TaskSet::build(&cfg, TaskName::Saturated, Split::Heldout).unwrap();
        let runs = grid_runs(&set.instances);
        let unit = pairs().iter().position(|p| *p == [1.0, 1.0]).unwrap();
        for (r, i) in runs[unit].iter().zip(&set.instances) {
            assert_eq!(*r, i.clik);
        }
    }
}
