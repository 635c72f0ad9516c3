//! The model from Python: `Arm` (kinematics and dynamics of the nominal arm), `Genome` (the 62
//! genes and the two fuzzy systems they describe), `simulate` → `SimulationResult` (one
//! closed-loop episode with its trace) and `evaluate_batch` (J of many genomes, in parallel with
//! the interpreter released).
//!
//! Everything is the core's: `simulate` and `evaluate_batch` prepare the scenario once and run
//! `episode::run` with the same schedulers as the CLI (`evaluate_batch` is the study crate's
//! `Objective`; `src/commands/simulate.rs`), so their numbers are bit-identical to `gfsclik simulate --json`
//! and `gfsclik train`.

use crate::convert;
use crate::errors::{ConfigError, Error, GenomeError, GfsClikError, Result};
use gfsclik_env::arm::{ArmParams, Dynamics, Pose};
use gfsclik_env::config::Config;
use gfsclik_env::control::{ConstantScheduler, FuzzyScheduler};
use gfsclik_env::episode::{self, EpisodeResult, PreparedScenario, TraceRow, TRACE_HEADER};
use gfsclik_env::error::fmt_num;
use gfsclik_env::fll::{self, FllOptions};
use gfsclik_env::genome::{self, GeneKind, Genome, GENOME_LEN};
use gfsclik_study::objective::Objective;
use numpy::ndarray::{arr1, arr2, Array2};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple, PyType};

// ---------------------------------------------------------------------------------------------
// Argument conversion
// ---------------------------------------------------------------------------------------------

/// A `ConfigError` for a bad argument: names it, says what is wrong and what was expected.
fn arg_error(name: &str, problem: impl std::fmt::Display, expected: &str) -> Error {
    Error::Py(ConfigError::new_err(format!(
        "invalid argument `{name}`: {problem}; expected {expected}"
    )))
}

/// The Python type name of `obj`, for messages.
fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string())
}

/// Reads a flat vector of real numbers of any length: a 1-D numpy array of a real dtype (float,
/// signed or unsigned integer), or a sequence of Python numbers. On failure returns what is wrong
/// ("has shape (3, 1)", "has dtype complex128", "is a str").
fn real_vector(obj: &Bound<'_, PyAny>) -> std::result::Result<Vec<f64>, String> {
    if let Ok(arr) = obj.cast::<PyUntypedArray>() {
        if arr.ndim() != 1 {
            return Err(format!("has shape {}", shape_text(arr.shape())));
        }
        if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
            return Ok(a.as_array().to_vec());
        }
        let dtype = arr.dtype();
        if matches!(dtype.kind(), b'f' | b'i' | b'u') {
            let converted = obj
                .call_method1("astype", ("float64",))
                .map_err(|e| format!("cannot be converted to float64: {e}"))?;
            let a = converted
                .extract::<PyReadonlyArray1<'_, f64>>()
                .map_err(|e| format!("cannot be converted to float64: {e}"))?;
            return Ok(a.as_array().to_vec());
        }
        return Err(format!("has dtype {dtype}"));
    }
    obj.extract::<Vec<f64>>().map_err(|_| {
        format!(
            "is a {} (not a flat sequence of real numbers)",
            type_name(obj)
        )
    })
}

/// `(3,)`, `(2, 31)`: a shape as numpy prints it.
fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A length-3 vector argument of the arm (`q`, `dq`, `tau`, `ddq`) with finite entries within
/// the core's magnitude bound (`gfsclik_env::arm::check_joint_vector`, docs/LIMITS.md); a
/// `ConfigError` naming the argument otherwise.
fn joint_vector(obj: &Bound<'_, PyAny>, name: &str, unit: &str) -> Result<[f64; 3]> {
    let expected = format!("3 finite values in {unit} (an array of shape (3,))");
    let v = real_vector(obj).map_err(|problem| arg_error(name, problem, &expected))?;
    let Ok(arr) = <[f64; 3]>::try_from(v.as_slice()) else {
        return Err(arg_error(
            name,
            format!("has {} values (shape ({},))", v.len(), v.len()),
            &expected,
        ));
    };
    if let Some(i) = arr.iter().position(|x| !x.is_finite()) {
        return Err(arg_error(
            &format!("{name}[{i}]"),
            format!("is {}", fmt_num(arr[i])),
            "a finite number",
        ));
    }
    Ok(gfsclik_env::arm::check_joint_vector(name, arr)?)
}

// `Genome.to_fll`'s default resolution is written as a literal (for its text signature).
const _: () = assert!(fll::DEFAULT_RESOLUTION == 10_000);

/// A name argument (`scenario`, `controller`): any object, so that a non-str is reported as a
/// `ConfigError` naming the argument rather than as pyo3's `TypeError`.
pub struct NameArg {
    /// The name, or the Python type name of the object given instead.
    name: std::result::Result<String, String>,
}

impl NameArg {
    pub(crate) fn of(name: &str) -> Self {
        Self {
            name: Ok(name.to_string()),
        }
    }

    pub(crate) fn get(&self, arg: &str, expected: &str) -> Result<&str> {
        self.name
            .as_deref()
            .map_err(|t| arg_error(arg, format!("is a {t}"), expected))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for NameArg {
    type Error = PyErr;
    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        Ok(Self {
            name: obj.extract::<String>().map_err(|_| type_name(&obj)),
        })
    }
}

/// The configuration: `None` = the defaults; a path (`str` or `os.PathLike`) is read by the
/// study crate's reader, the one the CLI's `--config` uses; anything else (a dict of sections)
/// goes through `gfsclik._config.config_json` and is parsed and validated by the core.
pub(crate) fn load_config(config: Option<&Bound<'_, PyAny>>) -> Result<Config> {
    match config {
        Some(obj) if !obj.is_none() => {
            if let Some(path) = config_path(obj)? {
                return Ok(gfsclik_study::files::load_config(Some(&path))?);
            }
            let text: Option<String> = obj
                .py()
                .import("gfsclik._config")?
                .getattr("config_json")?
                .call1((obj,))?
                .extract()?;
            convert::config(text.as_deref())
        }
        _ => convert::config(None),
    }
}

/// The path given as a `str` or `os.PathLike` (None for any other object, which
/// `gfsclik._config` handles and names in its error).
fn config_path(obj: &Bound<'_, PyAny>) -> Result<Option<std::path::PathBuf>> {
    let is_path = obj.is_instance_of::<pyo3::types::PyString>() || obj.hasattr("__fspath__")?;
    Ok(if is_path { Some(obj.extract()?) } else { None })
}

/// Reads a configuration file with the CLI's reader (`gfsclik_study::files::read_document`:
/// `.toml` or `.json` by the extension, at most `MAX_DOCUMENT_BYTES`) and returns it as JSON
/// text. `what = "config"`: an env configuration (`--config`), validated, returned whole with
/// the defaults filled in; errors raise `ConfigError`. `what = "optimizer config"`: an
/// optimizer's hyperparameters (`--optimizer-config`), a table/object returned as written;
/// errors raise `OptimizerError`. Every message is the CLI's, naming the file.
#[pyfunction]
#[pyo3(signature = (path, what = "config"), text_signature = "(path, what='config')")]
fn read_document(path: std::path::PathBuf, what: &str) -> PyResult<String> {
    let json = |r: std::result::Result<String, serde_json::Error>| {
        r.map_err(|e| GfsClikError::new_err(format!("cannot serialize a config (a bug): {e}")))
    };
    match what {
        "config" => {
            let cfg = gfsclik_study::files::load_config(Some(&path))
                .map_err(|e| ConfigError::new_err(e.chain()))?;
            json(serde_json::to_string(&cfg))
        }
        "optimizer config" => {
            let value = gfsclik_study::optimizers::load_optimizer_config(&path)
                .map_err(|e| crate::errors::OptimizerError::new_err(e.chain()))?;
            json(serde_json::to_string(&value))
        }
        other => Err(ConfigError::new_err(format!(
            "read_document: what = {other:?}: expected 'config' or 'optimizer config'"
        ))),
    }
}

/// The scenario named by `obj` (`"train"`, `"test"`, `"mc:<index>"`), prepared under `cfg`.
fn prepare(cfg: &Config, scenario: &NameArg) -> Result<PreparedScenario> {
    let name = scenario.get("scenario", "a str: `train`, `test` or `mc:<index>`")?;
    let (_, scenario) = convert::scenario(cfg, name)?;
    Ok(PreparedScenario::new(cfg, &scenario)?)
}

/// Serializes a core document to a Python object with exactly its serde fields.
fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> Result<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value).map_err(|e| {
        Error::Py(GfsClikError::new_err(format!(
            "cannot serialize a result (a bug): {e}"
        )))
    })?;
    Ok(convert::json_to_py(py, &v)?)
}

// ---------------------------------------------------------------------------------------------
// Arm
// ---------------------------------------------------------------------------------------------

/// The nominal 3-link planar arm of a configuration (its ``arm`` section), the model the CLIK
/// controller uses.
///
/// Links are massless rods of lengths ``l1, l2, l3`` with a point mass at each far end (the third
/// at the end effector), in a vertical plane with gravity along ``-y``; joint angles ``q`` are
/// relative (``θ1`` from the ``+x`` axis, ``θ2``, ``θ3`` from the previous link), in rad. Every
/// method takes numpy float arrays (or sequences) of shape ``(3,)`` and returns new float64
/// arrays; a wrong shape, dtype or a non-finite value raises :class:`ConfigError` naming the
/// argument.
///
/// Args:
///     config: ``None`` for the defaults (the paper's arm: 0.3 m links, 0.25 kg masses,
///         g = 9.81 m/s²), a dict of config sections, or a ``.toml``/``.json`` config path.
#[pyclass(module = "gfsclik._core", name = "Arm", frozen)]
pub struct PyArm {
    params: ArmParams,
}

#[pymethods]
impl PyArm {
    #[new]
    #[pyo3(signature = (config=None))]
    fn new(config: Option<&Bound<'_, PyAny>>) -> Result<Self> {
        Ok(Self {
            params: load_config(config)?.arm,
        })
    }

    /// The arm's parameters: ``link_lengths_m``, ``masses_kg``, ``gravity_mps2``,
    /// ``joint_limits_rad`` (the config's ``arm`` section), plus ``com_positions_m`` (distance
    /// of each link's mass from its joint: the link length, the masses being at the far ends) and
    /// ``inertias_kgm2`` (each link's rotational inertia about its centre of mass: 0, point
    /// masses).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        let dict = to_py(py, &self.params)?;
        dict.set_item("com_positions_m", self.params.link_lengths_m.to_vec())?;
        dict.set_item("inertias_kgm2", vec![0.0_f64; 3])?;
        Ok(dict)
    }

    /// The inertia matrix ``M(q)`` (3×3, kg·m², symmetric positive definite).
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let m = self.params.mass_matrix(&q.into());
        Ok(matrix3(py, |i, j| m[(i, j)]))
    }

    /// The Coriolis matrix ``C(q, dq)`` (3×3) from the Christoffel symbols: ``C(q, dq) @ dq``
    /// is the Coriolis/centrifugal torque and ``dM/dt − 2C`` is skew-symmetric.
    fn coriolis_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let dq = joint_vector(dq, "dq", "rad/s")?;
        let c = self.params.coriolis_matrix(&q.into(), &dq.into());
        Ok(matrix3(py, |i, j| c[(i, j)]))
    }

    /// The gravity torque ``G(q)`` (3,), N·m: ``M q̈ + C q̇ + G = τ``.
    fn gravity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let g = self.params.gravity(&q.into());
        Ok(arr1(&[g[0], g[1], g[2]]).into_pyarray(py))
    }

    /// Joint accelerations ``q̈ = M⁻¹(τ − C q̇ − G)`` (3,), rad/s², for torques ``tau`` (N·m).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let dq = joint_vector(dq, "dq", "rad/s")?;
        let tau = joint_vector(tau, "tau", "N·m")?;
        let a = self
            .params
            .forward_dynamics(&q.into(), &dq.into(), &tau.into());
        Ok(arr1(&[a[0], a[1], a[2]]).into_pyarray(py))
    }

    /// Torques ``τ = M q̈ + C q̇ + G`` (3,), N·m, that give joint accelerations ``ddq``.
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        dq: &Bound<'py, PyAny>,
        ddq: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let dq = joint_vector(dq, "dq", "rad/s")?;
        let ddq = joint_vector(ddq, "ddq", "rad/s²")?;
        let pose = Pose::new(&self.params, &q.into());
        let tau = Dynamics::new(&self.params, &pose, &dq.into()).inverse(&ddq.into());
        Ok(arr1(&[tau[0], tau[1], tau[2]]).into_pyarray(py))
    }

    /// Kinetic and potential energy ``(T, U)`` in J, with ``U = Σ mᵢ g yᵢ``.
    fn energy(&self, q: &Bound<'_, PyAny>, dq: &Bound<'_, PyAny>) -> Result<(f64, f64)> {
        let q = joint_vector(q, "q", "rad")?;
        let dq = joint_vector(dq, "dq", "rad/s")?;
        Ok(self.params.energy(&q.into(), &dq.into()))
    }

    /// Positions of the base and the three link ends, shape ``(4, 2)`` in m: row 0 the base
    /// ``(0, 0)`` (joint 1), rows 1 and 2 joints 2 and 3 (the ends of links 1 and 2, where the
    /// first two masses sit), row 3 the end effector (the third mass). Columns ``x, y``.
    fn forward_kinematics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let r = self.params.forward_kinematics(&q.into());
        Ok(arr2(&[
            [0.0, 0.0],
            [r[0].x, r[0].y],
            [r[1].x, r[1].y],
            [r[2].x, r[2].y],
        ])
        .into_pyarray(py))
    }

    /// The end-effector position ``(x, y)`` in m, shape ``(2,)`` (the last row of
    /// :meth:`forward_kinematics`).
    fn end_effector<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray1<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let r = self.params.forward_kinematics(&q.into());
        Ok(arr1(&[r[2].x, r[2].y]).into_pyarray(py))
    }

    /// The end-effector position Jacobian ``Jₑ(q) = ∂(x, y)/∂q``, shape ``(2, 3)``, m/rad.
    fn jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> Result<Bound<'py, PyArray2<f64>>> {
        let q = joint_vector(q, "q", "rad")?;
        let j = self.params.jacobian(&q.into());
        Ok(arr2(&[
            [j[(0, 0)], j[(0, 1)], j[(0, 2)]],
            [j[(1, 0)], j[(1, 1)], j[(1, 2)]],
        ])
        .into_pyarray(py))
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> Result<(Bound<'py, PyType>, (Bound<'py, PyDict>,))> {
        let py = slf.py();
        let config = PyDict::new(py);
        config.set_item("arm", to_py(py, &slf.get().params)?)?;
        Ok((slf.get_type(), (config,)))
    }

    fn __repr__(&self) -> String {
        let p = &self.params;
        format!(
            "Arm(link_lengths_m={:?}, masses_kg={:?}, gravity_mps2={})",
            p.link_lengths_m, p.masses_kg, p.gravity_mps2
        )
    }
}

/// A 3×3 float64 array with entries `f(i, j)`.
fn matrix3(py: Python<'_>, f: impl Fn(usize, usize) -> f64) -> Bound<'_, PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(i, j)| f(i, j)).into_pyarray(py)
}

// ---------------------------------------------------------------------------------------------
// Genome
// ---------------------------------------------------------------------------------------------

/// A validated 62-gene genome (σ1…σ62 of the paper) and the two fuzzy systems it describes:
/// FIS1 schedules K_p, FIS2 schedules K_d.
///
/// Genes σ1–σ12 are membership-function vertices (reals, each in its own interval), σ13–σ62
/// the rule outputs (integers 1…5 = VS…VL); see :meth:`gene_specs`. Three views, all lossless:
/// raw values (:meth:`from_vector` / :meth:`to_vector`), the normalized box ``[-1, 1]^62`` of the
/// gym action space (:meth:`from_normalized` / :meth:`to_normalized`, the core's one shared
/// decoder), and a labelled JSON document (:meth:`to_json` / :meth:`from_json`, the CLI's
/// genome files). Nothing is clamped: a wrong length or a gene out of range raises
/// :class:`GenomeError` naming it. Immutable, hashable, picklable; ``==`` compares the genes.
///
/// ``Genome()`` is the neutral genome; ``Genome(raw)`` is :meth:`from_vector`.
#[pyclass(module = "gfsclik._core", name = "Genome", frozen)]
#[derive(Clone)]
pub struct PyGenome {
    pub(crate) inner: Genome,
}

/// A genome from raw or normalized values given as any real vector; shape and dtype problems are
/// `GenomeError`s, the length and the genes are checked by the core.
fn genome_from(obj: &Bound<'_, PyAny>, normalized: bool) -> Result<Genome> {
    let what = if normalized {
        "normalized genome"
    } else {
        "raw genome"
    };
    let v = real_vector(obj).map_err(|problem| {
        Error::Py(GenomeError::new_err(format!(
            "invalid {what}: {problem}; expected {GENOME_LEN} gene values (an array of shape ({GENOME_LEN},))"
        )))
    })?;
    Ok(if normalized {
        Genome::from_normalized(&v)?
    } else {
        Genome::from_raw(&v)?
    })
}

/// Checks a FIS input against its range (the FIS is defined there; nothing is clamped).
fn fis_input(name: &str, v: f64, lo: f64, hi: f64, meaning: &str) -> Result<f64> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(arg_error(
            name,
            format!("is {}", fmt_num(v)),
            &format!("a finite number in [{lo}, {hi}] ({meaning})"),
        ))
    }
}

#[pymethods]
impl PyGenome {
    #[new]
    #[pyo3(signature = (raw=None))]
    fn new(raw: Option<&Bound<'_, PyAny>>) -> Result<Self> {
        let inner = match raw {
            Some(obj) if !obj.is_none() => genome_from(obj, false)?,
            _ => Genome::neutral(),
        };
        Ok(Self { inner })
    }

    /// The genome with raw gene values ``raw`` (62 values in σ order, e.g. ``to_vector()``'s).
    ///
    /// Raises:
    ///     GenomeError: wrong length (naming got and expected), a non-finite gene, a gene outside
    ///         its range or a rule gene that is not exactly an integer in 1…5 (naming σ, the gene
    ///         and its range), or a value that is not a flat real vector.
    #[staticmethod]
    fn from_vector(raw: &Bound<'_, PyAny>) -> Result<Self> {
        Ok(Self {
            inner: genome_from(raw, false)?,
        })
    }

    /// The genome at point ``x`` of the normalized box ``[-1, 1]^62`` (the gym action space),
    /// through the core's shared decoder: reals affinely (−1 ↦ lower bound, 1 ↦ upper bound),
    /// rule genes by five equal bins (edges −0.6, −0.2, 0.2, 0.6).
    ///
    /// Raises:
    ///     GenomeError: wrong length, or a component not finite or outside ``[-1, 1]`` (naming σ).
    #[staticmethod]
    fn from_normalized(x: &Bound<'_, PyAny>) -> Result<Self> {
        Ok(Self {
            inner: genome_from(x, true)?,
        })
    }

    /// The neutral genome: symmetric partitions and every rule M, so both FIS output 0.5
    /// everywhere and the gains stay the hand-tuned ones (plain CLIK).
    #[staticmethod]
    fn neutral() -> Self {
        Self {
            inner: Genome::neutral(),
        }
    }

    /// Reads a genome JSON document (``to_json``'s format, the CLI's genome files).
    ///
    /// Raises:
    ///     GenomeError: malformed JSON, wrong format or version, a bad label or gene.
    #[staticmethod]
    fn from_json(text: &Bound<'_, PyAny>) -> Result<Self> {
        let text: String = text.extract().map_err(|_| {
            Error::Py(GenomeError::new_err(format!(
                "malformed genome JSON: got a {}, expected the document as a str",
                type_name(text)
            )))
        })?;
        Ok(Self {
            inner: Genome::from_json(&text)?,
        })
    }

    /// The 62 genes: a list of dicts with ``sigma`` (1…62), ``index`` (σ − 1), ``name``,
    /// ``kind`` (``"real"`` or ``"integer"``), ``lo`` and ``hi`` (inclusive bounds of the raw
    /// value; floats for reals, ints for integers).
    #[staticmethod]
    fn gene_specs(py: Python<'_>) -> Result<Bound<'_, PyList>> {
        let list = PyList::empty(py);
        for spec in genome::gene_specs() {
            let d = PyDict::new(py);
            d.set_item("sigma", spec.sigma)?;
            d.set_item("index", spec.sigma - 1)?;
            d.set_item("name", &spec.name)?;
            match spec.kind {
                GeneKind::Real { lo, hi } => {
                    d.set_item("kind", "real")?;
                    d.set_item("lo", lo)?;
                    d.set_item("hi", hi)?;
                }
                GeneKind::Integer { lo, hi } => {
                    d.set_item("kind", "integer")?;
                    d.set_item("lo", lo)?;
                    d.set_item("hi", hi)?;
                }
            }
            list.append(d)?;
        }
        Ok(list)
    }

    /// The raw gene values, a new float64 array of shape ``(62,)``, exactly as given.
    fn to_vector<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.inner.raw())
    }

    /// The genome as a point of ``[-1, 1]^62``: the inverse of :meth:`from_normalized` for the
    /// reals (up to rounding), bin centres (−0.8, −0.4, 0, 0.4, 0.8) for the rule genes.
    fn to_normalized<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.to_normalized())
    }

    /// The genome as the labelled JSON document of the CLI (``format: gfsclik-genome``);
    /// :meth:`from_json` reads it back bit for bit.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// Both FIS as one fuzzylite FLL engine (inputs ``e``, ``edot``; outputs ``kp_scale``,
    /// ``kd_scale``; rule blocks ``kp``, ``kd``), as ``gfsclik export --fll`` writes it;
    /// ``resolution`` is the number of samples of fuzzylite's numeric centroid and ``config``
    /// supplies the scheduler and controller numbers recorded in the descriptions.
    #[pyo3(
        signature = (name="gfsclik", resolution=crate::convert::IntArg::of(10_000), config=None),
        text_signature = "($self, name='gfsclik', resolution=10000, config=None)"
    )]
    fn to_fll(
        &self,
        py: Python<'_>,
        name: &str,
        resolution: crate::convert::IntArg,
        config: Option<&Bound<'_, PyAny>>,
    ) -> Result<String> {
        let most = u32::MAX as usize;
        let resolution =
            u32::try_from(resolution.config(py, "resolution", 1, most)?).unwrap_or(u32::MAX);
        let cfg = load_config(config)?;
        let options = FllOptions {
            resolution,
            base_gains: Some([cfg.controller.kp0, cfg.controller.kd0]),
        };
        Ok(fll::to_fll_with(
            &self.inner,
            &cfg.scheduler,
            name,
            &options,
        ))
    }

    /// ``(u1, u2)``: the defuzzified outputs in ``[0, 1]`` of FIS1 (K_p scale) and FIS2 (K_d
    /// scale) for the FIS inputs ``e ∈ [0, 1]`` (the normalised tracking error
    /// ``‖x_d − x‖ / e_norm``) and ``edot ∈ [-1, 1]`` (its normalised rate). The controller then
    /// uses ``K_p = gain_scale · u1 · K_p⁰`` and ``K_d = gain_scale · u2 · K_d⁰``. Mamdani
    /// min/max with the exact centroid.
    ///
    /// Raises:
    ///     ConfigError: an input that is not finite or outside its range (naming it).
    fn fis_outputs(&self, e: f64, edot: f64) -> Result<(f64, f64)> {
        let e = fis_input("e", e, 0.0, 1.0, "the normalised tracking error")?;
        let edot = fis_input(
            "edot",
            edot,
            -1.0,
            1.0,
            "the normalised tracking-error rate",
        )?;
        let [u1, u2] = self.inner.fis_outputs(e, edot);
        Ok((u1, u2))
    }

    /// The genome's controller sheet, drawn by the same Rust renderer as
    /// ``gfsclik export --plot`` (identical bytes): the membership functions of both FIS as
    /// in the paper's Fig. 2 (the neutral genome faint behind), both rule tables as Table 1
    /// (rows ė, columns e) coloured by output label with the share of control steps at which
    /// each rule fired, and the control surfaces K_p/K_p⁰ and K_d/K_d⁰ over (e, ė) with the
    /// operating points of the genome's episodes on ``scenarios``.
    ///
    /// Args:
    ///     path: also write the sheet there, atomically (``.png`` or ``.svg``, which sets the
    ///         format).
    ///     format: ``"png"`` (default) or ``"svg"`` when no ``path`` is given.
    ///     config: as for :func:`simulate` (the scenarios, the input normalisation and the
    ///         gain scale).
    ///     scenarios: the episodes whose operating points are drawn (at most 4; ``()`` for
    ///         none), by default the training and testing scenarios.
    ///     name: the title (default ``"Genome"``).
    ///
    /// Returns:
    ///     bytes: the PNG or SVG document (``IPython.display.Image(genome.plot())`` shows it).
    ///
    /// Raises:
    ///     ConfigError: a bad format, scenario or config. StudyError: a bad output path.
    #[pyo3(signature = (path=None, *, format=None, config=None, scenarios=None, name=None))]
    fn plot<'py>(
        &self,
        py: Python<'py>,
        path: Option<std::path::PathBuf>,
        format: Option<&str>,
        config: Option<&Bound<'_, PyAny>>,
        scenarios: Option<Vec<String>>,
        name: Option<String>,
    ) -> Result<Bound<'py, pyo3::types::PyBytes>> {
        use gfsclik_study::report::{controllers, plot::PlotFormat};
        let format = match (&path, format) {
            (Some(p), None) => {
                gfsclik_study::files::check_output_path(p, "plot")?;
                PlotFormat::from_path(p)?
            }
            (None, None | Some("png")) => PlotFormat::Png,
            (None, Some("svg")) => PlotFormat::Svg,
            (Some(_), Some(_)) => {
                return Err(arg_error(
                    "format",
                    "is given with a path",
                    "either a path (whose extension sets the format) or a format",
                ))
            }
            (None, Some(other)) => {
                return Err(arg_error(
                    "format",
                    format!("is {other:?}"),
                    "'png' or 'svg'",
                ))
            }
        };
        let cfg = load_config(config)?;
        let names = scenarios.unwrap_or_else(|| vec!["train".into(), "test".into()]);
        if names.len() > 4 {
            return Err(arg_error(
                "scenarios",
                format!("has {} scenarios", names.len()),
                "at most 4",
            ));
        }
        let ids: Vec<(String, gfsclik_env::scenario::ScenarioId)> = names
            .iter()
            .map(|n| {
                let id = convert::scenario(&cfg, n)?.0;
                Ok((controllers::scenario_label(&id), id))
            })
            .collect::<Result<_>>()?;
        let name = name.unwrap_or_else(|| "Genome".into());
        let genome = &self.inner;
        let bytes = py.detach(|| -> Result<Vec<u8>> {
            let sets: Vec<(&str, &gfsclik_env::scenario::ScenarioId)> =
                ids.iter().map(|(l, id)| (l.as_str(), id)).collect();
            let bytes = controllers::render_sheet(format, &cfg, genome, &name, &sets)?;
            if let Some(p) = &path {
                gfsclik_study::files::write_all_atomic(&[(p.as_path(), &bytes)])?;
            }
            Ok(bytes)
        })?;
        Ok(pyo3::types::PyBytes::new(py, &bytes))
    }

    fn __len__(&self) -> usize {
        GENOME_LEN
    }

    fn __eq__(&self, other: PyRef<'_, Self>) -> bool {
        self.inner == other.inner
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for v in self.inner.raw() {
            // + 0.0 maps −0.0 to 0.0, which compare equal.
            (v + 0.0).to_bits().hash(&mut h);
        }
        h.finish()
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> (Bound<'py, PyType>, (Vec<f64>,)) {
        (slf.get_type(), (slf.get().inner.raw().to_vec(),))
    }

    fn __repr__(&self) -> String {
        let raw = self.inner.raw();
        let reals: Vec<String> = raw[..genome::N_REAL_GENES]
            .iter()
            .map(|v| format!("{v}"))
            .collect();
        let rules = |fis: &gfsclik_env::fuzzy::Fis| {
            fis.rules
                .iter()
                .map(|row| {
                    row.iter()
                        .map(|&k| gfsclik_env::fuzzy::LABELS[usize::from(k)])
                        .collect::<Vec<_>>()
                        .join(",")
                })
                .collect::<Vec<_>>()
                .join(" | ")
        };
        format!(
            "Genome(vertices=[{}], kp_rules=[{}], kd_rules=[{}])",
            reals.join(", "),
            rules(self.inner.fis_kp()),
            rules(self.inner.fis_kd())
        )
    }
}

// ---------------------------------------------------------------------------------------------
// simulate
// ---------------------------------------------------------------------------------------------

/// The columns of :attr:`SimulationResult.trace` (the CLI's trace CSV header).
fn trace_columns() -> Vec<&'static str> {
    TRACE_HEADER.split(',').collect()
}

/// One closed-loop episode: its metrics (the fields of ``gfsclik simulate --json``) and,
/// when recorded, its per-step trace.
///
/// Attributes:
///     scenario, controller: what was simulated (``"train"``, ``"mc:3"``; ``"clik"``, ``"gfs"``
///         or ``"neutral"``).
///     fitness: J of eq. 15 (effort plus penalties; always finite).
///     effort: ∫ τᵀτ dt (N²·m²·s). rmse: RMS end-effector position error (m).
///     max_position_error (m), max_velocity_error (m/s): the largest tracking errors.
///     violations: dict of bools ``joint_limit``, ``position``, ``velocity``, ``divergence``.
///     joint_limit, divergence: details of the first such event (dict) or ``None``.
///     position_violation_time_s, velocity_violation_time_s: first time over the limit or
///         ``None``. penalties: dict of the penalties incurred.
///     steps, duration_s: control steps simulated and simulated time.
///     trace: read-only float64 array ``(steps, 16)``, columns :attr:`trace_columns`
///         (t, q1..q3, dq1..dq3, tau1..tau3, xd, yd, x, y, kp, kd), or ``None`` when
///         ``simulate(..., trace=False)``.
#[pyclass(module = "gfsclik._core", name = "SimulationResult", frozen)]
pub struct PySimulationResult {
    result: EpisodeResult,
    controller: String,
    dt_s: f64,
    trace: Option<Py<PyArray2<f64>>>,
}

#[pymethods]
impl PySimulationResult {
    /// The episode's metrics record, the one studies keep (``EpisodeResult::summary`` of the
    /// core): a dict with ``fitness``, ``effort``, ``rmse``, ``max_position_error``,
    /// ``max_velocity_error``, ``joint_limit_violated`` and ``tracking_limit_exceeded`` (a
    /// position or velocity limit exceeded, or the run diverged).
    fn summary<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        to_py(py, &self.result.summary())
    }
    /// Scenario id (``train``, ``test``, ``mc:<index>``).
    #[getter]
    fn scenario(&self) -> &str {
        &self.result.scenario
    }
    /// ``"clik"``, ``"gfs"`` or ``"neutral"``.
    #[getter]
    fn controller(&self) -> &str {
        &self.controller
    }
    /// J of eq. 15.
    #[getter]
    fn fitness(&self) -> f64 {
        self.result.fitness
    }
    /// Control effort ∫ τᵀτ dt (N²·m²·s).
    #[getter]
    fn effort(&self) -> f64 {
        self.result.effort
    }
    /// RMS end-effector position error (m).
    #[getter]
    fn rmse(&self) -> f64 {
        self.result.rmse
    }
    /// Largest end-effector position error (m).
    #[getter]
    fn max_position_error(&self) -> f64 {
        self.result.max_position_error
    }
    /// Largest end-effector velocity error (m/s).
    #[getter]
    fn max_velocity_error(&self) -> f64 {
        self.result.max_velocity_error
    }
    /// Control steps simulated.
    #[getter]
    fn steps(&self) -> usize {
        self.result.steps
    }
    /// Simulated time (s).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.result.duration_s
    }
    /// Which limits were violated: ``joint_limit``, ``position``, ``velocity``, ``divergence``.
    #[getter]
    fn violations<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        let r = &self.result;
        let d = PyDict::new(py);
        d.set_item("joint_limit", r.joint_limit_violated)?;
        d.set_item("position", r.position_violation_time_s.is_some())?;
        d.set_item("velocity", r.velocity_violation_time_s.is_some())?;
        d.set_item("divergence", r.divergence.is_some())?;
        Ok(d)
    }
    /// The first joint-limit violation (``joint``, ``time_s``, ``angle_rad``, ``limits_rad``)
    /// or ``None``.
    #[getter]
    fn joint_limit<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        to_py(py, &self.result.joint_limit)
    }
    /// First time the position error exceeded its limit (s), or ``None``.
    #[getter]
    fn position_violation_time_s(&self) -> Option<f64> {
        self.result.position_violation_time_s
    }
    /// First time the velocity error exceeded its limit (s), or ``None``.
    #[getter]
    fn velocity_violation_time_s(&self) -> Option<f64> {
        self.result.velocity_violation_time_s
    }
    /// Time and reason of a divergence, or ``None``.
    #[getter]
    fn divergence<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        to_py(py, &self.result.divergence)
    }
    /// The penalties incurred (dict).
    #[getter]
    fn penalties<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>> {
        to_py(py, &self.result.penalties)
    }
    /// The per-step trace ``(steps, 16)`` (read-only), or ``None`` if not recorded.
    #[getter]
    fn trace<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.trace.as_ref().map(|t| t.bind(py).clone())
    }
    /// Names of the 16 trace columns.
    #[getter]
    fn trace_columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, trace_columns())
    }

    /// Every field of the CLI's ``simulate --json`` document that describes the episode (the
    /// core's result, plus ``controller``, ``dt_s``, ``env_version``, ``fitness_version``), as
    /// plain Python values.
    fn to_dict<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>> {
        // Absent optional fields stay `None` here, as in the CLI's JSON.
        let dict = convert::episode_info(py, &self.result)?;
        dict.del_item("position_violated")?;
        dict.del_item("velocity_violated")?;
        for (key, absent) in [
            ("joint_limit", self.result.joint_limit.is_none()),
            ("divergence", self.result.divergence.is_none()),
            (
                "position_violation_time_s",
                self.result.position_violation_time_s.is_none(),
            ),
            (
                "velocity_violation_time_s",
                self.result.velocity_violation_time_s.is_none(),
            ),
        ] {
            if absent {
                dict.set_item(key, py.None())?;
            }
        }
        dict.set_item("controller", &self.controller)?;
        dict.set_item("dt_s", self.dt_s)?;
        dict.set_item("env_version", gfsclik_env::ENV_VERSION)?;
        dict.set_item("fitness_version", gfsclik_env::FITNESS_VERSION)?;
        Ok(dict)
    }

    fn __repr__(&self) -> String {
        let r = &self.result;
        format!(
            "SimulationResult(scenario='{}', controller='{}', fitness={}, effort={}, rmse={}, steps={})",
            r.scenario, self.controller, r.fitness, r.effort, r.rmse, r.steps
        )
    }
}

/// The trace rows as an `(N, 16)` read-only array.
fn trace_array<'py>(py: Python<'py>, rows: &[TraceRow]) -> Result<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flat_map(|r| r.values()).collect();
    let arr = Array2::from_shape_vec((rows.len(), 16), flat).map_err(|e| {
        Error::Py(GfsClikError::new_err(format!(
            "cannot shape the trace (a bug): {e}"
        )))
    })?;
    let arr = arr.into_pyarray(py);
    let kwargs = PyDict::new(py);
    kwargs.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kwargs))?;
    Ok(arr)
}

/// Simulates one closed-loop episode, as ``gfsclik simulate`` does (bit-identical numbers).
///
/// Args:
///     scenario: ``"train"``, ``"test"`` or ``"mc:<index>"`` (Monte Carlo index below
///         ``monte_carlo.count``).
///     controller: ``"clik"`` (plain CLIK, the hand-tuned gains), ``"gfs"`` (fuzzy gain
///         scheduling by ``genome``; without one, the neutral genome) or ``"neutral"`` (gfs with
///         the neutral genome, which equals plain CLIK up to rounding). The same rule as
///         ``gfsclik simulate --controller``.
///     genome: a :class:`Genome`, for ``controller="gfs"`` only.
///     config: ``None``, a dict of config sections, or a ``.toml``/``.json`` path.
///     trace: record the per-step trace (``result.trace``).
///
/// Returns:
///     SimulationResult: the metrics and the trace.
///
/// Raises:
///     ConfigError: unknown scenario or controller, a genome given for ``clik`` or
///         ``neutral``, a bad config. GenomeError: ``genome`` is not a Genome.
#[pyfunction]
#[pyo3(
    signature = (scenario, controller=NameArg::of("clik"), genome=None, config=None, trace=true),
    text_signature = "(scenario, controller='clik', genome=None, config=None, trace=True)"
)]
fn simulate(
    py: Python<'_>,
    scenario: NameArg,
    controller: NameArg,
    genome: Option<&Bound<'_, PyAny>>,
    config: Option<&Bound<'_, PyAny>>,
    trace: bool,
) -> Result<PySimulationResult> {
    use gfsclik_study::controller::{Controller, CONTROLLER_NAMES};
    let controller = controller.get("controller", CONTROLLER_NAMES)?.to_string();
    let rule = Controller::parse(&controller)
        .ok_or_else(|| arg_error("controller", format!("is {controller:?}"), CONTROLLER_NAMES))?;
    let given = match genome {
        Some(g) if !g.is_none() => Some(
            g.cast::<PyGenome>()
                .map_err(|_| {
                    Error::Py(GenomeError::new_err(format!(
                        "invalid argument `genome`: is a {}; expected a gfsclik.Genome \
                         (Genome.from_vector, Genome.from_normalized or Genome.from_json)",
                        type_name(g)
                    )))
                })?
                .get()
                .inner
                .clone(),
        ),
        _ => None,
    };
    // The one rule of every front end (`gfsclik simulate --controller` too).
    let genome = rule
        .genome(given)
        .map_err(|why| arg_error("genome", why, "no genome, or controller=\"gfs\""))?;
    let cfg = load_config(config)?;
    let prepared = prepare(&cfg, &scenario)?;
    let gain_scale = cfg.scheduler.gain_scale;
    let mut result = py.detach(|| match genome {
        Some(g) => episode::run(&prepared, &mut FuzzyScheduler::new(g, gain_scale), trace),
        None => episode::run(&prepared, &mut ConstantScheduler, trace),
    });
    let rows = result.trace.take();
    let trace = match rows {
        Some(rows) => Some(trace_array(py, &rows)?.unbind()),
        None => None,
    };
    Ok(PySimulationResult {
        result,
        controller,
        dt_s: cfg.simulation.dt_s,
        trace,
    })
}

// ---------------------------------------------------------------------------------------------
// evaluate_batch
// ---------------------------------------------------------------------------------------------

/// Prefixes a genome error with the position of the genome in the batch.
fn in_batch(i: usize, e: gfsclik_env::EnvError) -> Error {
    Error::Py(GenomeError::new_err(format!("genome {i}: {e}")))
}

/// The batch as validated genomes: an `(n, 62)` real array, or a sequence whose items are
/// `Genome`s or real vectors of 62 values.
pub(crate) fn batch_genomes(genomes: &Bound<'_, PyAny>, normalized: bool) -> Result<Vec<Genome>> {
    // The batch cap (docs/LIMITS.md), checked on the size before anything is converted.
    let cap = |n: usize| -> Result<()> {
        gfsclik_study::limits::check_batch("genomes", n)
            .map(drop)
            .map_err(|e| Error::Py(GenomeError::new_err(format!("invalid argument {e}"))))
    };
    let decode = |i: usize, row: &[f64]| {
        let g = if normalized {
            Genome::from_normalized(row)
        } else {
            Genome::from_raw(row)
        };
        g.map_err(|e| in_batch(i, e))
    };
    if let Ok(arr) = genomes.cast::<PyUntypedArray>() {
        let shape = arr.shape().to_vec();
        if shape.len() != 2 || shape[1] != GENOME_LEN {
            return Err(Error::Py(GenomeError::new_err(format!(
                "invalid argument `genomes`: has shape {}; expected (n, {GENOME_LEN}): one genome \
                 per row (for a single genome pass x[None, :] or [genome])",
                shape_text(&shape)
            ))));
        }
        cap(shape[0])?;
        let dtype = arr.dtype();
        let converted;
        let source = if dtype.kind() == b'f' && dtype.itemsize() == 8 {
            genomes
        } else if matches!(dtype.kind(), b'f' | b'i' | b'u') {
            converted = genomes.call_method1("astype", ("float64",))?;
            &converted
        } else {
            return Err(Error::Py(GenomeError::new_err(format!(
                "invalid argument `genomes`: has dtype {dtype}; expected a real (float or \
                 integer) array of shape (n, {GENOME_LEN})"
            ))));
        };
        let a = source.extract::<PyReadonlyArray2<'_, f64>>()?;
        let view = a.as_array();
        let mut out = Vec::with_capacity(view.nrows());
        let mut row = Vec::with_capacity(GENOME_LEN);
        for (i, r) in view.rows().into_iter().enumerate() {
            row.clear();
            row.extend(r.iter().copied());
            out.push(decode(i, &row)?);
        }
        return Ok(out);
    }
    if genomes.extract::<String>().is_ok() || genomes.cast::<PyDict>().is_ok() {
        return Err(Error::Py(GenomeError::new_err(format!(
            "invalid argument `genomes`: is a {}; expected an (n, {GENOME_LEN}) array or a \
             sequence of Genome objects",
            type_name(genomes)
        ))));
    }
    if let Ok(n) = genomes.len() {
        cap(n)?;
    }
    let items = genomes.try_iter().map_err(|_| {
        Error::Py(GenomeError::new_err(format!(
            "invalid argument `genomes`: is a {}; expected an (n, {GENOME_LEN}) array or a \
             sequence of Genome objects",
            type_name(genomes)
        )))
    })?;
    let mut out = Vec::new();
    for (i, item) in items.enumerate() {
        // An iterator has no length: counted as it is read.
        cap(i + 1)?;
        let item = item?;
        if let Ok(g) = item.cast::<PyGenome>() {
            out.push(g.get().inner.clone());
            continue;
        }
        let v = real_vector(&item).map_err(|problem| {
            Error::Py(GenomeError::new_err(format!(
                "genome {i}: {problem}; expected a Genome or {GENOME_LEN} gene values"
            )))
        })?;
        out.push(decode(i, &v)?);
    }
    Ok(out)
}

/// The fitness J of every genome on one scenario, in order: a float64 array of shape ``(n,)``.
///
/// The scenario is prepared once and the episodes run in parallel on rayon's pool (size from
/// ``RAYON_NUM_THREADS``, else one thread per core) with the interpreter released, exactly as
/// the CLI's optimizer objective does; every episode is independent and deterministic, so the
/// values do not depend on the thread count and equal ``simulate(scenario, "gfs", g).fitness``.
///
/// Args:
///     genomes: an ``(n, 62)`` real array (one genome per row) or a sequence of
///         :class:`Genome` objects (or of 62-value vectors).
///     scenario: ``"train"``, ``"test"`` or ``"mc:<index>"``.
///     config: ``None``, a dict of config sections, or a ``.toml``/``.json`` path.
///     normalized: read numeric rows as points of ``[-1, 1]^62`` (decoded like
///         :meth:`Genome.from_normalized`) instead of raw genes. ``Genome`` items are used as
///         they are either way.
///
/// Raises:
///     GenomeError: a bad array shape or dtype, or an invalid genome (naming its row and gene).
///     ConfigError: unknown scenario or bad config.
#[pyfunction]
#[pyo3(
    signature = (genomes, scenario=NameArg::of("train"), config=None, normalized=false),
    text_signature = "(genomes, scenario='train', config=None, normalized=False)"
)]
fn evaluate_batch<'py>(
    py: Python<'py>,
    genomes: &Bound<'py, PyAny>,
    scenario: NameArg,
    config: Option<&Bound<'py, PyAny>>,
    normalized: bool,
) -> Result<Bound<'py, PyArray1<f64>>> {
    let genomes = batch_genomes(genomes, normalized)?;
    let cfg = load_config(config)?;
    let name = scenario.get("scenario", "a str: `train`, `test` or `mc:<index>`")?;
    let (_, scenario) = convert::scenario(&cfg, name)?;
    let objective = Objective::from_scenario(&cfg, &scenario)?;
    let fitness =
        crate::signals::interruptible(py, |stop| objective.fitness_of_until(&genomes, stop))?;
    Ok(fitness.into_pyarray(py))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyArm>()?;
    m.add_class::<PyGenome>()?;
    m.add_class::<PySimulationResult>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(read_document, m)?)?;
    m.add(
        "MAX_DOCUMENT_BYTES",
        gfsclik_study::files::MAX_DOCUMENT_BYTES,
    )?;
    m.add(
        "MAX_EVALUATION_BATCH",
        gfsclik_study::limits::MAX_EVALUATION_BATCH,
    )?;
    m.add("TRACE_COLUMNS", PyTuple::new(m.py(), trace_columns())?)?;
    Ok(())
}
