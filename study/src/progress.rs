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

#[cfg(test)]
mod tests {
    use super::*;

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
