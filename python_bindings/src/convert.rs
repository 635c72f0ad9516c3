//! Conversions shared by every binding: configs (JSON text from the Python side), scenario
//! names, and numeric vectors from numpy arrays or sequences with clear errors.

use crate::errors::{action_error, Error, Result};
use gfsclik_env::config::Config;
use gfsclik_env::scenario::{Scenario, ScenarioId};
use numpy::{PyReadonlyArray1, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyType;

/// Parses and validates a configuration given as JSON text (`None` = the defaults). The Python
/// side turns dicts and TOML/JSON files into this text.
pub fn config(json: Option<&str>) -> Result<Config> {
    let cfg: Config = match json {
        None => Config::default(),
        Some(text) => {
            gfsclik_study::files::parse_document(text, gfsclik_study::files::Format::Json).map_err(
                |e| {
                    Error::Py(crate::errors::ConfigError::new_err(format!(
                        "malformed config: {}",
                        e.short()
                    )))
                },
            )?
        }
    };
    cfg.validate()?;
    Ok(cfg)
}

/// Parses a scenario name (`train`, `test`, `mc:<index>`) and builds it under `cfg`.
pub fn scenario(cfg: &Config, name: &str) -> Result<(ScenarioId, Scenario)> {
    let id: ScenarioId = name.parse()?;
    let scenario = id.build(cfg)?;
    Ok((id, scenario))
}

/// Reads a 1-D float vector of length `len` (float32 or float64 numpy array, or a sequence of
/// numbers) for an action or genome. Integer, boolean, complex and object arrays are refused,
/// as are other shapes; `what` and `expected` name it in the error. Finiteness is checked by
/// the caller's core (which names the offending element).
pub fn float_vector(
    obj: &Bound<'_, PyAny>,
    len: usize,
    what: &str,
    expected: &str,
) -> Result<Vec<f64>> {
    let values = if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.ndim() != 1 || arr.len() != len {
            return Err(action_error(
                format!("{what} has shape {:?}", arr.shape()),
                expected,
            ));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f32>>() {
            a.as_array().iter().map(|&v| f64::from(v)).collect()
        } else if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
            a.as_array().to_vec()
        } else {
            let dtype = arr.dtype();
            return Err(action_error(format!("{what} has dtype {dtype}"), expected));
        }
    } else {
        let v: Vec<f64> = obj.extract().map_err(|_| {
            action_error(
                format!(
                    "{what} is a {}",
                    obj.get_type()
                        .name()
                        .map_or_else(|_| "?".into(), |n| n.to_string())
                ),
                expected,
            )
        })?;
        if v.len() != len {
            return Err(action_error(
                format!("{what} has {} values", v.len()),
                expected,
            ));
        }
        v
    };
    Ok(values)
}

/// Converts a JSON value into the matching Python object (dict, list, str, float, int, bool,
/// None): the one way results cross into Python, so `info` dicts and `result.to_dict()` carry
/// exactly the fields of the core's serde documents.
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::types::{PyDict, PyList};
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_f64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(f)) => f.into_pyobject(py)?.into_any(),
            (None, None) => n.to_string().into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(json_to_py(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, item) in map {
                dict.set_item(k, json_to_py(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// The `info` dict of an episode: every field of [`EpisodeResult`]'s JSON document (scenario,
/// fitness, effort, rmse, max errors, violations, penalties, steps, duration) plus the flags
/// `position_violated` / `velocity_violated`; the optional fields (`joint_limit`,
/// `divergence`, `position_violation_time_s`, `velocity_violation_time_s`) only when present.
/// Floats stay floats (J = 21.0 is not an int).
pub fn episode_info<'py>(
    py: Python<'py>,
    result: &gfsclik_env::episode::EpisodeResult,
) -> Result<Bound<'py, pyo3::types::PyDict>> {
    use pyo3::types::PyDictMethods;
    let value = serde_json::to_value(result).map_err(|e| {
        Error::Py(crate::errors::GfsClikError::new_err(format!(
            "cannot serialize an episode result: {e}"
        )))
    })?;
    // Optional fields (joint_limit, divergence, the violation times) are left out when absent
    // rather than set to None: gymnasium's vector envs cannot batch None beside a dict.
    let value = match value {
        serde_json::Value::Object(map) => {
            serde_json::Value::Object(map.into_iter().filter(|(_, v)| !v.is_null()).collect())
        }
        other => other,
    };
    let dict = json_to_py(py, &value)?
        .cast_into::<pyo3::types::PyDict>()
        .map_err(PyErr::from)?;
    // A float that happens to be integral (J = 21.0) must stay a Python float.
    for (key, value) in [
        ("effort", result.effort),
        ("rmse", result.rmse),
        ("max_position_error", result.max_position_error),
        ("max_velocity_error", result.max_velocity_error),
        ("fitness", result.fitness),
        ("duration_s", result.duration_s),
    ] {
        dict.set_item(key, value)?;
    }
    dict.set_item(
        "position_violated",
        result.position_violation_time_s.is_some(),
    )?;
    dict.set_item(
        "velocity_violated",
        result.velocity_violation_time_s.is_some(),
    )?;
    // The one derivation of the flag studies record (`EpisodeResult::summary`).
    dict.set_item(
        "tracking_limit_exceeded",
        result.summary().tracking_limit_exceeded,
    )?;
    Ok(dict)
}

/// An integer argument as Python gave it, extracted from any object: **the one integer rule**
/// of the package. A Python `int` or numpy integer (anything with `__index__`) of any size is
/// kept exactly; a `bool`, a `float` (`2.0`) or any other object is remembered with its type, so
/// the error is the package's own exception naming the argument ([`IntArg::get`]) instead of
/// pyo3's `TypeError`, or `OverflowError` for `2**64`. The range check and its message are the
/// study crate's (`gfsclik_study::limits::check_integer_in`), shared with the CLI and study files.
pub struct IntArg {
    /// The value, or what was given instead (the value's text beyond 128 bits, or the type).
    value: std::result::Result<i128, String>,
}

impl IntArg {
    /// A default value.
    pub const fn of(value: i128) -> Self {
        Self { value: Ok(value) }
    }

    /// The value checked against `lo..=hi`: an error naming `name`, the value as given and the
    /// range otherwise.
    pub fn get(&self, name: &str, lo: i128, hi: i128) -> gfsclik_study::Result<i128> {
        match &self.value {
            Ok(v) => gfsclik_study::limits::check_integer_in(name, *v, lo, hi),
            Err(given) => Err(gfsclik_study::limits::integer_error(name, given, lo, hi)),
        }
    }

    /// [`Self::get`] with the error raised as the exception class `error` (a subclass of
    /// `GfsClikError`: `ConfigError` for env parameters, `OptimizerError` for optimizer ones).
    pub fn get_as(
        &self,
        name: &str,
        lo: i128,
        hi: i128,
        error: &Bound<'_, PyType>,
    ) -> PyResult<i128> {
        self.get(name, lo, hi)
            .map_err(|e| PyErr::from_type(error.clone(), format!("invalid argument {e}")))
    }

    /// [`Self::get`] for a count or size (`lo ≥ 0`), raising `ConfigError`.
    pub fn config(&self, py: Python<'_>, name: &str, lo: usize, hi: usize) -> Result<usize> {
        let v = self.get_as(
            name,
            lo as i128,
            hi as i128,
            &py.get_type::<crate::errors::ConfigError>(),
        )?;
        Ok(usize::try_from(v).unwrap_or(usize::MAX))
    }

    /// The argument as given, for checks that have their own message (`num_envs`'s memory
    /// estimate): `Err` with the description of what was given instead of an integer.
    pub fn raw(&self) -> std::result::Result<i128, &str> {
        self.value.as_ref().copied().map_err(String::as_str)
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for IntArg {
    type Error = PyErr;
    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let described = |kind: String| {
            let text = obj
                .repr()
                .map_or_else(|_| "?".to_string(), |r| r.to_string());
            Self {
                value: Err(format!("{text} (a {kind})")),
            }
        };
        if obj.is_instance_of::<pyo3::types::PyBool>() {
            return Ok(described("bool".into()));
        }
        let Ok(index) = obj.py().import("operator")?.call_method1("index", (&*obj,)) else {
            return Ok(described(
                obj.get_type()
                    .name()
                    .map_or_else(|_| "?".to_string(), |n| n.to_string()),
            ));
        };
        Ok(Self {
            value: index.extract::<i128>().map_err(|_| {
                index
                    .str()
                    .map_or_else(|_| "?".to_string(), |t| t.to_string())
            }),
        })
    }
}

/// `check_integer(name, value, lo, hi, error=ConfigError)`: `value` as an `int` when it is an
/// integer (a Python `int` or numpy integer, not a `bool`) in `lo..=hi`, else `error` naming
/// `name`, the value and the range. The package's one integer rule ([`IntArg`]) for the
/// arguments the Python side checks itself (optimizer seeds and budgets, integers inside config
/// dicts).
#[pyfunction]
#[pyo3(signature = (name, value, lo, hi, error=None))]
pub fn check_integer(
    py: Python<'_>,
    name: &str,
    value: IntArg,
    lo: i128,
    hi: i128,
    error: Option<&Bound<'_, PyType>>,
) -> PyResult<i128> {
    let config = py.get_type::<crate::errors::ConfigError>();
    value.get_as(name, lo, hi, error.unwrap_or(&config))
}
