//! Conversions shared by every binding: configs (JSON text from the Python side), scenario
//! names, and numeric vectors from numpy arrays or sequences with clear errors.

use crate::errors::{action_error, Error, Result};
use gfsclik_env::config::Config;
use gfsclik_env::scenario::{Scenario, ScenarioId};
use numpy::{PyReadonlyArray1, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;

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
