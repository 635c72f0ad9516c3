//! [`CmaesConfig`]: every hyperparameter, its default and its valid range.
//!
//! Lengths (`sigma0`, `tolx`) are in the **normalized** space, where every variable spans
//! `[0, 1]` (see the crate docs); fitness thresholds (`tolfun`) are in the host's fitness units.

use gfsclik_optimizer::{CreateError, SearchSpace};
use serde::{Deserialize, Serialize};

/// Largest population size a configuration may ask for, and the cap of the IPOP growth.
pub const MAX_POPULATION_SIZE: usize = gfsclik_optimizer::MAX_BATCH;

/// Where each restart after the first places its initial mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RestartMean {
    /// Uniformly at random in the box, from the seeded stream of that restart (the IPOP-CMA-ES
    /// paper, Auger & Hansen 2005). The default.
    #[default]
    Random,
    /// The same initial mean as the first run (`initial_mean`, or the centre); only the larger
    /// population and fresh samples differ (pycma's `restarts` option with a fixed `x0`).
    Initial,
}

/// Hyperparameters of [`crate::Cmaes`]. Parse with [`CmaesConfig::from_json`]; an empty string
/// or `{}` gives all defaults, unknown fields are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CmaesConfig {
    /// Initial step size σ₀ as a fraction of every variable's range (normalized units).
    /// Default `0.3`; range `(0, 1]`.
    pub sigma0: f64,
    /// Population size λ of the first run. Default `null`: Hansen's `4 + ⌊3 ln n⌋` (10 for
    /// n = 10, 16 for the 62-gene genome). Range `2..=65536` (`gfsclik_optimizer::MAX_BATCH`).
    pub population_size: Option<usize>,
    /// Initial mean m₀ in the host's (original) coordinates, one value per variable, each within
    /// its bounds (integer variables may take fractional values: the distribution is
    /// continuous). Default `null`: the centre of the box.
    pub initial_mean: Option<Vec<f64>>,
    /// Number of restarts after a run meets a termination criterion (IPOP-CMA-ES). Default `0`:
    /// the optimizer finishes (empty `ask`) when the first run terminates. Any `u32`.
    pub restarts: u32,
    /// Factor by which each restart multiplies λ (λ_r = round(λ₀ · factor^r), capped at
    /// 65536). Default `2` (IPOP); `1` restarts with the same λ. Range `[1, 10]`.
    pub ipop_factor: f64,
    /// Initial mean of restarts 1, 2, …: `"random"` (default, uniform in the box) or `"initial"`.
    pub restart_mean: RestartMean,
    /// TolFun: terminate when the range of the best fitness over the last `10 + ⌈30n/λ⌉`
    /// generations and the range of the current generation's fitness are both below this.
    /// Default `1e-12`; range `[0, ∞)` (the comparison is strict, so `0` disables it).
    pub tolfun: f64,
    /// TolX: terminate when `σ · max(|p_c,i|, √C_ii) < tolx` in every coordinate (normalized
    /// units). Default `1e-11`; range `[0, ∞)` (`0` disables).
    pub tolx: f64,
    /// Terminate when the condition number of C (largest over smallest eigenvalue) exceeds this.
    /// Default `1e14`; range `(1, ∞)`.
    pub max_condition: f64,
    /// TolUpSigma: terminate when `σ/σ₀ > tolupsigma · √(largest eigenvalue of C)` (a diverging
    /// step size, typically a fitness that improves without bound). Default `1e20`; range
    /// `(1, ∞)`.
    pub tolupsigma: f64,
    /// Terminate the run when adding `0.1 σ` along a principal axis, or `0.2 σ √C_ii` along a
    /// coordinate, leaves the mean unchanged in floating point (NoEffectAxis / NoEffectCoord).
    /// Default `true`.
    pub no_effect_checks: bool,
    /// Stop the optimizer (empty `ask`) after this many generations in total, over all
    /// restarts. Default `null` (no limit); range `≥ 1`.
    pub max_generations: Option<u64>,
}

impl Default for CmaesConfig {
    fn default() -> Self {
        Self {
            sigma0: 0.3,
            population_size: None,
            initial_mean: None,
            restarts: 0,
            ipop_factor: 2.0,
            restart_mean: RestartMean::Random,
            tolfun: 1e-12,
            tolx: 1e-11,
            max_condition: 1e14,
            tolupsigma: 1e20,
            no_effect_checks: true,
            max_generations: None,
        }
    }
}

fn bad(field: &str, value: impl std::fmt::Display, range: &str) -> CreateError {
    CreateError::Config(format!(
        "cmaes: `{field}` = {value} is out of range: expected {range}"
    ))
}

impl CmaesConfig {
    /// Parse (empty string = defaults) and validate against `space`.
    ///
    /// # Errors
    /// [`CreateError::Config`] naming the field, its value and its valid range.
    pub fn from_json(config_json: &str, space: &SearchSpace) -> Result<Self, CreateError> {
        let cfg: Self = gfsclik_optimizer::parse_config(config_json)
            .map_err(|e| CreateError::Config(format!("cmaes: {e}")))?;
        cfg.validate(space)?;
        Ok(cfg)
    }

    /// Check every field's range (and `initial_mean` against `space`).
    ///
    /// # Errors
    /// [`CreateError::Config`] naming the first bad field, its value and its valid range.
    pub fn validate(&self, space: &SearchSpace) -> Result<(), CreateError> {
        if !(self.sigma0 > 0.0 && self.sigma0 <= 1.0) {
            return Err(bad("sigma0", self.sigma0, "a number in (0, 1]"));
        }
        if let Some(lambda) = self.population_size {
            if !(2..=MAX_POPULATION_SIZE).contains(&lambda) {
                return Err(bad(
                    "population_size",
                    lambda,
                    "an integer in 2..=65536, or null for 4 + floor(3 ln n)",
                ));
            }
        }
        if let Some(mean) = &self.initial_mean {
            if mean.len() != space.len() {
                return Err(CreateError::Config(format!(
                    "cmaes: `initial_mean` has {} values: expected {} (one per variable)",
                    mean.len(),
                    space.len()
                )));
            }
            for (i, (x, v)) in mean.iter().zip(space.variables()).enumerate() {
                if !(x.is_finite() && *x >= v.lower() && *x <= v.upper()) {
                    return Err(bad(
                        &format!("initial_mean[{i}]"),
                        x,
                        &format!("a number in [{}, {}]", v.lower(), v.upper()),
                    ));
                }
            }
        }
        if !(1.0..=10.0).contains(&self.ipop_factor) {
            return Err(bad("ipop_factor", self.ipop_factor, "a number in [1, 10]"));
        }
        if !(self.tolfun >= 0.0 && self.tolfun.is_finite()) {
            return Err(bad("tolfun", self.tolfun, "a finite number >= 0"));
        }
        if !(self.tolx >= 0.0 && self.tolx.is_finite()) {
            return Err(bad("tolx", self.tolx, "a finite number >= 0"));
        }
        if self.max_condition.is_nan() || self.max_condition <= 1.0 {
            return Err(bad("max_condition", self.max_condition, "a number > 1"));
        }
        if self.tolupsigma.is_nan() || self.tolupsigma <= 1.0 {
            return Err(bad("tolupsigma", self.tolupsigma, "a number > 1"));
        }
        if self.max_generations == Some(0) {
            return Err(bad("max_generations", 0, "an integer >= 1, or null"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> SearchSpace {
        SearchSpace::uniform_real(3, -1.0, 1.0).unwrap()
    }

    #[test]
    fn defaults_parse_and_round_trip() {
        let s = space();
        assert_eq!(
            CmaesConfig::from_json("", &s).unwrap(),
            CmaesConfig::default()
        );
        assert_eq!(
            CmaesConfig::from_json("{}", &s).unwrap(),
            CmaesConfig::default()
        );
        let json = serde_json::to_string(&CmaesConfig::default()).unwrap();
        assert_eq!(
            CmaesConfig::from_json(&json, &s).unwrap(),
            CmaesConfig::default()
        );
    }

    fn err(json: &str) -> String {
        match CmaesConfig::from_json(json, &space()) {
            Err(CreateError::Config(m)) => m,
            other => panic!("expected a config error for {json}, got {other:?}"),
        }
    }

    #[test]
    fn rejects_out_of_range_fields_naming_them() {
        for (json, field) in [
            (r#"{"sigma0": 0}"#, "sigma0"),
            (r#"{"sigma0": 1.5}"#, "sigma0"),
            (r#"{"population_size": 1}"#, "population_size"),
            (r#"{"population_size": 2000000}"#, "population_size"),
            (r#"{"ipop_factor": 0.5}"#, "ipop_factor"),
            (r#"{"tolfun": -1}"#, "tolfun"),
            (r#"{"tolx": -1e-3}"#, "tolx"),
            (r#"{"max_condition": 1}"#, "max_condition"),
            (r#"{"tolupsigma": 0.5}"#, "tolupsigma"),
            (r#"{"max_generations": 0}"#, "max_generations"),
            (r#"{"initial_mean": [0, 0]}"#, "initial_mean"),
            (r#"{"initial_mean": [0, 0, 2]}"#, "initial_mean[2]"),
        ] {
            let m = err(json);
            assert!(m.contains(&format!("`{field}`")), "{json}: {m}");
            assert!(m.contains("expected"), "{json}: {m}");
        }
        let m = err(r#"{"sigma": 0.2}"#);
        assert!(m.contains("unknown field `sigma`"), "{m}");
        let m = err(r#"{"restart_mean": "centre"}"#);
        assert!(m.contains("random"), "{m}");
    }

    #[test]
    fn accepts_edge_values() {
        let s = space();
        for json in [
            r#"{"sigma0": 1}"#,
            r#"{"population_size": 2}"#,
            r#"{"ipop_factor": 1, "restarts": 3, "restart_mean": "initial"}"#,
            r#"{"tolfun": 0, "tolx": 0, "no_effect_checks": false}"#,
            r#"{"initial_mean": [-1, 0.25, 1], "max_generations": 1}"#,
        ] {
            assert!(CmaesConfig::from_json(json, &s).is_ok(), "{json}");
        }
    }
}
