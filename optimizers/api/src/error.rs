//! The one error type of the optimizer API.

/// Everything that can go wrong between the host, a plugin and the driver. Every message names
/// the offending value (and the file, for plugins) and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum OptimizerError {
    /// A search space that cannot be searched (empty, unordered or non-finite bounds).
    #[error("invalid search space: {0}")]
    InvalidSpace(String),
    /// A hyperparameter configuration that does not parse or has an out-of-range field.
    #[error("invalid configuration for optimizer `{optimizer}`: {message}")]
    InvalidConfig {
        /// Name of the optimizer.
        optimizer: String,
        /// What is wrong, naming the field and its valid range.
        message: String,
    },
    /// A candidate returned by an optimizer that is not in the search space.
    #[error("optimizer returned an invalid candidate: {0}")]
    InvalidCandidate(String),
    /// Fitness values handed to `tell` that do not match the last `ask` or are not finite.
    #[error("invalid fitness values: {0}")]
    InvalidFitness(String),
    /// A call out of order (e.g. `tell` without a pending `ask`).
    #[error("protocol error: {0}")]
    Protocol(String),
    /// A plugin file that could not be loaded, lacks the entry symbol, or has another ABI.
    #[error("cannot load optimizer plugin {path}: {message}")]
    PluginLoad {
        /// The library file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// An optimizer name that is neither bundled nor found on the search path.
    #[error(
        "unknown optimizer `{name}`: expected one of {expected}, or a path to a plugin library"
    )]
    UnknownOptimizer {
        /// The name given.
        name: String,
        /// The names available.
        expected: String,
    },
    /// A call that was interrupted before it completed (Ctrl-C while a foreign optimizer's own
    /// code ran, e.g. a Python `ask`). The driver ends the run as
    /// [`StopReason::Interrupted`](crate::StopReason::Interrupted) rather than as a failure.
    #[error("the optimizer call was interrupted")]
    Interrupted,
    /// An error reported by the optimizer itself (including a caught panic).
    #[error("optimizer `{optimizer}` failed: {message}")]
    Failed {
        /// Name of the optimizer.
        optimizer: String,
        /// Its message.
        message: String,
    },
}

/// Format a float for error messages, in the compact form of every message of the project
/// (`gfsclik_env::error::fmt_num`, which this layer cannot see: it knows nothing of robots):
/// shortest round-trip form when moderate, scientific notation when huge or tiny (so 1e300
/// does not print as 301 digits), `NaN`/`inf` spelled out.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if x.is_nan() {
        "NaN".to_string()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.to_string()
    } else if a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}
