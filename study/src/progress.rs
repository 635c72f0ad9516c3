//! How long work reports its progress: through a [`Progress`] the caller passes in, so that the
//! library knows no terminal. The CLI draws bars; [`DecileLines`] writes a plain line every
//! 10 % of the work (logs, the Python runner); [`Silent`] reports nothing.

use std::sync::Mutex;

/// Receives the progress of one piece of work at a time: `begin`, any number of `advance`,
/// then `finish`. Called from worker threads (hence `Sync`).
pub trait Progress: Sync {
    /// Work of `total` units (episodes, trajectories) named `label` starts.
    fn begin(&self, label: &str, total: u64) {
        let _ = (label, total);
    }
    /// `done` units are finished; `message` is a short status.
    fn advance(&self, done: u64, message: &str) {
        let _ = (done, message);
    }
    /// The work ended; `message` sums it up.
    fn finish(&self, message: &str) {
        let _ = message;
    }
}

/// Reports nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Progress for Silent {}

/// A plain line on stderr at every tenth of the work and at its end.
#[derive(Debug, Default)]
pub struct DecileLines {
    state: Mutex<Deciles>,
}

#[derive(Debug, Default)]
struct Deciles {
    label: String,
    total: u64,
    next_decile: u64,
}

impl Deciles {
    /// The line to print when `done` units are finished, if a new tenth was reached.
    fn line(&mut self, done: u64, message: &str) -> Option<String> {
        let decile = done.saturating_mul(10) / self.total.max(1);
        (decile >= self.next_decile).then(|| {
            self.next_decile = decile + 1;
            format!("{}: {done}/{} {message}", self.label, self.total.max(1))
        })
    }
}

impl Progress for DecileLines {
    fn begin(&self, label: &str, total: u64) {
        if let Ok(mut s) = self.state.lock() {
            *s = Deciles {
                label: label.to_string(),
                total,
                next_decile: 1,
            };
        }
    }
    fn advance(&self, done: u64, message: &str) {
        let line = self
            .state
            .lock()
            .ok()
            .and_then(|mut s| s.line(done, message));
        if let Some(line) = line {
            eprintln!("{line}");
        }
    }
    fn finish(&self, message: &str) {
        if let Ok(s) = self.state.lock() {
            eprintln!("{}: {message}", s.label);
        }
    }
}

/// The line a study prints when one of its `total` runs finishes, for logs (stderr not a
/// terminal; a board takes hours): `[done/total] what (run 12 s; elapsed 3 min 05 s, ETA 41 min)`.
/// The ETA assumes the remaining runs cost what the finished ones did on average; runs found
/// in the records are not counted. Both study runners (`gfsclik bench`, `python -m
/// gfsclik.bench`) print it.
pub fn run_done_line(done: usize, total: usize, what: &str, run_s: f64, elapsed_s: f64) -> String {
    let remaining = total.saturating_sub(done);
    let eta = if done == 0 {
        "unknown".to_owned()
    } else {
        duration_text(elapsed_s / done as f64 * remaining as f64)
    };
    format!(
        "[{done}/{total}] done: {what} (run {}; elapsed {}, ETA {eta})",
        duration_text(run_s),
        duration_text(elapsed_s)
    )
}

/// A duration for people: `850 ms`, `12 s`, `3 min 05 s`, `2 h 07 min`.
pub fn duration_text(seconds: f64) -> String {
    if !seconds.is_finite() || seconds < 0.0 {
        return "unknown".to_owned();
    }
    if seconds < 1.0 {
        return format!("{:.0} ms", seconds * 1e3);
    }
    let s = seconds.round() as u64;
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_finished_run_line_has_the_count_and_an_eta() {
        assert_eq!(
            run_done_line(2, 10, "ga on paths seed 2", 12.4, 30.0),
            "[2/10] done: ga on paths seed 2 (run 12 s; elapsed 30 s, ETA 2 min 00 s)"
        );
        assert_eq!(
            run_done_line(0, 3, "x", 0.25, 0.0),
            "[0/3] done: x (run 250 ms; elapsed 0 ms, ETA unknown)"
        );
        assert!(run_done_line(1, 400, "x", 1.0, 3600.0).ends_with("ETA 399 h 00 min)"));
        assert_eq!(duration_text(f64::NAN), "unknown");
        assert_eq!(duration_text(7325.0), "2 h 02 min");
    }

    #[test]
    fn a_line_per_tenth() {
        let mut d = Deciles {
            label: "x".into(),
            total: 20,
            next_decile: 1,
        };
        let lines: Vec<_> = (1..=20).filter_map(|i| d.line(i, "")).collect();
        assert_eq!(lines.len(), 10);
        assert_eq!(lines[0], "x: 2/20 ");
    }
}
