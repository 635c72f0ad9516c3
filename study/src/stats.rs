//! The statistics of the leaderboard: quantiles (linear interpolation between order statistics,
//! numpy's default) and the two-sided Wilcoxon–Mann–Whitney rank-sum test, exact when there
//! are no ties (the null distribution by counting), else the normal approximation with tie
//! correction and continuity correction (scipy's `mannwhitneyu` with `method="exact"` or
//! `"asymptotic"`; the Python tests check both against scipy).

use serde::{Deserialize, Serialize};

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted values; NaN for none.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = q.clamp(0.0, 1.0) * (n - 1) as f64;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// The median of `values` (None for none): the one median of the crate.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    Some(quantile_sorted(&v, 0.5))
}

/// Median and quartiles of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Median.
    pub median: f64,
    /// First quartile.
    pub q1: f64,
    /// Third quartile.
    pub q3: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// The summary of `values` (None when empty).
    pub fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        Some(Self {
            n: v.len(),
            median: quantile_sorted(&v, 0.5),
            q1: quantile_sorted(&v, 0.25),
            q3: quantile_sorted(&v, 0.75),
            min: v[0],
            max: v[v.len() - 1],
        })
    }

    /// Interquartile range.
    pub fn iqr(&self) -> f64 {
        self.q3 - self.q1
    }
}

/// The result of a rank-sum test of `x` against `y`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RankSum {
    /// Mann–Whitney U of `x`: the number of pairs (x, y) with x > y, ties counting ½
    /// (U₁ = R₁ − n₁(n₁+1)/2 with mid-ranks), so a small U means `x` tends to be smaller.
    pub u: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// `exact` or `asymptotic`.
    pub method: String,
    /// Sizes of `x` and `y`.
    pub n: (usize, usize),
}

/// Mid-ranks (1-based) of the pooled sample and the tie groups' sizes (−0 ties with +0).
fn ranks(pooled: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..pooled.len()).collect();
    idx.sort_by(|&a, &b| pooled[a].total_cmp(&pooled[b]));
    let mut r = vec![0.0; pooled.len()];
    let mut ties = Vec::new();
    let mut i = 0;
    while i < idx.len() {
        let mut j = i + 1;
        while j < idx.len()
            && pooled[idx[j]].partial_cmp(&pooled[idx[i]]) == Some(std::cmp::Ordering::Equal)
        {
            j += 1;
        }
        let mid = (i + j + 1) as f64 / 2.0;
        for &k in &idx[i..j] {
            r[k] = mid;
        }
        if j - i > 1 {
            ties.push(j - i);
        }
        i = j;
    }
    (r, ties)
}

/// How many ways each U value arises under the null, for sizes `m`, `n` (index = U).
fn u_counts(m: usize, n: usize) -> Vec<f64> {
    // f[i][j][u]: arrangements of i x's and j y's with statistic u; built by the last element.
    let max_u = m * n;
    let mut prev: Vec<Vec<f64>> = vec![vec![0.0; max_u + 1]; n + 1];
    for row in prev.iter_mut() {
        row[0] = 1.0; // i = 0: one arrangement, U = 0
    }
    for _i in 1..=m {
        let i = _i;
        let mut cur: Vec<Vec<f64>> = vec![vec![0.0; max_u + 1]; n + 1];
        for j in 0..=n {
            for u in 0..=(i * j) {
                // Last element is an x (it exceeds all j y's: adds j) or a y.
                let mut c = 0.0;
                if u >= j {
                    c += prev[j][u - j];
                }
                if j > 0 {
                    c += cur[j - 1][u];
                }
                cur[j][u] = c;
            }
        }
        prev = cur;
    }
    prev.swap_remove(n)
}

/// The complementary error function (Numerical Recipes' Chebyshev fit, relative error below
/// 1.2e-7 everywhere).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// Spearman's rank correlation of paired samples `x` and `y` (midranks for ties): the
/// Pearson correlation of their ranks. None unless both have the same length ≥ 2 and neither is
/// constant.
pub fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 2 {
        return None;
    }
    let (rx, _) = ranks(x);
    let (ry, _) = ranks(y);
    let n = x.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    (sxx > 0.0 && syy > 0.0).then(|| sxy / (sxx * syy).sqrt())
}

/// The two-sided rank-sum test of `x` against `y` (None if either is empty).
pub fn rank_sum(x: &[f64], y: &[f64]) -> Option<RankSum> {
    let (m, n) = (x.len(), y.len());
    if m == 0 || n == 0 {
        return None;
    }
    let pooled: Vec<f64> = x.iter().chain(y).copied().collect();
    let (r, ties) = ranks(&pooled);
    let r1: f64 = r[..m].iter().sum();
    let u1 = r1 - (m * (m + 1)) as f64 / 2.0;
    let mn = (m * n) as f64;
    let u_big = u1.max(mn - u1);
    let exact_ok = ties.is_empty() && m * n <= 2500;
    let (p, method) = if exact_ok {
        let counts = u_counts(m, n);
        let total: f64 = counts.iter().sum();
        // P(U >= u_big); u_big is an integer without ties.
        let k = u_big.round() as usize;
        let upper: f64 = counts[k..].iter().sum();
        ((2.0 * upper / total).min(1.0), "exact")
    } else {
        let nn = (m + n) as f64;
        let tie_term: f64 = ties.iter().map(|&t| (t * t * t - t) as f64).sum::<f64>();
        let var = mn / 12.0 * ((nn + 1.0) - tie_term / (nn * (nn - 1.0)));
        if var <= 0.0 {
            (1.0, "asymptotic")
        } else {
            let z = (u_big - mn / 2.0 - 0.5) / var.sqrt();
            ((erfc(z / std::f64::consts::SQRT_2)).min(1.0), "asymptotic")
        }
    };
    Some(RankSum {
        u: u1,
        p_value: p,
        method: method.to_string(),
        n: (m, n),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::float_cmp)]
    use super::*;

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile_sorted(&v, 0.5), 2.5);
        assert_eq!(quantile_sorted(&v, 0.25), 1.75);
        assert_eq!(quantile_sorted(&v, 0.75), 3.25);
        let s = Summary::of(&[5.0, 1.0, 3.0]).unwrap();
        assert_eq!(
            (s.median, s.q1, s.q3, s.min, s.max),
            (3.0, 2.0, 4.0, 1.0, 5.0)
        );
        assert!(Summary::of(&[]).is_none());
    }

    #[test]
    fn null_distribution_counts_every_arrangement() {
        // C(m + n, m) arrangements in all, symmetric about mn/2.
        let c = u_counts(4, 3);
        assert_eq!(c.iter().sum::<f64>(), 35.0);
        for u in 0..=12 {
            assert_eq!(c[u], c[12 - u]);
        }
        assert_eq!(c[0], 1.0);
    }

    #[test]
    fn separated_samples_are_significant_and_identical_ones_are_not() {
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let y: Vec<f64> = (10..20).map(f64::from).collect();
        let t = rank_sum(&x, &y).unwrap();
        assert_eq!(t.method, "exact");
        assert_eq!(t.u, 0.0);
        // 2 / C(20, 10)
        assert!((t.p_value - 2.0 / 184_756.0).abs() < 1e-15);
        let same = rank_sum(&x, &x).unwrap();
        assert_eq!(same.method, "asymptotic");
        assert!(same.p_value > 0.9);
    }

    #[test]
    fn erfc_is_accurate() {
        assert!((erfc(0.0) - 1.0).abs() < 1e-7);
        assert!((erfc(1.0) - 0.157_299_207_050_285_1).abs() < 1e-7 * 0.16);
        assert!((erfc(-1.0) - 1.842_700_792_949_715).abs() < 1e-7);
    }

    #[test]
    fn spearman_matches_the_textbook_example() {
        // IQ against hours of TV per week (the Wikipedia example): ρ = −29/165.
        let iq = [
            106.0, 86.0, 100.0, 101.0, 99.0, 103.0, 97.0, 113.0, 112.0, 110.0,
        ];
        let tv = [7.0, 0.0, 27.0, 50.0, 28.0, 29.0, 20.0, 12.0, 6.0, 17.0];
        let rho = spearman(&iq, &tv).unwrap();
        assert!((rho - (-29.0 / 165.0)).abs() < 1e-12, "{rho}");
        // Monotone maps give ±1, ties use midranks, degenerate inputs give None.
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&x, &[1.0, 8.0, 27.0, 64.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((spearman(&x, &[4.0, 3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        let tied = spearman(&x, &[1.0, 1.0, 2.0, 2.0]).unwrap();
        assert!((tied - 0.894_427_190_999_915_9).abs() < 1e-12, "{tied}");
        assert_eq!(spearman(&x, &[1.0; 4]), None);
        assert_eq!(spearman(&x[..1], &x[..1]), None);
        assert_eq!(spearman(&x, &x[..3]), None);
    }
}
