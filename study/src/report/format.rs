//! The board's number formats, shared by the Markdown, the terminal board and the findings: a
//! median, a median with its quartiles or range, an estimate with its interval, a rank range.

use crate::stats::{Estimate, Summary};
use crate::text::num;

/// A median, or `–`.
pub(super) fn med(s: &Option<Summary>) -> String {
    s.map_or("–".into(), |s| num(s.median))
}

/// A median with its quartiles: `m [q1 – q3]`.
pub(super) fn med_iqr(s: &Option<Summary>) -> String {
    s.map_or("–".into(), |s| {
        format!("{} [{} – {}]", num(s.median), num(s.q1), num(s.q3))
    })
}

/// A count of `count` instances over seeds: `median/count [min–max]`.
pub(super) fn wins(s: &Option<Summary>, count: usize) -> String {
    s.map_or("–".into(), |s| {
        format!("{}/{count} [{}–{}]", num(s.median), num(s.min), num(s.max))
    })
}

/// An estimate with its interval, `digits` decimals (a share as percent with `pct`).
pub(super) fn estimate(e: &Estimate, digits: usize, pct: bool) -> String {
    let k = if pct { 100.0 } else { 1.0 };
    let unit = if pct { " %" } else { "" };
    format!(
        "{:.digits$}{unit} [{:.digits$} – {:.digits$}]",
        k * e.value,
        k * e.lo,
        k * e.hi
    )
}

/// [`estimate`], or `–` when there is none.
pub(super) fn est(e: &Option<Estimate>, digits: usize, pct: bool) -> String {
    e.as_ref().map_or("–".into(), |e| estimate(e, digits, pct))
}

/// A rank range: `3`, or `2–4` when shared.
pub(super) fn rank_text(best: usize, worst: usize) -> String {
    if best == worst {
        best.to_string()
    } else {
        format!("{best}–{worst}")
    }
}

/// A ratio's median with its quartiles, three decimals.
pub(super) fn ratio(s: &Option<Summary>) -> String {
    s.map_or("–".into(), |s| {
        format!("{:.3} [{:.3} – {:.3}]", s.median, s.q1, s.q3)
    })
}
