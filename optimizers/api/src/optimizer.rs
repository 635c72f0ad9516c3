//! The [`Optimizer`] trait: what an optimizer implements, in plain Rust.
//!
//! The host owns evaluation: it asks for a batch of candidates, evaluates them (in parallel, in
//! any order) and tells the fitness values back in the order they were asked. The optimizer never
//! calls back into the host. [`crate::export_optimizer!`] turns an implementation into the C
//! vtable through which the host drives every optimizer, bundled or loaded from a file.

use crate::space::SearchSpace;

/// An ask/tell optimizer that **minimises** a fitness over a [`SearchSpace`].
///
/// Contract (the host checks the optimizer's side of it and turns violations into errors):
/// - [`Optimizer::new`] is given the space, a seed and a JSON configuration. The seed is the only
///   source of randomness: the same `(space, seed, config)` and the same told fitness values must
///   give bit-identical candidates.
/// - [`Optimizer::ask`] returns a batch of candidates, each of length `space.len()` and inside the
///   space (integer variables integral). An empty batch means the optimizer has finished (its own
///   stopping rule, e.g. the GA's generation limit); the host then stops.
/// - [`Optimizer::tell`] receives one finite fitness per candidate of the last `ask`, in order.
///   Failed evaluations are told as a large finite penalty by the host, never as NaN.
pub trait Optimizer: Sized + 'static {
    /// Build the optimizer.
    ///
    /// `config_json` is a JSON object of hyperparameters; an empty string or `{}` means all
    /// defaults. Unknown fields and out-of-range values must be rejected with a message naming
    /// the field and its valid range.
    ///
    /// # Errors
    /// [`CreateError::Config`] for a bad configuration, [`CreateError::Other`] otherwise (e.g. a
    /// space the optimizer cannot handle).
    fn new(space: &SearchSpace, seed: u64, config_json: &str) -> Result<Self, CreateError>;

    /// The default configuration as a JSON object, every field present.
    fn default_config_json() -> String;

    /// The next batch of candidates; empty when finished.
    ///
    /// # Errors
    /// A message if the optimizer cannot continue.
    fn ask(&mut self) -> Result<Vec<Vec<f64>>, String>;

    /// The fitness of every candidate of the last `ask`, in order.
    ///
    /// # Errors
    /// A message if the values cannot be used (e.g. the wrong count).
    fn tell(&mut self, fitness: &[f64]) -> Result<(), String>;

    /// Optional internal state for the per-generation log, as a JSON object (e.g. CMA-ES's step
    /// size). The default is `{}`.
    fn status_json(&self) -> String {
        "{}".to_string()
    }
}

/// Why [`Optimizer::new`] failed.
#[derive(Debug, Clone, PartialEq)]
pub enum CreateError {
    /// The configuration is malformed or a field is out of range (message names the field).
    Config(String),
    /// Anything else, e.g. a search space the optimizer does not support.
    Other(String),
}

impl std::fmt::Display for CreateError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CreateError::Config(m) | CreateError::Other(m) => f.write_str(m),
        }
    }
}

/// Parse an optimizer configuration: an empty string means `T::default()`; otherwise a JSON
/// object deserialized with serde (use `#[serde(default, deny_unknown_fields)]` on `T`).
///
/// # Errors
/// [`CreateError::Config`] with serde's message (which names the unknown or mistyped field).
pub fn parse_config<T: serde::de::DeserializeOwned + Default>(
    config_json: &str,
) -> Result<T, CreateError> {
    if config_json.trim().is_empty() {
        return Ok(T::default());
    }
    serde_json::from_str(config_json).map_err(|e| CreateError::Config(e.to_string()))
}
