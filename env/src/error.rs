//! The one error type of the core crate.

/// Everything that can go wrong in the core: bad genomes, bad parameters, unknown scenarios,
/// bad actions. Every variant carries the offending value and what was expected, so that the
/// message alone tells the user what to fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// Work stopped on request before it finished (the stop flag of [`crate::task::TaskSet::build_until`]):
    /// how the Python bindings end a set being built at Ctrl-C.
    #[error("stopped before it finished")]
    Stopped,
    /// A genome (raw or normalized) of the wrong length.
    #[error("genome has {got} genes, expected {expected}")]
    GenomeLength {
        /// Length received.
        got: usize,
        /// Length expected (62).
        expected: usize,
    },
    /// A gene outside its range, not finite, or (integer genes) not an integer.
    #[error("gene σ{sigma} ({name}) = {} is invalid: expected {expected}", fmt_num(*value))]
    InvalidGene {
        /// Paper numbering, 1-based (σ1…σ62).
        sigma: usize,
        /// What the gene means, e.g. "FIS1 e vertex a".
        name: String,
        /// The offending value.
        value: f64,
        /// What was expected, e.g. "a finite number in [0, 0.5]".
        expected: String,
    },
    /// A genome JSON document that does not parse or does not describe a valid genome.
    #[error("malformed genome JSON: {0}")]
    GenomeJson(String),
    /// A configuration or scenario parameter with a bad value.
    #[error("invalid parameter `{name}` = {value}: expected {expected}")]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `controller.kp0`.
        name: String,
        /// The offending value, formatted.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// A scenario name that is not known.
    #[error("unknown scenario `{name}`: expected {expected}")]
    UnknownScenario {
        /// The name given.
        name: String,
        /// The accepted forms.
        expected: String,
    },
    /// An action handed to a gym-style environment that does not fit its action space.
    #[error("invalid action: {problem}; expected {expected}")]
    InvalidAction {
        /// What is wrong with it.
        problem: String,
        /// What the action space accepts.
        expected: String,
    },
    /// `step` called before `reset`, or after the episode ended.
    #[error("environment needs reset: {0}")]
    NeedsReset(String),
    /// A sub-env of a vector env failed while resetting or stepping (the others were reset
    /// or stepped all the same).
    #[error("sub-env {index}: {source}")]
    SubEnv {
        /// Index of the sub-env.
        index: usize,
        /// What went wrong in it.
        source: Box<EnvError>,
    },
    /// A vector env's action for one sub-env that does not fit the action space; refused
    /// before any sub-env moved.
    #[error("sub-env {index}: {source}")]
    SubEnvAction {
        /// Index of the sub-env.
        index: usize,
        /// Why its action was refused.
        source: Box<EnvError>,
    },
    /// A vector env stepped before one of its sub-envs was ever reset (nothing moved).
    #[error("sub-env {index} was never reset: call reset before step")]
    SubEnvNotReset {
        /// Index of the first such sub-env.
        index: usize,
    },
}

/// Formats a number for a message: plain when moderate, in scientific notation when huge or tiny
/// (so 1e308 does not print as 309 digits).
pub fn fmt_num(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e9).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Formats a byte count for a message in GiB: one decimal, in scientific notation with three
/// significant digits when huge (`7.2 GiB`, `4 GiB`, `4.98e15 GiB`).
pub fn fmt_gib(bytes: f64) -> String {
    let gib = bytes / f64::from(1u32 << 30);
    if gib.abs() >= 1e9 {
        format!("{gib:.2e} GiB")
    } else {
        format!("{} GiB", fmt_num((gib * 10.0).round() / 10.0))
    }
}

/// Shorthand used across the crate.
pub type Result<T, E = EnvError> = std::result::Result<T, E>;

/// Checks that `value` is finite and within `[lo, hi]`, naming the parameter on failure.
pub fn check_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(EnvError::InvalidParameter {
            name: name.to_string(),
            value: fmt_num(value),
            expected: format!("a finite number in [{}, {}]", fmt_num(lo), fmt_num(hi)),
        })
    }
}

/// Checks that `value` is finite and strictly positive, naming the parameter on failure.
pub fn check_positive(name: &str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(EnvError::InvalidParameter {
            name: name.to_string(),
            value: fmt_num(value),
            expected: "a finite number > 0".to_string(),
        })
    }
}
