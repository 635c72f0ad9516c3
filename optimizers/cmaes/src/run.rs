//! One CMA-ES run (between two restarts) in the normalized box `[0, 1]ⁿ`: sampling, repair,
//! the mean / path / covariance / step-size updates and the termination criteria.
//!
//! Equation numbers refer to Hansen, "The CMA Evolution Strategy: A Tutorial" (2016), §A
//! (algorithm summary, eqs. 38–47) and §B.3 (termination criteria).

use std::collections::VecDeque;

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::config::CmaesConfig;
use crate::params::StrategyParams;

/// Why a run stopped (tutorial §B.3, plus the optimizer-level generation limit).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// Fitness range of the recent history and of the current generation below `tolfun`.
    TolFun,
    /// Step size times every coordinate's standard deviation (and `p_c`) below `tolx`.
    TolX,
    /// Condition number of C above `max_condition` (or C lost positive definiteness).
    ConditionCov,
    /// A step of 0.1 σ along a principal axis of C does not change the mean.
    NoEffectAxis,
    /// A step of 0.2 σ √C_ii along a coordinate does not change the mean.
    NoEffectCoord,
    /// σ grew beyond `tolupsigma` times the largest standard deviation (or overflowed).
    TolUpSigma,
    /// The configured `max_generations` was reached.
    MaxGenerations,
}

impl Termination {
    /// The criterion's usual name (pycma / Hansen's MATLAB code), as reported in `status_json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Termination::TolFun => "tolfun",
            Termination::TolX => "tolx",
            Termination::ConditionCov => "condition_cov",
            Termination::NoEffectAxis => "no_effect_axis",
            Termination::NoEffectCoord => "no_effect_coord",
            Termination::TolUpSigma => "tolupsigma",
            Termination::MaxGenerations => "max_generations",
        }
    }
}

/// A sampled and repaired candidate of the current generation, in normalized coordinates.
#[derive(Debug, Clone)]
pub struct Sample {
    /// The repaired point `clamp(m + σ y, 0, 1)`, which the host evaluates (after scaling and
    /// integer rounding).
    pub x: DVector<f64>,
    /// The step used by the update: `(x − m)/σ`, clipped in Mahalanobis length.
    pub y: DVector<f64>,
}

/// A standard normal variate by the Box–Muller transform, both variates used. Written here
/// rather than taken from `rand_distr` so the stream is fixed by this crate alone.
struct Normal<'a> {
    rng: &'a mut ChaCha8Rng,
    spare: Option<f64>,
}

impl Normal<'_> {
    fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1] so the logarithm is finite.
        let u1 = 1.0 - self.rng.gen::<f64>();
        let u2: f64 = self.rng.gen();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// The state of the search distribution N(m, σ² C) of one run.
#[derive(Debug, Clone)]
pub struct Run {
    /// The fixed strategy parameters.
    pub params: StrategyParams,
    /// Mean m (normalized coordinates).
    pub mean: DVector<f64>,
    /// Step size σ (normalized units).
    pub sigma: f64,
    sigma0: f64,
    /// Covariance matrix C.
    cov: DMatrix<f64>,
    /// Eigenvectors of C (columns), B.
    b: DMatrix<f64>,
    /// Square roots of the eigenvalues of C, the diagonal of D.
    d: DVector<f64>,
    /// C^{-1/2} = B D⁻¹ Bᵀ.
    inv_sqrt_c: DMatrix<f64>,
    /// Evolution path of σ, p_σ.
    p_sigma: DVector<f64>,
    /// Evolution path of C, p_c.
    p_c: DVector<f64>,
    /// Generations completed in this run.
    pub generation: u64,
    eigen_generation: u64,
    /// Best fitness of each of the recent generations (for TolFun).
    best_history: VecDeque<f64>,
    history_len: usize,
}

impl Run {
    /// A fresh run at `mean` with step size `sigma0` and C = I.
    pub fn new(params: StrategyParams, mean: DVector<f64>, sigma0: f64) -> Self {
        let n = params.n;
        // §B.3 TolFun: "the last 10 + ⌈30n/λ⌉ generations".
        let history_len = 10 + (30.0 * n as f64 / params.lambda as f64).ceil() as usize;
        Self {
            params,
            mean,
            sigma: sigma0,
            sigma0,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            inv_sqrt_c: DMatrix::identity(n, n),
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            generation: 0,
            eigen_generation: 0,
            best_history: VecDeque::with_capacity(history_len + 1),
            history_len,
        }
    }

    /// √(largest/smallest eigenvalue of C): the ratio of the longest to the shortest axis.
    pub fn axis_ratio(&self) -> f64 {
        self.d.max() / self.d.min()
    }

    /// Draw λ candidates (eqs. 38–40) and repair them into the box.
    ///
    /// Repair (boundary handling): the sampled point m + σ B D z is clamped into `[0, 1]ⁿ`, the
    /// clamped point is what the host evaluates **and** what the update learns from
    /// ("Lamarckian" repair, tutorial §B.5). Its step y = (x − m)/σ is no longer N(0, C)
    /// distributed, so its Mahalanobis length is clipped to √n + 2n/(n+2), as Hansen
    /// prescribes for injected solutions ("Injecting external solutions into CMA-ES", 2011,
    /// §3), which keeps the step-size and covariance updates unbiased enough to be stable.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> Vec<Sample> {
        let n = self.params.n;
        let mut normal = Normal { rng, spare: None };
        let bd = &self.b * DMatrix::from_diagonal(&self.d);
        let max_len = (n as f64).sqrt() + 2.0 * n as f64 / (n as f64 + 2.0);
        (0..self.params.lambda)
            .map(|_| {
                let z = DVector::from_fn(n, |_, _| normal.sample());
                let y_raw = &bd * z; // eq. 39: y ~ N(0, C)
                let x_raw = &self.mean + self.sigma * &y_raw; // eq. 40
                let x = x_raw.map(|v| v.clamp(0.0, 1.0));
                let mut y = (&x - &self.mean) / self.sigma;
                let len = (&self.inv_sqrt_c * &y).norm();
                if len > max_len {
                    y *= max_len / len;
                }
                Sample { x, y }
            })
            .collect()
    }

    /// Update the distribution from one evaluated generation (eqs. 41–47), then check the
    /// termination criteria. `fitness[k]` belongs to `samples[k]`.
    pub fn update(
        &mut self,
        samples: &[Sample],
        fitness: &[f64],
        cfg: &CmaesConfig,
    ) -> Option<Termination> {
        let p = &self.params;
        let n = p.n;
        self.generation += 1;

        // Selection: rank by fitness, ties by sample index (a stable sort), so the order never
        // depends on anything but the told values.
        let mut order: Vec<usize> = (0..samples.len()).collect();
        order.sort_by(|&a, &b| fitness[a].total_cmp(&fitness[b]));
        let selected: Vec<&DVector<f64>> = order[..p.mu].iter().map(|&k| &samples[k].y).collect();

        // Eq. 41: ⟨y⟩_w = Σ wᵢ y_{i:λ}; eq. 42: m ← m + c_m σ ⟨y⟩_w with c_m = 1.
        let mut y_w = DVector::zeros(n);
        for (w, y) in p.weights.iter().zip(&selected) {
            y_w.axpy(*w, y, 1.0);
        }
        self.mean.axpy(self.sigma, &y_w, 1.0);

        // Eq. 43: p_σ ← (1 − c_σ) p_σ + √(c_σ (2 − c_σ) µ_eff) C^{-1/2} ⟨y⟩_w.
        let cs = p.c_sigma;
        let ps_gain = (cs * (2.0 - cs) * p.mu_eff).sqrt();
        self.p_sigma = (1.0 - cs) * &self.p_sigma + ps_gain * (&self.inv_sqrt_c * &y_w);
        let ps_norm = self.p_sigma.norm();

        // Eq. 45 with the h_σ stall: h_σ = 1 iff
        // ‖p_σ‖ / √(1 − (1 − c_σ)^{2(g+1)}) < (1.4 + 2/(n + 1)) E‖N(0, I)‖.
        let g = self.generation as f64;
        let h_sigma = ps_norm / (1.0 - (1.0 - cs).powf(2.0 * (g + 1.0))).sqrt()
            < (1.4 + 2.0 / (n as f64 + 1.0)) * p.chi_n;
        let cc = p.c_c;
        let pc_gain = if h_sigma {
            (cc * (2.0 - cc) * p.mu_eff).sqrt()
        } else {
            0.0
        };
        self.p_c = (1.0 - cc) * &self.p_c + pc_gain * &y_w;

        // Eq. 47 (positive weights, Σ wᵢ = 1):
        // C ← (1 + c₁ δ(h_σ) − c₁ − c_µ) C + c₁ p_c p_cᵀ + c_µ Σ wᵢ y_{i:λ} y_{i:λ}ᵀ,
        // δ(h_σ) = (1 − h_σ) c_c (2 − c_c).
        let delta_h = if h_sigma { 0.0 } else { cc * (2.0 - cc) };
        let keep = 1.0 + p.c_1 * delta_h - p.c_1 - p.c_mu;
        self.cov *= keep;
        self.cov.ger(p.c_1, &self.p_c, &self.p_c, 1.0);
        for (w, y) in p.weights.iter().zip(&selected) {
            self.cov.ger(p.c_mu * w, y, y, 1.0);
        }

        // Eq. 44: σ ← σ exp((c_σ/d_σ)(‖p_σ‖/E‖N(0, I)‖ − 1)).
        self.sigma *= ((cs / p.d_sigma) * (ps_norm / p.chi_n - 1.0)).exp();

        // Lazy eigendecomposition (§B.2).
        if self.generation - self.eigen_generation >= p.eigen_interval {
            if let Some(t) = self.decompose(cfg) {
                return Some(t);
            }
        }

        let best = fitness[order[0]];
        let worst = fitness[order[order.len() - 1]];
        self.best_history.push_back(best);
        if self.best_history.len() > self.history_len {
            self.best_history.pop_front();
        }
        self.check_termination(best, worst, cfg)
    }

    /// C = B D² Bᵀ, after symmetrizing away round-off. Fails (ConditionCov) if C is not
    /// finite, not positive definite or too ill-conditioned.
    fn decompose(&mut self, cfg: &CmaesConfig) -> Option<Termination> {
        self.eigen_generation = self.generation;
        let sym = (&self.cov + self.cov.transpose()) * 0.5;
        if sym.iter().any(|v| !v.is_finite()) {
            return Some(Termination::ConditionCov);
        }
        self.cov = sym;
        let eig = SymmetricEigen::new(self.cov.clone());
        let (min, max) = (eig.eigenvalues.min(), eig.eigenvalues.max());
        if min.is_nan() || min <= 0.0 || max / min > cfg.max_condition {
            return Some(Termination::ConditionCov);
        }
        self.d = eig.eigenvalues.map(f64::sqrt);
        self.b = eig.eigenvectors;
        let d_inv = DMatrix::from_diagonal(&self.d.map(|v| 1.0 / v));
        self.inv_sqrt_c = &self.b * d_inv * self.b.transpose();
        None
    }

    /// The termination criteria of tutorial §B.3 (and pycma's TolUpSigma).
    fn check_termination(&self, best: f64, worst: f64, cfg: &CmaesConfig) -> Option<Termination> {
        let n = self.params.n;
        if !self.sigma.is_finite() || self.sigma / self.sigma0 > cfg.tolupsigma * self.d.max() {
            return Some(Termination::TolUpSigma);
        }
        if self.best_history.len() >= self.history_len {
            let (lo, hi) = self
                .best_history
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &f| {
                    (lo.min(f), hi.max(f))
                });
            if hi - lo < cfg.tolfun && worst - best < cfg.tolfun {
                return Some(Termination::TolFun);
            }
        }
        let tolx_met =
            (0..n).all(|i| self.sigma * self.p_c[i].abs().max(self.cov[(i, i)].sqrt()) < cfg.tolx);
        if tolx_met {
            return Some(Termination::TolX);
        }
        if cfg.no_effect_checks {
            // "Unchanged in floating point" is tested as a zero difference: for close values
            // (m + δ) − m is exact, so it is 0 exactly when m + δ rounds back to m.
            let axis = (self.generation % n as u64) as usize;
            let scale = 0.1 * self.sigma * self.d[axis];
            let axis_no_effect = (0..n).all(|i| {
                let m = self.mean[i];
                (m + scale * self.b[(i, axis)]) - m == 0.0
            });
            if axis_no_effect {
                return Some(Termination::NoEffectAxis);
            }
            let coord_no_effect = (0..n).any(|i| {
                let m = self.mean[i];
                (m + 0.2 * self.sigma * self.cov[(i, i)].sqrt()) - m == 0.0
            });
            if coord_no_effect {
                return Some(Termination::NoEffectCoord);
            }
        }
        None
    }
}
