//! Benchmark tasks: a training set of scenario instances, a held-out set, and the fitness over a
//! set — the mean over its instances of each episode's J (eq. 15), so one evaluation of a genome
//! on an N-instance set costs N closed-loop episodes.
//!
//! | task             | training set                       | held-out set                      |
//! |------------------|------------------------------------|-----------------------------------|
//! | `paper`          | `train`                            | `test` + `mc:0` … `mc:{count−1}`   |
//! | `paths`          | N trajectories (default 16)        | 200 other trajectories + `test`   |
//! | `paths-accurate` | as `paths`, Δ_P also when RMSE > rmse_ratio × plain CLIK's RMSE    ||
//! | `payload`        | as `paths`, each with an unknown payload and link-mass errors      ||
//!
//! The generated sets (every task but `paper`) draw their trajectories from the Monte Carlo
//! family ([`crate::scenario::MonteCarloConfig`]) with their own ChaCha8 streams: instance i of
//! set c is stream `c·2³² + i` of a generator seeded with [`TasksConfig::seed`], and every
//! (task, split) has its own c ≥ 1, so no two sets share a stream, and the Monte Carlo
//! trajectories (seed `monte_carlo.seed`, streams below 2³²) are never drawn again. An instance
//! does not depend on how many others are drawn, nor in what order, nor on the thread count.
//!
//! A benchmark whose baseline fails on its instances mostly measures unavoidable penalties (34 of
//! the paper's 200 `mc:i` make plain CLIK leave a joint limit), so a generated instance is kept
//! only when plain CLIK (the hand-tuned gains) incurs no penalty on it; otherwise the next
//! candidate of the same stream is drawn, up to [`TasksConfig::max_attempts`] per instance.
//! [`TaskSet::attempts`] counts the candidates, so the rejection rate is measured, not assumed.

use crate::config::Config;
use crate::control::{ConstantScheduler, FuzzyScheduler};
use crate::episode::{self, EpisodeResult, EpisodeSummary, PreparedScenario};
use crate::error::{check_range, fmt_num, EnvError, Result};
use crate::genome::Genome;
use crate::limits::check_count;
use crate::scenario::{self, PlantMismatch, Scenario, ScenarioId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Most instances a generated set may have (each costs one plain-CLIK episode to generate and
/// one episode per evaluation; 10⁴ keeps a set's prepared references under ~2 GB).
pub const MAX_SET_INSTANCES: usize = 10_000;
/// Most candidates drawn per instance before the generator gives up.
pub const MAX_ATTEMPTS: usize = 10_000;

/// The benchmark tasks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TaskName {
    /// The paper's protocol: train on `train`; held-out = `test` and the Monte Carlo trajectories.
    Paper,
    /// Generated trajectories: a training set and a disjoint held-out set.
    Paths,
    /// As [`TaskName::Paths`], with a relative accuracy limit per instance.
    PathsAccurate,
    /// As [`TaskName::Paths`], with a payload and link-mass errors the controller does not know.
    Payload,
}

impl TaskName {
    /// Every task, in the order they are listed.
    pub const ALL: [TaskName; 4] = [
        TaskName::Paper,
        TaskName::Paths,
        TaskName::PathsAccurate,
        TaskName::Payload,
    ];

    /// The task's name as written in configs and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Paths => "paths",
            Self::PathsAccurate => "paths-accurate",
            Self::Payload => "payload",
        }
    }

    /// One line on what the task measures.
    pub fn description(self) -> &'static str {
        match self {
            Self::Paper => "the paper's protocol: train on `train`, held out: `test` and the Monte Carlo trajectories",
            Self::Paths => "generated trajectories: train on N of them, held out: 200 others and `test`",
            Self::PathsAccurate => "as `paths`, but Δ_P also applies when an episode's RMSE exceeds rmse_ratio × plain CLIK's on the same instance",
            Self::Payload => "as `paths`, each instance with an unknown payload and link-mass errors in the plant (the controller keeps the nominal model)",
        }
    }

    /// The stream code of a generated set (distinct for every task and split, ≥ 1).
    fn stream_code(self, split: Split) -> u64 {
        let base = match self {
            Self::Paper => 0,
            Self::Paths => 1,
            Self::PathsAccurate => 2,
            Self::Payload => 3,
        };
        2 * base + u64::from(split == Split::Heldout) - 1
    }
}

const TASK_FORMS: &str = "`paper`, `paths`, `paths-accurate` or `payload`";

impl FromStr for TaskName {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.as_str() == s)
            .ok_or_else(|| EnvError::InvalidParameter {
                name: "task".into(),
                value: format!("`{s}`"),
                expected: TASK_FORMS.into(),
            })
    }
}

impl fmt::Display for TaskName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for TaskName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for TaskName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The two sets of a task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// What an optimizer trains on.
    Train,
    /// What its solution is scored on.
    Heldout,
}

impl Split {
    /// `train` or `heldout`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Heldout => "heldout",
        }
    }
}

impl FromStr for Split {
    type Err = EnvError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "train" => Ok(Self::Train),
            "heldout" => Ok(Self::Heldout),
            _ => Err(EnvError::InvalidParameter {
                name: "split".into(),
                value: format!("`{s}`"),
                expected: "`train` or `heldout`".into(),
            }),
        }
    }
}

impl fmt::Display for Split {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Sizes of a generated task's two sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SetSizes {
    /// Instances in the training set (default 16).
    pub train_count: usize,
    /// Generated instances in the held-out set (default 200; the paper's `test` is added).
    pub heldout_count: usize,
}

impl Default for SetSizes {
    fn default() -> Self {
        Self {
            train_count: 16,
            heldout_count: 200,
        }
    }
}

impl SetSizes {
    fn validate(&self, prefix: &str) -> Result<()> {
        for (key, n) in [
            ("train_count", self.train_count),
            ("heldout_count", self.heldout_count),
        ] {
            check_count(&format!("tasks.{prefix}.{key}"), n, 1, MAX_SET_INSTANCES)?;
        }
        Ok(())
    }
}

/// The `paths` task.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PathsTask {
    /// Set sizes.
    #[serde(flatten)]
    pub sizes: SetSizes,
}

/// The `paths-accurate` task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccurateTask {
    /// Set sizes.
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// Δ_P applies when an episode's RMSE exceeds this × plain CLIK's RMSE on the instance
    /// (default 1.0: at least as accurate as plain CLIK).
    pub rmse_ratio: f64,
}

impl Default for AccurateTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            rmse_ratio: 1.0,
        }
    }
}

/// The `payload` task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PayloadTask {
    /// Set sizes.
    #[serde(flatten)]
    pub sizes: SetSizes,
    /// Range of the unknown end-effector payload, drawn uniformly per instance (kg; default
    /// [0, 0.5]).
    #[serde(deserialize_with = "crate::limits::strict_array")]
    pub payload_kg: [f64; 2],
    /// Each true link mass is the model's × a factor drawn uniformly in [1 − e, 1 + e]
    /// (default e = 0.1: ±10 %).
    pub mass_error: f64,
}

impl Default for PayloadTask {
    fn default() -> Self {
        Self {
            sizes: SetSizes::default(),
            payload_kg: [0.0, 0.5],
            mass_error: 0.1,
        }
    }
}

/// Every task's parameters (the `[tasks]` section of a config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TasksConfig {
    /// Seed of the generated sets' streams (default 2025).
    pub seed: u64,
    /// Candidates drawn per instance before the generator gives up (default 100).
    pub max_attempts: usize,
    /// The `paths` task.
    pub paths: PathsTask,
    /// The `paths-accurate` task.
    #[serde(rename = "paths-accurate")]
    pub paths_accurate: AccurateTask,
    /// The `payload` task.
    pub payload: PayloadTask,
}

impl Default for TasksConfig {
    fn default() -> Self {
        Self {
            seed: 2025,
            max_attempts: 100,
            paths: PathsTask::default(),
            paths_accurate: AccurateTask::default(),
            payload: PayloadTask::default(),
        }
    }
}

impl TasksConfig {
    /// Checks every field; the error names the offending one.
    pub fn validate(&self) -> Result<()> {
        if self.seed > i64::MAX as u64 {
            return Err(EnvError::InvalidParameter {
                name: "tasks.seed".into(),
                value: self.seed.to_string(),
                expected: format!("an integer in 0..={}", i64::MAX),
            });
        }
        check_count("tasks.max_attempts", self.max_attempts, 1, MAX_ATTEMPTS)?;
        self.paths.sizes.validate("paths")?;
        self.paths_accurate.sizes.validate("paths-accurate")?;
        let r = self.paths_accurate.rmse_ratio;
        if !(r.is_finite() && r > 0.0 && r <= 100.0) {
            return Err(EnvError::InvalidParameter {
                name: "tasks.paths-accurate.rmse_ratio".into(),
                value: fmt_num(r),
                expected: "a finite ratio in (0, 100]".into(),
            });
        }
        self.payload.sizes.validate("payload")?;
        let [lo, hi] = self.payload.payload_kg;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi && hi <= 100.0) {
            return Err(EnvError::InvalidParameter {
                name: "tasks.payload.payload_kg".into(),
                value: format!("[{}, {}]", fmt_num(lo), fmt_num(hi)),
                expected: "[min, max] in kg with 0 ≤ min ≤ max ≤ 100".into(),
            });
        }
        check_range(
            "tasks.payload.mass_error",
            self.payload.mass_error,
            0.0,
            0.9,
        )?;
        Ok(())
    }

    /// The set sizes of a generated task (`None` for `paper`, whose sets are fixed).
    pub fn sizes(&self, task: TaskName) -> Option<SetSizes> {
        match task {
            TaskName::Paper => None,
            TaskName::Paths => Some(self.paths.sizes),
            TaskName::PathsAccurate => Some(self.paths_accurate.sizes),
            TaskName::Payload => Some(self.payload.sizes),
        }
    }
}

/// What defines a task's instances under a config: hashing its JSON identifies the task in
/// records (a change of any field here changes the instances or their fitness).
#[derive(Debug, Clone, Serialize)]
pub struct TaskDefinition {
    /// The task.
    pub task: TaskName,
    /// Instances of (train, held-out).
    pub counts: [usize; 2],
    /// The config sections the instances and their fitness depend on.
    pub config: Config,
}

/// The number of instances of a task's split under `cfg`.
pub fn instance_count(cfg: &Config, task: TaskName, split: Split) -> usize {
    match (task, cfg.tasks.sizes(task), split) {
        (TaskName::Paper, _, Split::Train) => 1,
        (TaskName::Paper, _, Split::Heldout) => 1 + cfg.monte_carlo.count,
        (_, Some(s), Split::Train) => s.train_count,
        (_, Some(s), Split::Heldout) => s.heldout_count + 1,
        (_, None, _) => unreachable!("every generated task has set sizes"),
    }
}

/// The scenario ids of split `split` of `task` under `cfg`, in set order (what
/// [`TaskSet::build`] builds; their names are the instances' names, without building them).
pub fn ids(cfg: &Config, task: TaskName, split: Split) -> Vec<ScenarioId> {
    match (task, split) {
        (TaskName::Paper, Split::Train) => vec![ScenarioId::Train],
        (TaskName::Paper, Split::Heldout) => std::iter::once(ScenarioId::Test)
            .chain((0..cfg.monte_carlo.count).map(ScenarioId::MonteCarlo))
            .collect(),
        _ => (0..instance_count(cfg, task, split))
            .map(|index| ScenarioId::Instance { task, split, index })
            .collect(),
    }
}

/// The definition of `task` under `cfg` (for hashing into records).
pub fn definition(cfg: &Config, task: TaskName) -> TaskDefinition {
    TaskDefinition {
        task,
        counts: [
            instance_count(cfg, task, Split::Train),
            instance_count(cfg, task, Split::Heldout),
        ],
        config: cfg.clone(),
    }
}

/// One instance of a set: the prepared scenario and what plain CLIK does on it.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The scenario, prepared under the set's config.
    pub prepared: PreparedScenario,
    /// Plain CLIK's episode on it (the baseline of every ratio and win count).
    pub clik: EpisodeSummary,
}

/// A set of instances, built under one config.
#[derive(Debug, Clone)]
pub struct TaskSet {
    /// The task.
    pub task: TaskName,
    /// Which of its sets.
    pub split: Split,
    /// The instances, in order.
    pub instances: Vec<Instance>,
    /// Candidates drawn to generate the set (= instances when none was rejected; the fixed
    /// scenarios of `paper` and `test` count once).
    pub attempts: usize,
    gain_scale: f64,
}

impl TaskSet {
    /// Builds split `split` of `task` under `cfg` (in parallel; the result does not depend on
    /// the thread count).
    pub fn build(cfg: &Config, task: TaskName, split: Split) -> Result<Self> {
        cfg.validate()?;
        Self::from_ids(cfg, task, split, &ids(cfg, task, split))
    }

    /// A set of the scenarios `ids` (in order), as `split` of `task`: how a study lays out the
    /// `paper` task with its own training and testing scenarios and Monte Carlo count.
    pub fn from_ids(
        cfg: &Config,
        task: TaskName,
        split: Split,
        ids: &[ScenarioId],
    ) -> Result<Self> {
        cfg.validate()?;
        let built = ids
            .par_iter()
            .map(|id| match id {
                ScenarioId::Instance { task, split, index } => generate(cfg, *task, *split, *index),
                _ => Ok((baseline(cfg, &id.build(cfg)?)?, 1)),
            })
            .collect::<Result<Vec<_>>>()?;
        let attempts = built.iter().map(|(_, a)| a).sum();
        Ok(Self {
            task,
            split,
            instances: built.into_iter().map(|(i, _)| i).collect(),
            attempts,
            gain_scale: cfg.scheduler.gain_scale,
        })
    }

    /// The instances' names (each a [`ScenarioId`] that builds the instance again).
    pub fn names(&self) -> Vec<String> {
        self.instances
            .iter()
            .map(|i| i.prepared.scenario().name.clone())
            .collect()
    }

    /// Number of instances.
    pub fn len(&self) -> usize {
        self.instances.len()
    }

    /// Whether the set is empty (never, for a built set).
    pub fn is_empty(&self) -> bool {
        self.instances.is_empty()
    }

    /// Every instance's episode under the fuzzy schedule of `genome`, in order, in parallel.
    pub fn run_genome(&self, genome: &Genome, record_trace: bool) -> Vec<EpisodeResult> {
        self.instances
            .par_iter()
            .map(|inst| {
                let mut s = FuzzyScheduler::new(genome.clone(), self.gain_scale);
                episode::run(&inst.prepared, &mut s, record_trace)
            })
            .collect()
    }

    /// The set fitness of every genome, in order ([`set_fitness`] over the instances).
    pub fn fitness_of(&self, genomes: &[Genome]) -> Vec<f64> {
        set_fitness(
            self.len(),
            |i| &self.instances[i].prepared,
            genomes,
            self.gain_scale,
        )
    }

    /// Plain CLIK's set fitness.
    pub fn clik_fitness(&self) -> f64 {
        mean(
            &self
                .instances
                .iter()
                .map(|i| i.clik.fitness)
                .collect::<Vec<_>>(),
        )
    }
}

/// The set fitness of every genome on the `n` instances `prepared(0)` … `prepared(n − 1)`, in
/// genome order: the mean over the instances of each episode's J. Every (genome, instance)
/// episode runs in parallel; the sums are taken in instance order, so the values do not depend
/// on the thread count. (`n` ≥ 1; a one-instance set is the fitness of one scenario.)
pub fn set_fitness<'a>(
    n: usize,
    prepared: impl Fn(usize) -> &'a PreparedScenario + Sync,
    genomes: &[Genome],
    gain_scale: f64,
) -> Vec<f64> {
    let js: Vec<f64> = (0..genomes.len() * n)
        .into_par_iter()
        .map(|k| {
            let mut s = FuzzyScheduler::new(genomes[k / n].clone(), gain_scale);
            episode::run(prepared(k % n), &mut s, false).fitness
        })
        .collect();
    js.chunks(n.max(1)).map(mean).collect()
}

/// The set fitness: the mean of the per-instance J, summed in order.
pub fn mean(js: &[f64]) -> f64 {
    js.iter().sum::<f64>() / js.len() as f64
}

fn baseline(cfg: &Config, scenario: &Scenario) -> Result<Instance> {
    let prepared = PreparedScenario::new(cfg, scenario)?;
    let clik = episode::run(&prepared, &mut ConstantScheduler, false).summary();
    Ok(Instance { prepared, clik })
}

/// The scenario of instance `index` of split `split` of a generated task (named
/// `<task>/<split>:<index>`); the last instance of a held-out set (index = `heldout_count`) is
/// the paper's testing scenario, under the task's rules.
pub fn instance(cfg: &Config, task: TaskName, split: Split, index: usize) -> Result<Scenario> {
    Ok(generate(cfg, task, split, index)?
        .0
        .prepared
        .scenario()
        .clone())
}

/// Instance `index` of a generated set, with the number of candidates drawn for it.
fn generate(cfg: &Config, task: TaskName, split: Split, index: usize) -> Result<(Instance, usize)> {
    let name = format!("{task}/{split}:{index}");
    let count = instance_count(cfg, task, split);
    if task == TaskName::Paper || index >= count {
        return Err(EnvError::UnknownScenario {
            name,
            expected: match task {
                TaskName::Paper => {
                    "the `paper` task's instances are `train`, `test` and `mc:<index>`".into()
                }
                _ => format!("an index in 0..{count} (`gfsclik tasks` lists the sets)"),
            },
        });
    }
    cfg.tasks.validate()?;
    let rules = |mut scenario: Scenario| -> Result<Instance> {
        if task == TaskName::PathsAccurate {
            let clik = baseline(cfg, &scenario)?.clik;
            scenario.rmse_limit_m = Some(cfg.tasks.paths_accurate.rmse_ratio * clik.rmse);
        }
        baseline(cfg, &scenario)
    };
    if split == Split::Heldout && index == count - 1 {
        let mut test = scenario::testing();
        test.name = name;
        return Ok((rules(test)?, 1));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.tasks.seed);
    rng.set_stream((task.stream_code(split) << 32) | index as u64);
    for attempt in 1..=cfg.tasks.max_attempts {
        let mut scenario = scenario::draw(&cfg.arm, &cfg.monte_carlo, &mut rng, name.clone())?;
        if task == TaskName::Payload {
            let p = &cfg.tasks.payload;
            let e = p.mass_error;
            scenario.plant = PlantMismatch {
                payload_kg: rng.gen_range(p.payload_kg[0]..=p.payload_kg[1]),
                mass_scale: [0; 3].map(|_| rng.gen_range(1.0 - e..=1.0 + e)),
            };
        }
        let inst = baseline(cfg, &scenario)?;
        if inst.clik.joint_limit_violated || inst.clik.tracking_limit_exceeded {
            continue;
        }
        if task == TaskName::PathsAccurate {
            scenario.rmse_limit_m = Some(cfg.tasks.paths_accurate.rmse_ratio * inst.clik.rmse);
            return Ok((baseline(cfg, &scenario)?, attempt));
        }
        return Ok((inst, attempt));
    }
    Err(EnvError::InvalidParameter {
        name: format!("tasks (instance {name})"),
        value: format!("{} candidates", cfg.tasks.max_attempts),
        expected: "settings under which plain CLIK keeps every limit on some candidate (raise tasks.max_attempts or widen monte_carlo's ranges)".into(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp, clippy::type_complexity)]
    use super::*;

    fn small() -> Config {
        let mut cfg = Config::default();
        cfg.tasks.paths.sizes = SetSizes {
            train_count: 4,
            heldout_count: 5,
        };
        cfg.tasks.paths_accurate.sizes = cfg.tasks.paths.sizes;
        cfg.tasks.payload.sizes = cfg.tasks.paths.sizes;
        cfg.monte_carlo.count = 3;
        cfg
    }

    fn waypoints(set: &TaskSet) -> Vec<Vec<[f64; 2]>> {
        set.instances
            .iter()
            .map(|i| i.prepared.scenario().trajectory.waypoints_m.clone())
            .collect()
    }

    #[test]
    fn names_parse_print_and_refuse() {
        for t in TaskName::ALL {
            assert_eq!(t.as_str().parse::<TaskName>().unwrap(), t);
        }
        let err = "path".parse::<TaskName>().unwrap_err().to_string();
        assert!(
            err.contains("`path`") && err.contains("paths-accurate"),
            "{err}"
        );
        assert!("test".parse::<Split>().is_err());
    }

    #[test]
    fn sets_are_seeded_disjoint_and_baseline_clean() {
        let cfg = small();
        let mut seen: Vec<Vec<[f64; 2]>> = Vec::new();
        for task in [TaskName::Paths, TaskName::PathsAccurate, TaskName::Payload] {
            for split in [Split::Train, Split::Heldout] {
                let a = TaskSet::build(&cfg, task, split).unwrap();
                let b = TaskSet::build(&cfg, task, split).unwrap();
                assert_eq!(waypoints(&a), waypoints(&b), "{task}/{split} is not seeded");
                assert_eq!(a.len(), instance_count(&cfg, task, split));
                assert!(a.attempts >= a.len());
                for inst in &a.instances {
                    // Plain CLIK keeps every limit on every generated instance.
                    let c = inst.clik;
                    assert!(
                        !c.joint_limit_violated && !c.tracking_limit_exceeded,
                        "{task}/{split}"
                    );
                    if !inst
                        .prepared
                        .scenario()
                        .name
                        .ends_with(&format!(":{}", a.len() - 1))
                        || split == Split::Train
                    {
                        seen.push(inst.prepared.scenario().trajectory.waypoints_m.clone());
                    }
                }
            }
        }
        let paper = TaskSet::build(&cfg, TaskName::Paper, Split::Heldout).unwrap();
        seen.extend(waypoints(&paper));
        let n = seen.len();
        seen.sort_by(|x, y| x.partial_cmp(y).unwrap());
        seen.dedup();
        assert_eq!(seen.len(), n, "two sets share an instance");
        let other = Config {
            tasks: TasksConfig {
                seed: 7,
                ..cfg.tasks.clone()
            },
            ..cfg.clone()
        };
        assert_ne!(
            waypoints(&TaskSet::build(&cfg, TaskName::Paths, Split::Train).unwrap()),
            waypoints(&TaskSet::build(&other, TaskName::Paths, Split::Train).unwrap())
        );
    }

    #[test]
    fn instance_names_build_the_instances_again() {
        let cfg = small();
        for task in [TaskName::PathsAccurate, TaskName::Payload] {
            let set = TaskSet::build(&cfg, task, Split::Heldout).unwrap();
            for inst in &set.instances {
                let s = inst.prepared.scenario();
                let id: ScenarioId = s.name.parse().unwrap();
                assert_eq!(&id.build(&cfg).unwrap(), s);
            }
            // The last held-out instance is the paper's testing path under the task's rules.
            let last = set.instances.last().unwrap().prepared.scenario();
            assert_eq!(last.trajectory, scenario::testing().trajectory);
            assert_eq!(last.rmse_limit_m.is_some(), task == TaskName::PathsAccurate);
        }
        let err = "paths/train:4".parse::<ScenarioId>().unwrap().build(&cfg);
        assert!(err.unwrap_err().to_string().contains("0..4"));
    }

    #[test]
    fn paper_sets_are_the_papers_scenarios() {
        let cfg = small();
        let train = TaskSet::build(&cfg, TaskName::Paper, Split::Train).unwrap();
        assert_eq!(train.len(), 1);
        assert_eq!(train.instances[0].prepared.scenario().name, "train");
        let held = TaskSet::build(&cfg, TaskName::Paper, Split::Heldout).unwrap();
        let names: Vec<_> = held
            .instances
            .iter()
            .map(|i| i.prepared.scenario().name.clone())
            .collect();
        assert_eq!(names, ["test", "mc:0", "mc:1", "mc:2"]);
    }

    #[test]
    fn set_fitness_is_the_mean_of_single_episodes_for_any_thread_count() {
        let cfg = small();
        let set = TaskSet::build(&cfg, TaskName::Payload, Split::Train).unwrap();
        let genomes: Vec<Genome> = (0..3)
            .map(|k| {
                let x: Vec<f64> = (0..crate::genome::GENOME_LEN)
                    .map(|i| ((i * 7 + k * 13) % 11) as f64 / 5.0 - 1.0)
                    .collect();
                Genome::from_raw(&crate::genome::decode_normalized(&x).unwrap()).unwrap()
            })
            .collect();
        let by_threads: Vec<Vec<f64>> = [1, 2, 4]
            .iter()
            .map(|&n| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
                    .install(|| set.fitness_of(&genomes))
            })
            .collect();
        assert!(by_threads.iter().all(|v| v == &by_threads[0]));
        for (g, j) in genomes.iter().zip(&by_threads[0]) {
            let single: Vec<f64> = set
                .instances
                .iter()
                .map(|inst| {
                    let mut s = FuzzyScheduler::new(g.clone(), cfg.scheduler.gain_scale);
                    episode::run(&inst.prepared, &mut s, false).fitness
                })
                .collect();
            assert_eq!(j.to_bits(), mean(&single).to_bits());
            assert_eq!(
                set.run_genome(g, false)
                    .iter()
                    .map(|r| r.fitness)
                    .collect::<Vec<_>>(),
                single
            );
        }
        let neutral = set.fitness_of(&[Genome::neutral()])[0];
        assert!((neutral - set.clik_fitness()).abs() <= 1e-9 * neutral);
    }

    #[test]
    fn relative_rmse_limit_fires_only_above_the_limit() {
        let cfg = Config::default();
        let mut scenario = scenario::training();
        let clik = baseline(&cfg, &scenario).unwrap().clik;
        // Low gains track worse than plain CLIK: over a limit at plain CLIK's RMSE, under a
        // limit far above it.
        for (limit, fires) in [(clik.rmse, true), (clik.rmse * 100.0, false)] {
            scenario.rmse_limit_m = Some(limit);
            let prepared = PreparedScenario::new(&cfg, &scenario).unwrap();
            let mut s = crate::control::ExternalScheduler::new(2.0);
            s.set(0.25, 1.0).unwrap();
            let r = episode::run(&prepared, &mut s, false);
            assert_eq!(
                r.rmse_limit_exceeded, fires,
                "limit {limit}, rmse {}",
                r.rmse
            );
            assert_eq!(r.penalties.position > 0.0, fires);
            assert_eq!(r.summary().tracking_limit_exceeded, fires);
            // Plain CLIK on its own limit is not penalized (the limit is inclusive).
            let c = episode::run(&prepared, &mut ConstantScheduler, false);
            assert!(!c.rmse_limit_exceeded && c.penalties.total() == 0.0);
        }
    }

    #[test]
    fn payload_mismatch_is_in_the_plant_only() {
        let cfg = small();
        let set = TaskSet::build(&cfg, TaskName::Payload, Split::Train).unwrap();
        for inst in &set.instances {
            let s = inst.prepared.scenario();
            let plant = inst.prepared.plant();
            assert!(s.plant.payload_kg >= 0.0 && s.plant.payload_kg <= 0.5);
            assert!(s.plant.mass_scale.iter().all(|m| (0.9..=1.1).contains(m)));
            assert_ne!(plant.masses_kg, cfg.arm.masses_kg, "the plant is the model");
        }
        // The controller keeps the nominal model: with the same reference, the torques of the
        // first step are those of the nominal scenario, the motion that follows is not.
        let inst = &set.instances[0];
        let mut nominal = inst.prepared.scenario().clone();
        nominal.plant = PlantMismatch::default();
        let nominal = PreparedScenario::new(&cfg, &nominal).unwrap();
        let a = episode::run(&inst.prepared, &mut ConstantScheduler, true);
        let b = episode::run(&nominal, &mut ConstantScheduler, true);
        let (ta, tb) = (a.trace.unwrap(), b.trace.unwrap());
        assert_eq!(ta[0].tau, tb[0].tau);
        assert_ne!(ta[1].q, tb[1].q);
    }

    #[test]
    fn bad_task_settings_are_refused_with_the_value() {
        let cases: Vec<(Box<dyn Fn(&mut TasksConfig)>, &str, &str)> = vec![
            (
                Box::new(|t| t.paths.sizes.train_count = 0),
                "tasks.paths.train_count",
                "0",
            ),
            (
                Box::new(|t| t.payload.sizes.heldout_count = MAX_SET_INSTANCES + 1),
                "tasks.payload.heldout_count",
                "10001",
            ),
            (
                Box::new(|t| t.payload.payload_kg = [0.5, 0.1]),
                "payload_kg",
                "[0.5, 0.1]",
            ),
            (
                Box::new(|t| t.payload.payload_kg = [-0.1, 0.1]),
                "payload_kg",
                "-0.1",
            ),
            (
                Box::new(|t| t.paths_accurate.rmse_ratio = 0.0),
                "rmse_ratio",
                "0",
            ),
            (
                Box::new(|t| t.paths_accurate.rmse_ratio = -1.0),
                "rmse_ratio",
                "-1",
            ),
            (
                Box::new(|t| t.paths_accurate.rmse_ratio = f64::NAN),
                "rmse_ratio",
                "NaN",
            ),
            (
                Box::new(|t| t.payload.mass_error = 1.5),
                "mass_error",
                "1.5",
            ),
            (Box::new(|t| t.max_attempts = 0), "max_attempts", "0"),
        ];
        for (edit, name, value) in cases {
            let mut cfg = Config::default();
            edit(&mut cfg.tasks);
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains(name) && err.contains(value), "{err}");
        }
    }

    #[test]
    fn the_payload_range_takes_exactly_two_values() {
        for bad in ["[0.1]", "[0.0, 0.1, 0.2]"] {
            let text = format!(r#"{{"payload": {{"payload_kg": {bad}}}}}"#);
            let err = serde_json::from_str::<TasksConfig>(&text)
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("invalid length") && err.contains("expected an array of length 2"),
                "{bad}: {err}"
            );
        }
        let ok: TasksConfig =
            serde_json::from_str(r#"{"payload": {"payload_kg": [0.1, 0.2]}}"#).unwrap();
        assert_eq!(ok.payload.payload_kg, [0.1, 0.2]);
    }
}
