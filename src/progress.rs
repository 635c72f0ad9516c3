//! Progress reporting on stderr: an indicatif bar on a terminal, a plain line every 10 % of the
//! work otherwise (CI logs, the study crate's [`DecileLines`]), nothing with `--no-progress`.

use gfsclik_study::progress::{DecileLines, Progress as Sink};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;

/// A progress reporter for `total` units of work (evaluations, episodes).
pub struct Progress {
    bar: Option<ProgressBar>,
    plain: Option<DecileLines>,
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
        let plain = (enabled && !terminal).then(|| {
            let lines = DecileLines::default();
            lines.begin(label, total);
            lines
        });
        Self { bar, plain }
    }

    /// Reports `done` units finished, with a short status message.
    pub fn update(&mut self, done: u64, message: &str) {
        if let Some(bar) = &self.bar {
            bar.set_position(done);
            bar.set_message(message.to_string());
        } else if let Some(lines) = &self.plain {
            lines.advance(done, message);
        }
    }

    /// Ends the report with a final message.
    pub fn finish(&mut self, message: &str) {
        if let Some(bar) = self.bar.take() {
            bar.finish_with_message(message.to_string());
        } else if let Some(lines) = self.plain.take() {
            lines.finish(message);
        }
    }
}

/// The study crate's progress callbacks, shown as one [`Progress`] per piece of work.
pub struct Bars {
    enabled: bool,
    current: Mutex<Option<Progress>>,
}

impl Bars {
    /// Bars on stderr, or nothing when `enabled` is false.
    pub fn new(enabled: bool) -> Self {
        Self {
            enabled,
            current: Mutex::new(None),
        }
    }
}

impl Sink for Bars {
    fn begin(&self, label: &str, total: u64) {
        if let Ok(mut c) = self.current.lock() {
            *c = Some(Progress::new(label, total, self.enabled));
        }
    }
    fn advance(&self, done: u64, message: &str) {
        if let Ok(mut c) = self.current.lock() {
            if let Some(p) = c.as_mut() {
                p.update(done, message);
            }
        }
    }
    fn finish(&self, message: &str) {
        if let Ok(mut c) = self.current.lock() {
            if let Some(mut p) = c.take() {
                p.finish(message);
            }
        }
    }
}
