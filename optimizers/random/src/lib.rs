//! # gfsclik-random
//!
//! Uniform random search: the floor every gfsclik optimizer has to beat on the same budget.
//!
//! ## Algorithm
//!
//! Every [`ask`](Optimizer::ask) returns `batch_size` candidates drawn independently and
//! uniformly in the [`SearchSpace`]: real variables uniform in `[lower, upper]`, integer
//! variables uniform in `lower..=upper` (each integer equally likely). Told fitness values only
//! update the statistics; they never influence the draws. The search never finishes by itself:
//! the host's evaluation budget stops it.
//!
//! Determinism: batch `b` (0, 1, 2, …) is drawn from stream `b` of a ChaCha8 generator seeded
//! with the run seed, so candidates depend on the seed and the batch index only.
//!
//! ## Developer map
//!
//! Everything lives in this file: [`RandomConfig`] (parsing, validation), `sample_candidate`
//! (the uniform draw), [`RandomSearch`] (the ask/tell state and `status_json`).
//!
//! ```
//! use gfsclik_optimizer::{Optimizer, SearchSpace, Variable};
//! use gfsclik_random::RandomSearch;
//!
//! let space = SearchSpace::new(vec![Variable::Integer { lower: 1, upper: 5 }]).unwrap();
//! let mut search = RandomSearch::new(&space, 7, r#"{"batch_size": 4}"#).unwrap();
//! let batch = search.ask().unwrap();
//! assert_eq!(batch.len(), 4);
//! search.tell(&[3.0, 1.0, 2.0, 5.0]).unwrap();
//! assert_eq!(search.best().unwrap().1, 1.0);
//! ```

use gfsclik_optimizer::{CreateError, Optimizer, SearchSpace, Variable};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Hyperparameters of random search. A missing field takes its default, an unknown field is an
/// error.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomConfig {
    /// Candidates per `ask`. Default 20 (the GA's population size, so the two log comparable
    /// batches). Valid: 1..=[`gfsclik_optimizer::MAX_BATCH`] (65 536).
    pub batch_size: usize,
}

impl Default for RandomConfig {
    fn default() -> Self {
        Self { batch_size: 20 }
    }
}

impl RandomConfig {
    /// Parse a JSON configuration (empty string: all defaults) and validate it.
    ///
    /// # Errors
    /// [`CreateError::Config`] naming the offending field, its value and the valid range.
    pub fn from_json(config_json: &str) -> Result<Self, CreateError> {
        let config: Self = gfsclik_optimizer::parse_config(config_json).map_err(|e| match e {
            // serde_json's type errors do not name the field; there is only one.
            CreateError::Config(m) if !m.contains("field") => {
                CreateError::Config(format!("field `batch_size`: {m}"))
            }
            other => other,
        })?;
        config.validate().map_err(CreateError::Config)?;
        Ok(config)
    }

    /// Check every field against its documented range.
    ///
    /// # Errors
    /// A message naming the field, its value and the valid range.
    pub fn validate(&self) -> Result<(), String> {
        gfsclik_optimizer::limits::check_count(
            "batch_size",
            self.batch_size,
            1,
            gfsclik_optimizer::MAX_BATCH,
        )?;
        Ok(())
    }
}

/// A candidate drawn uniformly in the space.
fn sample_candidate<R: Rng>(space: &SearchSpace, rng: &mut R) -> Vec<f64> {
    space
        .variables()
        .iter()
        .map(|v| match *v {
            Variable::Real { lower, upper } => rng.gen_range(lower..=upper).clamp(lower, upper),
            Variable::Integer { lower, upper } => rng.gen_range(lower..=upper) as f64,
        })
        .collect()
}

/// Uniform random search over a [`SearchSpace`]; see the crate docs.
#[derive(Debug, Clone)]
pub struct RandomSearch {
    space: SearchSpace,
    config: RandomConfig,
    seed: u64,
    /// Batches told so far; the next batch draws from this stream.
    batches: u64,
    pending: Option<Vec<Vec<f64>>>,
    best: Option<(Vec<f64>, f64)>,
    evaluations: u64,
}

impl RandomSearch {
    /// The configuration in use.
    pub fn config(&self) -> &RandomConfig {
        &self.config
    }

    /// The best candidate told so far and its fitness (the earliest one on ties).
    pub fn best(&self) -> Option<(&[f64], f64)> {
        self.best.as_ref().map(|(x, f)| (x.as_slice(), *f))
    }

    /// Batches told so far.
    pub fn batches(&self) -> u64 {
        self.batches
    }
}

impl Optimizer for RandomSearch {
    fn new(space: &SearchSpace, seed: u64, config_json: &str) -> Result<Self, CreateError> {
        Ok(Self {
            space: space.clone(),
            config: RandomConfig::from_json(config_json)?,
            seed,
            batches: 0,
            pending: None,
            best: None,
            evaluations: 0,
        })
    }

    fn default_config_json() -> String {
        serde_json::to_string(&RandomConfig::default()).expect("RandomConfig serializes to JSON")
    }

    fn ask(&mut self) -> Result<Vec<Vec<f64>>, String> {
        if let Some(pending) = &self.pending {
            return Err(format!(
                "ask called while the batch of {} candidates awaits tell",
                pending.len()
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(self.batches);
        let batch: Vec<Vec<f64>> = (0..self.config.batch_size)
            .map(|_| sample_candidate(&self.space, &mut rng))
            .collect();
        self.pending = Some(batch.clone());
        Ok(batch)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), String> {
        let Some(batch) = self.pending.take() else {
            return Err("tell called without a pending ask".to_string());
        };
        let problem = if fitness.len() != batch.len() {
            Some(format!(
                "tell got {} fitness values, expected {} (one per candidate of the last ask)",
                fitness.len(),
                batch.len()
            ))
        } else {
            fitness
                .iter()
                .enumerate()
                .find(|(_, f)| !f.is_finite())
                .map(|(i, f)| format!("fitness {i} = {f} is invalid: expected a finite number"))
        };
        if let Some(message) = problem {
            self.pending = Some(batch);
            return Err(message);
        }
        for (x, &f) in batch.into_iter().zip(fitness) {
            if self.best.as_ref().is_none_or(|(_, b)| f < *b) {
                self.best = Some((x, f));
            }
        }
        self.batches += 1;
        self.evaluations += fitness.len() as u64;
        Ok(())
    }

    /// `{"batches", "evaluations", "best_fitness"}`: batches and candidates told so far and the
    /// best fitness seen (`null` before the first tell).
    fn status_json(&self) -> String {
        serde_json::json!({
            "batches": self.batches,
            "evaluations": self.evaluations,
            "best_fitness": self.best.as_ref().map(|(_, f)| *f),
        })
        .to_string()
    }
}

gfsclik_optimizer::export_optimizer!(
    RandomSearch,
    name = "random",
    description = "Uniform random search in the bounds, batches of 20; never stops by itself",
    entry_if_feature = "plugin"
);

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> SearchSpace {
        SearchSpace::new(vec![
            Variable::Real {
                lower: -2.0,
                upper: 0.5,
            },
            Variable::Integer { lower: 1, upper: 5 },
            Variable::Integer { lower: 7, upper: 7 },
            Variable::Real {
                lower: 0.0,
                upper: 1e-12,
            },
        ])
        .unwrap()
    }

    fn bits(batch: &[Vec<f64>]) -> Vec<Vec<u64>> {
        batch
            .iter()
            .map(|x| x.iter().map(|g| g.to_bits()).collect())
            .collect()
    }

    /// The first `n` batches, telling the first coordinate as fitness.
    fn batches(seed: u64, config: &str, n: usize) -> Vec<Vec<Vec<u64>>> {
        let mut search = RandomSearch::new(&space(), seed, config).unwrap();
        (0..n)
            .map(|_| {
                let batch = search.ask().unwrap();
                let fitness: Vec<f64> = batch.iter().map(|x| x[0]).collect();
                search.tell(&fitness).unwrap();
                bits(&batch)
            })
            .collect()
    }

    #[test]
    fn candidates_are_in_bounds_and_integral_and_cover_the_integers() {
        let space = space();
        let mut search = RandomSearch::new(&space, 1, "").unwrap();
        let mut seen = [false; 5];
        for _ in 0..50 {
            let batch = search.ask().unwrap();
            for x in &batch {
                space.check(x).unwrap();
                seen[x[1] as usize - 1] = true;
            }
            search.tell(&vec![0.0; batch.len()]).unwrap();
        }
        assert!(seen.iter().all(|&s| s), "{seen:?}");
        assert_eq!(search.batches(), 50);
    }

    #[test]
    fn batch_size_is_honoured_and_it_never_finishes() {
        let b = batches(2, r#"{"batch_size": 3}"#, 200);
        assert!(b.iter().all(|batch| batch.len() == 3));
        assert_eq!(batches(2, "", 1)[0].len(), 20);
    }

    #[test]
    fn deterministic_per_seed() {
        assert_eq!(batches(3, "", 5), batches(3, "", 5));
        let other = batches(4, "", 5);
        assert_ne!(batches(3, "", 5)[0], other[0]);
        // Successive batches are different streams.
        let b = batches(3, "", 2);
        assert_ne!(b[0], b[1]);
    }

    #[test]
    fn best_and_status_track_the_minimum() {
        let mut search = RandomSearch::new(&space(), 5, r#"{"batch_size": 2}"#).unwrap();
        let status: serde_json::Value = serde_json::from_str(&search.status_json()).unwrap();
        assert!(status["best_fitness"].is_null());
        let first = search.ask().unwrap();
        search.tell(&[4.0, 2.0]).unwrap();
        search.ask().unwrap();
        search.tell(&[3.0, 2.0]).unwrap();
        let (x, f) = search.best().unwrap();
        assert_eq!(bits(&[x.to_vec()]), bits(&first[1..]));
        assert!((f - 2.0).abs() < f64::EPSILON);
        let status: serde_json::Value = serde_json::from_str(&search.status_json()).unwrap();
        assert_eq!(status["batches"], 2);
        assert_eq!(status["evaluations"], 4);
        assert_eq!(status["best_fitness"], 2.0);
    }

    #[test]
    fn protocol_errors_keep_the_pending_batch() {
        let mut search = RandomSearch::new(&space(), 6, r#"{"batch_size": 2}"#).unwrap();
        assert!(search
            .tell(&[1.0])
            .unwrap_err()
            .contains("without a pending ask"));
        search.ask().unwrap();
        assert!(search.ask().unwrap_err().contains("awaits tell"));
        assert!(search.tell(&[1.0]).unwrap_err().contains("expected 2"));
        assert!(search
            .tell(&[1.0, f64::INFINITY])
            .unwrap_err()
            .contains("fitness 1 = inf"));
        search.tell(&[1.0, 2.0]).unwrap();
    }

    #[test]
    fn config_errors_name_the_field_and_range() {
        let error = |json: &str| match RandomSearch::new(&space(), 0, json) {
            Err(CreateError::Config(m)) => m,
            other => panic!("expected a config error for {json}, got {other:?}"),
        };
        let m = error(r#"{"batch_size": 0}"#);
        assert!(
            m.contains("batch_size = 0") && m.contains("1..=65536"),
            "{m}"
        );
        assert!(error(r#"{"batch_size": -3}"#).contains("batch_size"));
        assert!(error(r#"{"batch_size": "x"}"#).contains("batch_size"));
        assert!(error(r#"{"batchsize": 3}"#).contains("batchsize"));
        assert_eq!(
            RandomConfig::from_json(&RandomSearch::default_config_json()).unwrap(),
            RandomConfig::default()
        );
    }

    /// The exported C table drives the very same search: same batches, bit for bit.
    #[test]
    fn vtable_matches_the_rust_type() {
        let plugin = gfsclik_optimizer::Plugin::bundled(optimizer_vtable()).unwrap();
        assert_eq!(plugin.name(), "random");
        let mut via_abi = plugin.create(&space(), 11, "").unwrap();
        let mut direct = RandomSearch::new(&space(), 11, "").unwrap();
        for _ in 0..3 {
            let a = via_abi.ask().unwrap();
            let b = direct.ask().unwrap();
            assert_eq!(bits(&a), bits(&b));
            let fitness: Vec<f64> = a.iter().map(|x| x[1]).collect();
            via_abi.tell(&fitness).unwrap();
            direct.tell(&fitness).unwrap();
        }
        let err = plugin
            .create(&space(), 0, r#"{"batch_size": 0}"#)
            .unwrap_err();
        assert!(err.to_string().contains("batch_size = 0"), "{err}");
    }
}
