//! The statistics of the leaderboard: quantiles (linear interpolation between order statistics,
//! numpy's default) and the two-sided Wilcoxon–Mann–Whitney rank-sum test, exact when there
//! are no ties (the null distribution by counting), else the normal approximation with tie
//! correction and continuity correction (scipy's `mannwhitneyu` with `method="exact"` or
//! `"asymptotic"`; the Python tests check both against scipy); and the statistics of a board
//! whose verdicts hold (docs/STUDIES.md, *The statistics*): the interquartile mean
//! ([`iqm`], scipy's `trim_mean(x, 0.25)`, rliable's `aggregate_iqm`), percentile intervals of a
//! seeded stratified bootstrap ([`stratified_bootstrap`], rliable's `StratifiedBootstrap`), the
//! probability of improvement ([`probability_of_improvement`], rliable's), the Wilson interval
//! of a rate ([`wilson`]) and Kendall's τ-b ([`kendall_tau`], scipy's `kendalltau`). The
//! Python tests recompute them with rliable and scipy.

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

/// Bootstrap resamples of every interval on the board.
pub const BOOTSTRAP_REPS: usize = 2000;
/// The seed of the board's bootstrap (fixed: the intervals are part of what `--check` compares).
pub const BOOTSTRAP_SEED: u64 = 2021;
/// The central share of an interval (95 %).
pub const CONFIDENCE: f64 = 0.95;

/// The interquartile mean: the mean of the values left after cutting ⌊n/4⌋ from each end of the
/// sorted sample (scipy's `trim_mean(x, 0.25)`, rliable's IQM). None for no value.
pub fn iqm(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let cut = v.len() / 4;
    let kept = &v[cut..v.len() - cut];
    Some(kept.iter().sum::<f64>() / kept.len() as f64)
}

/// The arithmetic mean (None for no value).
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// SplitMix64 (Steele, Lea and Flood, 2014): the bootstrap's generator, seeded explicitly and
/// run serially, so an interval is bit-identical whatever the thread count.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// The generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform index in `0..n` (n ≥ 1; Lemire's multiply-shift, bias below n / 2⁶⁴).
    pub fn index(&mut self, n: usize) -> usize {
        ((u128::from(self.next_u64()) * n as u128) >> 64) as usize
    }
}

/// A point estimate with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The statistic on the sample.
    pub value: f64,
    /// Lower end of the interval.
    pub lo: f64,
    /// Upper end of the interval.
    pub hi: f64,
}

impl Estimate {
    /// An estimate without uncertainty (a deterministic baseline's).
    pub fn exact(value: f64) -> Self {
        Self {
            value,
            lo: value,
            hi: value,
        }
    }

    /// Whether the two intervals share a point.
    pub fn overlaps(&self, other: &Self) -> bool {
        self.lo <= other.hi && other.lo <= self.hi
    }
}

/// The statistic `stat` of `strata` (the runs of each stratum: a task, or an entry) with the
/// percentile interval of a stratified bootstrap: `reps` resamples, each drawing every stratum's
/// values with replacement within the stratum (so every resample keeps each stratum's size), from
/// a [`SplitMix64`] seeded with `seed`; the interval's ends are the (1 ∓ [`CONFIDENCE`])/2
/// quantiles of the resampled statistic (numpy's linear interpolation). None when a stratum is
/// empty or the statistic is undefined on the sample; resamples on which it is undefined are
/// left out.
pub fn stratified_bootstrap(
    strata: &[&[f64]],
    stat: impl Fn(&[Vec<f64>]) -> Option<f64>,
    reps: usize,
    seed: u64,
) -> Option<Estimate> {
    if strata.is_empty() || strata.iter().any(|s| s.is_empty()) {
        return None;
    }
    let sample: Vec<Vec<f64>> = strata.iter().map(|s| s.to_vec()).collect();
    let value = stat(&sample)?;
    let mut rng = SplitMix64::new(seed);
    let mut resample = sample.clone();
    let mut values = Vec::with_capacity(reps);
    for _ in 0..reps {
        for (out, s) in resample.iter_mut().zip(strata) {
            for v in out.iter_mut() {
                *v = s[rng.index(s.len())];
            }
        }
        if let Some(v) = stat(&resample).filter(|v| v.is_finite()) {
            values.push(v);
        }
    }
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let tail = (1.0 - CONFIDENCE) / 2.0;
    Some(Estimate {
        value,
        lo: quantile_sorted(&values, tail),
        hi: quantile_sorted(&values, 1.0 - tail),
    })
}

/// The IQM of one entry's runs with its 95 % bootstrap interval (one stratum).
pub fn iqm_estimate(runs: &[f64], seed: u64) -> Option<Estimate> {
    stratified_bootstrap(&[runs], |s| iqm(&s[0]), BOOTSTRAP_REPS, seed)
}

/// The mean of one entry's runs with its 95 % bootstrap interval.
pub fn mean_estimate(runs: &[f64], seed: u64) -> Option<Estimate> {
    stratified_bootstrap(&[runs], |s| mean(&s[0]), BOOTSTRAP_REPS, seed)
}

/// The probability that a run of `x` improves on a run of `y` when lower is better: over all
/// pairs, 1 when x < y, ½ when x = y (rliable's probability of improvement, the Mann–Whitney U
/// of −x against −y over n·m). None if either is empty.
pub fn probability_of_improvement(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.is_empty() || y.is_empty() {
        return None;
    }
    let mut u = 0.0;
    for a in x {
        for b in y {
            u += match a.partial_cmp(b) {
                Some(std::cmp::Ordering::Less) => 1.0,
                Some(std::cmp::Ordering::Equal) => 0.5,
                _ => 0.0,
            };
        }
    }
    Some(u / (x.len() * y.len()) as f64)
}

/// [`probability_of_improvement`] with its 95 % interval: `x` and `y` resampled independently
/// (rliable's `StratifiedIndependentBootstrap`).
pub fn improvement_estimate(x: &[f64], y: &[f64], seed: u64) -> Option<Estimate> {
    stratified_bootstrap(
        &[x, y],
        |s| probability_of_improvement(&s[0], &s[1]),
        BOOTSTRAP_REPS,
        seed,
    )
}

/// The Wilson score interval of a rate of `k` in `n` at [`CONFIDENCE`] (None for n = 0).
pub fn wilson(k: usize, n: usize) -> Option<Estimate> {
    if n == 0 || k > n {
        return None;
    }
    const Z: f64 = 1.959_963_984_540_054; // the 97.5 % normal quantile
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let denom = 1.0 + Z * Z / n;
    let centre = (p + Z * Z / (2.0 * n)) / denom;
    let half = Z * (p * (1.0 - p) / n + Z * Z / (4.0 * n * n)).sqrt() / denom;
    Some(Estimate {
        value: p,
        lo: (centre - half).max(0.0),
        hi: (centre + half).min(1.0),
    })
}

/// Kendall's τ-b of paired samples (scipy's `kendalltau`, ties in either corrected for). None
/// unless both have the same length ≥ 2 and neither is constant.
pub fn kendall_tau(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 2 {
        return None;
    }
    let (mut concordant, mut discordant, mut tie_x, mut tie_y) = (0.0_f64, 0.0, 0.0, 0.0);
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let dx = x[i].partial_cmp(&x[j]);
            let dy = y[i].partial_cmp(&y[j]);
            use std::cmp::Ordering::Equal;
            match (dx, dy) {
                (Some(Equal), Some(Equal)) => {}
                (Some(Equal), _) => tie_x += 1.0,
                (_, Some(Equal)) => tie_y += 1.0,
                (a, b) if a == b => concordant += 1.0,
                _ => discordant += 1.0,
            }
        }
    }
    let denom = ((concordant + discordant + tie_x) * (concordant + discordant + tie_y)).sqrt();
    (denom > 0.0).then(|| (concordant - discordant) / denom)
}

/// Every way of splitting `n` items into two halves (the first ⌊n/2⌋ and the rest), each
/// unordered split once, as the indices of the first half; for n > 16 only the split of the
/// first ⌊n/2⌋ items from the rest (C(16, 8)/2 = 6435 splits at most).
pub fn half_splits(n: usize) -> Vec<Vec<usize>> {
    let k = n / 2;
    if n < 2 {
        return Vec::new();
    }
    if n > 16 {
        return vec![(0..k).collect()];
    }
    let mut out = Vec::new();
    for mask in 0u32..(1 << n) {
        if mask.count_ones() as usize != k {
            continue;
        }
        // Each unordered split once: for even n, the half without item 0 is the other's mirror.
        if n % 2 == 0 && mask & 1 == 0 {
            continue;
        }
        out.push((0..n).filter(|i| mask >> i & 1 == 1).collect());
    }
    out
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

    #[test]
    fn iqm_trims_a_quarter_from_each_end_like_scipy() {
        // scipy.stats.trim_mean(range(10), 0.25) cuts 2 from each end: mean of 2..=7.
        let v: Vec<f64> = (0..10).map(f64::from).collect();
        assert_eq!(iqm(&v), Some(4.5));
        assert_eq!(iqm(&[3.0, 100.0, 1.0, 2.0, -50.0]), Some(2.0));
        assert_eq!(iqm(&[7.0]), Some(7.0));
        assert_eq!(iqm(&[]), None);
    }

    #[test]
    fn the_bootstrap_is_seeded_and_covers_the_statistic() {
        let x: Vec<f64> = (0..10).map(|i| f64::from(i) * 0.1 + 1.0).collect();
        let a = iqm_estimate(&x, 5).unwrap();
        let b = iqm_estimate(&x, 5).unwrap();
        assert_eq!(a, b, "not deterministic");
        assert_ne!(a, iqm_estimate(&x, 6).unwrap());
        assert!(a.lo <= a.value && a.value <= a.hi && a.lo < a.hi, "{a:?}");
        assert!(a.lo >= 1.0 && a.hi <= 1.9);
        // A constant sample has a point interval.
        let c = iqm_estimate(&[2.0; 4], 1).unwrap();
        assert_eq!((c.lo, c.value, c.hi), (2.0, 2.0, 2.0));
        // Strata keep their sizes: the mean of a two-task matrix resampled within tasks.
        let t1 = [0.0, 0.0, 0.0];
        let t2 = [1.0, 1.0];
        let e = stratified_bootstrap(
            &[&t1, &t2],
            |s| Some(s[1].iter().sum::<f64>() - s[0].iter().sum::<f64>()),
            100,
            3,
        )
        .unwrap();
        assert_eq!((e.lo, e.value, e.hi), (2.0, 2.0, 2.0));
        assert!(stratified_bootstrap(&[&t1, &[]], |_| Some(0.0), 10, 1).is_none());
    }

    #[test]
    fn probability_of_improvement_counts_pairs_with_half_ties() {
        assert_eq!(probability_of_improvement(&[1.0, 2.0], &[3.0]), Some(1.0));
        assert_eq!(probability_of_improvement(&[1.0, 3.0], &[2.0]), Some(0.5));
        assert_eq!(probability_of_improvement(&[2.0], &[2.0]), Some(0.5));
        assert_eq!(probability_of_improvement(&[], &[2.0]), None);
        let e = improvement_estimate(&[0.9, 0.95, 1.1], &[1.0], 1).unwrap();
        assert!((e.value - 2.0 / 3.0).abs() < 1e-15);
        assert!(e.lo >= 0.0 && e.hi <= 1.0 && e.lo < e.hi);
    }

    #[test]
    fn wilson_matches_the_closed_form() {
        // 0 of 10: [0, z²/(n + z²)].
        let z2 = 1.959_963_984_540_054_f64.powi(2);
        let e = wilson(0, 10).unwrap();
        assert_eq!(e.lo, 0.0);
        assert!((e.hi - z2 / (10.0 + z2)).abs() < 1e-12);
        // 5 of 10 is symmetric about ½ (statsmodels: 0.2366, 0.7634).
        let h = wilson(5, 10).unwrap();
        assert!((h.lo - 0.236_593_090_6).abs() < 1e-9 && (h.lo + h.hi - 1.0).abs() < 1e-12);
        assert!(wilson(1, 0).is_none() && wilson(3, 2).is_none());
    }

    #[test]
    fn kendall_tau_b_matches_scipy() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(kendall_tau(&x, &x), Some(1.0));
        assert_eq!(kendall_tau(&x, &[5.0, 4.0, 3.0, 2.0, 1.0]), Some(-1.0));
        // scipy.stats.kendalltau([1,2,3,4,5], [1,3,2,5,4]) = 0.6; with a tie ([1,1,2,3,4]) 9/√90
        assert!((kendall_tau(&x, &[1.0, 3.0, 2.0, 5.0, 4.0]).unwrap() - 0.6).abs() < 1e-15);
        let t = kendall_tau(&x, &[1.0, 1.0, 2.0, 3.0, 4.0]).unwrap();
        assert!((t - 0.948_683_298_050_513_7).abs() < 1e-12, "{t}");
        assert_eq!(kendall_tau(&x, &[1.0; 5]), None);
    }

    #[test]
    fn half_splits_list_each_unordered_split_once() {
        assert_eq!(half_splits(4).len(), 3);
        assert_eq!(half_splits(5).len(), 10);
        assert_eq!(half_splits(10).len(), 126);
        assert_eq!(half_splits(20), vec![(0..10).collect::<Vec<_>>()]);
        assert!(half_splits(1).is_empty());
    }
}
