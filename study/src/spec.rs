//! The study file: what to run (optimizers × tasks × seeds at one budget, every solution scored
//! on its task's held-out set), parsed and checked once, and the plan of runs it expands to,
//! each with a stable key.
//!
//! The schema, every key with its meaning, is [`STUDY_FILE_EXAMPLE`] (`study/src/study_file.toml`):
//! `gfsclik bench --help`, `python -m gfsclik.bench --help` and docs/STUDIES.md show that one
//! text, and tests check that it parses and names every key the parser accepts.

use crate::error::{bail, Result, ResultExt, StudyError};
use crate::objective::genome_space;
use crate::optimizers;
use gfsclik_env::config::Config;
use gfsclik_env::gym::{ScenarioSource, ScheduleObservation, MAX_DECISION_INTERVAL_STEPS};
use gfsclik_env::scenario::ScenarioId;
use gfsclik_env::task::{Split, TaskName};
use serde::{Deserialize, Deserializer, Serialize};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// An annotated study file that uses every key of the schema (top level and each entry kind),
/// with its meaning and default: the one text of the schema that `gfsclik bench --help`,
/// `python -m gfsclik.bench --help` and docs/STUDIES.md show. Tests check that it loads and that
/// it names every key the parser accepts, so the help and the docs cannot drift from the code.
pub const STUDY_FILE_EXAMPLE: &str = include_str!("study_file.toml");

/// Version of the study semantics (budget counting, evaluation protocol, record layout). Part
/// of every run key and of the config hash.
pub const STUDY_VERSION: &str = "2";

use crate::limits::MAX_SEEDS;

/// The most CPUs one run may ask a cluster for (`num_cpus`; a typo guard).
pub const MAX_NUM_CPUS: u64 = 1024;
/// The most sub-envs an SB3 entry may train on (`n_envs`; a typo guard, far below the core's
/// `gym::vector::MAX_ENVS`).
pub const MAX_SB3_N_ENVS: u64 = 1024;
/// The `n_envs` of an SB3 entry on `GfsClikSchedule-v0` that does not say (on `GfsClik-v0` the
/// default is one env, trained without the vector env).
pub const DEFAULT_SCHEDULE_N_ENVS: u64 = 8;

/// How an optimizer entry is run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EntryKind {
    /// An optimizer behind the C ABI (bundled or a plugin file): `gfsclik bench` and
    /// `python -m gfsclik.bench` both run it, with identical results.
    Plugin,
    /// A stable-baselines3 agent on `GfsClik-v0` or `GfsClikSchedule-v0` (Python runner only).
    Sb3,
    /// A Python ask/tell optimizer given by `module:attribute` (Python runner only).
    Python,
}

impl EntryKind {
    /// The name used in study files and records.
    pub fn name(self) -> &'static str {
        match self {
            Self::Plugin => "plugin",
            Self::Sb3 => "sb3",
            Self::Python => "python",
        }
    }
}

/// One `[[optimizers]]` table, typed: what each kind of entry may hold. `kind` defaults to
/// `plugin`; after [`Study::load`] every default is filled in (`plugin` = the id, an SB3
/// entry's `reward` and `policy`, empty `config`/`hyperparameters`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EntrySpec {
    /// An optimizer behind the C ABI.
    Plugin {
        /// Row name.
        id: String,
        /// Bundled name, a name on `GFSCLIK_PLUGIN_PATH`, or a library path relative to the
        /// study file (default: the id).
        #[serde(default)]
        plugin: String,
        /// Hyperparameters laid over the optimizer's defaults.
        #[serde(default, deserialize_with = "config_table")]
        config: Map<String, Value>,
    },
    /// A stable-baselines3 agent.
    Sb3 {
        /// Row name.
        id: String,
        /// One of [`SB3_ALGORITHMS`].
        algorithm: String,
        /// One of [`SB3_ENVS`].
        env: String,
        /// Time between the agent's decisions (ms), `GfsClikSchedule-v0` only.
        #[serde(
            default,
            skip_serializing_if = "Option::is_none",
            deserialize_with = "milliseconds"
        )]
        decision_interval_ms: Option<f64>,
        /// The reward it is trained on (default: the env's first, see [`sb3_rewards`]).
        #[serde(default)]
        reward: String,
        /// The SB3 policy class (default `MlpPolicy`).
        #[serde(default)]
        policy: String,
        /// Constructor arguments of the algorithm.
        #[serde(default, deserialize_with = "hyperparameter_table")]
        hyperparameters: Map<String, Value>,
        /// Sub-envs of the native vector env it trains on (`gfsclik.sb3`); after loading,
        /// always set on `GfsClikSchedule-v0` (default [`DEFAULT_SCHEDULE_N_ENVS`]), `None` on
        /// `GfsClik-v0` unless given (one env, no vector env).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        n_envs: Option<u64>,
    },
    /// A Python ask/tell optimizer.
    Python {
        /// Row name.
        id: String,
        /// `module:attribute` of a class or factory.
        factory: String,
        /// Keyword arguments of the factory.
        #[serde(default, deserialize_with = "config_table")]
        config: Map<String, Value>,
    },
}

impl EntrySpec {
    /// How the entry is run.
    pub fn kind(&self) -> EntryKind {
        match self {
            Self::Plugin { .. } => EntryKind::Plugin,
            Self::Sb3 { .. } => EntryKind::Sb3,
            Self::Python { .. } => EntryKind::Python,
        }
    }
}

/// One `[[optimizers]]` table, checked.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    /// Row name, unique in the study.
    pub id: String,
    /// The entry, typed, defaults filled in.
    pub spec: EntrySpec,
    /// The table as written (checked), with `kind` (and a plugin's `plugin`) filled in, as
    /// JSON: the part of the run key the user controls.
    pub table: Map<String, Value>,
    /// For plugins: the optimizer's defaults with `config` laid over them. For the other kinds,
    /// `config`/`hyperparameters` as given.
    pub effective_config: Value,
    /// CPUs one run of this entry asks a cluster for (`num_cpus`, default 1; the Ray backend
    /// of `python -m gfsclik.bench`). Scheduling only: results do not depend on it, so it is
    /// not part of `table`, the run key or the record.
    pub num_cpus: u64,
    /// For a plugin loaded from a library file: its identity (name, ABI version and a content
    /// hash of the file, [`optimizers::plugin_identity`]), part of the run keys and of the
    /// config hash, so that a library rebuilt at the same path makes new runs. `None` for a
    /// bundled optimizer and the other kinds (their keys are what they always were).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plugin_identity: Option<Value>,
}

impl Entry {
    /// How it is run.
    pub fn kind(&self) -> EntryKind {
        self.spec.kind()
    }

    /// The observation layout this entry's agent sees on `target` when it is not the 13-entry
    /// one every task had before the belt's entries (an SB3 entry on `GfsClikSchedule-v0` on
    /// the `conveyor` task); `None` otherwise.
    pub fn schedule_observation(&self, target: &RunTarget) -> Option<ScheduleObservation> {
        let EntrySpec::Sb3 { env, .. } = &self.spec else {
            return None;
        };
        let source = match target.scenario {
            Some(id) => ScenarioSource::Fixed(id),
            None => ScenarioSource::Task(target.task, gfsclik_env::task::Split::Train),
        };
        let layout = ScheduleObservation::for_source(source);
        (env == "GfsClikSchedule-v0" && layout != ScheduleObservation::Base).then_some(layout)
    }

    /// A one-line description for reports.
    pub fn describe(&self) -> String {
        match &self.spec {
            EntrySpec::Plugin { plugin, .. } => format!("plugin `{plugin}`"),
            EntrySpec::Python { factory, .. } => format!("Python ask/tell `{factory}`"),
            EntrySpec::Sb3 { algorithm, env, .. } => {
                let mut d = format!("SB3 {algorithm} on {env}");
                // As written (an integer stays an integer in the text).
                if let Some(ms) = self.table.get("decision_interval_ms") {
                    d.push_str(&format!(", a decision every {ms} ms"));
                }
                d
            }
        }
    }
}

/// A parsed, checked study.
#[derive(Debug, Clone)]
pub struct Study {
    /// Where the study file is (relative paths in it are resolved against its directory).
    pub path: PathBuf,
    /// Name.
    pub name: String,
    /// Free text.
    pub description: String,
    /// Output directory (resolved).
    pub out: PathBuf,
    /// Run seeds.
    pub seeds: Vec<u64>,
    /// Closed-loop episodes per run.
    pub budget: u64,
    /// Benchmark tasks, in file order.
    pub tasks: Vec<TaskName>,
    /// The `paper` task's training scenarios.
    pub scenarios: Vec<ScenarioId>,
    /// The `paper` task's testing scenario (first in its held-out set).
    pub test_scenario: ScenarioId,
    /// Monte Carlo trajectories in the `paper` task's held-out set.
    pub monte_carlo: usize,
    /// Id of the rank-sum reference row (None when the study has no such entry).
    pub reference: Option<String>,
    /// The task on whose held-out set every genome solution of the other tasks is also scored
    /// without retraining (`zero_shot = "conveyor"`; None: no zero-shot evaluation). An
    /// evaluation of the solution only, so not part of the run keys: a record made without it
    /// is completed in place ([`Study::complete_records`](crate::Study::complete_records)).
    pub zero_shot: Option<TaskName>,
    /// The environment configuration (defaults with `[config]` laid over them).
    pub config: Config,
    /// The optimizer entries, in file order.
    pub entries: Vec<Entry>,
    /// Plugin files on the search path that did not load while the entries were resolved
    /// (not fatal: for the caller to report).
    pub warnings: Vec<String>,
}

/// What one run trains on: a task's training set, or for the `paper` task one of the study's
/// training scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RunTarget {
    /// The task.
    pub task: TaskName,
    /// The `paper` task's training scenario (None for the other tasks).
    pub scenario: Option<ScenarioId>,
}

impl std::fmt::Display for RunTarget {
    /// The training scenario, or `<task>/train` for a generated task's training set.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.scenario {
            Some(id) => write!(f, "{id}"),
            None => write!(f, "{}/train", self.task),
        }
    }
}

/// One planned run.
#[derive(Debug, Clone, Serialize)]
pub struct PlannedRun {
    /// Stable key: a hash of everything that determines the run's result.
    pub run_key: String,
    /// Entry id.
    pub optimizer: String,
    /// Entry kind.
    pub kind: EntryKind,
    /// The task.
    pub task: TaskName,
    /// What it trains on: the `paper` task's training scenario, or `<task>/train`.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
    /// Names of the training set's instances (scenario ids), in order.
    pub train_instances: Vec<String>,
    /// Names of the held-out set's instances, in order.
    pub heldout_instances: Vec<String>,
    /// The target itself.
    #[serde(skip)]
    pub target: RunTarget,
}

/// 64-bit FNV-1a of `bytes`, as 16 hex digits: stable across platforms, versions and languages.
pub fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The hash of a JSON value in canonical form (serde_json's maps are sorted by key).
pub fn hash_json(value: &Value) -> String {
    fnv1a64(value.to_string().as_bytes())
}

/// The largest seed of a study with an SB3 entry (2³²−1: stable-baselines3 and numpy seeds are
/// 32-bit).
pub const MAX_SB3_SEED: u64 = u32::MAX as u64;

/// The longest `decision_interval_ms` of an SB3 entry (10⁸ ms: [`MAX_DECISION_INTERVAL_STEPS`]
/// control steps of the longest control step, 0.1 s); under the study's own control step it
/// must also be a whole number of steps, at most [`MAX_DECISION_INTERVAL_STEPS`].
pub const MAX_DECISION_INTERVAL_MS: f64 = 1e8;

/// The control steps between two decisions of an agent acting every `ms` milliseconds under a
/// control step of `dt_s` seconds; `Err` says what was expected. The rule of the Python runner
/// (a whole number of steps within a relative 10⁻⁶), checked when the study is loaded.
pub fn decision_interval_steps(ms: f64, dt_s: f64) -> std::result::Result<usize, String> {
    let dt_ms = dt_s * 1e3;
    let steps = ms / dt_ms;
    let k = steps.round();
    let whole = k >= 1.0 && (steps - k).abs() <= 1e-6 * steps.max(1.0);
    if !(ms.is_finite() && whole) {
        return Err(format!(
            "a positive multiple of the control step `simulation.dt_s` = {} ms",
            gfsclik_env::limits::fmt_num(dt_ms)
        ));
    }
    if k > MAX_DECISION_INTERVAL_STEPS as f64 {
        return Err(format!(
            "at most {MAX_DECISION_INTERVAL_STEPS} control steps of {} ms ({} ms)",
            gfsclik_env::limits::fmt_num(dt_ms),
            gfsclik_env::limits::fmt_num(MAX_DECISION_INTERVAL_STEPS as f64 * dt_ms)
        ));
    }
    Ok(k as usize)
}

/// The SB3 algorithms the Python runner knows.
pub const SB3_ALGORITHMS: &[&str] = &["PPO", "A2C", "SAC", "TD3", "DDPG"];
/// The environments an SB3 entry can train on.
pub const SB3_ENVS: &[&str] = &["GfsClik-v0", "GfsClikSchedule-v0"];

/// The rewards an SB3 entry on `env` can be trained on; the first is the default.
pub fn sb3_rewards(env: &str) -> &'static [&'static str] {
    match env {
        "GfsClik-v0" => &["neg_log_j", "neg_j"],
        "GfsClikSchedule-v0" => &["signed_log", "raw"],
        _ => &[],
    }
}

/// Deserializes one field of an entry, so that a value of the wrong type is reported with its
/// key and the value as written (serde's own message names neither inside a tagged enum).
fn named_field<'de, D, T>(d: D, key: &str, expected: &str) -> std::result::Result<T, D::Error>
where
    D: Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    let value = Value::deserialize(d)?;
    serde_json::from_value(value.clone())
        .map_err(|_| serde::de::Error::custom(format!("`{key}` = {value}: expected {expected}")))
}

fn milliseconds<'de, D: Deserializer<'de>>(d: D) -> std::result::Result<Option<f64>, D::Error> {
    named_field(
        d,
        "decision_interval_ms",
        "a positive number of milliseconds",
    )
    .map(Some)
}

fn config_table<'de, D: Deserializer<'de>>(
    d: D,
) -> std::result::Result<Map<String, Value>, D::Error> {
    named_field(d, "config", "a table")
}

fn hyperparameter_table<'de, D: Deserializer<'de>>(
    d: D,
) -> std::result::Result<Map<String, Value>, D::Error> {
    named_field(d, "hyperparameters", "a table of constructor arguments")
}

/// `seeds = N` (seeds 1..=N) or `seeds = [a, b, …]`.
#[derive(Debug, Clone)]
enum Seeds {
    Count(i64),
    List(Vec<i64>),
}

impl<'de> Deserialize<'de> for Seeds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Seeds;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a count (seeds 1..=N) or a list of seeds")
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<Seeds, E> {
                Ok(Seeds::Count(v))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<Seeds, E> {
                Ok(Seeds::Count(i64::try_from(v).unwrap_or(i64::MAX)))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<Seeds, A::Error> {
                let mut v = Vec::new();
                while let Some(s) = seq.next_element::<i64>()? {
                    v.push(s);
                }
                Ok(Seeds::List(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// The top level of a study file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StudyFile {
    name: Option<String>,
    description: Option<String>,
    out: Option<String>,
    seeds: Option<Seeds>,
    budget: Option<i64>,
    tasks: Option<Vec<String>>,
    scenarios: Option<Vec<String>>,
    test_scenario: Option<String>,
    monte_carlo: Option<i64>,
    reference: Option<String>,
    zero_shot: Option<String>,
    config: Option<Config>,
    /// Finite numbers only: a `nan` or `inf` in an entry's `config` is refused naming its key.
    optimizers: Option<Vec<crate::files::FiniteValue>>,
}

/// The text of a serde error about a study file, in the study's words (a key, not a field).
fn serde_text(e: &impl std::fmt::Display) -> String {
    e.to_string()
        .trim_end()
        .replace("unknown field", "unknown key")
        .replace('\n', "\n  ")
}

fn non_empty(value: Option<String>, key: &str, what: &str) -> Result<Option<String>> {
    match value {
        Some(s) if s.trim().is_empty() => {
            bail!("`{key}` = {s:?} in {what}: expected a non-empty string")
        }
        v => Ok(v),
    }
}

fn uint(value: i64, key: &str, lo: u64, hi: u64) -> Result<u64> {
    crate::limits::check_integer(key, i128::from(value), u128::from(lo), u128::from(hi))
        .map(|n| n as u64)
}

impl Study {
    /// Reads and checks the study file at `path` (TOML). Plugin entries are resolved (bundled,
    /// search path, or a path relative to the study file) to fill their effective configuration.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::files::read_capped(path, "study file", crate::files::MAX_DOCUMENT_BYTES)?;
        Self::from_toml(path, &text)
    }

    /// Checks the text of a study file (`path` names it and anchors relative paths).
    pub fn from_toml(path: &Path, text: &str) -> Result<Self> {
        let file: StudyFile = crate::files::parse_document(text, crate::files::Format::Toml)
            .map_err(|e| StudyError::Parse {
                what: "study file".into(),
                path: path.to_path_buf(),
                message: serde_text(&e),
            })?;
        Self::from_file(path, file)
            .with_context(|| format!("invalid study file `{}`", path.display()))
    }

    /// Checks an already parsed study document (`path` names it and anchors relative paths).
    pub fn from_value(path: &Path, value: &Value) -> Result<Self> {
        if !value.is_object() {
            bail!("expected a table at the top level");
        }
        let file: StudyFile = crate::files::parse_value(value.clone())
            .map_err(|e| StudyError::invalid(serde_text(&e.short())))?;
        Self::from_file(path, file)
    }

    fn from_file(path: &Path, top: StudyFile) -> Result<Self> {
        let what = "the study";
        let dir = crate::files::parent_dir(path);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "study".into());
        let name = non_empty(top.name, "name", what)?.unwrap_or(stem);
        if !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            return Err(StudyError::value(
                "name",
                format!("{name:?}"),
                "letters, digits, `-`, `_` or `.` only",
            ));
        }
        let description = non_empty(top.description, "description", what)?.unwrap_or_default();
        let out = match non_empty(top.out, "out", what)? {
            Some(o) => dir.join(o),
            None => dir.join(format!("{name}-study")),
        };
        let seeds = match top.seeds {
            None => bail!("missing key `seeds`: expected a count (seeds 1..=N) or a list of seeds"),
            Some(Seeds::List(list)) => {
                let seeds = list
                    .iter()
                    .map(|&v| uint(v, "seeds[…]", 0, u64::MAX))
                    .collect::<Result<Vec<_>>>()?;
                if seeds.is_empty() {
                    return Err(StudyError::value("seeds", "[]", "at least one seed"));
                }
                let mut sorted = seeds.clone();
                sorted.sort_unstable();
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    bail!("`seeds` lists seed {} twice", w[0]);
                }
                seeds
            }
            Some(Seeds::Count(n)) => (1..=uint(n, "seeds", 1, MAX_SEEDS)?).collect(),
        };
        let budget = match top.budget {
            None => bail!("missing key `budget`: expected the closed-loop episodes per run"),
            Some(v) => crate::limits::check_budget("budget", i128::from(v))?,
        };
        let scenario = |s: &str, key: &str| -> Result<ScenarioId> {
            s.parse().map_err(|e: gfsclik_env::EnvError| {
                StudyError::from(e).context(format!("`{key}` = {s:?}"))
            })
        };
        let scenarios = match top.scenarios {
            None => vec![ScenarioId::Train],
            Some(list) if !list.is_empty() => {
                let ids = list
                    .iter()
                    .map(|s| scenario(s, "scenarios[…]"))
                    .collect::<Result<Vec<_>>>()?;
                if let Some(twice) = ids
                    .iter()
                    .enumerate()
                    .find_map(|(i, id)| ids[..i].contains(id).then_some(id))
                {
                    bail!(
                        "`scenarios` lists scenario `{twice}` twice: each training scenario once"
                    );
                }
                ids
            }
            Some(_) => {
                return Err(StudyError::value(
                    "scenarios",
                    "[]",
                    "a non-empty list of scenario names",
                ))
            }
        };
        let tasks = match top.tasks {
            None => vec![TaskName::Paper],
            Some(list) if !list.is_empty() => {
                let mut tasks = Vec::new();
                for t in &list {
                    let task: TaskName = t.parse().map_err(|e: gfsclik_env::EnvError| {
                        StudyError::from(e).context(format!("`tasks` = {list:?}"))
                    })?;
                    if tasks.contains(&task) {
                        bail!("`tasks` lists `{task}` twice");
                    }
                    tasks.push(task);
                }
                tasks
            }
            Some(_) => return Err(StudyError::value(
                "tasks",
                "[]",
                "a non-empty list of task names (`paper`, `paths`, `paths-accurate`, `payload`, `conveyor`)",
            )),
        };
        let zero_shot = match non_empty(top.zero_shot, "zero_shot", what)? {
            None => None,
            Some(s) => {
                let task: TaskName = s.parse().map_err(|e: gfsclik_env::EnvError| {
                    StudyError::from(e).context(format!("`zero_shot` = {s:?}"))
                })?;
                if task == TaskName::Paper {
                    return Err(StudyError::value(
                        "zero_shot",
                        "\"paper\"",
                        "a generated task (`paths`, `paths-accurate`, `payload`, `conveyor`): the `paper` task's held-out set depends on the training scenario",
                    ));
                }
                Some(task)
            }
        };
        let test_scenario = match non_empty(top.test_scenario, "test_scenario", what)? {
            None => ScenarioId::Test,
            Some(s) => scenario(&s, "test_scenario")?,
        };
        let mut config = match top.config {
            None => Config::default(),
            Some(cfg) => {
                cfg.validate().context("invalid [config]")?;
                cfg
            }
        };
        let monte_carlo = match top.monte_carlo {
            None => config.monte_carlo.count,
            Some(v) => uint(
                v,
                "monte_carlo",
                0,
                gfsclik_env::limits::MAX_MONTE_CARLO as u64,
            )? as usize,
        };
        if monte_carlo > 0 {
            config.monte_carlo.count = monte_carlo;
            config
                .validate()
                .context("`monte_carlo` makes the configuration invalid")?;
        }
        for id in scenarios.iter().chain(std::iter::once(&test_scenario)) {
            id.build(&config).with_context(|| {
                format!("scenario `{id}` does not exist under this configuration")
            })?;
        }
        let Some(tables) = top.optimizers else {
            bail!("missing `[[optimizers]]` tables: expected at least one optimizer entry");
        };
        if tables.is_empty() {
            bail!("`optimizers` is empty: expected at least one optimizer entry");
        }
        let mut entries: Vec<Entry> = Vec::new();
        let mut warnings = Vec::new();
        for (i, t) in tables.iter().enumerate() {
            let entry = parse_entry(&t.0, i, &dir, &mut warnings)?;
            if entries.iter().any(|e| e.id == entry.id) {
                bail!(
                    "two optimizer entries have the id `{}`: ids must be unique",
                    entry.id
                );
            }
            entries.push(entry);
        }
        let reference = match non_empty(top.reference, "reference", what)? {
            Some(r) => {
                if !entries.iter().any(|e| e.id == r) {
                    return Err(StudyError::value(
                        "reference",
                        format!("{r:?} is not an optimizer id"),
                        format!(
                            "one of {}",
                            entries
                                .iter()
                                .map(|e| e.id.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
                Some(r)
            }
            None => entries.iter().find(|e| e.id == "ga").map(|e| e.id.clone()),
        };
        let study = Self {
            path: path.to_path_buf(),
            name,
            description,
            out,
            seeds,
            budget,
            tasks,
            scenarios,
            test_scenario,
            monte_carlo,
            reference,
            zero_shot,
            config,
            entries,
            warnings,
        };
        study.check_runs()?;
        Ok(study)
    }

    /// What would fail once a run starts, refused now, naming the key as written: an SB3
    /// entry's seeds (32-bit) and `decision_interval_ms` (a whole number of the study's control
    /// steps, at most [`MAX_DECISION_INTERVAL_STEPS`]); a `budget` below one evaluation of a
    /// genome on a task's training set; a set whose references would not fit in memory
    /// ([`gfsclik_env::task::check_set_bytes`]).
    fn check_runs(&self) -> Result<()> {
        let dt_s = self.config.simulation.dt_s;
        for entry in &self.entries {
            let what = format!("optimizer `{}`", entry.id);
            match &entry.spec {
                EntrySpec::Sb3 {
                    decision_interval_ms,
                    ..
                } => {
                    if let Some(&seed) = self.seeds.iter().find(|&&s| s > MAX_SB3_SEED) {
                        bail!(
                            "`seeds` holds {seed}: expected seeds in 0..={MAX_SB3_SEED} (2³²−1) in a study with an SB3 entry ({what}): stable-baselines3 seeds are 32-bit"
                        );
                    }
                    if let Some(ms) = *decision_interval_ms {
                        let written = entry
                            .table
                            .get("decision_interval_ms")
                            .map_or_else(|| gfsclik_env::limits::fmt_num(ms), ToString::to_string);
                        decision_interval_steps(ms, dt_s).map_err(|expected| {
                            StudyError::invalid(format!(
                                "`decision_interval_ms` = {written} in {what}: expected {expected}"
                            ))
                        })?;
                    }
                }
                EntrySpec::Plugin { .. } | EntrySpec::Python { .. } => {
                    for target in self.targets() {
                        let per_eval = self.instance_ids(&target)[0].len() as u64;
                        if self.budget < per_eval {
                            let key = match target.task {
                                TaskName::Paper => String::new(),
                                task => format!(" (`tasks.{task}.train_count` = {per_eval})"),
                            };
                            return Err(StudyError::value(
                                "budget",
                                self.budget,
                                format!(
                                    "at least {per_eval} closed-loop episodes: one evaluation of a genome on the training set of task `{}`{key} costs {per_eval} ({what})",
                                    target.task
                                ),
                            ));
                        }
                    }
                }
            }
        }
        let mut sets = Vec::new();
        for target in self.targets() {
            let [train, heldout] = self.instance_ids(&target);
            sets.push((target.task, Split::Train, train));
            sets.push((target.task, Split::Heldout, heldout));
        }
        if let Some(task) = self.zero_shot {
            sets.push((
                task,
                Split::Heldout,
                gfsclik_env::task::ids(&self.config, task, Split::Heldout),
            ));
        }
        for (task, split, ids) in sets {
            gfsclik_env::task::check_set_bytes(&self.config, task, split, &ids)
                .map_err(StudyError::from)
                .context("invalid [config]")?;
        }
        if self.tasks.contains(&TaskName::Conveyor) || self.zero_shot == Some(TaskName::Conveyor) {
            gfsclik_env::task::check_conveyor(&self.config)
                .map_err(StudyError::from)
                .context("invalid [config]")?;
        }
        Ok(())
    }

    /// The entry with id `id`.
    pub fn entry(&self, id: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.id == id)
    }

    /// Everything that determines the study's results, as canonical JSON (the config hash and
    /// every run key derive from it; the output directory and description do not count).
    pub fn identity(&self) -> Value {
        let mut identity = json!({
            "study_version": STUDY_VERSION,
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "name": self.name,
            "seeds": self.seeds,
            "budget": self.budget,
            "tasks": self.tasks,
            "scenarios": self.scenarios.iter().map(ToString::to_string).collect::<Vec<_>>(),
            "test_scenario": self.test_scenario.to_string(),
            "monte_carlo": self.monte_carlo,
            "reference": self.reference,
            "config": self.config,
            "optimizers": self.entries.iter().map(|e| {
                let mut optimizer = json!({
                    "table": e.table,
                    "effective_config": e.effective_config,
                });
                // Only for a library file, so a study of bundled optimizers keeps its hash.
                if let Some(plugin) = &e.plugin_identity {
                    optimizer["plugin"] = plugin.clone();
                }
                optimizer
            }).collect::<Vec<_>>(),
        });
        // Present only when set, so the hash of a study without it is what it always was.
        if let (Some(task), Some(map)) = (self.zero_shot, identity.as_object_mut()) {
            map.insert("zero_shot".into(), json!(task));
        }
        identity
    }

    /// The config hash recorded in the leaderboard.
    pub fn config_hash(&self) -> String {
        hash_json(&self.identity())
    }

    /// The key of one run: entry, target, seed and every setting shared by all runs; for an
    /// entry on `GfsClikSchedule-v0` whose observation has more than the 13 entries (the
    /// conveyor task's belt), also that layout's id (`"observation"`; absent otherwise, so
    /// every other run keeps its key); for a plugin loaded from a library file, its identity
    /// (`"plugin"`: name, ABI version, content hash; absent for a bundled optimizer).
    pub fn run_key(&self, entry: &Entry, target: &RunTarget, seed: u64) -> Result<String> {
        let mut key = json!({
            "study_version": STUDY_VERSION,
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "budget": self.budget,
            "test_scenario": self.test_scenario.to_string(),
            "monte_carlo": self.monte_carlo,
            "config": self.config,
            "table": entry.table,
            "effective_config": entry.effective_config,
            "task": target.task,
            "task_hash": self.task_hash(target.task)?,
            "scenario": target.to_string(),
            "seed": seed,
        });
        if let Some(layout) = entry.schedule_observation(target) {
            key["observation"] = json!(layout.id());
        }
        if let Some(plugin) = &entry.plugin_identity {
            key["plugin"] = plugin.clone();
        }
        Ok(hash_json(&key))
    }

    /// The hash of a task's definition under the study's config.
    pub fn task_hash(&self, task: TaskName) -> Result<String> {
        crate::task::definition_hash(&self.config, task)
    }

    /// Every run target, task by task (the `paper` task once per training scenario).
    pub fn targets(&self) -> Vec<RunTarget> {
        self.tasks
            .iter()
            .flat_map(|&task| match task {
                TaskName::Paper => self
                    .scenarios
                    .iter()
                    .map(|&s| RunTarget {
                        task,
                        scenario: Some(s),
                    })
                    .collect::<Vec<_>>(),
                _ => vec![RunTarget {
                    task,
                    scenario: None,
                }],
            })
            .collect()
    }

    /// The names of a target's training and held-out instances, in set order: for `paper`,
    /// `[scenario]` and `[test_scenario, mc:0, …]`; for a generated task its sets' instances.
    pub fn instance_ids(&self, target: &RunTarget) -> [Vec<ScenarioId>; 2] {
        use gfsclik_env::task::instance_count;
        match target.scenario {
            Some(s) => [
                vec![s],
                std::iter::once(self.test_scenario)
                    .chain((0..self.monte_carlo).map(ScenarioId::MonteCarlo))
                    .collect(),
            ],
            None => [Split::Train, Split::Heldout].map(|split| {
                (0..instance_count(&self.config, target.task, split))
                    .map(|index| ScenarioId::Instance {
                        task: target.task,
                        split,
                        index,
                    })
                    .collect()
            }),
        }
    }

    /// Every run, entry by entry, then target, then seed.
    pub fn plan(&self) -> Result<Vec<PlannedRun>> {
        let mut runs = Vec::new();
        for entry in &self.entries {
            for target in self.targets() {
                let [train, heldout] = self.instance_ids(&target);
                let names = |v: &[ScenarioId]| v.iter().map(ToString::to_string).collect();
                for &seed in &self.seeds {
                    runs.push(PlannedRun {
                        run_key: self.run_key(entry, &target, seed)?,
                        optimizer: entry.id.clone(),
                        kind: entry.kind(),
                        task: target.task,
                        scenario: target.to_string(),
                        seed,
                        train_instances: names(&train),
                        heldout_instances: names(&heldout),
                        target,
                    });
                }
            }
        }
        Ok(runs)
    }
}

impl Entry {
    /// Parses and checks one `[[optimizers]]` table exactly as [`Study::load`] parses each of a
    /// study file's (plugins resolved against `dir`, defaults filled in); also the warnings of
    /// the plugin search. For runners called without a study file.
    pub fn parse(value: &Value, dir: &Path) -> Result<(Self, Vec<String>)> {
        let mut warnings = Vec::new();
        let entry = parse_entry(value, 0, dir, &mut warnings)?;
        Ok((entry, warnings))
    }
}

fn parse_entry(
    value: &Value,
    index: usize,
    dir: &Path,
    warnings: &mut Vec<String>,
) -> Result<Entry> {
    let what = format!("optimizers[{index}]");
    let Some(table) = value.as_object() else {
        return Err(StudyError::value(what, value, "a table"));
    };
    let id = match table.get("id") {
        None => bail!("{what} has no `id`: expected a row name such as \"ga\""),
        Some(Value::String(s)) if !s.trim().is_empty() => s.clone(),
        Some(v) => bail!("`id` = {v} in {what}: expected a non-empty string"),
    };
    if !id
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
    {
        bail!("`id` = {id:?} in {what}: expected letters, digits, `-`, `_` or `.` only");
    }
    let what = format!("optimizer `{id}`");
    let mut table = table.clone();
    // Scheduling only (results do not depend on it): kept out of the table, hence out of the
    // run key, the config hash and the record.
    let num_cpus = match table.remove("num_cpus") {
        None => 1,
        Some(v) => match v.as_u64() {
            Some(n) if (1..=MAX_NUM_CPUS).contains(&n) => n,
            _ => bail!(
                "`num_cpus` = {v} in {what}: expected an integer in 1..={MAX_NUM_CPUS} (CPUs one run asks a cluster for)"
            ),
        },
    };
    // An entry without `kind` is a plugin: the tag is inserted before the typed parse.
    let kind = table
        .entry("kind")
        .or_insert_with(|| json!("plugin"))
        .clone();
    let mut spec: EntrySpec =
        serde_json::from_value(Value::Object(table.clone())).map_err(|e| {
            let text = serde_text(&e);
            match kind.as_str() {
                Some("plugin" | "sb3" | "python") => {
                    StudyError::invalid(format!("{text} in {what}"))
                }
                _ => StudyError::invalid(format!(
                    "`kind` = {kind} in {what}: expected \"plugin\", \"sb3\" or \"python\""
                )),
            }
        })?;
    let blank = |key: &str, v: &str| -> Result<()> {
        if v.trim().is_empty() {
            bail!("`{key}` = {v:?} in {what}: expected a non-empty string");
        }
        Ok(())
    };
    let mut plugin_identity = None;
    let effective_config = match &mut spec {
        EntrySpec::Plugin { id, plugin, config } => {
            if table.contains_key("plugin") {
                blank("plugin", plugin)?;
            } else {
                plugin.clone_from(id);
            }
            table.insert("plugin".into(), json!(plugin));
            let given = table
                .contains_key("config")
                .then(|| Value::Object(config.clone()));
            let (resolved, found) = optimizers::resolve(&plugin_reference(plugin, dir), &[])
                .with_context(|| {
                    let path = std::env::var("GFSCLIK_PLUGIN_PATH")
                        .map_or_else(|_| "unset".to_owned(), |p| format!("`{p}`"));
                    format!(
                        "{what}: cannot find plugin `{plugin}` (not bundled, no such library file \
                         relative to the study file, and not on GFSCLIK_PLUGIN_PATH, which is \
                         {path}; every command on a study needs its plugin libraries, \
                         `--report-only` and `--check` too: a library's content hash is part of \
                         its run keys)"
                    )
                })?;
            warnings.extend(found.iter().map(ToString::to_string));
            let effective =
                optimizers::effective_config(&resolved.default_config_json()?, given.as_ref())?;
            // Let the optimizer reject bad hyperparameters now, not after hours of other runs.
            resolved
                .create(&genome_space()?, 1, &effective.to_string())
                .with_context(|| format!("{what}: the optimizer rejects its configuration"))?;
            plugin_identity = optimizers::plugin_identity(&resolved)?;
            effective
        }
        EntrySpec::Python {
            factory, config, ..
        } => {
            let ok = factory
                .split_once(':')
                .is_some_and(|(m, a)| !m.is_empty() && !a.is_empty());
            if !ok {
                bail!("`factory` = {factory:?} in {what}: expected \"module:attribute\"");
            }
            Value::Object(config.clone())
        }
        EntrySpec::Sb3 {
            algorithm,
            env,
            decision_interval_ms,
            reward,
            policy,
            hyperparameters,
            n_envs,
            ..
        } => {
            if !SB3_ALGORITHMS.contains(&algorithm.as_str()) {
                bail!(
                    "`algorithm` = {algorithm:?} in {what}: expected one of {}",
                    SB3_ALGORITHMS.join(", ")
                );
            }
            if !SB3_ENVS.contains(&env.as_str()) {
                bail!(
                    "`env` = {env:?} in {what}: expected one of {}",
                    SB3_ENVS.join(", ")
                );
            }
            // As written, so that an integer reads as an integer.
            let written = table.get("decision_interval_ms").unwrap_or(&Value::Null);
            match (env.as_str(), *decision_interval_ms) {
                ("GfsClikSchedule-v0", None) => bail!(
                    "{what} trains on GfsClikSchedule-v0 but has no `decision_interval_ms`: expected the time between the agent's decisions, e.g. 50"
                ),
                ("GfsClikSchedule-v0", Some(ms))
                    if !(ms.is_finite() && ms > 0.0 && ms <= MAX_DECISION_INTERVAL_MS) =>
                {
                    bail!(
                        "`decision_interval_ms` = {written} in {what}: expected a positive number of milliseconds, at most {} ({MAX_DECISION_INTERVAL_STEPS} control steps of the longest control step, 0.1 s)",
                        gfsclik_env::limits::fmt_num(MAX_DECISION_INTERVAL_MS)
                    )
                }
                ("GfsClikSchedule-v0", Some(_)) | (_, None) => {}
                (_, Some(_)) => bail!(
                    "`decision_interval_ms` = {written} in {what}: only GfsClikSchedule-v0 has decisions within an episode (GfsClik-v0 decides once per episode)"
                ),
            }
            let rewards = sb3_rewards(env);
            if table.contains_key("reward") {
                if !rewards.contains(&reward.as_str()) {
                    bail!(
                        "`reward` = {reward:?} in {what}: expected one of {} for env {env} (default {})",
                        rewards.join(", "),
                        rewards.first().copied().unwrap_or_default()
                    );
                }
            } else {
                *reward = rewards.first().copied().unwrap_or_default().to_string();
            }
            if table.contains_key("policy") {
                blank("policy", policy)?;
            } else {
                *policy = "MlpPolicy".to_string();
            }
            if let Some(n) = *n_envs {
                if !(1..=MAX_SB3_N_ENVS).contains(&n) {
                    bail!(
                        "`n_envs` = {n} in {what}: expected an integer in 1..={MAX_SB3_N_ENVS} (sub-envs of the vector env it trains on)"
                    );
                }
            } else if env == "GfsClikSchedule-v0" {
                // Filled in, so the default is part of the run key.
                *n_envs = Some(DEFAULT_SCHEDULE_N_ENVS);
                table.insert("n_envs".into(), json!(DEFAULT_SCHEDULE_N_ENVS));
            }
            Value::Object(hyperparameters.clone())
        }
    };
    Ok(Entry {
        id,
        spec,
        table,
        effective_config,
        num_cpus,
        plugin_identity,
    })
}

/// What to resolve a plugin reference as: a bundled or search-path name as is; a library file
/// (a path with a separator or a library extension) relative to the study file's directory.
pub fn plugin_reference(plugin: &str, dir: &Path) -> String {
    let looks_like_path = plugin.contains('/')
        || plugin.contains('\\')
        || [".so", ".dylib", ".dll"]
            .iter()
            .any(|x| plugin.ends_with(x));
    if looks_like_path {
        dir.join(plugin).display().to_string()
    } else {
        plugin.to_string()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The keys a `deny_unknown_fields` type accepts, read off the error serde gives for an
    /// unknown one ("unknown field `…`, expected one of `a`, `b`"): the parser's own list.
    fn accepted_keys(error: &str) -> Vec<String> {
        let list = error
            .split("expected one of ")
            .nth(1)
            .or_else(|| error.split("expected ").nth(1))
            .unwrap_or_else(|| panic!("no key list in {error:?}"));
        list.split(',')
            .filter_map(|k| k.split('`').nth(1))
            .map(str::to_owned)
            .collect()
    }

    #[test]
    fn the_study_file_example_loads_and_names_every_key_of_the_schema() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("example.toml");
        let study = Study::from_toml(&path, STUDY_FILE_EXAMPLE).unwrap();
        assert_eq!(
            study.entries.iter().map(|e| e.kind()).collect::<Vec<_>>(),
            [EntryKind::Plugin, EntryKind::Sb3, EntryKind::Python]
        );
        let written = |key: &str| {
            STUDY_FILE_EXAMPLE.lines().any(|l| {
                l.trim_start().starts_with(&format!("{key} ="))
                    || l.starts_with(&format!("[{key}]"))
                    || l.starts_with(&format!("[[{key}]]"))
            })
        };
        let top = toml::from_str::<StudyFile>("__probe__ = 1")
            .unwrap_err()
            .to_string();
        let mut keys = accepted_keys(&top);
        assert!(keys.len() >= 13, "{keys:?}");
        for kind in ["plugin", "sb3", "python"] {
            let e = serde_json::from_value::<EntrySpec>(json!({"kind": kind, "__probe__": 1}))
                .unwrap_err()
                .to_string();
            let entry_keys = accepted_keys(&e);
            assert!(
                entry_keys.contains(&"id".to_owned()),
                "{kind}: {entry_keys:?}"
            );
            keys.extend(entry_keys);
        }
        keys.extend(["kind".to_owned(), "num_cpus".to_owned()]);
        let missing: Vec<_> = keys.iter().filter(|k| !written(k)).collect();
        assert!(
            missing.is_empty(),
            "keys of the parser not in study_file.toml: {missing:?}"
        );
    }

    #[test]
    fn fnv1a64_matches_the_reference_vectors() {
        assert_eq!(fnv1a64(b""), "cbf29ce484222325");
        assert_eq!(fnv1a64(b"a"), "af63dc4c8601ec8c");
        assert_eq!(fnv1a64(b"foobar"), "85944171f73967e8");
    }

    fn study(extra: &str) -> Study {
        let text = format!(
            "seeds = [3, 1]\nbudget = 16\nmonte_carlo = 0\n{extra}\n[[optimizers]]\nid = \"ga\"\n\n[[optimizers]]\nid = \"p\"\nkind = \"python\"\nfactory = \"m:f\"\n"
        );
        Study::from_toml(Path::new("dir/s.toml"), &text).unwrap()
    }

    #[test]
    fn the_plan_and_its_keys() {
        let s = study("");
        assert_eq!(s.name, "s");
        assert_eq!(s.out, Path::new("dir/s-study"));
        assert_eq!(s.reference.as_deref(), Some("ga"));
        let plan = s.plan().unwrap();
        let seeds: Vec<_> = plan
            .iter()
            .map(|p| (p.optimizer.as_str(), p.seed))
            .collect();
        assert_eq!(seeds, [("ga", 3), ("ga", 1), ("p", 3), ("p", 1)]);
        let mut keys: Vec<_> = plan.iter().map(|p| p.run_key.clone()).collect();
        keys.sort();
        keys.dedup();
        assert_eq!(keys.len(), 4, "every run has its own key");
        // Keys and the hash are stable, ignore the description and output directory, and
        // follow everything that changes results.
        let again = study("description = \"x\"\nout = \"elsewhere\"");
        assert_eq!(again.plan().unwrap()[0].run_key, plan[0].run_key);
        assert_eq!(again.config_hash(), s.config_hash());
        let cfg = study("[config]\nsimulation = { dt_s = 0.002 }");
        assert_ne!(cfg.plan().unwrap()[0].run_key, plan[0].run_key);
        assert_ne!(cfg.config_hash(), s.config_hash());
        // The GA's effective configuration (its defaults) is part of its entry.
        assert_eq!(s.entries[0].effective_config["population_size"], 20);
        // A task's settings change its runs' keys (through the task hash) and the hash.
        let sized = study("[config.tasks.paths]\ntrain_count = 3");
        assert_ne!(sized.plan().unwrap()[0].run_key, plan[0].run_key);
    }

    #[test]
    fn a_non_finite_config_value_is_refused_naming_the_file_and_key() {
        for (value, shown) in [("nan", "NaN"), ("-inf", "-inf")] {
            let text = format!(
                "seeds = 1\nbudget = 10\n[[optimizers]]\nid = \"cmaes\"\nconfig = {{ sigma0 = {value} }}\n"
            );
            let e = Study::from_toml(Path::new("dir/s.toml"), &text)
                .unwrap_err()
                .chain();
            for needle in [
                "dir/s.toml",
                "`optimizers[0].config.sigma0`",
                shown,
                "line 5",
            ] {
                assert!(e.contains(needle), "{e:?} should mention {needle:?}");
            }
            assert!(!e.contains("null"), "{e}");
        }
    }

    /// A study of a per-step SB3 entry and a per-episode one on `paths` and `conveyor`: its
    /// (optimizer, task, key) triples for seed 1. (The GA, once part of it, cannot train at
    /// this budget of 10 on 16-instance sets: such a study is refused at load now. Its keys
    /// never depended on the observation: `schedule_observation` is `None` for it, below.)
    fn observation_keys() -> Vec<(String, TaskName, String)> {
        let text = "seeds = [1]\nbudget = 10\nmonte_carlo = 0\ntasks = [\"paths\", \"conveyor\"]\n\
            [[optimizers]]\nid = \"sched\"\nkind = \"sb3\"\nalgorithm = \"PPO\"\n\
            env = \"GfsClikSchedule-v0\"\ndecision_interval_ms = 50\n\n\
            [[optimizers]]\nid = \"genome\"\nkind = \"sb3\"\nalgorithm = \"PPO\"\n\
            env = \"GfsClik-v0\"\n";
        let s = Study::from_toml(Path::new("dir/s.toml"), text).unwrap();
        s.plan()
            .unwrap()
            .into_iter()
            .map(|p| (p.optimizer, p.task, p.run_key))
            .collect()
    }

    #[test]
    fn only_the_conveyor_schedule_runs_change_key_with_the_belt_observation() {
        // When the schedule env gained the belt's entries (3b435bb), every run but the per-step
        // one on the conveyor kept its key (checked then against the keys computed by the code
        // before it). The generated sets' rule `geometric/1` changed every task hash of `paths`
        // and `conveyor`, so these are the keys since: pinned, so that the next change of a run
        // key is seen.
        let now = [
            ("sched", "paths", "5c3e2d0fc92eea4d"),
            ("sched", "conveyor", "0ab73affce21ae20"),
            ("genome", "paths", "25c3739aaaf5c94d"),
            ("genome", "conveyor", "72db07bb346d46d6"),
        ];
        let keys = observation_keys();
        assert_eq!(keys.len(), now.len());
        for ((optimizer, task, key), (o, t, pinned)) in keys.iter().zip(now) {
            assert_eq!((optimizer.as_str(), task.to_string().as_str()), (o, t));
            assert_eq!(key, pinned, "{o} on {t}");
        }
        let s = study("");
        let sched = Entry::parse(
            &json!({"id": "s", "kind": "sb3", "algorithm": "PPO",
                "env": "GfsClikSchedule-v0", "decision_interval_ms": 50}),
            Path::new("."),
        )
        .unwrap()
        .0;
        let conveyor = RunTarget {
            task: TaskName::Conveyor,
            scenario: None,
        };
        assert_eq!(
            sched.schedule_observation(&conveyor),
            Some(ScheduleObservation::Belt)
        );
        assert_eq!(s.entries[0].schedule_observation(&conveyor), None);
    }

    #[test]
    fn a_conveyor_study_plans_its_sets_and_leaves_the_other_tasks_keys_alone() {
        let s = study(
            "tasks = [\"conveyor\"]\n[config.tasks.conveyor]\ntrain_count = 2\nheldout_count = 2",
        );
        let plan = s.plan().unwrap();
        assert_eq!(plan[0].scenario, "conveyor/train");
        assert_eq!(
            plan[0].train_instances,
            ["conveyor/train:0", "conveyor/train:1"]
        );
        // No paper `test` at the end of the conveyor's held-out set.
        assert_eq!(
            plan[0].heldout_instances,
            ["conveyor/heldout:0", "conveyor/heldout:1"]
        );
        // With its defaults the conveyor section is not in the config, so the other tasks'
        // run keys and hashes are those of a study written before the task existed.
        let before = study("tasks = [\"paths\"]");
        let explicit = study("tasks = [\"paths\"]\n[config.tasks.conveyor]\nplace_fraction = 0.5");
        assert_eq!(before.config_hash(), explicit.config_hash());
        assert_eq!(
            before.plan().unwrap()[0].run_key,
            explicit.plan().unwrap()[0].run_key
        );
        let changed = study("tasks = [\"paths\"]\n[config.tasks.conveyor]\nplace_fraction = 0.2");
        assert_ne!(before.config_hash(), changed.config_hash());
    }

    #[test]
    fn tasks_expand_to_targets_with_their_instances() {
        let s = study("tasks = [\"paths\", \"paper\"]\n[config.tasks.paths]\ntrain_count = 2\nheldout_count = 3");
        let plan = s.plan().unwrap();
        let targets: Vec<_> = plan
            .iter()
            .map(|p| (p.optimizer.as_str(), p.scenario.as_str(), p.seed))
            .collect();
        assert_eq!(
            targets,
            [
                ("ga", "paths/train", 3),
                ("ga", "paths/train", 1),
                ("ga", "train", 3),
                ("ga", "train", 1),
                ("p", "paths/train", 3),
                ("p", "paths/train", 1),
                ("p", "train", 3),
                ("p", "train", 1),
            ]
        );
        assert_eq!(plan[0].train_instances, ["paths/train:0", "paths/train:1"]);
        assert_eq!(
            plan[0].heldout_instances,
            [
                "paths/heldout:0",
                "paths/heldout:1",
                "paths/heldout:2",
                "paths/heldout:3"
            ]
        );
        // `monte_carlo = 0`: the paper task holds out its testing scenario only.
        assert_eq!(plan[2].train_instances, ["train"]);
        assert_eq!(plan[2].heldout_instances, ["test"]);
        for (extra, needle) in [
            ("tasks = [\"paths\", \"paths\"]", "`paths` twice"),
            ("tasks = []", "non-empty list of task names"),
            ("tasks = [\"path\"]", "`path`"),
            ("scenarios = [\"train\", \"train\"]", "`train` twice"),
        ] {
            let text = format!("seeds = 1\nbudget = 10\n{extra}\n[[optimizers]]\nid = \"ga\"\n");
            let err = Study::from_toml(Path::new("s.toml"), &text)
                .unwrap_err()
                .chain();
            assert!(err.contains(needle), "{extra}: {err}");
        }
    }

    fn entry_error(value: Value) -> String {
        Entry::parse(&value, Path::new(".")).unwrap_err().chain()
    }

    #[test]
    fn num_cpus_schedules_without_changing_keys_and_n_envs_is_part_of_them() {
        let parse = |v: Value| Entry::parse(&v, Path::new(".")).unwrap().0;
        let py = json!({"id": "p", "kind": "python", "factory": "m:f"});
        let plain = parse(py.clone());
        assert_eq!(plain.num_cpus, 1);
        let mut with = py.clone();
        with["num_cpus"] = json!(4);
        let four = parse(with);
        assert_eq!(four.num_cpus, 4);
        // Scheduling only: not in the table, so not in the run key, hash or record.
        assert_eq!(four.table, plain.table);
        for bad in [json!(0), json!(1025), json!(1.5), json!("2")] {
            let mut v = py.clone();
            v["num_cpus"] = bad.clone();
            let e = entry_error(v);
            assert!(
                e.contains("`num_cpus`") && e.contains("1..=1024"),
                "{bad}: {e}"
            );
        }
        // The per-step env trains on 8 sub-envs unless told, and the default is in the table
        // (a run key follows it); GfsClik-v0 keeps one env and its table.
        let sched = json!({"id": "s", "kind": "sb3", "algorithm": "PPO",
            "env": "GfsClikSchedule-v0", "decision_interval_ms": 50});
        let e = parse(sched.clone());
        assert!(matches!(
            e.spec,
            EntrySpec::Sb3 {
                n_envs: Some(8),
                ..
            }
        ));
        assert_eq!(e.table["n_envs"], json!(8));
        let mut one = sched.clone();
        one["n_envs"] = json!(1);
        assert_ne!(parse(one).table, e.table);
        let genome = parse(json!({"id": "g", "kind": "sb3", "algorithm": "PPO",
            "env": "GfsClik-v0"}));
        assert!(matches!(genome.spec, EntrySpec::Sb3 { n_envs: None, .. }));
        assert!(!genome.table.contains_key("n_envs"));
        let mut bad = sched;
        bad["n_envs"] = json!(0);
        let e = entry_error(bad);
        assert!(e.contains("`n_envs` = 0") && e.contains("1..=1024"), "{e}");
    }

    #[test]
    fn one_entry_is_checked_as_a_study_file_entry_and_its_errors_name_key_and_value() {
        let sb3 = json!({"id": "a", "kind": "sb3", "algorithm": "PPO", "env": "GfsClikSchedule-v0",
            "decision_interval_ms": 50});
        let (entry, _) = Entry::parse(&sb3, Path::new(".")).unwrap();
        let EntrySpec::Sb3 {
            reward,
            policy,
            decision_interval_ms,
            ..
        } = &entry.spec
        else {
            panic!("not an sb3 entry: {:?}", entry.spec)
        };
        assert_eq!(
            (reward.as_str(), policy.as_str()),
            ("signed_log", "MlpPolicy")
        );
        assert_eq!(*decision_interval_ms, Some(50.0));
        let with = |key: &str, v: Value| {
            let mut e = sb3.clone();
            e[key] = v;
            entry_error(e)
        };
        let e = with("reward", json!("neg_log_j"));
        assert!(
            e.contains("`reward` = \"neg_log_j\"") && e.contains("signed_log, raw"),
            "{e}"
        );
        let e = with("decision_interval_ms", json!("50"));
        assert!(
            e.contains("`decision_interval_ms` = \"50\": expected a positive number"),
            "{e}"
        );
        let e = with("hyperparameters", json!(3));
        assert!(e.contains("`hyperparameters` = 3: expected a table"), "{e}");
        let e = with("hyperparameter", json!({}));
        assert!(
            e.contains("unknown key `hyperparameter`") && e.contains("optimizer `a`"),
            "{e}"
        );
        let e = entry_error(json!({"id": "p", "kind": "python", "factory": "m:f", "config": [1]}));
        assert!(
            e.contains("`config` = [1]: expected a table in optimizer `p`"),
            "{e}"
        );
    }
}
