//! The study file: what to run (optimizers × seeds × training scenarios at one budget, every
//! solution evaluated on the testing scenario and the Monte Carlo set), parsed and checked once,
//! and the plan of runs it expands to, each with a stable key.
//!
//! ```toml
//! name = "leaderboard"        # names the study in records and reports (default: file stem)
//! description = "…"           # optional, shown in LEADERBOARD.md
//! out = "../leaderboard"      # output directory, relative to this file (default: `<name>-study`)
//! seeds = 10                  # seeds 1..=10, or an explicit list: seeds = [1, 2, 7]
//! budget = 2000               # closed-loop episodes per run
//! scenarios = ["train"]       # training scenarios (default ["train"])
//! test_scenario = "test"      # where each run's solution is tested (default "test")
//! monte_carlo = 200           # Monte Carlo trajectories each solution is compared on (0: none)
//! reference = "ga"            # the row the rank-sum test compares against (default "ga")
//!
//! [config]                    # optional environment settings over the defaults (`gfsclik config`)
//!
//! [[optimizers]]              # one table per row of the board; `id` names it
//! id = "ga"
//! kind = "plugin"             # plugin (Rust, run by both runners) | sb3 | python (Python runner)
//! plugin = "ga"               # bundled name, a name on GFSCLIK_PLUGIN_PATH, or a library path
//! config = { population = 50 }
//! ```

use crate::objective::genome_space;
use crate::optimizers;
use anyhow::{anyhow, bail, Context, Result};
use gfsclik_env::config::Config;
use gfsclik_env::scenario::ScenarioId;
use serde::Serialize;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// Version of the study semantics (budget counting, evaluation protocol, record layout). Part
/// of every run key and of the config hash.
pub const STUDY_VERSION: &str = "1";

/// The most seeds or episodes a study may ask for (a typo guard, not a resource limit).
const MAX_SEEDS: u64 = 10_000;
const MAX_BUDGET: u64 = 100_000_000;

/// How an optimizer entry is run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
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

/// One `[[optimizers]]` table.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    /// Row name, unique in the study.
    pub id: String,
    /// How it is run.
    pub kind: EntryKind,
    /// The table as written (checked), as JSON: the part of the run key the user controls.
    pub table: Map<String, Value>,
    /// For plugins: the optimizer's defaults with `config` laid over them. For the other kinds,
    /// `config`/`hyperparameters` as given.
    pub effective_config: Value,
}

impl Entry {
    /// A one-line description for reports.
    pub fn describe(&self) -> String {
        let s = |k: &str| self.table.get(k).and_then(Value::as_str).unwrap_or("");
        match self.kind {
            EntryKind::Plugin => format!("plugin `{}`", s("plugin")),
            EntryKind::Python => format!("Python ask/tell `{}`", s("factory")),
            EntryKind::Sb3 => {
                let mut d = format!("SB3 {} on {}", s("algorithm"), s("env"));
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
    /// Training scenarios.
    pub scenarios: Vec<ScenarioId>,
    /// Testing scenario.
    pub test_scenario: ScenarioId,
    /// Monte Carlo trajectories per evaluation.
    pub monte_carlo: usize,
    /// Id of the rank-sum reference row (None when the study has no such entry).
    pub reference: Option<String>,
    /// The environment configuration (defaults with `[config]` laid over them).
    pub config: Config,
    /// The optimizer entries, in file order.
    pub entries: Vec<Entry>,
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
    /// Training scenario.
    pub scenario: String,
    /// Seed.
    pub seed: u64,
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

const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "out",
    "seeds",
    "budget",
    "scenarios",
    "test_scenario",
    "monte_carlo",
    "reference",
    "config",
    "optimizers",
];
const PLUGIN_KEYS: &[&str] = &["id", "kind", "plugin", "config"];
const PYTHON_KEYS: &[&str] = &["id", "kind", "factory", "config"];
const SB3_KEYS: &[&str] = &[
    "id",
    "kind",
    "algorithm",
    "env",
    "decision_interval_ms",
    "reward",
    "policy",
    "hyperparameters",
];
/// The SB3 algorithms the Python runner knows.
pub const SB3_ALGORITHMS: &[&str] = &["PPO", "A2C", "SAC", "TD3", "DDPG"];
/// The environments an SB3 entry can train on.
pub const SB3_ENVS: &[&str] = &["GfsClik-v0", "GfsClikSchedule-v0"];

fn check_keys(table: &Map<String, Value>, allowed: &[&str], what: &str) -> Result<()> {
    for key in table.keys() {
        if !allowed.contains(&key.as_str()) {
            bail!(
                "unknown key `{key}` in {what}: expected one of {}",
                allowed.join(", ")
            );
        }
    }
    Ok(())
}

fn string<'a>(table: &'a Map<String, Value>, key: &str, what: &str) -> Result<Option<&'a str>> {
    match table.get(key) {
        None => Ok(None),
        Some(Value::String(s)) if !s.trim().is_empty() => Ok(Some(s)),
        Some(v) => bail!("`{key}` = {v} in {what}: expected a non-empty string"),
    }
}

fn uint(value: &Value, key: &str, lo: u64, hi: u64) -> Result<u64> {
    match value.as_u64() {
        Some(n) if (lo..=hi).contains(&n) => Ok(n),
        _ => bail!("`{key}` = {value}: expected an integer in {lo}..={hi}"),
    }
}

fn table_of<'a>(
    table: &'a Map<String, Value>,
    key: &str,
    what: &str,
) -> Result<Option<&'a Map<String, Value>>> {
    match table.get(key) {
        None => Ok(None),
        Some(Value::Object(m)) => Ok(Some(m)),
        Some(v) => bail!("`{key}` = {v} in {what}: expected a table"),
    }
}

impl Study {
    /// Reads and checks the study file at `path` (TOML). Plugin entries are resolved (bundled,
    /// search path, or a path relative to the study file) to fill their effective configuration.
    pub fn load(path: &Path) -> Result<Self> {
        let shown = path.display();
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read study file `{shown}`"))?;
        let toml_value: toml::Value = toml::from_str(&text).map_err(|e| {
            anyhow!(
                "invalid study file `{shown}`: {}",
                e.to_string().trim_end().replace('\n', "\n  ")
            )
        })?;
        let value = serde_json::to_value(toml_value)?;
        Self::from_value(path, &value).with_context(|| format!("invalid study file `{shown}`"))
    }

    /// Checks an already parsed study document (`path` names it and anchors relative paths).
    pub fn from_value(path: &Path, value: &Value) -> Result<Self> {
        let Some(top) = value.as_object() else {
            bail!("expected a table at the top level");
        };
        check_keys(top, TOP_KEYS, "the study")?;
        let dir = crate::files::parent_dir(path);
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "study".into());
        let name = string(top, "name", "the study")?
            .unwrap_or(&stem)
            .to_string();
        if !name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            bail!("`name` = {name:?}: expected letters, digits, `-`, `_` or `.` only");
        }
        let description = string(top, "description", "the study")?
            .unwrap_or("")
            .to_string();
        let out = match string(top, "out", "the study")? {
            Some(o) => dir.join(o),
            None => dir.join(format!("{name}-study")),
        };
        let seeds = match top.get("seeds") {
            None => bail!("missing key `seeds`: expected a count (seeds 1..=N) or a list of seeds"),
            Some(Value::Array(list)) => {
                let seeds = list
                    .iter()
                    .map(|v| uint(v, "seeds[…]", 0, u64::MAX))
                    .collect::<Result<Vec<_>>>()?;
                if seeds.is_empty() {
                    bail!("`seeds` = []: expected at least one seed");
                }
                let mut sorted = seeds.clone();
                sorted.sort_unstable();
                if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
                    bail!("`seeds` lists seed {} twice", w[0]);
                }
                seeds
            }
            Some(v) => (1..=uint(v, "seeds", 1, MAX_SEEDS)?).collect(),
        };
        let budget = match top.get("budget") {
            None => bail!("missing key `budget`: expected the closed-loop episodes per run"),
            Some(v) => uint(v, "budget", 1, MAX_BUDGET)?,
        };
        let scenario = |s: &str, key: &str| -> Result<ScenarioId> {
            s.parse().map_err(|e| anyhow!("`{key}` = {s:?}: {e}"))
        };
        let scenarios = match top.get("scenarios") {
            None => vec![ScenarioId::Train],
            Some(Value::Array(list)) if !list.is_empty() => list
                .iter()
                .map(|v| match v.as_str() {
                    Some(s) => scenario(s, "scenarios[…]"),
                    None => bail!("`scenarios` holds {v}: expected scenario names"),
                })
                .collect::<Result<Vec<_>>>()?,
            Some(v) => bail!("`scenarios` = {v}: expected a non-empty list of scenario names"),
        };
        let test_scenario = match string(top, "test_scenario", "the study")? {
            None => ScenarioId::Test,
            Some(s) => scenario(s, "test_scenario")?,
        };
        let mut config = match table_of(top, "config", "the study")? {
            None => Config::default(),
            Some(t) => {
                let cfg: Config = serde_json::from_value(Value::Object(t.clone()))
                    .map_err(|e| anyhow!("invalid [config]: {e}"))?;
                cfg.validate().context("invalid [config]")?;
                cfg
            }
        };
        let monte_carlo = match top.get("monte_carlo") {
            None => config.monte_carlo.count,
            Some(v) => uint(v, "monte_carlo", 0, 1_000_000)? as usize,
        };
        if monte_carlo > 0 {
            config.monte_carlo.count = monte_carlo;
            config
                .validate()
                .context("`monte_carlo` makes the configuration invalid")?;
        }
        for id in scenarios.iter().chain(std::iter::once(&test_scenario)) {
            id.build(&config.arm, &config.monte_carlo)
                .with_context(|| {
                    format!("scenario `{id}` does not exist under this configuration")
                })?;
        }
        let Some(Value::Array(tables)) = top.get("optimizers") else {
            bail!("missing `[[optimizers]]` tables: expected at least one optimizer entry");
        };
        if tables.is_empty() {
            bail!("`optimizers` is empty: expected at least one optimizer entry");
        }
        let mut entries: Vec<Entry> = Vec::new();
        for (i, t) in tables.iter().enumerate() {
            let entry = parse_entry(t, i, &dir)?;
            if entries.iter().any(|e| e.id == entry.id) {
                bail!(
                    "two optimizer entries have the id `{}`: ids must be unique",
                    entry.id
                );
            }
            entries.push(entry);
        }
        let reference = match string(top, "reference", "the study")? {
            Some(r) => {
                if !entries.iter().any(|e| e.id == r) {
                    bail!(
                        "`reference` = {r:?} is not an optimizer id: expected one of {}",
                        entries
                            .iter()
                            .map(|e| e.id.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
                Some(r.to_string())
            }
            None => entries.iter().find(|e| e.id == "ga").map(|e| e.id.clone()),
        };
        Ok(Self {
            path: path.to_path_buf(),
            name,
            description,
            out,
            seeds,
            budget,
            scenarios,
            test_scenario,
            monte_carlo,
            reference,
            config,
            entries,
        })
    }

    /// The entry with id `id`.
    pub fn entry(&self, id: &str) -> Option<&Entry> {
        self.entries.iter().find(|e| e.id == id)
    }

    /// Everything that determines the study's results, as canonical JSON (the config hash and
    /// every run key derive from it; the output directory and description do not count).
    pub fn identity(&self) -> Value {
        json!({
            "study_version": STUDY_VERSION,
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "name": self.name,
            "seeds": self.seeds,
            "budget": self.budget,
            "scenarios": self.scenarios.iter().map(ToString::to_string).collect::<Vec<_>>(),
            "test_scenario": self.test_scenario.to_string(),
            "monte_carlo": self.monte_carlo,
            "reference": self.reference,
            "config": self.config,
            "optimizers": self.entries.iter().map(|e| json!({
                "table": e.table,
                "effective_config": e.effective_config,
            })).collect::<Vec<_>>(),
        })
    }

    /// The config hash recorded in the leaderboard.
    pub fn config_hash(&self) -> String {
        hash_json(&self.identity())
    }

    /// The key of one run: entry, scenario, seed and every setting shared by all runs.
    pub fn run_key(&self, entry: &Entry, scenario: &ScenarioId, seed: u64) -> String {
        hash_json(&json!({
            "study_version": STUDY_VERSION,
            "env_version": gfsclik_env::ENV_VERSION,
            "fitness_version": gfsclik_env::FITNESS_VERSION,
            "budget": self.budget,
            "test_scenario": self.test_scenario.to_string(),
            "monte_carlo": self.monte_carlo,
            "config": self.config,
            "table": entry.table,
            "effective_config": entry.effective_config,
            "scenario": scenario.to_string(),
            "seed": seed,
        }))
    }

    /// Every run, entry by entry, then scenario, then seed.
    pub fn plan(&self) -> Vec<PlannedRun> {
        let mut runs = Vec::new();
        for entry in &self.entries {
            for scenario in &self.scenarios {
                for &seed in &self.seeds {
                    runs.push(PlannedRun {
                        run_key: self.run_key(entry, scenario, seed),
                        optimizer: entry.id.clone(),
                        kind: entry.kind,
                        scenario: scenario.to_string(),
                        seed,
                    });
                }
            }
        }
        runs
    }
}

fn parse_entry(value: &Value, index: usize, dir: &Path) -> Result<Entry> {
    let what = format!("optimizers[{index}]");
    let Some(table) = value.as_object() else {
        bail!("{what} = {value}: expected a table");
    };
    let id = string(table, "id", &what)?
        .ok_or_else(|| anyhow!("{what} has no `id`: expected a row name such as \"ga\""))?
        .to_string();
    if !id
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
    {
        bail!("`id` = {id:?} in {what}: expected letters, digits, `-`, `_` or `.` only");
    }
    let what = format!("optimizer `{id}`");
    let kind = match string(table, "kind", &what)? {
        Some("plugin") | None => EntryKind::Plugin,
        Some("sb3") => EntryKind::Sb3,
        Some("python") => EntryKind::Python,
        Some(other) => {
            bail!("`kind` = {other:?} in {what}: expected \"plugin\", \"sb3\" or \"python\"")
        }
    };
    let mut table = table.clone();
    table.insert("kind".into(), json!(kind.name()));
    let effective_config = match kind {
        EntryKind::Plugin => {
            check_keys(&table, PLUGIN_KEYS, &what)?;
            let plugin = string(&table, "plugin", &what)?.unwrap_or(&id).to_string();
            table.insert("plugin".into(), json!(plugin));
            let given = table_of(&table, "config", &what)?
                .cloned()
                .map(Value::Object);
            let mut registry = optimizers::registry(&[])?;
            let resolved = registry
                .resolve(&plugin_reference(&plugin, dir))
                .with_context(|| format!("{what}: cannot find plugin `{plugin}`"))?;
            let config =
                optimizers::effective_config(&resolved.default_config_json()?, given.as_ref())?;
            // Let the optimizer reject bad hyperparameters now, not after hours of other runs.
            resolved
                .create(&genome_space()?, 1, &config.to_string())
                .with_context(|| format!("{what}: the optimizer rejects its configuration"))?;
            config
        }
        EntryKind::Python => {
            check_keys(&table, PYTHON_KEYS, &what)?;
            let factory = string(&table, "factory", &what)?.ok_or_else(|| {
                anyhow!("{what} has no `factory`: expected \"module:attribute\", e.g. \"gfsclik.bench.optimizers:PyCma\"")
            })?;
            let ok = factory
                .split_once(':')
                .is_some_and(|(m, a)| !m.is_empty() && !a.is_empty());
            if !ok {
                bail!("`factory` = {factory:?} in {what}: expected \"module:attribute\"");
            }
            Value::Object(
                table_of(&table, "config", &what)?
                    .cloned()
                    .unwrap_or_default(),
            )
        }
        EntryKind::Sb3 => {
            check_keys(&table, SB3_KEYS, &what)?;
            let algorithm = string(&table, "algorithm", &what)?.ok_or_else(|| {
                anyhow!(
                    "{what} has no `algorithm`: expected one of {}",
                    SB3_ALGORITHMS.join(", ")
                )
            })?;
            if !SB3_ALGORITHMS.contains(&algorithm) {
                bail!(
                    "`algorithm` = {algorithm:?} in {what}: expected one of {}",
                    SB3_ALGORITHMS.join(", ")
                );
            }
            let env = string(&table, "env", &what)?.ok_or_else(|| {
                anyhow!(
                    "{what} has no `env`: expected one of {}",
                    SB3_ENVS.join(", ")
                )
            })?;
            if !SB3_ENVS.contains(&env) {
                bail!(
                    "`env` = {env:?} in {what}: expected one of {}",
                    SB3_ENVS.join(", ")
                );
            }
            match (env, table.get("decision_interval_ms")) {
                ("GfsClikSchedule-v0", None) => bail!(
                    "{what} trains on GfsClikSchedule-v0 but has no `decision_interval_ms`: expected the time between the agent's decisions, e.g. 50"
                ),
                ("GfsClikSchedule-v0", Some(v)) => match v.as_f64() {
                    Some(ms) if ms.is_finite() && ms > 0.0 => {}
                    _ => bail!("`decision_interval_ms` = {v} in {what}: expected a positive number of milliseconds"),
                },
                (_, Some(v)) => bail!(
                    "`decision_interval_ms` = {v} in {what}: only GfsClikSchedule-v0 has decisions within an episode (GfsClik-v0 decides once per episode)"
                ),
                (_, None) => {}
            }
            string(&table, "reward", &what)?;
            string(&table, "policy", &what)?;
            Value::Object(
                table_of(&table, "hyperparameters", &what)?
                    .cloned()
                    .unwrap_or_default(),
            )
        }
    };
    Ok(Entry {
        id,
        kind,
        table,
        effective_config,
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

    #[test]
    fn fnv1a64_matches_the_reference_vectors() {
        assert_eq!(fnv1a64(b""), "cbf29ce484222325");
        assert_eq!(fnv1a64(b"a"), "af63dc4c8601ec8c");
        assert_eq!(fnv1a64(b"foobar"), "85944171f73967e8");
    }

    fn study(extra: &str) -> Study {
        let text = format!(
            "seeds = [3, 1]\nbudget = 10\nmonte_carlo = 0\n{extra}\n[[optimizers]]\nid = \"ga\"\n\n[[optimizers]]\nid = \"p\"\nkind = \"python\"\nfactory = \"m:f\"\n"
        );
        let value = serde_json::to_value(toml::from_str::<toml::Value>(&text).unwrap()).unwrap();
        Study::from_value(Path::new("dir/s.toml"), &value).unwrap()
    }

    #[test]
    fn the_plan_and_its_keys() {
        let s = study("");
        assert_eq!(s.name, "s");
        assert_eq!(s.out, Path::new("dir/s-study"));
        assert_eq!(s.reference.as_deref(), Some("ga"));
        let plan = s.plan();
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
        assert_eq!(again.plan()[0].run_key, plan[0].run_key);
        assert_eq!(again.config_hash(), s.config_hash());
        let cfg = study("[config]\nsimulation = { dt_s = 0.002 }");
        assert_ne!(cfg.plan()[0].run_key, plan[0].run_key);
        assert_ne!(cfg.config_hash(), s.config_hash());
        // The GA's effective configuration (its defaults) is part of its entry.
        assert_eq!(s.entries[0].effective_config["population_size"], 20);
    }
}
