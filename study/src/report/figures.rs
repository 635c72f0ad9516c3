//! The board's figures, per run target: convergence, Pareto, interval and performance-profile
//! plots (drawn by [`super::plot`]).

use super::format::rank_text;
use super::plot::{self, render_convergence, ConvergencePlotInput, PlotFormat};
use crate::error::Result;
use crate::leaderboard::{Baseline, Leaderboard, Row};
use crate::spec::Study;
use gfsclik_env::task::TaskName;

/// The file stem of a run target's figures: `<task>`, or `paper-<scenario>` when the `paper`
/// task has several training scenarios.
pub fn figure_stem(board: &Leaderboard, row_scenario: &str, task: TaskName) -> String {
    if task == TaskName::Paper && board.scenarios.len() > 1 {
        format!("paper-{row_scenario}")
    } else {
        task.to_string()
    }
}

/// The convergence figure of one run target in `format`: the median anytime curve of every
/// entry with runs on it.
pub fn convergence_figure(
    board: &Leaderboard,
    clik: &Baseline,
    format: PlotFormat,
) -> Result<Option<Vec<u8>>> {
    let rows: Vec<&Row> = board
        .rows
        .iter()
        .filter(|r| r.scenario == clik.scenario && r.task == clik.task)
        .collect();
    let points: Vec<Vec<(u64, f64)>> = rows
        .iter()
        .map(|r| r.anytime.iter().map(|p| (p.episodes, p.median)).collect())
        .collect();
    let curves: Vec<(&str, &[(u64, f64)])> = rows
        .iter()
        .zip(&points)
        .filter(|(_, p)| !p.is_empty())
        .map(|(r, p)| (r.id.as_str(), p.as_slice()))
        .collect();
    if curves.is_empty() {
        return Ok(None);
    }
    let title = format!(
        "{}: median best training J over {} seeds, {} episodes per run",
        clik.scenario,
        board.seeds.len(),
        board.budget
    );
    render_convergence(
        format,
        &ConvergencePlotInput {
            curves: &curves,
            baseline: Some(("plain CLIK", clik.train_j)),
            title: Some(&title),
        },
    )
    .map(Some)
}

/// The Pareto figure of one run target in `format`: per run the median held-out effort and
/// RMSE ratios to plain CLIK, a distinct colour and marker per entry (None without runs).
pub fn pareto_figure(
    board: &Leaderboard,
    clik: &Baseline,
    format: PlotFormat,
) -> Result<Option<Vec<u8>>> {
    let rows: Vec<&Row> = board
        .rows
        .iter()
        .filter(|r| r.scenario == clik.scenario && r.task == clik.task && !r.seeds.is_empty())
        .collect();
    if rows.is_empty() {
        return Ok(None);
    }
    let points: Vec<Vec<(f64, f64)>> = rows
        .iter()
        .map(|r| {
            r.seeds
                .iter()
                .map(|s| (s.heldout_effort_ratio, s.heldout_rmse_ratio))
                .collect()
        })
        .collect();
    let series: Vec<plot::ParetoSeries<'_>> = rows
        .iter()
        .zip(&points)
        .map(|(r, p)| plot::ParetoSeries {
            label: &r.id,
            points: p,
        })
        .collect();
    plot::render_pareto(
        format,
        &plot::ParetoPlotInput {
            target: &clik.scenario,
            series: &series,
        },
    )
    .map(Some)
}

/// The interval figure of one run target in `format`: its ranked entries, best first, each with
/// its clean effort IQM, 95 % interval and runs (None without a ranked entry).
pub fn interval_figure(
    board: &Leaderboard,
    clik: &Baseline,
    format: PlotFormat,
) -> Result<Option<Vec<u8>>> {
    let Some(ranking) = board.rankings.iter().find(|r| r.scenario == clik.scenario) else {
        return Ok(None);
    };
    let mut rows: Vec<plot::IntervalRow> = Vec::new();
    for p in &ranking.placed {
        let Some(r) = board
            .rows
            .iter()
            .find(|r| r.id == p.id && r.scenario == clik.scenario)
        else {
            continue;
        };
        let e = p.clean_effort;
        rows.push(plot::IntervalRow {
            label: format!("{} ({})", r.id, rank_text(p.best, p.worst)),
            estimate: (e.lo, e.value, e.hi),
            runs: r
                .seeds
                .iter()
                .filter_map(|s| s.score.clean_effort_ratio)
                .collect(),
        });
    }
    if rows.is_empty() {
        return Ok(None);
    }
    plot::render_intervals(
        format,
        &plot::IntervalPlotInput {
            target: &clik.scenario,
            rows: &rows,
        },
    )
    .map(Some)
}

/// The performance profile of one run target in `format`, from the records of its rows' runs
/// and plain CLIK's per-instance results (None without a finished run).
pub fn profile_figure(
    study: &Study,
    file: &crate::record::RecordFile,
    clik: &Baseline,
    format: PlotFormat,
) -> Result<Option<Vec<u8>>> {
    let base = &clik.heldout_instances;
    let mut curves = Vec::new();
    for entry in &study.entries {
        let Some(target) = study
            .targets()
            .into_iter()
            .find(|t| t.to_string() == clik.scenario)
        else {
            continue;
        };
        let mut ratios = Vec::new();
        let mut pairs = 0;
        for &seed in &study.seeds {
            let Some(r) = file.get(&study.run_key(entry, &target, seed)?) else {
                continue;
            };
            let sol = &r.evaluation.instances.heldout;
            if sol.len() != base.len() {
                continue;
            }
            pairs += sol.len();
            ratios.extend(
                (0..sol.len())
                    .filter(|&i| !sol.violated(i))
                    .map(|i| crate::task::ratio(sol.effort[i], base.effort[i])),
            );
        }
        if pairs > 0 {
            curves.push(plot::ProfileCurve {
                label: entry.id.clone(),
                feasible_ratios: ratios,
                pairs,
            });
        }
    }
    if curves.is_empty() {
        return Ok(None);
    }
    let feasible = (0..base.len()).filter(|&i| !base.violated(i)).count();
    plot::render_profile(
        format,
        &plot::ProfilePlotInput {
            target: &clik.scenario,
            curves: &curves,
            clik_feasible: feasible as f64 / base.len().max(1) as f64,
        },
    )
    .map(Some)
}
