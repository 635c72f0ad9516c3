//! A complete gfsclik optimizer plugin: a (1+λ) hill climber, the worked example of
//! `docs/PLUGINS.md`.
//!
//! Each generation mutates the current parent λ times with Gaussian steps of
//! `step × (upper − lower)` per coordinate, projects the offspring into the space (integer
//! variables rounded) and keeps the best offspring if it is at least as good as the parent. The
//! first ask evaluates the parent alone, drawn uniformly from the space.
//!
//! Build it as a loadable library and run it:
//!
//! ```sh
//! cargo build -p gfsclik-optimizer --example hill_climb
//! echo '{"lambda": 16, "step": 0.05}' > hill.json
//! gfsclik train --optimizer target/debug/examples/libhill_climb.so \
//!     --optimizer-config hill.json --out runs/hill
//! ```

use gfsclik_optimizer::{parse_config, CreateError, Optimizer, SearchSpace};
use serde::{Deserialize, Serialize};

/// Hyperparameters, as JSON: `{"lambda": 8, "step": 0.1}`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HillClimbConfig {
    /// Offspring per generation, 1..=100000.
    pub lambda: usize,
    /// Mutation standard deviation as a fraction of each variable's range, in (0, 1].
    pub step: f64,
}

impl Default for HillClimbConfig {
    fn default() -> Self {
        Self {
            lambda: 8,
            step: 0.1,
        }
    }
}

impl HillClimbConfig {
    fn validate(&self) -> Result<(), CreateError> {
        if !(1..=100_000).contains(&self.lambda) {
            return Err(CreateError::Config(format!(
                "field `lambda` = {} is out of range: expected an integer in 1..=100000",
                self.lambda
            )));
        }
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 1.0) {
            return Err(CreateError::Config(format!(
                "field `step` = {} is out of range: expected a number in (0, 1]",
                self.step
            )));
        }
        Ok(())
    }
}

/// splitmix64 (Steele, Lea & Flood 2014): tiny, seedable, good enough for mutations. The API
/// crate does not depend on `rand`, and a plugin needs no more than this.
#[derive(Debug, Clone)]
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) with 53 random bits.
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller; one of the pair is discarded for simplicity).
    fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // in (0, 1]: ln is finite
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The (1+λ) hill climber.
#[derive(Debug, Clone)]
pub struct HillClimb {
    space: SearchSpace,
    config: HillClimbConfig,
    rng: SplitMix64,
    parent: Vec<f64>,
    /// Fitness of `parent`; `None` until the first tell.
    parent_fitness: Option<f64>,
    /// The last batch asked, kept to pick the winner at tell.
    offspring: Vec<Vec<f64>>,
    generation: u64,
}

impl Optimizer for HillClimb {
    fn new(space: &SearchSpace, seed: u64, config_json: &str) -> Result<Self, CreateError> {
        let config: HillClimbConfig = parse_config(config_json)?;
        config.validate()?;
        let mut rng = SplitMix64(seed);
        let mut parent: Vec<f64> = space
            .variables()
            .iter()
            .map(|v| v.lower() + rng.uniform() * (v.upper() - v.lower()))
            .collect();
        space.project(&mut parent);
        Ok(Self {
            space: space.clone(),
            config,
            rng,
            parent,
            parent_fitness: None,
            offspring: Vec::new(),
            generation: 0,
        })
    }

    fn default_config_json() -> String {
        serde_json::to_string(&HillClimbConfig::default()).unwrap_or_else(|_| "{}".into())
    }

    fn ask(&mut self) -> Result<Vec<Vec<f64>>, String> {
        self.offspring = if self.parent_fitness.is_none() {
            vec![self.parent.clone()]
        } else {
            (0..self.config.lambda)
                .map(|_| {
                    let mut child: Vec<f64> = self
                        .parent
                        .iter()
                        .zip(self.space.variables())
                        .map(|(x, v)| {
                            x + self.config.step * (v.upper() - v.lower()) * self.rng.normal()
                        })
                        .collect();
                    self.space.project(&mut child);
                    child
                })
                .collect()
        };
        Ok(self.offspring.clone())
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), String> {
        if fitness.len() != self.offspring.len() {
            return Err(format!(
                "got {} fitness values, expected {}",
                fitness.len(),
                self.offspring.len()
            ));
        }
        let best = fitness
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .map(|(i, f)| (i, *f));
        if let Some((i, f)) = best {
            if self.parent_fitness.is_none_or(|parent| f <= parent) {
                self.parent = self.offspring[i].clone();
                self.parent_fitness = Some(f);
            }
        }
        self.generation += 1;
        Ok(())
    }

    fn status_json(&self) -> String {
        serde_json::json!({
            "generation": self.generation,
            "best_fitness": self.parent_fitness,
            "lambda": self.config.lambda,
        })
        .to_string()
    }
}

gfsclik_optimizer::export_optimizer!(
    HillClimb,
    name = "hill_climb",
    description = "(1+λ) hill climber with Gaussian mutations (example plugin)"
);
