//! The exception tree (rooted at `GfsClikError`) and the local wrapper error that maps the core
//! crates' errors onto it, once, here.

use gfsclik_env::EnvError;
use gfsclik_optimizer::OptimizerError as CoreOptimizerError;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

pyo3::create_exception!(
    gfsclik,
    GfsClikError,
    PyException,
    "Root of every error raised by gfsclik."
);
pyo3::create_exception!(
    gfsclik,
    ConfigError,
    GfsClikError,
    "A configuration, scenario or parameter with a bad value; the message names it."
);
pyo3::create_exception!(
    gfsclik,
    GenomeError,
    GfsClikError,
    "A genome of the wrong length, with a gene out of range, or malformed genome JSON."
);
pyo3::create_exception!(
    gfsclik,
    ActionError,
    GfsClikError,
    "An action that does not fit the environment's action space (shape, dtype, NaN, range)."
);
pyo3::create_exception!(
    gfsclik,
    ResetNeeded,
    GfsClikError,
    "`step` called before `reset` or after the episode ended."
);
pyo3::create_exception!(
    gfsclik,
    OptimizerError,
    GfsClikError,
    "An optimizer refused its configuration, returned a bad candidate, or was driven out of order."
);
pyo3::create_exception!(
    gfsclik,
    PluginError,
    OptimizerError,
    "An optimizer plugin that cannot be found or loaded (missing file or symbol, wrong ABI)."
);

pyo3::create_exception!(
    gfsclik,
    StudyError,
    GfsClikError,
    "A study file, run record or leaderboard that is invalid, stale or inconsistent; the message names it."
);

/// The error every binding returns: converts into the matching Python exception.
#[derive(Debug)]
pub enum Error {
    /// From the core crate.
    Env(EnvError),
    /// From the optimizer API.
    Optimizer(CoreOptimizerError),
    /// From the study crate (objective, config files): raised as the exception of its root
    /// cause (a core or optimizer error), else as `StudyError`, with the whole chain as text.
    Study(gfsclik_study::StudyError),
    /// Already a Python exception (a failed conversion, or raised by Python code we called).
    Py(PyErr),
}

/// Result of the bindings.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl From<EnvError> for Error {
    fn from(e: EnvError) -> Self {
        Self::Env(e)
    }
}

impl From<CoreOptimizerError> for Error {
    fn from(e: CoreOptimizerError) -> Self {
        Self::Optimizer(e)
    }
}

impl From<gfsclik_study::StudyError> for Error {
    fn from(e: gfsclik_study::StudyError) -> Self {
        Self::Study(e)
    }
}

/// A study error as the Python `StudyError`, its whole chain as the message (what `StudyCore`
/// raises for everything, as before the study crate existed).
pub fn study_error(e: &gfsclik_study::StudyError) -> PyErr {
    StudyError::new_err(e.chain())
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Self::Py(e)
    }
}

/// The exception of a core error, with message `msg`.
fn env_exception(e: &EnvError, msg: String) -> PyErr {
    env_exception_class(e)(msg)
}

/// The exception of an optimizer error, with message `msg`.
fn optimizer_exception(e: &CoreOptimizerError, msg: String) -> PyErr {
    match e {
        CoreOptimizerError::PluginLoad { .. } | CoreOptimizerError::UnknownOptimizer { .. } => {
            PluginError::new_err(msg)
        }
        _ => OptimizerError::new_err(msg),
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        match e {
            Error::Env(e) => env_exception(&e, e.to_string()),
            Error::Optimizer(e) => optimizer_exception(&e, e.to_string()),
            Error::Study(e) => {
                let msg = e.chain();
                match e.root() {
                    gfsclik_study::StudyError::Env(env) => env_exception(env, msg),
                    gfsclik_study::StudyError::Optimizer(o) => optimizer_exception(o, msg),
                    // A config file that cannot be read or parsed.
                    gfsclik_study::StudyError::Io { .. }
                    | gfsclik_study::StudyError::Parse { .. }
                    | gfsclik_study::StudyError::UnsupportedExtension { .. }
                    | gfsclik_study::StudyError::TooLarge { .. }
                    | gfsclik_study::StudyError::NotARegularFile { .. } => {
                        ConfigError::new_err(msg)
                    }
                    _ => StudyError::new_err(msg),
                }
            }
            Error::Py(e) => e,
        }
    }
}

/// The exception class of a core error. A vector env's sub-env error is raised as the class
/// of its cause (its message names the sub-env); a refused sub-env action always as
/// `ActionError`, even when the genome decoder refused it.
fn env_exception_class(e: &EnvError) -> fn(String) -> PyErr {
    match e {
        EnvError::SubEnv { source, .. } => env_exception_class(source),
        EnvError::SubEnvAction { .. } | EnvError::InvalidAction { .. } => ActionError::new_err,
        EnvError::GenomeLength { .. } | EnvError::InvalidGene { .. } | EnvError::GenomeJson(_) => {
            GenomeError::new_err
        }
        EnvError::NeedsReset(_) | EnvError::SubEnvNotReset { .. } => ResetNeeded::new_err,
        _ => ConfigError::new_err,
    }
}

/// A `ConfigError` naming `name`, its bad `value` and what was `expected`.
pub fn config_error(name: &str, value: impl std::fmt::Display, expected: &str) -> Error {
    Error::Py(ConfigError::new_err(format!(
        "invalid parameter `{name}` = {value}: expected {expected}"
    )))
}

/// An `ActionError` saying what is wrong with an action and what was expected.
pub fn action_error(problem: impl std::fmt::Display, expected: &str) -> Error {
    Error::Py(ActionError::new_err(format!(
        "invalid action: {problem}; expected {expected}"
    )))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("GfsClikError", py.get_type::<GfsClikError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("GenomeError", py.get_type::<GenomeError>())?;
    m.add("ActionError", py.get_type::<ActionError>())?;
    m.add("ResetNeeded", py.get_type::<ResetNeeded>())?;
    m.add("OptimizerError", py.get_type::<OptimizerError>())?;
    m.add("PluginError", py.get_type::<PluginError>())?;
    m.add("StudyError", py.get_type::<StudyError>())?;
    Ok(())
}

/// The error of a borrow that failed because another thread holds the object.
fn in_use<T: pyo3::PyClass>() -> PyErr {
    GfsClikError::new_err(format!(
        "this {} is in use by another thread (or by a call that has not returned): an \
         environment is not shared between threads; give each thread its own",
        T::NAME
    ))
}

/// The exclusive borrow of a native env (or other stateful object) for one call, or a clear
/// `GfsClikError` when another thread (or a call still running) is using it, instead of pyo3's
/// bare `RuntimeError: Already borrowed`.
pub fn exclusive<'py, T>(slf: &Bound<'py, T>) -> PyResult<PyRefMut<'py, T>>
where
    T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False>,
{
    slf.try_borrow_mut().map_err(|_| in_use::<T>())
}

/// The shared borrow of `slf` for a read-only call, with [`exclusive`]'s message when another
/// thread is stepping it.
pub fn shared<'py, T>(slf: &Bound<'py, T>) -> PyResult<PyRef<'py, T>>
where
    T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False>,
{
    slf.try_borrow().map_err(|_| in_use::<T>())
}
