//! The board for a terminal (what `gfsclik bench` and `python -m gfsclik.bench` print).

use super::format::{est, rank_text};
use crate::leaderboard::{Leaderboard, RANKING_RULE};

/// The board for a terminal: per run target, its ranking (the ranked table of
/// `LEADERBOARD.md` in short: rank, runs, violation rate, clean effort ratio, probability of
/// improvement over plain CLIK; ✗ marks rows worse than plain CLIK), entries not ranked yet
/// with their runs, then the stability line.
pub fn board_text(board: &Leaderboard) -> String {
    let mut out = String::new();
    let line = |rank: &str, id: &str, runs: &str, rate: &str, diff: &str, effort: &str, p: &str| {
        format!("{rank:<7} {id:<16} {runs:>5}  {rate:<22} {diff:<24} {effort:<30} {p}\n")
    };
    for ranking in &board.rankings {
        out.push_str(&format!("on {}\n", ranking.scenario));
        out.push_str(&line(
            "rank",
            "optimizer",
            "runs",
            "violation rate",
            "Δ violations",
            "clean effort ratio (IQM)",
            "P(better than plain CLIK)",
        ));
        let clik = board
            .plain_clik
            .iter()
            .find(|c| c.scenario == ranking.scenario);
        for p in &ranking.placed {
            let mut rank = rank_text(p.best, p.worst);
            match board
                .rows
                .iter()
                .find(|r| r.id == p.id && r.scenario == ranking.scenario)
            {
                None => {
                    let rate = est(
                        &clik.and_then(|c| {
                            crate::stats::wilson(c.heldout_violations, c.heldout_count)
                        }),
                        1,
                        true,
                    );
                    out.push_str(&line(&rank, "plain CLIK", "-", &rate, "0", "1", "-"));
                }
                Some(r) => {
                    if p.worse_than_clik {
                        rank.push_str(" ✗");
                    }
                    out.push_str(&line(
                        &rank,
                        &r.id,
                        &r.runs.to_string(),
                        &est(&r.violation_rate, 1, true),
                        &est(&r.violation_diff, 2, true),
                        &est(&r.clean_effort, 4, false),
                        &est(&r.improvement_over_clik, 2, false),
                    ));
                }
            }
        }
        for r in board
            .rows
            .iter()
            .filter(|r| r.scenario == ranking.scenario)
            .filter(|r| !ranking.placed.iter().any(|p| p.id == r.id))
        {
            let runs = format!("{}/{}", r.runs, r.runs + r.missing_seeds.len());
            let why = if r.missing_seeds.is_empty() {
                "(not ranked: no instance that neither it nor plain CLIK violates)"
            } else {
                "(not ranked yet: runs missing)"
            };
            out.push_str(&line("-", &r.id, &runs, why, "", "", ""));
        }
        if let Some(st) = &ranking.stability {
            out.push_str(&format!(
                "stability over seed halves: Kendall tau {:.2}; {} strict orderings, {:.1} hold in both halves\n",
                st.tau, st.strict, st.strict_held
            ));
        }
        out.push('\n');
    }
    if !board.rankings.is_empty() {
        out.push_str(&format!("Ranking rule: {RANKING_RULE}\n"));
    }
    out
}
