//! Progress reporting on stderr: an indicatif bar on a terminal, a plain line every 10 % of the
//! work otherwise (CI logs), nothing with `--no-progress`.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;

/// A progress reporter for `total` units of work (evaluations, episodes).
pub struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    label: String,
    total: u64,
    next_decile: u64,
}

impl Progress {
    /// A reporter; `enabled = false` reports nothing.
    pub fn new(label: &str, total: u64, enabled: bool) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let bar = (enabled && terminal).then(|| {
            let bar = ProgressBar::new(total);
            let style = ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} ({eta}) {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar());
            bar.set_style(style);
            bar.set_prefix(label.to_string());
            bar
        });
        Self {
            bar,
            plain: enabled && !terminal,
            label: label.to_string(),
            total: total.max(1),
            next_decile: 1,
        }
    }

    /// Reports `done` units finished, with a short status message.
    pub fn update(&mut self, done: u64, message: &str) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            bar.set_message(message.to_string());
        } else if self.plain {
            let decile = done.saturating_mul(10) / self.total;
            if decile >= self.next_decile {
                eprintln!("{}: {done}/{} {message}", self.label, self.total);
                self.next_decile = decile + 1;
            }
        }
    }

    /// Ends the report with a final message.
    pub fn finish(&mut self, message: &str) {
        if let Some(bar) = self.bar.take() {
            bar.finish_with_message(message.to_string());
        } else if self.plain {
            eprintln!("{}: {message}", self.label);
        }
    }
}
