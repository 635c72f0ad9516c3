//! What the board shows, in a few lines: per task, plain CLIK's violations, the entries strictly
//! better than plain CLIK under the ranking rule (feasibility, then performance, with the
//! intervals that separate them), those strictly worse, and the ranking's split-half stability. Computed from the
//! board's data only, written at the top of `LEADERBOARD.md` between [`BEGIN`] and [`END`], and
//! copied into the repository's README by `scripts/leaderboard.sh` (a test checks both copies
//! against `leaderboard.json`), so nobody writes them by hand.

use super::format::estimate as est;
use crate::leaderboard::{Baseline, Leaderboard};

/// The id of plain CLIK's row in a ranking.
const CLIK: &str = "plain CLIK";

/// The line that opens the findings block (an HTML comment: invisible in rendered Markdown).
pub const BEGIN: &str =
    "<!-- findings: generated from leaderboard.json with the board; do not edit -->";
/// The line that closes it.
pub const END: &str = "<!-- end of findings -->";

/// The line of one task: plain CLIK's violations, the entries strictly better and worse than
/// it under the ranking rule (with the intervals that make them so), and the stability.
fn task_line(board: &Leaderboard, clik: &Baseline) -> String {
    let mut line = format!(
        "- **`{}`**: plain CLIK breaks a limit on {} of {} held-out instances",
        clik.task, clik.heldout_violations, clik.heldout_count
    );
    let Some(ranking) = board.rankings.iter().find(|r| r.scenario == clik.scenario) else {
        line.push_str("; no ranking.");
        return line;
    };
    let Some(base) = ranking.placed.iter().find(|p| p.id == CLIK) else {
        line.push_str("; no ranking.");
        return line;
    };
    let entries: Vec<_> = ranking.placed.iter().filter(|p| p.id != CLIK).collect();
    if entries.is_empty() {
        line.push_str("; no entry has every run recorded yet.");
        return line;
    }
    let better: Vec<String> = entries
        .iter()
        .filter(|p| p.better_than_clik)
        .map(|p| {
            format!(
                "`{}` (Δ violations {}, clean effort ratio {})",
                p.id,
                est(&p.violation_diff, 2, true),
                est(&p.clean_effort, 4, false)
            )
        })
        .collect();
    let worse: Vec<String> = entries
        .iter()
        .filter(|p| p.worse_than_clik)
        .map(|p| format!("`{}`", p.id))
        .collect();
    line.push_str(&format!(
        " (plain CLIK ranks {}). ",
        if base.best == base.worst {
            base.best.to_string()
        } else {
            format!("{}–{}", base.best, base.worst)
        }
    ));
    if better.is_empty() {
        line.push_str("No entry is strictly better than plain CLIK: every interval overlaps it on feasibility and performance, or one is worse");
    } else {
        line.push_str(&format!(
            "Strictly better than plain CLIK (feasibility, then performance): {}",
            better.join("; ")
        ));
    }
    if !worse.is_empty() {
        line.push_str(&format!(". Strictly worse: {}", worse.join(", ")));
    }
    match &ranking.stability {
        Some(st) => line.push_str(&format!(
            ". Split-half τ {:.2}; {} strict orderings, {:.1} hold in both halves on average.",
            st.tau, st.strict, st.strict_held
        )),
        None => line.push('.'),
    }
    line
}

/// The findings block, [`BEGIN`] to [`END`] (each line ends with a newline).
pub fn block(board: &Leaderboard) -> String {
    let n = board.seeds.len();
    let mut out = format!("{BEGIN}\n");
    out.push_str(&format!(
        "**What the board shows** ({} per entry; under the ranking rule above; intervals are 95 % \
         bootstrap intervals over seeds; the clean effort ratio is the geometric mean over the \
         held-out instances on which neither the entry nor plain CLIK breaks a limit, below 1 is \
         better):\n\n",
        crate::text::counted(n, "seed"),
    ));
    for clik in &board.plain_clik {
        out.push_str(&task_line(board, clik));
        out.push('\n');
    }
    out.push_str(END);
    out.push('\n');
    out
}

/// The findings block inside `text` (from [`BEGIN`] to [`END`], both lines included), if any.
pub fn extract(text: &str) -> Option<&str> {
    let start = text.find(BEGIN)?;
    let end = text[start..].find(END)? + start + END.len();
    let end = if text[end..].starts_with('\n') {
        end + 1
    } else {
        end
    };
    Some(&text[start..end])
}
