//! What the board shows, in a few lines: per task, the entry with the lowest median held-out J,
//! the largest effort saving and what it costs in RMSE and violations, and whether any entry
//! beats plain CLIK on every seed, with the strength the seed count allows. Computed from the
//! board's data only, written at the top of `LEADERBOARD.md` between [`BEGIN`] and [`END`], and
//! copied into the repository's README by `scripts/leaderboard.sh` (a test checks both copies
//! against `leaderboard.json`), so nobody writes them by hand.

use crate::leaderboard::{Baseline, Leaderboard, Row};
use crate::text::num;

/// The line that opens the findings block (an HTML comment: invisible in rendered Markdown).
pub const BEGIN: &str =
    "<!-- findings: generated from leaderboard.json with the board; do not edit -->";
/// The line that closes it.
pub const END: &str = "<!-- end of findings -->";

/// Whether `row` beats plain CLIK on one seed: lower median effort ratio, RMSE ratio no worse,
/// and no more violated held-out instances than plain CLIK has.
fn beats_on_seed(seed: &crate::leaderboard::SeedResult, clik: &Baseline) -> bool {
    seed.heldout_effort_ratio < 1.0
        && seed.heldout_rmse_ratio <= 1.0
        && seed.heldout_violations <= clik.heldout_violations
}

fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    (n > 0).then(|| {
        if n % 2 == 1 {
            values[n / 2]
        } else {
            0.5 * (values[n / 2 - 1] + values[n / 2])
        }
    })
}

fn median_of(row: &Row, f: impl Fn(&crate::leaderboard::SeedResult) -> f64) -> Option<f64> {
    median(&mut row.seeds.iter().map(f).collect::<Vec<_>>())
}

/// `v` with 4 significant digits (scientific outside 10⁻³…10⁵): findings are read, not
/// recomputed (`leaderboard.json` has every digit).
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return crate::text::num(v);
    }
    let mag = v.abs().log10().floor();
    if !(-3.0..5.0).contains(&mag) {
        return format!("{v:.3e}");
    }
    let decimals = (3.0 - mag).max(0.0) as usize;
    format!("{v:.decimals$}")
}

/// `v` against `base`: a percent change ("−1.25 %") while below ±100 %, else the factor
/// ("×2.06e6", where penalties dominate).
fn change(v: f64, base: f64) -> String {
    let ratio = v / base;
    let pct = 100.0 * (ratio - 1.0);
    if pct.abs() >= 100.0 {
        format!("×{}", short(ratio))
    } else if pct < 0.0 {
        format!("−{:.2} %", -pct)
    } else {
        format!("+{pct:.2} %")
    }
}

/// The line of one task.
fn task_line(board: &Leaderboard, clik: &Baseline) -> String {
    let rows: Vec<&Row> = board
        .rows
        .iter()
        .filter(|r| r.scenario == clik.scenario && r.task == clik.task && !r.seeds.is_empty())
        .collect();
    let mut line = format!(
        "- **`{}`**: plain CLIK J {} ({} of {} held-out instances violated)",
        clik.task,
        short(clik.heldout_j),
        clik.heldout_violations,
        clik.heldout_count
    );
    if rows.is_empty() {
        line.push_str("; no runs recorded yet.");
        return line;
    }
    let lowest = rows
        .iter()
        .filter_map(|r| median_of(r, |s| s.heldout_j).map(|j| (j, *r)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    if let Some((j, r)) = lowest {
        let violations = median_of(r, |s| s.heldout_violations as f64).unwrap_or(0.0);
        line.push_str(&format!(
            ". Lowest median held-out J: `{}` {} ({}; {} violated){}",
            r.id,
            short(j),
            change(j, clik.heldout_j),
            num(violations),
            if j > clik.heldout_j {
                ", so no entry is below plain CLIK"
            } else {
                ""
            }
        ));
    }
    let saving = rows
        .iter()
        .filter_map(|r| median_of(r, |s| s.heldout_effort_ratio).map(|e| (e, *r)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    if let Some((e, r)) = saving {
        line.push_str(&format!(
            ". Largest effort saving: `{}`, effort ratio {} at RMSE ratio {}",
            r.id,
            short(e),
            short(median_of(r, |s| s.heldout_rmse_ratio).unwrap_or(f64::NAN)),
        ));
    }
    let winners: Vec<String> = rows
        .iter()
        .filter(|r| r.seeds.iter().all(|s| beats_on_seed(s, clik)))
        .map(|r| format!("`{}`", r.id))
        .collect();
    if winners.is_empty() {
        line.push_str(
            ". No entry lowers effort with RMSE no worse and no extra violation on every seed.",
        );
    } else {
        line.push_str(&format!(
            ". Lower effort with RMSE no worse and no extra violation on every seed: {}.",
            winners.join(", ")
        ));
    }
    line
}

/// The findings block, [`BEGIN`] to [`END`] (each line ends with a newline).
pub fn block(board: &Leaderboard) -> String {
    let n = board.seeds.len();
    let mut out = format!("{BEGIN}\n");
    out.push_str(&format!(
        "**What the board shows** ({} per entry; medians over seeds; ratios are the median over \
         held-out instances of the solution's effort or RMSE over plain CLIK's on the same \
         instance, below 1 is better):\n\n",
        crate::text::counted(n, "seed"),
    ));
    for clik in &board.plain_clik {
        out.push_str(&task_line(board, clik));
        out.push('\n');
    }
    if n > 0 {
        let p = 2.0 * 0.5_f64.powi(i32::try_from(n).unwrap_or(i32::MAX));
        out.push_str(&format!(
            "\nWith {n} seeds, even an entry that beats plain CLIK on every seed has a two-sided \
             sign-test p of {}{}.\n",
            num(p),
            if p > 0.05 {
                ", above 0.05: no such claim on this board is significant"
            } else {
                ""
            }
        ));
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
