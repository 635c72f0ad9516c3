//! `LEADERBOARD.md`: the ranking rule, the findings, per task its ranked table, stability line,
//! details table and figures, the all-task aggregate and the zero-shot section.

use super::figures::figure_stem;
use super::findings;
use super::format::{est, med, med_iqr, rank_text, ratio, wins};
use crate::leaderboard::{Baseline, Leaderboard, Ranking, Row, RANKING_RULE};
use crate::paper::{
    PAPER_MC_COUNT, PAPER_MC_EFFORT_LOWER, PAPER_MC_RMSE_BETTER, PAPER_TEST_GFS, PAPER_TRAIN_GFS,
};
use crate::text::num;
use gfsclik_env::task::TaskName;

/// The ranked table of one run target (plain CLIK a row; ✗ marks the rows strictly worse than
/// it), then its stability line.
fn ranking_table(board: &Leaderboard, ranking: &Ranking) -> String {
    let mut md = String::from("| rank | optimizer | runs | violation rate | Δ violations vs plain CLIK | clean effort ratio (IQM) | clean RMSE ratio (IQM) | instance win rate | P(better than plain CLIK) | P(better than reference) |\n|---|---|---|---|---|---|---|---|---|---|\n");
    let clik = board
        .plain_clik
        .iter()
        .find(|c| c.scenario == ranking.scenario);
    for p in &ranking.placed {
        let rank = rank_text(p.best, p.worst);
        let Some(r) = board
            .rows
            .iter()
            .find(|r| r.id == p.id && r.scenario == ranking.scenario)
        else {
            // Plain CLIK is deterministic: its rate's interval is the Wilson interval over the
            // instances drawn.
            let rate = est(
                &clik.and_then(|c| crate::stats::wilson(c.heldout_violations, c.heldout_count)),
                1,
                true,
            );
            md.push_str(&format!(
                "| {rank} | plain CLIK (hand-tuned gains, measured) | – | {rate} | 0 | 1 | 1 | – | – | – |\n"
            ));
            continue;
        };
        let mark = if p.worse_than_clik { " ✗" } else { "" };
        let reference = if board.reference.as_deref() == Some(r.id.as_str()) {
            "reference".to_string()
        } else {
            est(&r.improvement_over_reference, 2, false)
        };
        md.push_str(&format!(
            "| {rank}{mark} | **{}** | {} | {} | {} | {} | {} | {} | {} | {reference} |\n",
            r.id,
            r.runs,
            est(&r.violation_rate, 1, true),
            est(&r.violation_diff, 2, true),
            est(&r.clean_effort, 4, false),
            est(&r.clean_rmse, 3, false),
            est(&r.win_rate, 1, true),
            est(&r.improvement_over_clik, 2, false),
        ));
    }
    let unranked: Vec<&Row> = board
        .rows
        .iter()
        .filter(|r| r.scenario == ranking.scenario)
        .filter(|r| !ranking.placed.iter().any(|p| p.id == r.id))
        .collect();
    for r in unranked {
        md.push_str(&format!(
            "| – | **{}** (not ranked: {}/{} runs) | {} | – | – | – | – | – | – | – |\n",
            r.id,
            r.runs,
            r.runs + r.missing_seeds.len(),
            r.runs
        ));
    }
    md.push('\n');
    match &ranking.stability {
        Some(st) => md.push_str(&format!(
            "Stability over seed halves ({} splits of the {} seeds): Kendall's τ between the two halves' orderings {:.2} on average; {} strict orderings, of which {:.1} hold in both halves on average.\n\n",
            st.splits,
            board.seeds.len(),
            st.tau,
            st.strict,
            st.strict_held
        )),
        None => md.push_str("Stability over seed halves: needs at least 2 seeds.\n\n"),
    }
    md
}

/// The all-task aggregate section.
fn aggregate_section(board: &Leaderboard) -> String {
    if board.aggregate.is_empty() {
        return String::new();
    }
    let mut md = format!(
        "## All tasks\n\nPer entry over every task × run ({} targets): the IQM of the clean effort ratio to plain CLIK (plain CLIK = 1; the per-instance oracle of `gfsclik tasks --headroom` is not yet the 1 of this scale) and the mean violation-rate difference, each with the 95 % interval of a bootstrap stratified by task.\n\n| optimizer | targets | clean effort ratio (IQM) | Δ violations vs plain CLIK |\n|---|---|---|---|\n",
        board.plain_clik.len()
    );
    let mut rows: Vec<_> = board.aggregate.iter().collect();
    rows.sort_by(|a, b| a.clean_effort.value.total_cmp(&b.clean_effort.value));
    for a in rows {
        md.push_str(&format!(
            "| **{}** | {} | {} | {} |\n",
            a.id,
            a.targets,
            est(&Some(a.clean_effort), 4, false),
            est(&Some(a.violation_diff), 2, true),
        ));
    }
    md.push_str("\nAn entry beats plain CLIK over all tasks only where its effort interval lies wholly below 1 and its violation interval does not lie wholly above 0.\n\n");
    md
}

/// `LEADERBOARD.md`.
pub fn markdown(board: &Leaderboard, regenerate: &str) -> String {
    let mut md = String::new();
    let n_seeds = board.seeds.len();
    md.push_str(&format!("# Leaderboard: `{}`\n\n", board.study));
    if !board.description.is_empty() {
        md.push_str(&format!("{}\n\n", board.description));
    }
    md.push_str(&format!(
        "Every optimizer gets the same fitness (J of eq. 15; on a task's set, the mean J over its instances), the same budget of **{} closed-loop episodes** per run (one evaluation on an N-instance set costs N) and the same {n_seeds} seeds; each run trains on its task's training set, and its solution is then scored against plain CLIK instance by instance on the task's **held-out** set, which the board ranks on: each task's ranked table gives the statistics below with their 95 % intervals; its details table gives medians over seeds with the interquartile range in brackets, and the rank-sum p-value there tests the solution's held-out J against `{}`. Generated by `{regenerate}`; do not edit by hand.\n\n",
        board.budget,
        board.reference.as_deref().unwrap_or("–"),
    ));
    md.push_str(&format!("**Ranking rule.** {RANKING_RULE} The statistics (docs/STUDIES.md, *The statistics*): a run's violation rate is the share of held-out instances with any penalty; its clean effort (RMSE) ratio is the geometric mean, over the instances on which neither it nor plain CLIK breaks a limit, of its effort (RMSE) over plain CLIK's; intervals are 95 % percentile intervals of a seeded bootstrap over runs ({} resamples). Held-out J (eq. 15) stays the training fitness; its penalties dominate it, so it is not what the board ranks.\n\n", crate::stats::BOOTSTRAP_REPS));
    md.push_str(&findings::block(board));
    md.push('\n');
    md.push_str(&format!(
        "| provenance | |\n|---|---|\n| env version | {} |\n| fitness version | {} |\n| config hash | `{}` |\n| commit | {} |\n| gfsclik | {} |\n\n",
        board.env_version,
        board.fitness_version,
        board.config_hash,
        match (&board.commit, board.dirty) {
            (Some(c), Some(true)) => format!("`{c}` (with uncommitted changes)"),
            (Some(c), _) => format!("`{c}`"),
            (None, _) => "unknown".into(),
        },
        board.gfsclik_version
    ));
    for clik in &board.plain_clik {
        let scenario = &clik.scenario;
        let paper = clik.task == TaskName::Paper;
        md.push_str(&format!(
            "## Task `{}`: trained on `{scenario}`\n\n",
            clik.task
        ));
        let rejected = clik.heldout_attempts.saturating_sub(clik.heldout_count);
        md.push_str(&format!(
            "{} Training set: {} instance{}; held-out set: {} instances{}.\n\n",
            clik.task.description(),
            clik.train_count,
            if clik.train_count == 1 { "" } else { "s" },
            clik.heldout_count,
            if paper {
                format!(
                    " (`{}` and {} Monte Carlo trajectories; plain CLIK leaves a limit on {} of them)",
                    board.test_scenario, board.monte_carlo, clik.heldout_violations
                )
            } else {
                format!(
                    ", generated from {} candidates ({rejected} refused on geometric grounds: a path leaving the workspace or no start pose inside the joint limits); plain CLIK leaves a limit on {} of them{}",
                    clik.heldout_attempts,
                    clik.heldout_violations,
                    if clik.test.is_some() { ", plus the paper's testing path" } else { "" }
                )
            }
        ));
        if let Some(ranking) = board.rankings.iter().find(|r| &r.scenario == scenario) {
            md.push_str(&ranking_table(board, ranking));
        }
        md.push_str("Details (medians over seeds [IQR]; held-out J is listed, not ranked):\n\n");
        // The zero-shot column, on the sections of the tasks other than the `zero_shot` one.
        let zero = board.zero_shot.as_ref().filter(|z| z.task != clik.task);
        let (zero_head, zero_rule) = match zero {
            Some(z) => (format!(" zero-shot J on `{}` |", z.task), "---|"),
            None => (String::new(), ""),
        };
        md.push_str(&format!("| by J | optimizer | runs | held-out J | train J | effort ratio | RMSE ratio | effort lower | RMSE better | violations | test J |{zero_head} wall (s) | p vs reference |\n|---|---|---|---|---|---|---|---|---|---|---|{zero_rule}---|---|\n"));
        let n = clik.heldout_count;
        md.push_str(&format!(
            "| – | plain CLIK (hand-tuned gains, measured) | – | {} | {} | 1 | 1 | – | – | {}/{n} | {} |{} – | – |\n",
            num(clik.heldout_j),
            num(clik.train_j),
            clik.heldout_violations,
            clik.test.map_or_else(|| "–".to_string(), |t| num(t.fitness)),
            zero.map_or_else(String::new, |z| format!(" {} |", num(z.heldout_j))),
        ));
        if paper && scenario == "train" && board.test_scenario == "test" {
            md.push_str(&format!(
                "| – | *paper's GFS (GA), reported, not measured* | 1 | – | *{}* | – | – | *{}/{} MC* | *{}/{} MC* | – | *{}* |{} – | – |\n",
                num(PAPER_TRAIN_GFS.effort),
                PAPER_MC_EFFORT_LOWER,
                PAPER_MC_COUNT,
                PAPER_MC_RMSE_BETTER,
                PAPER_MC_COUNT,
                num(PAPER_TEST_GFS.effort),
                if zero.is_some() { " – |" } else { "" },
            ));
        }
        let mut rows: Vec<&Row> = board
            .rows
            .iter()
            .filter(|r| &r.scenario == scenario && r.task == clik.task)
            .collect();
        rows.sort_by(|a, b| {
            let key = |r: &Row| r.heldout_j.map_or(f64::INFINITY, |s| s.median);
            key(a).total_cmp(&key(b))
        });
        for (i, r) in rows.iter().enumerate() {
            let runs = if r.missing_seeds.is_empty() {
                r.runs.to_string()
            } else {
                format!("{}/{}", r.runs, r.runs + r.missing_seeds.len())
            };
            let p = match (
                &r.rank_sum,
                board.reference.as_deref() == Some(r.id.as_str()),
            ) {
                (_, true) => "reference".to_string(),
                (Some(t), _) => format!("{:.3}", t.p_value),
                (None, _) => "–".into(),
            };
            md.push_str(&format!(
                "| {} | **{}**: {} | {runs} | {} | {} | {} | {} | {} | {} | {} | {} |{} {} | {p} |\n",
                if r.runs > 0 {
                    (i + 1).to_string()
                } else {
                    "–".into()
                },
                r.id,
                r.description,
                med_iqr(&r.heldout_j),
                med_iqr(&r.train_j),
                ratio(&r.heldout_effort_ratio),
                ratio(&r.heldout_rmse_ratio),
                wins(&r.heldout_effort_lower, n),
                wins(&r.heldout_rmse_better, n),
                wins(&r.heldout_violations, n),
                med(&r.test_j),
                zero.map_or_else(String::new, |_| format!(" {} |", med(&r.zero_shot_j))),
                med(&r.wall_s),
            ));
        }
        md.push('\n');
        let stem = figure_stem(board, scenario, clik.task);
        md.push_str(&format!(
            "![Clean effort ratio per ranked entry: IQM, 95 % interval, runs](intervals-{stem}.svg) ![Performance profile over the held-out instances](profile-{stem}.svg) ![Held-out effort and RMSE ratios to plain CLIK, one point per run](pareto-{stem}.svg) ![Median best training J against episodes on `{scenario}`](convergence-{stem}.svg)\n\n"
        ));
    }
    md.push_str(&aggregate_section(board));
    if let Some(z) = &board.zero_shot {
        md.push_str(&zero_shot_section(board, z));
    }
    md.push_str("Columns of the details tables: *by J* orders the rows by median held-out J, which is listed, not ranked (the ranked tables rank). *held-out J* is the mean J of each run's solution over the held-out set (for an ask/tell optimizer the best genome it found; for an RL agent on the per-step env its final deterministic policy; for one on the genome env its final deterministic genome, on `paper` the action of its best episode). *train J* is its mean J over the training set (J on the training scenario for `paper`). *effort ratio* and *RMSE ratio* are the medians over the held-out instances of the solution's effort and RMSE divided by plain CLIK's on the same instance (below 1 is better). *effort lower*, *RMSE better* and *violations* count the held-out instances on which the solution's effort (RMSE) is lower than plain CLIK's, or on which it incurred a penalty, as median [min–max] over seeds. *test J* is J on the paper's testing path (in every held-out set). *wall* is the optimization's wall time on the machine that made the board (not comparable across machines). `leaderboard.json` has every number, the quartiles, the anytime curves, each seed's results and, for `paper`, the Monte Carlo wins; `runs.jsonl` has every run's record with its solution.\n\n");
    let missing: Vec<&Row> = board
        .rows
        .iter()
        .filter(|r| !r.missing_seeds.is_empty())
        .collect();
    if !missing.is_empty() {
        md.push_str("**Incomplete:** ");
        let parts: Vec<String> = missing
            .iter()
            .map(|r| {
                format!(
                    "`{}` on `{}` lacks {} of {} seeds",
                    r.id,
                    r.scenario,
                    r.missing_seeds.len(),
                    n_seeds
                )
            })
            .collect();
        md.push_str(&parts.join("; "));
        md.push_str(" (a `plugin` entry runs with `gfsclik bench`; `sb3` and `python` entries with `python -m gfsclik.bench`).\n");
    }
    let failed: Vec<String> = board
        .rows
        .iter()
        .flat_map(|r| {
            r.failed.iter().map(move |f| {
                format!(
                    "- `{}` on `{}` seed {}: {}\n",
                    r.id,
                    r.scenario,
                    f.seed,
                    f.error.replace('\n', " ")
                )
            })
        })
        .collect();
    if !failed.is_empty() {
        md.push_str(&format!(
            "\n**Failed runs** ({}; retried when the study is run again):\n\n",
            failed.len()
        ));
        for line in failed {
            md.push_str(&line);
        }
    }
    md
}

/// The board's zero-shot section: every row of another task whose runs have a zero-shot
/// evaluation, on the `zero_shot` task's held-out set beside plain CLIK, task by task in study
/// order and ranked by its median J there.
fn zero_shot_section(board: &Leaderboard, z: &Baseline) -> String {
    let n = z.heldout_count;
    let mut md = format!(
        "## Zero-shot to `{task}`\n\nEvery genome solution of the other tasks, **not trained for it**, scored on the held-out set of `{task}` ({n} instances) against plain CLIK: the paper's claim (§4) that a GFS adapts to a new operation \"without any additional training or manual tuning\", measured. Medians over seeds, IQR in brackets; *violations* as median [min–max] over seeds, and *runs violating* the runs that incur a penalty on at least one instance. A per-step policy is trained for its task's observations and gets no zero-shot score (–).\n\n| trained on | optimizer | runs | J on `{task}` | effort ratio | RMSE ratio | violations | runs violating |\n|---|---|---|---|---|---|---|---|\n| – | plain CLIK (hand-tuned gains, measured) | – | {} | 1 | 1 | {}/{n} | – |\n",
        num(z.heldout_j),
        z.heldout_violations,
        task = z.task,
    );
    for clik in board.plain_clik.iter().filter(|c| c.task != z.task) {
        let trained_on = if clik.task == TaskName::Paper {
            format!("`paper` (`{}`)", clik.scenario)
        } else {
            format!("`{}`", clik.task)
        };
        let mut rows: Vec<&Row> = board
            .rows
            .iter()
            .filter(|r| r.scenario == clik.scenario && r.task == clik.task && r.runs > 0)
            .collect();
        rows.sort_by(|a, b| {
            let key = |r: &Row| r.zero_shot_j.map_or(f64::INFINITY, |s| s.median);
            key(a).total_cmp(&key(b))
        });
        for r in rows {
            let violating = r
                .seeds
                .iter()
                .filter_map(|s| s.zero_shot_violations)
                .filter(|&v| v > 0)
                .count();
            md.push_str(&format!(
                "| {} | **{}** | {} | {} | {} | {} | {} | {} |\n",
                trained_on,
                r.id,
                r.runs,
                med_iqr(&r.zero_shot_j),
                ratio(&r.zero_shot_effort_ratio),
                ratio(&r.zero_shot_rmse_ratio),
                wins(&r.zero_shot_violations, n),
                if r.zero_shot_j.is_some() {
                    format!("{violating}/{}", r.runs)
                } else {
                    "–".into()
                },
            ));
        }
    }
    md.push('\n');
    md
}
