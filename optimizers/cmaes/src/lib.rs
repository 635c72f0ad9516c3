//! # gfsclik-cmaes
//!
//! Hansen's standard (µ/µ_w, λ)-CMA-ES ("The CMA Evolution Strategy: A Tutorial", 2016) as an
//! ask/tell [`Optimizer`] over any mixed real/integer [`SearchSpace`]. It **minimises**.
//!
//! ## Algorithm
//!
//! - **Normalized space.** Every variable is mapped affinely onto `[0, 1]`: a real variable
//!   `[lower, upper]` as is, an integer variable `lower..=upper` as `[lower − ½, upper + ½]`
//!   so that every integer owns the same width after rounding. One step size σ then suits
//!   every variable; `sigma0` (0.3) and `tolx` are fractions of the range. The initial mean is
//!   the centre of the box or [`CmaesConfig::initial_mean`].
//! - **Generation.** λ = 4 + ⌊3 ln n⌋ samples x = m + σ B D z (eqs. 38–40); the µ = ⌊λ/2⌋ best
//!   recombine with positive log weights (eq. 49; no active CMA, i.e. no negative weights);
//!   cumulation paths p_σ and p_c with the h_σ stall (eqs. 43, 45); rank-one + rank-µ
//!   covariance update (eq. 47); cumulative step-size adaptation (eq. 44). Every constant is
//!   Table 1 of the tutorial ([`params::StrategyParams`]). B and D are recomputed lazily,
//!   every max(1, ⌊1/(10 n (c₁ + c_µ))⌋) generations (§B.2).
//! - **Bounds: Lamarckian repair.** A sample outside the box is clamped onto it; the host
//!   evaluates the clamped point and the update learns from the same clamped point, its step
//!   clipped in Mahalanobis length to √n + 2n/(n+2) (Hansen 2011, injecting external
//!   solutions). Why: the host owns the fitness, so the penalty methods of §B.5 (which add
//!   `‖x − repair(x)‖²` to f and need its scale) are not available; resampling wastes
//!   evaluations and cannot place the optimum on a bound (common in the genome); mirroring
//!   distorts the landscape near the faces. With repair, the ranking is of the points actually
//!   evaluated and the mean stays inside the box (a convex combination of repaired points).
//! - **Integers.** Sampled continuously like reals; the distribution keeps the continuous,
//!   unrounded value, and only the candidate handed to the host is rounded (by
//!   [`SearchSpace::project`]). There is no σ floor for integer coordinates: if σ shrinks
//!   below the integer resolution the run ends through TolFun on the resulting plateau.
//! - **Termination and restarts** (§B.3): TolFun, TolX, condition number of C, NoEffectAxis,
//!   NoEffectCoord, TolUpSigma ([`Termination`]). With `restarts = 0` (default) the first
//!   termination finishes the optimizer (`ask` returns an empty batch); otherwise it restarts
//!   up to `restarts` times with λ multiplied by `ipop_factor` (2, IPOP-CMA-ES) each time, from
//!   a random mean (or the initial one). `max_generations` caps the total.
//! - **Determinism.** Generation g of restart r draws from a `ChaCha8Rng` keyed by the seed, on
//!   stream `r · 2⁴⁰ + g` (stream `r · 2⁴⁰` draws that restart's random mean); normal variates
//!   by Box–Muller in this crate. No threads, no global state: the same (space, seed, config)
//!   and the same told fitness give bit-identical candidates.
//!
//! ## Developer map
//!
//! | phase | where |
//! |---|---|
//! | configuration, defaults, validation | [`config`] ([`CmaesConfig`]) |
//! | Table 1 constants, weights, eigen interval | [`params`] |
//! | normalization, seeding, ask/tell protocol, restarts, status | this file ([`Cmaes`]) |
//! | sampling + repair (eqs. 38–40) | [`run::Run::sample`] |
//! | selection, mean, paths, C, σ (eqs. 41–47) | [`run::Run::update`] |
//! | eigendecomposition (§B.2) | `run::Run::decompose` |
//! | termination criteria (§B.3) | `run::Run::check_termination` |
//! | quality vs pycma | `tests/quality.rs`, `scripts/pycma_reference.py`, `examples/benchmark.rs` |

pub mod config;
pub mod params;
pub mod run;

use gfsclik_optimizer::{CreateError, Optimizer, SearchSpace};
use nalgebra::DVector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use config::{CmaesConfig, RestartMean, MAX_POPULATION_SIZE};
pub use run::Termination;

use params::{default_population_size, StrategyParams};
use run::{Run, Sample};

gfsclik_optimizer::export_optimizer!(
    Cmaes,
    name = "cmaes",
    description = "CMA-ES (Hansen's tutorial defaults, lambda = 4 + floor(3 ln n), sigma0 = 0.3 of each range) with bound repair and optional IPOP restarts",
    entry_if_feature = "plugin"
);

/// Streams per restart: generation g of restart r uses stream `r · 2⁴⁰ + g`.
const STREAMS_PER_RESTART: u64 = 1 << 40;

/// The CMA-ES optimizer. See the crate docs for the algorithm and [`CmaesConfig`] for options.
#[derive(Debug, Clone)]
pub struct Cmaes {
    space: SearchSpace,
    cfg: CmaesConfig,
    seed: u64,
    /// Normalized u ∈ [0, 1] maps to `offset + u · width` in host coordinates.
    offset: Vec<f64>,
    width: Vec<f64>,
    lambda0: usize,
    run: Run,
    restart: u32,
    total_generations: u64,
    evaluations: u64,
    pending: Option<Vec<Sample>>,
    best_fitness: Option<f64>,
    best_candidate: Option<Vec<f64>>,
    terminations: Vec<Termination>,
    finished: bool,
}

impl Cmaes {
    fn rng(&self, restart: u32, generation: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        // Wrapping: streams stay distinct for the first 2²⁴ restarts of 2⁴⁰ generations each.
        rng.set_stream(
            u64::from(restart)
                .wrapping_mul(STREAMS_PER_RESTART)
                .wrapping_add(generation),
        );
        rng
    }

    fn to_candidate(&self, u: &DVector<f64>) -> Vec<f64> {
        let mut x: Vec<f64> = u
            .iter()
            .zip(self.offset.iter().zip(&self.width))
            .map(|(u, (o, w))| o + u * w)
            .collect();
        self.space.project(&mut x);
        x
    }

    fn population_size_of(&self, restart: u32) -> usize {
        let lambda = self.lambda0 as f64 * self.cfg.ipop_factor.powf(f64::from(restart));
        lambda.round().min(MAX_POPULATION_SIZE as f64) as usize
    }

    fn start_restart(&mut self) {
        self.restart += 1;
        let n = self.space.len();
        let mean = match self.cfg.restart_mean {
            RestartMean::Random => {
                let mut rng = self.rng(self.restart, 0);
                DVector::from_fn(n, |_, _| rng.gen::<f64>())
            }
            RestartMean::Initial => self.initial_mean(),
        };
        let params = StrategyParams::new(n, self.population_size_of(self.restart));
        self.run = Run::new(params, mean, self.cfg.sigma0);
    }

    fn initial_mean(&self) -> DVector<f64> {
        match &self.cfg.initial_mean {
            Some(m) => DVector::from_fn(m.len(), |i, _| {
                ((m[i] - self.offset[i]) / self.width[i]).clamp(0.0, 1.0)
            }),
            None => DVector::from_element(self.space.len(), 0.5),
        }
    }

    /// Restart index of the current run (0 for the first run).
    pub fn restart(&self) -> u32 {
        self.restart
    }

    /// Generations completed in total, over all restarts.
    pub fn generations(&self) -> u64 {
        self.total_generations
    }

    /// Fitness evaluations told so far.
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }

    /// Population size λ of the current run.
    pub fn population_size(&self) -> usize {
        self.run.params.lambda
    }

    /// Current step size σ (normalized units).
    pub fn sigma(&self) -> f64 {
        self.run.sigma
    }

    /// Current mean in host coordinates (projected: integer coordinates rounded).
    pub fn mean(&self) -> Vec<f64> {
        self.to_candidate(&self.run.mean)
    }

    /// Best fitness told so far and its candidate.
    pub fn best(&self) -> Option<(f64, &[f64])> {
        self.best_fitness.zip(self.best_candidate.as_deref())
    }

    /// The termination criterion that ended each completed run, in order.
    pub fn terminations(&self) -> &[Termination] {
        &self.terminations
    }

    /// Whether the optimizer has finished (`ask` returns an empty batch).
    pub fn is_finished(&self) -> bool {
        self.finished
    }
}

impl Optimizer for Cmaes {
    fn new(space: &SearchSpace, seed: u64, config_json: &str) -> Result<Self, CreateError> {
        let cfg = CmaesConfig::from_json(config_json, space)?;
        let n = space.len();
        let (offset, width): (Vec<f64>, Vec<f64>) = space
            .variables()
            .iter()
            .map(|v| {
                if v.is_integer() {
                    (v.lower() - 0.5, v.upper() - v.lower() + 1.0)
                } else {
                    (v.lower(), v.upper() - v.lower())
                }
            })
            .unzip();
        if let Some(i) = width.iter().position(|w| !(w.is_finite() && *w > 0.0)) {
            return Err(CreateError::Other(format!(
                "cmaes: variable {i} has a range that is not a finite positive number"
            )));
        }
        let lambda0 = cfg
            .population_size
            .unwrap_or_else(|| default_population_size(n));
        let params = StrategyParams::new(n, lambda0);
        let placeholder = Run::new(params, DVector::zeros(n), cfg.sigma0);
        let mut me = Self {
            space: space.clone(),
            cfg,
            seed,
            offset,
            width,
            lambda0,
            run: placeholder,
            restart: 0,
            total_generations: 0,
            evaluations: 0,
            pending: None,
            best_fitness: None,
            best_candidate: None,
            terminations: Vec::new(),
            finished: false,
        };
        me.run.mean = me.initial_mean();
        Ok(me)
    }

    fn default_config_json() -> String {
        serde_json::to_string(&CmaesConfig::default()).unwrap_or_else(|_| "{}".to_string())
    }

    fn ask(&mut self) -> Result<Vec<Vec<f64>>, String> {
        if self.finished {
            return Ok(Vec::new());
        }
        if self.pending.is_some() {
            return Err("cmaes: ask called twice without tell in between".to_string());
        }
        if self
            .cfg
            .max_generations
            .is_some_and(|max| self.total_generations >= max)
        {
            self.terminations.push(Termination::MaxGenerations);
            self.finished = true;
            return Ok(Vec::new());
        }
        let mut rng = self.rng(self.restart, self.run.generation + 1);
        let samples = self.run.sample(&mut rng);
        let batch = samples.iter().map(|s| self.to_candidate(&s.x)).collect();
        self.pending = Some(samples);
        Ok(batch)
    }

    fn tell(&mut self, fitness: &[f64]) -> Result<(), String> {
        let Some(samples) = self.pending.take() else {
            return Err("cmaes: tell called without a pending ask".to_string());
        };
        if fitness.len() != samples.len() {
            let msg = format!(
                "cmaes: got {} fitness values, expected {} (one per asked candidate)",
                fitness.len(),
                samples.len()
            );
            self.pending = Some(samples);
            return Err(msg);
        }
        if let Some(i) = fitness.iter().position(|f| !f.is_finite()) {
            let msg = format!(
                "cmaes: fitness {i} is {}, expected a finite number",
                fitness[i]
            );
            self.pending = Some(samples);
            return Err(msg);
        }
        self.evaluations += samples.len() as u64;
        self.total_generations += 1;
        for (f, s) in fitness.iter().zip(&samples) {
            if self.best_fitness.is_none_or(|b| *f < b) {
                self.best_fitness = Some(*f);
                self.best_candidate = Some(self.to_candidate(&s.x));
            }
        }
        if let Some(t) = self.run.update(&samples, fitness, &self.cfg) {
            self.terminations.push(t);
            if self.restart < self.cfg.restarts {
                self.start_restart();
            } else {
                self.finished = true;
            }
        }
        Ok(())
    }

    fn status_json(&self) -> String {
        serde_json::json!({
            "generation": self.total_generations,
            "run_generation": self.run.generation,
            "restart": self.restart,
            "evaluations": self.evaluations,
            "population_size": self.run.params.lambda,
            "sigma": self.run.sigma,
            "best_fitness": self.best_fitness,
            "condition": self.run.axis_ratio(),
            "finished": self.finished,
            "termination": self.terminations.last().map(|t| t.as_str()),
        })
        .to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gfsclik_optimizer::Variable;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| (v - 1.0) * (v - 1.0)).sum()
    }

    fn mixed_space() -> SearchSpace {
        SearchSpace::new(vec![
            Variable::Real {
                lower: -2.0,
                upper: 3.0,
            },
            Variable::Integer { lower: 1, upper: 5 },
            Variable::Integer { lower: 0, upper: 0 },
            Variable::Real {
                lower: 0.0,
                upper: 1e-3,
            },
        ])
        .unwrap()
    }

    #[test]
    fn same_seed_same_batches_other_seed_differs() {
        let space = SearchSpace::uniform_real(5, -5.0, 5.0).unwrap();
        let trace = |seed| {
            let mut opt = Cmaes::new(&space, seed, r#"{"restarts": 2}"#).unwrap();
            let mut all = Vec::new();
            for _ in 0..40 {
                let batch = opt.ask().unwrap();
                let f: Vec<f64> = batch.iter().map(|x| sphere(x)).collect();
                opt.tell(&f).unwrap();
                all.push(batch);
            }
            (all, opt.status_json())
        };
        let (a, sa) = trace(7);
        let (b, sb) = trace(7);
        assert!(a
            .iter()
            .flatten()
            .flatten()
            .zip(b.iter().flatten().flatten())
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(sa, sb);
        let (c, _) = trace(8);
        assert_ne!(a[0], c[0]);
    }

    #[test]
    fn candidates_inside_bounds_and_integral() {
        let space = mixed_space();
        // A large σ₀ pushes many samples outside the box, exercising the repair.
        let mut opt = Cmaes::new(&space, 3, r#"{"sigma0": 1, "restarts": 1}"#).unwrap();
        for _ in 0..60 {
            let batch = opt.ask().unwrap();
            if batch.is_empty() {
                break;
            }
            for x in &batch {
                space.check(x).unwrap();
            }
            // Pull towards the upper corner so the bounds stay active.
            let f: Vec<f64> = batch.iter().map(|x| -x[0] - x[1] - x[3]).collect();
            opt.tell(&f).unwrap();
        }
        let mean = opt.mean();
        space.check(&mean).unwrap();
    }

    #[test]
    fn finishes_cleanly_on_a_flat_function() {
        let space = SearchSpace::uniform_real(4, 0.0, 1.0).unwrap();
        let mut opt = Cmaes::new(&space, 1, "").unwrap();
        let mut generations = 0;
        loop {
            let batch = opt.ask().unwrap();
            if batch.is_empty() {
                break;
            }
            opt.tell(&vec![1.0; batch.len()]).unwrap();
            generations += 1;
            assert!(generations < 1000, "did not stop on a flat function");
        }
        assert_eq!(opt.terminations(), &[Termination::TolFun]);
        assert!(opt.ask().unwrap().is_empty());
        let status: serde_json::Value = serde_json::from_str(&opt.status_json()).unwrap();
        assert_eq!(status["termination"], "tolfun");
        assert_eq!(status["finished"], true);
    }

    #[test]
    fn restarts_happen_double_lambda_and_are_bounded() {
        let space = SearchSpace::uniform_real(3, 0.0, 1.0).unwrap();
        let mut opt = Cmaes::new(&space, 5, r#"{"restarts": 3}"#).unwrap();
        let lambda0 = opt.population_size();
        let mut lambdas = vec![lambda0];
        loop {
            let batch = opt.ask().unwrap();
            if batch.is_empty() {
                break;
            }
            opt.tell(&vec![0.0; batch.len()]).unwrap();
            if opt.population_size() != *lambdas.last().unwrap() {
                lambdas.push(opt.population_size());
            }
            assert!(opt.generations() < 10_000);
        }
        assert_eq!(opt.restart(), 3);
        assert_eq!(opt.terminations().len(), 4);
        assert_eq!(
            lambdas,
            vec![lambda0, 2 * lambda0, 4 * lambda0, 8 * lambda0]
        );
    }

    #[test]
    fn max_generations_finishes() {
        let space = SearchSpace::uniform_real(3, 0.0, 1.0).unwrap();
        let mut opt = Cmaes::new(&space, 5, r#"{"max_generations": 4, "restarts": 9}"#).unwrap();
        for _ in 0..4 {
            let batch = opt.ask().unwrap();
            assert!(!batch.is_empty());
            let f: Vec<f64> = batch.iter().map(|x| sphere(x)).collect();
            opt.tell(&f).unwrap();
        }
        assert!(opt.ask().unwrap().is_empty());
        assert_eq!(opt.terminations(), &[Termination::MaxGenerations]);
        assert_eq!(opt.evaluations(), 4 * opt.population_size() as u64);
    }

    #[test]
    fn protocol_errors() {
        let space = SearchSpace::uniform_real(2, 0.0, 1.0).unwrap();
        let mut opt = Cmaes::new(&space, 0, "").unwrap();
        assert!(opt.tell(&[1.0]).is_err());
        let batch = opt.ask().unwrap();
        assert!(opt.ask().is_err());
        assert!(opt.tell(&[1.0]).is_err());
        let mut f = vec![1.0; batch.len()];
        f[1] = f64::NAN;
        assert!(opt.tell(&f).unwrap_err().contains("fitness 1"));
        // The batch is still pending after a rejected tell.
        opt.tell(&vec![1.0; batch.len()]).unwrap();
    }

    /// A genome-shaped space (12 reals, 50 integers in 1..=5): valid candidates throughout, and
    /// a separable quadratic whose optimum has integral integer coordinates: some candidate
    /// gets every integer right early, while the reals keep converging.
    #[test]
    fn genome_like_mixed_space() {
        let mut vars = vec![
            Variable::Real {
                lower: -1.0,
                upper: 1.0
            };
            12
        ];
        vars.extend(vec![Variable::Integer { lower: 1, upper: 5 }; 50]);
        let space = SearchSpace::new(vars).unwrap();
        let target: Vec<f64> = (0..62)
            .map(|i| if i < 12 { 0.25 } else { (1 + i % 5) as f64 })
            .collect();
        let f = |x: &[f64]| -> f64 { x.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum() };
        let mut opt = Cmaes::new(&space, 11, r#"{"max_generations": 400}"#).unwrap();
        let mut integers_solved_at = None;
        loop {
            let batch = opt.ask().unwrap();
            if batch.is_empty() {
                break;
            }
            for x in &batch {
                space.check(x).unwrap();
                let integer_error: f64 = x[12..]
                    .iter()
                    .zip(&target[12..])
                    .map(|(a, b)| (a - b).abs())
                    .sum();
                if integer_error < 0.5 && integers_solved_at.is_none() {
                    integers_solved_at = Some(opt.generations());
                }
            }
            let fitness: Vec<f64> = batch.iter().map(|x| f(x)).collect();
            opt.tell(&fitness).unwrap();
        }
        let (best, _) = opt.best().unwrap();
        // Measured (seed 11): every integer right from generation 71, f ≈ 7e-5 at 400.
        assert!(
            integers_solved_at.is_some_and(|g| g < 150),
            "{integers_solved_at:?}"
        );
        assert!(best < 1e-3, "best {best}");
    }

    /// The exported C table drives the very same optimizer: same batches, bit for bit.
    #[test]
    fn vtable_matches_the_rust_type() {
        let space = mixed_space();
        let plugin = gfsclik_optimizer::Plugin::bundled(super::optimizer_vtable()).unwrap();
        assert_eq!(plugin.name(), "cmaes");
        let config = r#"{"max_generations": 6}"#;
        let mut via_abi = plugin.create(&space, 4, config).unwrap();
        let mut direct = Cmaes::new(&space, 4, config).unwrap();
        let bits = |batch: &[Vec<f64>]| -> Vec<Vec<u64>> {
            batch
                .iter()
                .map(|x| x.iter().map(|g| g.to_bits()).collect())
                .collect()
        };
        loop {
            let a = via_abi.ask().unwrap();
            let b = direct.ask().unwrap();
            assert_eq!(bits(&a), bits(&b));
            if a.is_empty() {
                break;
            }
            let fitness: Vec<f64> = a.iter().map(|x| sphere(x)).collect();
            via_abi.tell(&fitness).unwrap();
            direct.tell(&fitness).unwrap();
        }
        let status = via_abi.status_json().unwrap();
        assert_eq!(status["generation"], 6);
        assert_eq!(status["termination"], "max_generations");
        let err = plugin.create(&space, 0, r#"{"sigma0": 2}"#).unwrap_err();
        assert!(err.to_string().contains("`sigma0` = 2"), "{err}");
    }

    #[test]
    fn initial_mean_and_default_config() {
        let space = mixed_space();
        let json = Cmaes::default_config_json();
        assert!(Cmaes::new(&space, 0, &json).is_ok());
        let opt = Cmaes::new(&space, 0, r#"{"initial_mean": [2.5, 4.2, 0, 1e-3]}"#).unwrap();
        let expected = [2.5, 4.0, 0.0, 1e-3];
        assert!(opt
            .mean()
            .iter()
            .zip(expected)
            .all(|(m, e)| (m - e).abs() < 1e-12));
        assert!(matches!(
            Cmaes::new(&space, 0, r#"{"initial_mean": [9, 1, 0, 0]}"#),
            Err(CreateError::Config(_))
        ));
    }
}
