//! Strategy parameters: Table 1 of Hansen, "The CMA Evolution Strategy: A Tutorial" (2016),
//! with positive recombination weights only (no active CMA).

/// The fixed parameters of one run, a function of the dimension `n` and the population size λ.
#[derive(Debug, Clone, PartialEq)]
pub struct StrategyParams {
    /// Dimension n.
    pub n: usize,
    /// Population size λ.
    pub lambda: usize,
    /// Parent number µ = ⌊λ/2⌋.
    pub mu: usize,
    /// Positive recombination weights w₁ ≥ … ≥ w_µ > 0, summing to 1.
    pub weights: Vec<f64>,
    /// Variance-effective selection mass µ_eff = (Σ wᵢ)² / Σ wᵢ².
    pub mu_eff: f64,
    /// Learning rate of the step-size path, c_σ.
    pub c_sigma: f64,
    /// Damping of the step size, d_σ.
    pub d_sigma: f64,
    /// Learning rate of the covariance path, c_c.
    pub c_c: f64,
    /// Rank-one learning rate, c₁.
    pub c_1: f64,
    /// Rank-µ learning rate, c_µ.
    pub c_mu: f64,
    /// E‖N(0, I)‖ ≈ √n (1 − 1/(4n) + 1/(21n²)).
    pub chi_n: f64,
    /// Generations between two eigendecompositions of C (lazy update, tutorial §B.2).
    pub eigen_interval: u64,
}

/// Hansen's default population size, λ = 4 + ⌊3 ln n⌋ (Table 1, eq. 48).
pub fn default_population_size(n: usize) -> usize {
    4 + (3.0 * (n as f64).ln()).floor() as usize
}

impl StrategyParams {
    /// Table 1 of the tutorial for dimension `n ≥ 1` and population size `lambda ≥ 2`.
    pub fn new(n: usize, lambda: usize) -> Self {
        let nf = n as f64;
        // Eq. 49: w'ᵢ = ln((λ+1)/2) − ln i. Only the µ = ⌊λ/2⌋ positive ones are used (no
        // active CMA), normalized to sum 1 (eq. 53 without the negative part).
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        // Eq. 8 with Σ wᵢ = 1.
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();

        // Eq. 55 (step-size control).
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        // Eq. 56-58 (covariance matrix adaptation), α_cov = 2.
        let alpha_cov = 2.0;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = alpha_cov / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(
            alpha_cov * (mu_eff - 2.0 + 1.0 / mu_eff)
                / ((nf + 2.0).powi(2) + alpha_cov * mu_eff / 2.0),
        );
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        // §B.2: "B and D need to be updated only every max(1, ⌊1/(10 n (c₁ + c_µ))⌋)
        // generations", which keeps the O(n³) eigendecomposition at O(n²) per evaluation.
        let eigen_interval = (1.0 / (10.0 * nf * (c_1 + c_mu))).floor().max(1.0) as u64;
        Self {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            eigen_interval,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn default_population_sizes() {
        assert_eq!(default_population_size(1), 4);
        assert_eq!(default_population_size(2), 6);
        assert_eq!(default_population_size(10), 10);
        assert_eq!(default_population_size(62), 16);
    }

    #[test]
    fn table_1_values_for_n_10() {
        // Reference values computed independently (Python) from the tutorial's formulas.
        let p = StrategyParams::new(10, 10);
        assert_eq!(p.mu, 5);
        assert!(close(p.weights.iter().sum::<f64>(), 1.0, 1e-15));
        assert!(p.weights.windows(2).all(|w| w[0] > w[1]));
        assert!(close(p.mu_eff, 3.167_299_3, 1e-6), "{}", p.mu_eff);
        assert!(close(p.c_sigma, 0.284_428_6, 1e-6), "{}", p.c_sigma);
        assert!(close(p.d_sigma, 1.284_428_6, 1e-6), "{}", p.d_sigma);
        assert!(close(p.c_c, 0.294_990_4, 1e-6), "{}", p.c_c);
        assert!(close(p.c_1, 0.015_283_8, 1e-6), "{}", p.c_1);
        assert!(close(p.c_mu, 0.020_154_3, 1e-6), "{}", p.c_mu);
        assert!(close(p.chi_n, 3.084_7, 1e-3), "{}", p.chi_n);
        assert_eq!(p.eigen_interval, 1);
    }

    #[test]
    fn tiny_population_is_valid() {
        let p = StrategyParams::new(1, 2);
        assert_eq!(p.mu, 1);
        assert!(close(p.mu_eff, 1.0, 1e-15));
        assert!(close(p.c_mu, 0.0, 1e-15));
        assert!(p.c_1 + p.c_mu <= 1.0);
    }
}
