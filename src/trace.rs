//! The trace CSV: [`TRACE_HEADER`], then one row per control step.

use gfsclik_env::episode::{TraceRow, TRACE_HEADER};
use std::fmt::Write;

/// The trace as CSV text. Numbers use Rust's `{}` formatting (shortest text that parses back
/// to the same `f64`).
pub fn to_csv(rows: &[TraceRow]) -> String {
    let mut out = String::with_capacity(TRACE_HEADER.len() + 1 + rows.len() * 256);
    out.push_str(TRACE_HEADER);
    out.push('\n');
    for row in rows {
        for (i, v) in row.values().iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            // Writing to a String cannot fail.
            let _ = write!(out, "{v}");
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn rows_round_trip() {
        let row = TraceRow {
            t: 0.001,
            q: [0.1, -0.2, 1.0 / 3.0],
            dq: [1e-300, 0.0, -5.5],
            tau: [1.0, 2.0, 3.0],
            xd: [0.5, 0.25],
            x: [0.1 + 0.2, 7.0],
            kp: 1.0,
            kd: 0.75,
        };
        let csv = to_csv(&[row]);
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(TRACE_HEADER));
        let values: Vec<f64> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(values, row.values().to_vec());
        assert_eq!(lines.next(), None);
    }
}
