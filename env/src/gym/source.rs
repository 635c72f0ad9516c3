//! Where each reset of an env takes its scenario from: [`ScenarioSource`], the one cache of
//! built task sets ([`SharedSets`]), and the picker both envs draw through.

use crate::config::Config;
use crate::episode::PreparedScenario;
use crate::error::Result;
use crate::scenario::{monte_carlo, MonteCarloConfig, Scenario, ScenarioId};
use crate::task::{Split, TaskName, TaskSet};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// Where each reset takes its scenario from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioSource {
    /// Always the same scenario.
    Fixed(ScenarioId),
    /// A fresh Monte Carlo scenario per reset, drawn with a generator seed taken from the
    /// environment's RNG (so not one of the 200 evaluation trajectories, except by chance).
    RandomMonteCarlo,
    /// An instance of a benchmark task's set per reset, its index drawn uniformly from the
    /// environment's RNG (the set is built once, when the environment is: [`TaskSet::build`]).
    Task(TaskName, Split),
}

/// How many task sets a [`SharedSets`] made by [`SharedSets::new`] keeps (a held-out set of
/// 201 instances holds ~40 MB of prepared references).
pub const MAX_SHARED_SETS: usize = 8;

/// The one cache of built task sets (a set costs one plain-CLIK episode per instance, more with
/// rejections, to build): the sub-envs of a vector env share one per task, an env keeps the
/// sets its per-reset overrides ask for, and the Python module keeps the sets its calls build.
///
/// Sets are keyed by the config they were built under (its JSON text, so a hit means settings
/// equal to the bit), the task and the split. At most `capacity` sets are kept, the least
/// recently used dropped first; an env holds its own set, so dropping it from the cache never takes it from
/// the env. Clones share one cache, which may be used from several threads: a set is built
/// outside the lock, so two threads may both build one (identically) and the first kept wins.
#[derive(Debug, Clone)]
pub struct SharedSets {
    inner: Arc<Mutex<Kept>>,
}

#[derive(Debug)]
struct Kept {
    capacity: usize,
    /// (config JSON, set), the least recently used first.
    sets: VecDeque<(String, Arc<TaskSet>)>,
}

impl Default for SharedSets {
    fn default() -> Self {
        Self::new()
    }
}

impl SharedSets {
    /// An empty cache keeping up to [`MAX_SHARED_SETS`] sets.
    pub fn new() -> Self {
        Self::with_capacity(MAX_SHARED_SETS)
    }

    /// An empty cache keeping up to `capacity` sets (at least 1).
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            inner: Arc::new(Mutex::new(Kept {
                capacity: capacity.max(1),
                sets: VecDeque::new(),
            })),
        }
    }

    /// Builds, once each, the set of every [`ScenarioSource::Task`] among `sources`, under
    /// `cfg`, into a cache large enough to keep them all.
    pub fn for_sources(cfg: &Config, sources: &[ScenarioSource]) -> Result<Self> {
        let mut tasks: Vec<(TaskName, Split)> = Vec::new();
        for source in sources {
            if let ScenarioSource::Task(task, split) = *source {
                if !tasks.contains(&(task, split)) {
                    tasks.push((task, split));
                }
            }
        }
        let shared = Self::with_capacity(tasks.len().max(MAX_SHARED_SETS));
        for (task, split) in tasks {
            shared.get_or_build(cfg, task, split)?;
        }
        Ok(shared)
    }

    /// The set of `task`'s split `split` built under `cfg`, if kept.
    pub fn get(&self, cfg: &Config, task: TaskName, split: Split) -> Option<Arc<TaskSet>> {
        let key = config_key(cfg)?;
        self.find(&key, task, split)
    }

    /// The set of `task`'s split `split` under `cfg`: the kept one, else built
    /// ([`TaskSet::build`]) and kept.
    pub fn get_or_build(&self, cfg: &Config, task: TaskName, split: Split) -> Result<Arc<TaskSet>> {
        self.get_or_build_until(cfg, task, split, &AtomicBool::new(false))
    }

    /// [`get_or_build`](Self::get_or_build) whose build can be stopped by raising `stop`
    /// ([`TaskSet::build_until`]: [`EnvError::Stopped`](crate::EnvError::Stopped), nothing
    /// kept).
    pub fn get_or_build_until(
        &self,
        cfg: &Config,
        task: TaskName,
        split: Split,
        stop: &AtomicBool,
    ) -> Result<Arc<TaskSet>> {
        // A config that cannot be written as JSON (none can) would only bypass the cache.
        let key = config_key(cfg);
        if let Some(set) = key.as_deref().and_then(|k| self.find(k, task, split)) {
            return Ok(set);
        }
        let set = Arc::new(TaskSet::build_until(cfg, task, split, stop)?);
        let Some(key) = key else {
            return Ok(set);
        };
        let mut kept = self.lock();
        if let Some((_, first)) = kept
            .sets
            .iter()
            .find(|(k, s)| s.task == task && s.split == split && *k == key)
        {
            return Ok(Arc::clone(first));
        }
        while kept.sets.len() >= kept.capacity {
            kept.sets.pop_front();
        }
        kept.sets.push_back((key, Arc::clone(&set)));
        Ok(set)
    }

    /// How many sets are kept.
    pub fn len(&self) -> usize {
        self.lock().sets.len()
    }

    /// Whether no set is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The kept set, moved to the back of the queue (the most recently used).
    fn find(&self, key: &str, task: TaskName, split: Split) -> Option<Arc<TaskSet>> {
        let mut kept = self.lock();
        let i = kept
            .sets
            .iter()
            .position(|(k, s)| s.task == task && s.split == split && k == key)?;
        let entry = kept.sets.remove(i)?;
        let set = Arc::clone(&entry.1);
        kept.sets.push_back(entry);
        Some(set)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Kept> {
        // A panic while holding the lock cannot leave the queue half-updated (one push or pop).
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// The key of the sets built under `cfg`: its JSON text.
fn config_key(cfg: &Config) -> Option<String> {
    serde_json::to_string(cfg).ok()
}

/// The position of the scenario `id` in `set` (the instance's own prepared scenario is then
/// reused instead of being generated again).
fn position_in(set: &TaskSet, id: ScenarioId) -> Option<usize> {
    match id {
        ScenarioId::Instance { task, split, index } => {
            (task == set.task && split == set.split && index < set.len()).then_some(index)
        }
        _ if set.task == TaskName::Paper => {
            let name = id.to_string();
            set.instances
                .iter()
                .position(|i| i.prepared.scenario().name == name)
        }
        _ => None,
    }
}

/// How a source is written in errors: a scenario id, `random` or `task <task>/<split>`.
pub(super) fn describe_source(source: ScenarioSource) -> String {
    match source {
        ScenarioSource::Fixed(id) => format!("{:?}", id.to_string()),
        ScenarioSource::RandomMonteCarlo => "\"random\"".into(),
        ScenarioSource::Task(task, split) => format!("task {task}/{split}"),
    }
}

/// Draws each reset's prepared scenario from an env's source (or a one-reset override), on the
/// env's seeded stream; shared by both envs.
pub(super) struct ScenarioPicker {
    cfg: Config,
    source: ScenarioSource,
    rng: ChaCha8Rng,
    fixed: Option<PreparedScenario>,
    /// The set of a [`ScenarioSource::Task`] source.
    pub(super) set: Option<Arc<TaskSet>>,
    /// The last fixed scenario asked for by a per-reset override, kept to skip re-preparing it.
    override_cache: Option<(ScenarioId, PreparedScenario)>,
    /// Where the env's own set came from, and where the sets of per-reset overrides are kept.
    sets: SharedSets,
}

impl ScenarioPicker {
    pub(super) fn new(cfg: Config, source: ScenarioSource, shared: &SharedSets) -> Result<Self> {
        cfg.validate()?;
        let (fixed, set) = match source {
            ScenarioSource::Fixed(id) => {
                let scenario = id.build(&cfg)?;
                (Some(PreparedScenario::new(&cfg, &scenario)?), None)
            }
            ScenarioSource::RandomMonteCarlo => (None, None),
            ScenarioSource::Task(task, split) => {
                (None, Some(shared.get_or_build(&cfg, task, split)?))
            }
        };
        Ok(Self {
            cfg,
            source,
            rng: ChaCha8Rng::seed_from_u64(0),
            fixed,
            set,
            override_cache: None,
            sets: shared.clone(),
        })
    }

    /// The set of `task`'s split `split`: the env's own, or the cache's (built for an
    /// override if need be).
    fn task_set(&mut self, task: TaskName, split: Split) -> Result<Arc<TaskSet>> {
        match &self.set {
            Some(set) if set.task == task && set.split == split => Ok(Arc::clone(set)),
            _ => self.sets.get_or_build(&self.cfg, task, split),
        }
    }

    /// The next episode's scenario: from `source` when given (this reset only), else from the
    /// environment's own source. The seed, when given, reseeds the stream first; only random
    /// Monte Carlo scenarios and task instances draw from it. A fixed scenario that is an
    /// instance of the env's own set is that instance (not generated again).
    pub(super) fn next(
        &mut self,
        seed: Option<u64>,
        source: Option<ScenarioSource>,
    ) -> Result<PreparedScenario> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        let source = source.unwrap_or(self.source);
        match (source, &self.fixed) {
            (ScenarioSource::Fixed(_), Some(p)) if self.source == source => Ok(p.clone()),
            (ScenarioSource::Fixed(id), _) => {
                if let Some(set) = &self.set {
                    if let Some(i) = position_in(set, id) {
                        return Ok(set.instances[i].prepared.clone());
                    }
                }
                if let Some((cached, p)) = &self.override_cache {
                    if *cached == id {
                        return Ok(p.clone());
                    }
                }
                let scenario = id.build(&self.cfg)?;
                let p = PreparedScenario::new(&self.cfg, &scenario)?;
                self.override_cache = Some((id, p.clone()));
                Ok(p)
            }
            (ScenarioSource::RandomMonteCarlo, _) => {
                let mc = MonteCarloConfig {
                    // 63 bits: seeds stay writable as TOML integers.
                    seed: self.rng.next_u64() >> 1,
                    ..self.cfg.monte_carlo.clone()
                };
                let scenario = monte_carlo(&self.cfg.arm, &mc, 0)?;
                let scenario = Scenario {
                    name: format!("mc-seed:{}", mc.seed),
                    ..scenario
                };
                PreparedScenario::new(&self.cfg, &scenario)
            }
            (ScenarioSource::Task(task, split), _) => {
                let set = self.task_set(task, split)?;
                // Drawn as a u64, so the index does not depend on the platform's usize.
                let index = self.rng.gen_range(0..set.len() as u64) as usize;
                Ok(set.instances[index].prepared.clone())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::genome::Genome;
    use crate::gym::observation::clip_observation;
    use crate::gym::testing::small_tasks;
    use crate::gym::{
        scenario_observation, GenomeEnv, RewardTransform, ScheduleEnv, ScheduleEnvConfig,
    };

    #[test]
    fn reset_can_override_the_scenario_for_one_episode() {
        let cfg = Config::default();
        let mut env = GenomeEnv::new(
            cfg.clone(),
            ScenarioSource::Fixed(ScenarioId::Train),
            RewardTransform::NegJ,
        )
        .unwrap();
        env.reset_from(None, Some(ScenarioSource::Fixed(ScenarioId::Test)))
            .unwrap();
        assert_eq!(env.scenario().unwrap().name, "test");
        env.reset(None).unwrap();
        assert_eq!(env.scenario().unwrap().name, "train");
        // A random override draws from the seeded stream like a random env.
        let mut random =
            GenomeEnv::new(cfg, ScenarioSource::RandomMonteCarlo, RewardTransform::NegJ).unwrap();
        let a = random.reset(Some(5)).unwrap();
        let b = env
            .reset_from(Some(5), Some(ScenarioSource::RandomMonteCarlo))
            .unwrap();
        assert_eq!(a, b);
        assert!(env
            .reset_from(
                None,
                Some(ScenarioSource::Fixed(ScenarioId::MonteCarlo(999)))
            )
            .is_err());
    }

    /// The instance names of `n` resets (the first with `seed`).
    fn draws(env: &mut GenomeEnv, seed: u64, n: usize) -> Vec<String> {
        (0..n)
            .map(|k| {
                env.reset((k == 0).then_some(seed)).unwrap();
                env.scenario().unwrap().name.clone()
            })
            .collect()
    }

    #[test]
    fn task_envs_draw_seeded_instances_of_their_set() {
        let cfg = small_tasks();
        let source = ScenarioSource::Task(TaskName::Paths, Split::Train);
        let mut env = GenomeEnv::new(cfg.clone(), source, RewardTransform::NegJ).unwrap();
        let set = TaskSet::build(&cfg, TaskName::Paths, Split::Train).unwrap();
        assert_eq!(env.task_set().unwrap().names(), set.names());
        let a = draws(&mut env, 3, 40);
        // Same seed, same sequence; the draw is the uniform index of the env's ChaCha8 stream.
        assert_eq!(draws(&mut env, 3, 40), a);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let expected: Vec<String> = (0..40)
            .map(|_| format!("paths/train:{}", rng.gen_range(0..5u64)))
            .collect();
        assert_eq!(a, expected);
        assert_ne!(draws(&mut env, 4, 40), a);
        // Every instance drawn is the set's own (prepared alike), and 40 draws reach all five.
        let mut seen = std::collections::BTreeSet::new();
        for name in &a {
            env.reset_from(None, Some(ScenarioSource::Fixed(name.parse().unwrap())))
                .unwrap();
            let i: usize = name.rsplit(':').next().unwrap().parse().unwrap();
            assert_eq!(
                env.scenario().unwrap(),
                set.instances[i].prepared.scenario()
            );
            seen.insert(i);
        }
        assert_eq!(seen.len(), 5);
        // The observation describes the instance drawn.
        let obs = env.reset(Some(3)).unwrap();
        let first: usize = a[0].rsplit(':').next().unwrap().parse().unwrap();
        let mut want = scenario_observation(&set.instances[first].prepared);
        clip_observation(&mut want, env.observation_bounds());
        assert_eq!(obs, want);
        // A step runs the episode on that instance: J as the set's own episode.
        let (_, out) = env.step(&Genome::neutral().to_normalized()).unwrap();
        assert_eq!(out.info.scenario, a[0]);
        assert_eq!(
            out.info.fitness.to_bits(),
            set.run_genome(&Genome::neutral(), false)[first]
                .fitness
                .to_bits()
        );
    }

    #[test]
    fn task_envs_take_overrides_and_the_paper_task() {
        let cfg = small_tasks();
        let mut env = ScheduleEnv::new(
            cfg.clone(),
            ScenarioSource::Task(TaskName::Paper, Split::Heldout),
            ScheduleEnvConfig::default(),
        )
        .unwrap();
        assert_eq!(
            env.task_set().unwrap().names(),
            ["test", "mc:0", "mc:1", "mc:2"]
        );
        for _ in 0..10 {
            env.reset(None).unwrap();
            let name = env.scenario().unwrap().name.clone();
            assert!(
                ["test", "mc:0", "mc:1", "mc:2"].contains(&name.as_str()),
                "{name}"
            );
        }
        // A task override for one episode, then the env's own set again.
        env.reset_from(
            Some(1),
            Some(ScenarioSource::Task(TaskName::Payload, Split::Heldout)),
        )
        .unwrap();
        assert!(env.scenario().unwrap().name.starts_with("payload/heldout:"));
        env.reset_from(None, Some(ScenarioSource::Fixed(ScenarioId::MonteCarlo(1))))
            .unwrap();
        assert_eq!(env.scenario().unwrap().name, "mc:1");
        env.reset(None).unwrap();
        assert!(!env.scenario().unwrap().name.starts_with("payload"));
        // Bad settings are refused when the env is built, naming the value.
        let mut bad = cfg;
        bad.tasks.paths.sizes.train_count = 0;
        let err = GenomeEnv::new(
            bad,
            ScenarioSource::Task(TaskName::Paths, Split::Train),
            RewardTransform::NegJ,
        )
        .err()
        .unwrap()
        .to_string();
        assert!(
            err.contains("tasks.paths.train_count") && err.contains('0'),
            "{err}"
        );
    }

    #[test]
    fn shared_sets_key_by_config_drop_the_least_recently_used_and_are_shared_by_clones() {
        let cfg = small_tasks();
        let mut other = cfg.clone();
        other.tasks.paths.sizes.train_count = 2;
        let paths = (TaskName::Paths, Split::Train);
        let sets = SharedSets::with_capacity(2);
        assert!(sets.is_empty() && sets.get(&cfg, paths.0, paths.1).is_none());
        let a = sets.get_or_build(&cfg, paths.0, paths.1).unwrap();
        assert!(Arc::ptr_eq(
            &a,
            &sets.get_or_build(&cfg, paths.0, paths.1).unwrap()
        ));
        // Another config is another set, even of the same task and split.
        assert!(sets.get(&other, paths.0, paths.1).is_none());
        let b = sets.get_or_build(&other, paths.0, paths.1).unwrap();
        assert_eq!((a.len(), b.len()), (5, 2));
        // A clone is the same cache; a third set drops the least recently used, `b` (`a` was
        // used after it was built).
        assert!(Arc::ptr_eq(&a, &sets.get(&cfg, paths.0, paths.1).unwrap()));
        let clone = sets.clone();
        let c = clone
            .get_or_build(&cfg, TaskName::Paper, Split::Heldout)
            .unwrap();
        assert_eq!(sets.len(), 2);
        assert!(sets.get(&other, paths.0, paths.1).is_none());
        assert!(Arc::ptr_eq(
            &c,
            &sets.get(&cfg, TaskName::Paper, Split::Heldout).unwrap()
        ));
        // A stopped build is an error and keeps nothing.
        let stop = AtomicBool::new(true);
        let err = sets.get_or_build_until(&cfg, TaskName::Payload, Split::Train, &stop);
        assert!(matches!(err, Err(crate::EnvError::Stopped)), "{err:?}");
        assert!(sets.get(&cfg, TaskName::Payload, Split::Train).is_none());
        // An env takes its set from the cache and keeps the sets of its overrides there.
        let mut env = GenomeEnv::with_sets(
            cfg.clone(),
            ScenarioSource::Task(TaskName::Paper, Split::Heldout),
            RewardTransform::NegJ,
            &sets,
        )
        .unwrap();
        assert!(std::ptr::eq(env.task_set().unwrap(), &*c));
        env.reset_from(Some(1), Some(ScenarioSource::Task(paths.0, paths.1)))
            .unwrap();
        assert!(Arc::ptr_eq(&a, &sets.get(&cfg, paths.0, paths.1).unwrap()));
        assert!(env.scenario().unwrap().name.starts_with("paths/train:"));
    }
}
