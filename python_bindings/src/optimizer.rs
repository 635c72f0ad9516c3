//! The optimizer plugins from Python: [`PyOptimizerCore`] (`gfsclik._core.OptimizerCore`), one
//! running optimizer (bundled GA, CMA-ES, random search, or any plugin library) driven by ask/tell,
//! plus `available_optimizers`, `genome_space` and `drive`: the Rust driver's loop over an
//! `OptimizerCore` or any Python ask/tell object, with a Python objective and observer (the loop
//! of `gfsclik.run`).
//!
//! Optimizers are found by the CLI's own resolver (`gfsclik_study::optimizers::resolve`): a
//! bundled name loads nothing; any other name is looked up after loading the extra
//! `plugin_paths` and the libraries in the directories of `GFSCLIK_PLUGIN_PATH` (broken ones are
//! warnings), else loaded as a path to a library. The configuration given is laid over the optimizer's
//! defaults one level deep, as `gfsclik train --optimizer-config` does, so the same seed and
//! configuration give the same candidates from Python and from the CLI.
//!
//! The plugin instance sits behind a mutex, so an optimizer may be used (and dropped) from any
//! Python thread, one call at a time, as the ABI allows. `ask` and `tell` are short (the
//! objective is the expensive part) and run with the interpreter held.

use std::ffi::CString;
use std::path::PathBuf;
use std::sync::Mutex;

use crate::convert::{json_to_py, IntArg};
use crate::errors::{Error, OptimizerError as PyOptimizerError, Result};
use gfsclik_optimizer::error::fmt_num;
use gfsclik_optimizer::host::{Instance, Plugin, PluginSource};
use gfsclik_optimizer::registry::Registry;
use gfsclik_optimizer::{OptimizerError, SearchSpace, Variable};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::PyRuntimeWarning;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

/// Integer bounds beyond this magnitude are not exactly representable as `f64` (as in the API).
const MAX_INTEGER_BOUND: f64 = 9_007_199_254_740_992.0; // 2^53

fn optimizer_error(message: String) -> Error {
    Error::Py(PyOptimizerError::new_err(message))
}

/// Emits each registry warning as a Python `RuntimeWarning` (the CLI prints them on stderr).
fn warn_all(py: Python<'_>, warnings: Vec<OptimizerError>) -> Result<()> {
    let category = py.get_type::<PyRuntimeWarning>();
    for warning in warnings {
        let text = warning.to_string().replace('\0', "\u{FFFD}");
        let message = CString::new(text)
            .map_err(|e| optimizer_error(format!("cannot format a plugin warning: {e}")))?;
        PyErr::warn(py, category.as_any(), &message, 1)?;
    }
    Ok(())
}

/// The full registry `gfsclik optimizers` lists: bundled, the search path, then every
/// `plugin_paths` entry (a directory is scanned like a search-path directory; a file must load).
fn build_registry(py: Python<'_>, plugin_paths: &[PathBuf]) -> Result<Registry> {
    let (registry, warnings) = gfsclik_study::optimizers::registry(plugin_paths)?;
    warn_all(py, warnings)?;
    Ok(registry)
}

/// Resolves a name or path as `gfsclik train --optimizer` does, by the study crate's one
/// resolver (the search path is only scanned when the name is not bundled).
fn resolve(py: Python<'_>, name_or_path: &str, plugin_paths: &[PathBuf]) -> Result<Plugin> {
    let (plugin, warnings) = gfsclik_study::optimizers::resolve(name_or_path, plugin_paths)?;
    warn_all(py, warnings)?;
    Ok(plugin)
}

fn source_kind(plugin: &Plugin) -> (&'static str, Option<String>) {
    match plugin.source() {
        PluginSource::Bundled => ("bundled", None),
        PluginSource::File(path) => ("plugin", Some(path.display().to_string())),
    }
}

fn parse_json_object(text: &str, what: &str) -> Result<serde_json::Map<String, Value>> {
    match serde_json::from_str::<Value>(text) {
        Ok(Value::Object(map)) => Ok(map),
        Ok(other) => Err(optimizer_error(format!(
            "{what} is {other}: expected a JSON object of hyperparameters"
        ))),
        Err(e) => Err(optimizer_error(format!("{what} is not valid JSON: {e}"))),
    }
}

/// The optimizer's defaults with `given` laid over them one level deep (the study crate's
/// `effective_config`, as the CLI); the optimizer itself rejects unknown keys and bad values.
fn effective_config(plugin: &Plugin, given: Option<&str>) -> Result<Value> {
    let defaults = plugin.default_config_json()?;
    parse_json_object(
        &defaults,
        &format!("the default configuration of optimizer `{}`", plugin.name()),
    )?;
    let given = given
        .map(|text| {
            parse_json_object(
                text,
                &format!("the configuration of optimizer `{}`", plugin.name()),
            )
        })
        .transpose()?
        .map(Value::Object);
    gfsclik_study::optimizers::effective_config(&defaults, given.as_ref())
        .map_err(|e| optimizer_error(e.chain()))
}

/// Reads a 1-D vector of numbers (float64/float32 array or a sequence of numbers).
fn number_vector(obj: &Bound<'_, PyAny>, what: &str) -> Result<Vec<f64>> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.ndim() != 1 {
            return Err(optimizer_error(format!(
                "{what} has shape {:?}: expected a 1-D array of numbers",
                arr.shape()
            )));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
            return Ok(a.as_array().to_vec());
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f32>>() {
            return Ok(a.as_array().iter().map(|&v| f64::from(v)).collect());
        }
        return Err(optimizer_error(format!(
            "{what} has dtype {}: expected a float32 or float64 array",
            arr.dtype()
        )));
    }
    obj.extract::<Vec<f64>>().map_err(|_| {
        let type_name = obj
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        optimizer_error(format!(
            "{what} is a {type_name}: expected a 1-D array or sequence of numbers"
        ))
    })
}

/// Reads the integer mask (bool array or sequence of bools).
fn bool_vector(obj: &Bound<'_, PyAny>, what: &str) -> Result<Vec<bool>> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.ndim() != 1 {
            return Err(optimizer_error(format!(
                "{what} has shape {:?}: expected a 1-D array of bools",
                arr.shape()
            )));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, bool>>() {
            return Ok(a.as_array().to_vec());
        }
        return Err(optimizer_error(format!(
            "{what} has dtype {}: expected a bool array",
            arr.dtype()
        )));
    }
    obj.extract::<Vec<bool>>().map_err(|_| {
        optimizer_error(format!(
            "{what} is not a sequence of bools: expected one bool per variable"
        ))
    })
}

/// Builds the search space from bounds and an integer mask, naming the first bad variable.
fn search_space(lower: &[f64], upper: &[f64], integer: Option<&[bool]>) -> Result<SearchSpace> {
    if lower.len() != upper.len() {
        return Err(optimizer_error(format!(
            "lower has {} values and upper {}: expected one lower and one upper bound per variable",
            lower.len(),
            upper.len()
        )));
    }
    if let Some(mask) = integer {
        if mask.len() != lower.len() {
            return Err(optimizer_error(format!(
                "integer mask has {} values: expected {} (one per variable)",
                mask.len(),
                lower.len()
            )));
        }
    }
    let integral = |x: f64| x.is_finite() && x.fract() == 0.0 && x.abs() <= MAX_INTEGER_BOUND;
    let mut variables = Vec::with_capacity(lower.len());
    for (i, (&lo, &hi)) in lower.iter().zip(upper).enumerate() {
        let is_integer = integer.is_some_and(|mask| mask[i]);
        if is_integer {
            for (name, x) in [("lower", lo), ("upper", hi)] {
                if !integral(x) {
                    return Err(optimizer_error(format!(
                        "invalid search space: variable {i} is an integer variable but its {name} \
                         bound is {}; expected an integer within ±2^53",
                        fmt_num(x)
                    )));
                }
            }
            // Exact: both are integral and within ±2^53.
            variables.push(Variable::Integer {
                lower: lo as i64,
                upper: hi as i64,
            });
        } else {
            variables.push(Variable::Real {
                lower: lo,
                upper: hi,
            });
        }
    }
    Ok(SearchSpace::new(variables)?)
}

/// One running optimizer: a bundled optimizer or a plugin library, created over a search space
/// with a seed and a configuration, driven by `ask` / `tell`. The public wrapper is
/// `gfsclik.Optimizer`.
#[pyclass(module = "gfsclik._core", name = "OptimizerCore")]
pub struct PyOptimizerCore {
    plugin: Plugin,
    /// Behind a mutex so the class is `Sync` (an optimizer may be used from any thread, one at
    /// a time, as the ABI allows); `ask`/`tell` take `&mut self` and do not lock.
    instance: Mutex<Instance>,
    /// The instance's search space (for the getters, without locking).
    space: SearchSpace,
    config: Value,
    seed: u64,
    finished: bool,
    pending: Option<usize>,
    batches: u64,
}

#[pymethods]
impl PyOptimizerCore {
    /// Creates optimizer `name_or_path` (a bundled name, a name on `GFSCLIK_PLUGIN_PATH` or in
    /// `plugin_paths`, or the path of a plugin library) over the box `lower`..`upper`, with the
    /// variables flagged in `integer` restricted to integers, the run seed `seed` and the
    /// configuration `config_json` (a JSON object laid over the defaults; `None` = defaults).
    #[new]
    #[pyo3(
        signature = (name_or_path, lower, upper, integer=None, seed=IntArg::of(0), config_json=None, plugin_paths=None),
        text_signature = "(name_or_path, lower, upper, integer=None, seed=0, config_json=None, plugin_paths=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        name_or_path: &str,
        lower: &Bound<'_, PyAny>,
        upper: &Bound<'_, PyAny>,
        integer: Option<&Bound<'_, PyAny>>,
        seed: IntArg,
        config_json: Option<&str>,
        plugin_paths: Option<Vec<PathBuf>>,
    ) -> Result<Self> {
        let optimizer_error = py.get_type::<PyOptimizerError>();
        let seed = seed.get_as("seed", 0, u64::MAX.into(), &optimizer_error)? as u64;
        let lower = number_vector(lower, "lower")?;
        let upper = number_vector(upper, "upper")?;
        let integer = integer
            .map(|mask| bool_vector(mask, "integer mask"))
            .transpose()?;
        let space = search_space(&lower, &upper, integer.as_deref())?;
        let plugin = resolve(py, name_or_path, plugin_paths.as_deref().unwrap_or(&[]))?;
        let config = effective_config(&plugin, config_json)?;
        let instance = plugin.create(&space, seed, &config.to_string())?;
        Ok(Self {
            plugin,
            space: instance.space().clone(),
            instance: Mutex::new(instance),
            config,
            seed,
            finished: false,
            pending: None,
            batches: 0,
        })
    }

    /// The next batch of candidates as a fresh `(batch, dimension)` float64 array; an empty
    /// `(0, dimension)` batch means the optimizer has finished.
    fn ask<'py>(&mut self, py: Python<'py>) -> Result<Bound<'py, PyArray2<f64>>> {
        let batch = self.next_batch()?;
        let n = self.space.len();
        let rows = batch.len();
        let flat: Vec<f64> = batch.concat();
        let array = Array2::from_shape_vec((rows, n), flat)
            .map_err(|e| optimizer_error(format!("cannot shape a batch of candidates: {e}")))?;
        Ok(array.into_pyarray(py))
    }

    /// Tells the fitness (minimised) of every candidate of the last `ask`, in order: a 1-D
    /// array of exactly that many finite values.
    fn tell(&mut self, fitness: &Bound<'_, PyAny>) -> Result<()> {
        let values = number_vector(fitness, "fitness")?;
        self.tell_values(&values)
    }

    /// The optimizer's internal state (its `status_json`) as a dict.
    fn status<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        Ok(json_to_py(py, &self.status_value()?)?)
    }

    /// The optimizer's name.
    #[getter]
    fn name(&self) -> &str {
        self.plugin.name()
    }

    /// Its one-line description.
    #[getter]
    fn description(&self) -> &str {
        self.plugin.description()
    }

    /// `"bundled"`, or `"plugin"` for a library loaded from a file (see `path`).
    #[getter]
    fn source(&self) -> &'static str {
        source_kind(&self.plugin).0
    }

    /// The library file it was loaded from; `None` for a bundled optimizer.
    #[getter]
    fn path(&self) -> Option<String> {
        source_kind(&self.plugin).1
    }

    /// The ABI version of its function table.
    #[getter]
    fn abi_version(&self) -> u32 {
        self.plugin.abi_version()
    }

    /// Number of variables of the search space.
    #[getter]
    fn dimension(&self) -> usize {
        self.space.len()
    }

    /// The run seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// The optimizer's default configuration, a dict with every field.
    #[getter]
    fn default_config<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        let value: Value = serde_json::from_str(&self.plugin.default_config_json()?)
            .map_err(|e| optimizer_error(format!("default configuration is not JSON: {e}")))?;
        Ok(json_to_py(py, &value)?)
    }

    /// The effective configuration it was created with (defaults with the given fields laid
    /// over), a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        Ok(json_to_py(py, &self.config)?)
    }

    /// Whether an `ask` has returned an empty batch (the optimizer has finished).
    #[getter]
    fn finished(&self) -> bool {
        self.finished
    }

    /// Number of candidates of the last `ask` still waiting for `tell`, or `None`.
    #[getter]
    fn pending(&self) -> Option<usize> {
        self.pending
    }

    /// Number of non-empty batches asked so far.
    #[getter]
    fn batches(&self) -> u64 {
        self.batches
    }

    /// Lower bounds of the search space, a fresh float64 array.
    #[getter]
    fn lower<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self.space.variables().iter().map(Variable::lower).collect();
        v.into_pyarray(py)
    }

    /// Upper bounds of the search space, a fresh float64 array.
    #[getter]
    fn upper<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v: Vec<f64> = self.space.variables().iter().map(Variable::upper).collect();
        v.into_pyarray(py)
    }

    /// Which variables are integers, a fresh bool array.
    #[getter]
    fn integer<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v: Vec<bool> = self
            .space
            .variables()
            .iter()
            .map(Variable::is_integer)
            .collect();
        v.into_pyarray(py)
    }

    fn __repr__(&self) -> String {
        let source = match source_kind(&self.plugin) {
            (_, Some(path)) => path,
            (kind, None) => kind.to_string(),
        };
        format!(
            "OptimizerCore(name={:?}, source={:?}, dimension={}, seed={})",
            self.plugin.name(),
            source,
            self.space.len(),
            self.seed
        )
    }
}

/// The calls behind `ask`, `tell` and `status`, shared with [`drive`], which drives the instance
/// without a Python round trip but must leave `finished`, `pending` and `batches` as they would
/// be after the same calls from Python.
impl PyOptimizerCore {
    fn next_batch(&mut self) -> Result<Vec<Vec<f64>>> {
        let batch = self.instance.get_mut().map_err(|_| poisoned())?.ask()?;
        if batch.is_empty() {
            self.finished = true;
        } else {
            self.pending = Some(batch.len());
            self.batches += 1;
        }
        Ok(batch)
    }

    fn tell_values(&mut self, values: &[f64]) -> Result<()> {
        self.instance
            .get_mut()
            .map_err(|_| poisoned())?
            .tell(values)?;
        self.pending = None;
        Ok(())
    }

    fn status_value(&self) -> Result<Value> {
        Ok(self
            .instance
            .lock()
            .map_err(|_| poisoned())?
            .status_json()?)
    }
}

/// Every optimizer `OptimizerCore` can select by name: the bundled ones, those found on
/// `GFSCLIK_PLUGIN_PATH`, and those in `plugin_paths` (library files, or directories scanned like
/// the search path). One dict each: name, description, source (`"bundled"` / `"plugin"`), path
/// (`None` if bundled), abi_version, default_config.
#[pyfunction]
#[pyo3(signature = (plugin_paths=None))]
fn available_optimizers<'py>(
    py: Python<'py>,
    plugin_paths: Option<Vec<PathBuf>>,
) -> Result<Bound<'py, PyList>> {
    let registry = build_registry(py, plugin_paths.as_deref().unwrap_or(&[]))?;
    let list = PyList::empty(py);
    for plugin in registry.plugins() {
        let (source, path) = source_kind(plugin);
        let dict = PyDict::new(py);
        dict.set_item("name", plugin.name())?;
        dict.set_item("description", plugin.description())?;
        dict.set_item("source", source)?;
        dict.set_item("path", path)?;
        dict.set_item("abi_version", plugin.abi_version())?;
        let config = match plugin
            .default_config_json()
            .ok()
            .and_then(|c| serde_json::from_str::<Value>(&c).ok())
        {
            Some(value) => json_to_py(py, &value)?,
            None => py.None().into_bound(py),
        };
        dict.set_item("default_config", config)?;
        list.append(dict)?;
    }
    Ok(list)
}

/// The search space of the raw 62-gene genome (Table 3 of the paper), from the core's gene
/// specs: `(lower, upper, integer_mask)` as float64, float64 and bool arrays.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn genome_space<'py>(
    py: Python<'py>,
) -> Result<(
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
)> {
    let space = gfsclik_study::objective::genome_space().map_err(|e| optimizer_error(e.chain()))?;
    let mut lower = Vec::with_capacity(space.len());
    let mut upper = Vec::with_capacity(space.len());
    let mut integer = Vec::with_capacity(space.len());
    for v in space.variables() {
        match *v {
            Variable::Real {
                lower: lo,
                upper: hi,
            } => {
                lower.push(lo);
                upper.push(hi);
                integer.push(false);
            }
            Variable::Integer {
                lower: lo,
                upper: hi,
            } => {
                lower.push(lo as f64);
                upper.push(hi as f64);
                integer.push(true);
            }
        }
    }
    Ok((
        lower.into_pyarray(py),
        upper.into_pyarray(py),
        integer.into_pyarray(py),
    ))
}
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyOptimizerCore>()?;
    m.add_function(wrap_pyfunction!(available_optimizers, m)?)?;
    m.add_function(wrap_pyfunction!(genome_space, m)?)?;
    m.add_function(wrap_pyfunction!(drive, m)?)?;
    m.add(
        "PLUGIN_PATH_ENV",
        gfsclik_optimizer::registry::PLUGIN_PATH_ENV,
    )?;
    Ok(())
}

/// The error of a call after a panic while the instance was locked (cannot happen: every call
/// into the plugin catches its panics), reported rather than unwrapped.
fn poisoned() -> Error {
    optimizer_error("the optimizer instance is unusable after an earlier panic".to_string())
}

// ===== drive: the driver's loop over Python optimizers, objectives and callbacks ==============

use gfsclik_optimizer::driver::{self, BatchPosition, DriverError, Halt};
use gfsclik_optimizer::{AskTell, GenerationRecord};

/// The Python exception that ended the run, kept whole so that it is raised again, unchanged,
/// once the driver has returned: the driver itself only learns that a call failed or was
/// interrupted.
#[derive(Default)]
struct Raised(std::cell::Cell<Option<PyErr>>);

impl Raised {
    fn is_interrupt(py: Python<'_>, err: &PyErr) -> bool {
        err.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py)
    }

    /// A Python exception of an optimizer call, as the driver's [`OptimizerError`]: `Interrupted`
    /// for a `KeyboardInterrupt` (Ctrl-C), else `Failed`; the exception itself is kept.
    fn optimizer_error(&self, py: Python<'_>, err: PyErr) -> OptimizerError {
        let error = if Self::is_interrupt(py, &err) {
            OptimizerError::Interrupted
        } else {
            OptimizerError::Failed {
                optimizer: "python".to_string(),
                message: err.to_string(),
            }
        };
        self.0.set(Some(err));
        error
    }

    /// A binding error of an optimizer call: the optimizer API's own errors pass as they are
    /// (the driver reports them), Python exceptions are kept.
    fn binding_error(&self, py: Python<'_>, err: Error) -> OptimizerError {
        match err {
            Error::Optimizer(e) => e,
            other => self.optimizer_error(py, other.into()),
        }
    }

    /// A Python exception of the objective or the observer, as a [`Halt`]: a
    /// `KeyboardInterrupt` is kept and interrupts the run, any other exception fails it.
    fn halt(&self, py: Python<'_>, err: PyErr) -> Halt<PyErr> {
        if Self::is_interrupt(py, &err) {
            self.0.set(Some(err));
            Halt::Interrupted
        } else {
            Halt::Failed(err)
        }
    }
}

/// A `gfsclik.Optimizer`'s native instance, driven without a Python round trip. The core is
/// borrowed per call, so the objective and callbacks may still look at the optimizer.
struct NativeAskTell<'a, 'py> {
    core: &'a Bound<'py, PyOptimizerCore>,
    raised: &'a Raised,
    /// Whether the records carry the optimizer's status (only a callback looks at it).
    status: bool,
}

impl AskTell for NativeAskTell<'_, '_> {
    fn ask(&mut self) -> std::result::Result<Vec<Vec<f64>>, OptimizerError> {
        let py = self.core.py();
        // Ctrl-C while only Rust ran (no Python code between two batches) surfaces here.
        py.check_signals()
            .map_err(|e| self.raised.optimizer_error(py, e))?;
        let mut core = self
            .core
            .try_borrow_mut()
            .map_err(|e| self.raised.optimizer_error(py, e.into()))?;
        core.next_batch()
            .map_err(|e| self.raised.binding_error(py, e))
    }

    fn tell(&mut self, fitness: &[f64]) -> std::result::Result<(), OptimizerError> {
        let py = self.core.py();
        let mut core = self
            .core
            .try_borrow_mut()
            .map_err(|e| self.raised.optimizer_error(py, e.into()))?;
        core.tell_values(fitness)
            .map_err(|e| self.raised.binding_error(py, e))
    }

    fn status(&self) -> std::result::Result<Value, OptimizerError> {
        if !self.status {
            return Ok(Value::Object(serde_json::Map::new()));
        }
        let py = self.core.py();
        let core = self
            .core
            .try_borrow()
            .map_err(|e| self.raised.optimizer_error(py, e.into()))?;
        core.status_value()
            .map_err(|e| self.raised.binding_error(py, e))
    }
}

/// Any Python object with `ask()` returning a `(candidates, dimension)` float64 array and
/// `tell(fitness)` taking a float64 array. It reports no status: `gfsclik.run` shows a Python
/// optimizer's `status()` to its callback itself, as the Python value it is.
struct PythonAskTell<'a, 'py> {
    object: &'a Bound<'py, PyAny>,
    raised: &'a Raised,
}

impl AskTell for PythonAskTell<'_, '_> {
    fn ask(&mut self) -> std::result::Result<Vec<Vec<f64>>, OptimizerError> {
        let py = self.object.py();
        let batch = py
            .check_signals()
            .and_then(|()| self.object.call_method0("ask"))
            .and_then(|batch| {
                let type_name = batch.get_type().name()?.to_string();
                batch
                    .extract::<numpy::PyReadonlyArray2<'_, f64>>()
                    .map(|array| {
                        let array = array.as_array();
                        array.rows().into_iter().map(|row| row.to_vec()).collect()
                    })
                    .map_err(|_| {
                        PyOptimizerError::new_err(format!(
                            "ask() of the Python optimizer returned a {type_name}: expected a \
                             2-D (candidates, dimension) float64 array"
                        ))
                    })
            });
        batch.map_err(|e| self.raised.optimizer_error(py, e))
    }

    fn tell(&mut self, fitness: &[f64]) -> std::result::Result<(), OptimizerError> {
        let py = self.object.py();
        self.object
            .call_method1("tell", (PyArray1::from_slice(py, fitness),))
            .map(drop)
            .map_err(|e| self.raised.optimizer_error(py, e))
    }
}

/// A generation record as the dict `gfsclik.run`'s callback receives.
fn record_dict<'py>(py: Python<'py>, record: &GenerationRecord) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    dict.set_item("generation", record.generation)?;
    dict.set_item("evaluations", record.evaluations)?;
    dict.set_item("batch_size", record.batch_size)?;
    dict.set_item("batch_best", record.batch_best)?;
    dict.set_item("batch_mean", record.batch_mean)?;
    dict.set_item("best_fitness", record.best_fitness)?;
    dict.set_item("improved", record.improved)?;
    dict.set_item("status", json_to_py(py, &record.status)?)?;
    Ok(dict)
}

/// Runs the optimizer loop of `gfsclik train` (`gfsclik_optimizer::driver::drive`: budget,
/// truncation of the last batch, best so far, anytime curve, stop reasons) over `optimizer` and
/// `objective`, for at most `budget` evaluations.
///
/// `optimizer` is an `OptimizerCore` (driven natively) or any object with `ask()`, returning a
/// `(candidates, dimension)` float64 array (empty when finished), and `tell(fitness)`.
/// `objective(X, generation, evaluations)` receives a fresh `(k, dimension)` float64 batch, its
/// number (from 1) and the evaluations spent before it, and returns `k` fitness values as a 1-D
/// float64 array. `observer(record)`, if given, is called after each batch with a fresh dict
/// (generation, evaluations, batch_size, batch_best, batch_mean, best_fitness, improved,
/// status); returning `True` stops the run before the next batch. `status` asks an
/// `OptimizerCore` for its status in every record (else `{}`).
///
/// Returns a dict: best (float64 array), best_fitness, evaluations, generations, stop_reason
/// (`"budget_exhausted"`, `"optimizer_finished"` or `"interrupted"`), curve (a list of
/// `(evaluations, best fitness)`) and records (one dict per batch, as the observer saw them).
/// A Python exception raised by `ask`, `tell`, the objective or the observer is raised again
/// unchanged, except a `KeyboardInterrupt` after at least one batch: the run then returns what
/// it has, with stop reason `"interrupted"` (the batch being evaluated is dropped, not told).
#[pyfunction]
#[pyo3(signature = (optimizer, objective, budget, observer=None, status=true))]
fn drive<'py>(
    py: Python<'py>,
    optimizer: &Bound<'py, PyAny>,
    objective: &Bound<'py, PyAny>,
    budget: IntArg,
    observer: Option<&Bound<'py, PyAny>>,
    status: bool,
) -> Result<Bound<'py, PyDict>> {
    // `gfsclik train --budget`'s bound, with the package's one integer rule.
    let most = gfsclik_study::limits::MAX_BUDGET;
    let budget =
        budget.get_as("budget", 1, most.into(), &py.get_type::<PyOptimizerError>())? as u64;
    let raised = Raised::default();
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut records: Vec<GenerationRecord> = Vec::new();
    let evaluate = |batch: &[Vec<f64>], at: BatchPosition| -> std::result::Result<_, Halt<PyErr>> {
        let dimension = batch.first().map_or(0, Vec::len);
        let x = Array2::from_shape_vec((batch.len(), dimension), batch.concat())
            .map_err(|e| PyOptimizerError::new_err(format!("cannot shape a batch: {e}")))?
            .into_pyarray(py);
        let values = objective
            .call1((x, at.generation, at.evaluations))
            .map_err(|e| raised.halt(py, e))?;
        let fitness = values
            .extract::<PyReadonlyArray1<'_, f64>>()
            .map_err(|_| {
                PyOptimizerError::new_err(format!(
                    "the objective of batch {} returned a {}: expected a 1-D float64 array",
                    at.generation,
                    values
                        .get_type()
                        .name()
                        .map_or_else(|_| "?".to_string(), |n| n.to_string())
                ))
            })?
            .as_array()
            .to_vec();
        Ok(fitness)
    };
    let observe = |record: &GenerationRecord| -> std::result::Result<(), Halt<PyErr>> {
        records.push(record.clone());
        if let Some(observer) = observer {
            let answer = observer
                .call1((record_dict(py, record)?,))
                .map_err(|e| raised.halt(py, e))?;
            if answer
                .cast::<pyo3::types::PyBool>()
                .is_ok_and(|b| b.is_true())
            {
                stop.store(true, std::sync::atomic::Ordering::SeqCst);
            }
        }
        Ok(())
    };
    let outcome = if let Ok(core) = optimizer.cast::<PyOptimizerCore>() {
        let mut native = NativeAskTell {
            core,
            raised: &raised,
            status,
        };
        driver::drive(&mut native, budget, evaluate, observe, &stop)
    } else {
        let mut foreign = PythonAskTell {
            object: optimizer,
            raised: &raised,
        };
        driver::drive(&mut foreign, budget, evaluate, observe, &stop)
    };
    // A kept exception is what ended the run; after a partial result it was a Ctrl-C that the
    // result answers.
    let raised = raised.0.take();
    let outcome = match outcome {
        Ok(outcome) => outcome,
        Err(e) => {
            return Err(match (raised, e) {
                (Some(err), _) => err.into(),
                (None, DriverError::Objective(err) | DriverError::Observer(err)) => err.into(),
                (None, DriverError::Optimizer(err)) => err.into(),
                (None, other) => optimizer_error(other.to_string()),
            })
        }
    };
    let result = PyDict::new(py);
    result.set_item("best", outcome.best.into_pyarray(py))?;
    result.set_item("best_fitness", outcome.best_fitness)?;
    result.set_item("evaluations", outcome.evaluations)?;
    result.set_item("generations", outcome.generations)?;
    let reason = serde_json::to_value(outcome.stop_reason)
        .map_err(|e| optimizer_error(format!("cannot name a stop reason: {e}")))?;
    result.set_item("stop_reason", json_to_py(py, &reason)?)?;
    result.set_item("curve", outcome.curve)?;
    let records = records
        .iter()
        .map(|record| record_dict(py, record))
        .collect::<PyResult<Vec<_>>>()?;
    result.set_item("records", records)?;
    Ok(result)
}
