//! The one error type of the crate. Every variant's text is its own message only; the cause, if
//! any, is its [`std::error::Error::source`], so that a chain prints like
//! `invalid study file `s.toml`: `budget` = 0: expected an integer in 1..=100000000` through
//! [`StudyError::chain`] (or anyhow's `{:#}` in the CLI).

use gfsclik_env::EnvError;
use gfsclik_optimizer::OptimizerError;
use std::path::PathBuf;

/// Errors of studies, records, boards, the objective and the files they read and write.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// A field of a study file, run output or record with a bad value.
    #[error("`{field}` = {value}: expected {expected}")]
    InvalidValue {
        /// The field (e.g. `budget`, `seeds[…]`).
        field: String,
        /// The value as written.
        value: String,
        /// What was expected instead.
        expected: String,
    },
    /// An input that breaks a rule that is not about one field's value (duplicate ids, a
    /// missing key, an incomplete evaluation); the message names what and why.
    #[error("{message}")]
    Invalid {
        /// What is wrong and what was expected.
        message: String,
    },
    /// A file that could not be read or written.
    #[error("cannot {action} `{}`", path.display())]
    Io {
        /// What was attempted (`read study file`, `write`, …).
        action: String,
        /// The file.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// A TOML or JSON file that does not parse into what it should hold.
    #[error("invalid {what} `{}`: {message}", path.display())]
    Parse {
        /// What the file should hold (`study file`, `config file`, …).
        what: String,
        /// The file.
        path: PathBuf,
        /// The parser's message, with the position.
        message: String,
    },
    /// A configuration file whose extension is neither `.toml` nor `.json`.
    #[error("{what} `{}` has an unsupported extension: expected `.toml` or `.json`", path.display())]
    UnsupportedExtension {
        /// What the file should hold (`config file`, `optimizer config`).
        what: String,
        /// The file.
        path: PathBuf,
    },
    /// A file larger than the reader's cap (`files::MAX_DOCUMENT_BYTES`, `files::MAX_RECORDS_BYTES`).
    #[error("{what} `{}` is too large: expected at most {limit} bytes (the cap on this kind of file, docs/LIMITS.md)", path.display())]
    TooLarge {
        /// What the file should hold (`config file`, `optimizer config`).
        what: String,
        /// The file.
        path: PathBuf,
        /// The cap, in bytes.
        limit: u64,
    },
    /// A path that is not a regular file (a FIFO, a socket, a device, a directory), refused by
    /// the one reader (`files::read_capped`) before anything is read.
    #[error("{what} `{}` is {kind}: expected a regular file (a pipe or a device is not read: it could block or never end)", path.display())]
    NotARegularFile {
        /// What the file should hold (`config file`, `run records`).
        what: String,
        /// The path.
        path: PathBuf,
        /// What it is instead (`a FIFO (named pipe)`, `a character device`, …).
        kind: &'static str,
    },
    /// The committed board does not match the code and the study file.
    #[error("the leaderboard in `{}` is stale:\n  {}\nregenerate it with `{regenerate}` and commit the result", out.display(), problems.join("\n  "))]
    Stale {
        /// The study's output directory.
        out: PathBuf,
        /// Each mismatch.
        problems: Vec<String>,
        /// The command that regenerates the board.
        regenerate: String,
    },
    /// Two outputs of the same study that should be identical are not.
    #[error("{message}")]
    Differs {
        /// Which run or file differs, and the first differing field.
        message: String,
    },
    /// Work was stopped by its stop flag (Ctrl-C): a plugin run, or the evaluation of a run,
    /// a record or a board (nothing of it is recorded or written).
    #[error("the run was interrupted")]
    Interrupted,
    /// Drawing a figure failed.
    #[error("{0}")]
    Plot(String),
    /// From the core.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// From an optimizer or the plugin host.
    #[error(transparent)]
    Optimizer(#[from] OptimizerError),
    /// A JSON document that cannot be written or read.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// `source` explained by where it happened.
    #[error("{context}")]
    Context {
        /// Where or on what the error happened.
        context: String,
        /// The error.
        #[source]
        source: Box<StudyError>,
    },
}

/// Result of the crate.
pub type Result<T, E = StudyError> = std::result::Result<T, E>;

impl StudyError {
    /// An [`StudyError::Invalid`] with `message`.
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::Invalid {
            message: message.into(),
        }
    }

    /// An [`StudyError::InvalidValue`].
    pub fn value(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        Self::InvalidValue {
            field: field.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }

    /// An [`StudyError::Io`].
    pub fn io(action: impl Into<String>, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            action: action.into(),
            path: path.into(),
            source,
        }
    }

    /// The error explained by `context`.
    pub fn context(self, context: impl Into<String>) -> Self {
        Self::Context {
            context: context.into(),
            source: Box::new(self),
        }
    }

    /// The whole chain, outermost first, joined by `: ` (what the CLI prints).
    pub fn chain(&self) -> String {
        let mut text = self.to_string();
        let mut next = std::error::Error::source(self);
        while let Some(e) = next {
            text.push_str(": ");
            text.push_str(&e.to_string());
            next = e.source();
        }
        text
    }

    /// Whether the error is a stop on request ([`StudyError::Interrupted`], with or without
    /// context), not a failure.
    pub fn is_interrupted(&self) -> bool {
        matches!(self.root(), Self::Interrupted)
    }

    /// The innermost error of the chain that is a [`StudyError`] (itself when it has no
    /// [`StudyError::Context`]): what a caller dispatches on.
    pub fn root(&self) -> &StudyError {
        match self {
            Self::Context { source, .. } => source.root(),
            other => other,
        }
    }
}

/// Adds context to a failed result, like anyhow's `Context`, without losing the typed cause.
pub trait ResultExt<T> {
    /// The error explained by `context`.
    fn context(self, context: impl Into<String>) -> Result<T>;
    /// The error explained by the context `f` makes (only called on failure).
    fn with_context<C: Into<String>>(self, f: impl FnOnce() -> C) -> Result<T>;
}

impl<T, E: Into<StudyError>> ResultExt<T> for std::result::Result<T, E> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.map_err(|e| e.into().context(context))
    }
    fn with_context<C: Into<String>>(self, f: impl FnOnce() -> C) -> Result<T> {
        self.map_err(|e| e.into().context(f()))
    }
}

/// Returns a [`StudyError::Invalid`] made by `format!`.
macro_rules! bail {
    ($($arg:tt)*) => {
        return Err($crate::error::StudyError::invalid(format!($($arg)*)))
    };
}
pub(crate) use bail;

#[cfg(feature = "report")]
impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for StudyError
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Self {
        Self::Plot(e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_reads_outermost_first() {
        let e = StudyError::value("budget", 0, "an integer in 1..=9")
            .context("invalid study file `s.toml`");
        assert_eq!(
            e.chain(),
            "invalid study file `s.toml`: `budget` = 0: expected an integer in 1..=9"
        );
        assert!(matches!(e.root(), StudyError::InvalidValue { field, .. } if field == "budget"));
    }
}
