//! Mamdani fuzzy inference with five triangular membership functions per variable.
//!
//! This is the gain scheduler's inner loop (DESIGN.md, "Fuzzy gain scheduler"): two FIS map the
//! normalised tracking error `e ∈ [0, 1]` and its rate `ė ∈ [−1, 1]` to a scale `u ∈ [0, 1]` for
//! K_p and K_d. AND = min, implication = min, aggregation = max, centroid defuzzification.
//!
//! Everything here runs twice per control step (1000 steps per simulated second), so nothing
//! allocates: memberships come from the interval structure of the partition, only the ≤ 4 rules
//! that can fire are evaluated, and the centroid is computed exactly from the piecewise-linear
//! aggregated output instead of by sampling.

use std::fmt;

use serde::{Deserialize, Serialize};

/// The five linguistic labels, in order: Very Small, Small, Medium, Large, Very Large.
pub const LABELS: [&str; 5] = ["VS", "S", "M", "L", "VL"];

/// Range of the (normalised) tracking-error input `e`.
pub const E_RANGE: [f64; 2] = [0.0, 1.0];
/// Range of the (normalised) tracking-error-rate input `ė`.
pub const EDOT_RANGE: [f64; 2] = [-1.0, 1.0];
/// Range of the output `u` (the gain scale before the paper's factor 2).
pub const OUT_RANGE: [f64; 2] = [0.0, 1.0];

/// A linguistic label; serialised as `"VS"`, `"S"`, `"M"`, `"L"`, `"VL"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[allow(clippy::upper_case_acronyms)] // the paper's own labels; they are also the JSON strings
pub enum Label {
    /// Very Small (index 0).
    VS,
    /// Small (index 1).
    S,
    /// Medium (index 2).
    M,
    /// Large (index 3).
    L,
    /// Very Large (index 4).
    VL,
}

impl Label {
    /// All labels in index order.
    pub const ALL: [Label; 5] = [Label::VS, Label::S, Label::M, Label::L, Label::VL];

    /// Position 0..=4 of the label (VS = 0 … VL = 4); also the index of its membership function.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The label at position `index`, or `None` when `index > 4`.
    pub const fn from_index(index: usize) -> Option<Label> {
        match index {
            0 => Some(Label::VS),
            1 => Some(Label::S),
            2 => Some(Label::M),
            3 => Some(Label::L),
            4 => Some(Label::VL),
            _ => None,
        }
    }

    /// The label's name as written in [`LABELS`] and in genome files.
    pub const fn as_str(self) -> &'static str {
        LABELS[self as usize]
    }

    /// The label called `name` (exact, case-sensitive match against [`LABELS`]).
    pub fn from_name(name: &str) -> Option<Label> {
        Label::ALL.into_iter().find(|label| label.as_str() == name)
    }
}

impl fmt::Display for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Five triangular membership functions VS, S, M, L, VL forming a Ruspini partition of
/// `[lo, hi]`.
///
/// With centre `c = (lo + hi) / 2` and free vertices `a ∈ [lo, c]`, `b ∈ [c, hi]`, the vertex
/// list is `v = [lo, a, c, b, hi]` and MF `k` is `tri(v[k−1], v[k], v[k+1])` (with `v[−1] = lo`,
/// `v[5] = hi`): VS = tri(lo, lo, a), S = tri(lo, a, c), M = tri(a, c, b), L = tri(c, b, hi),
/// VL = tri(b, hi, hi). On each interval `[v[j], v[j+1]]` only MF `j` (falling 1 → 0) and MF
/// `j+1` (rising 0 → 1) are non-zero, so the memberships always sum to 1.
///
/// The fields are private so that `c` always matches `lo` and `hi`; read them with the getters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Partition5 {
    lo: f64,
    a: f64,
    c: f64,
    b: f64,
    hi: f64,
}

impl Partition5 {
    /// The partition of `[lo, hi]` with free vertices `a` and `b`.
    ///
    /// Requires `lo < hi`, `lo ≤ a ≤ c ≤ b ≤ hi` (checked only by `debug_assert!`: validating
    /// genes is the genome's job, and this sits on the path that builds every evaluated FIS).
    /// Coincident vertices (`a = lo`, `a = c`, `b = c`, `b = hi`) are allowed; see
    /// [`memberships`](Self::memberships) for how they are handled.
    pub fn new(lo: f64, hi: f64, a: f64, b: f64) -> Self {
        let c = 0.5 * (lo + hi);
        debug_assert!(
            lo < hi && lo <= a && a <= c && c <= b && b <= hi,
            "Partition5 needs lo < hi and lo <= a <= c <= b <= hi, got lo={lo} a={a} c={c} b={b} hi={hi}"
        );
        Self { lo, a, c, b, hi }
    }

    /// Lower end of the range (peak of VS).
    pub fn lo(&self) -> f64 {
        self.lo
    }

    /// Free vertex `a ∈ [lo, c]` (peak of S).
    pub fn a(&self) -> f64 {
        self.a
    }

    /// Centre `c = (lo + hi) / 2` (peak of M).
    pub fn c(&self) -> f64 {
        self.c
    }

    /// Free vertex `b ∈ [c, hi]` (peak of L).
    pub fn b(&self) -> f64 {
        self.b
    }

    /// Upper end of the range (peak of VL).
    pub fn hi(&self) -> f64 {
        self.hi
    }

    /// The vertex list `[lo, a, c, b, hi]`; MF `k` peaks at element `k`.
    pub fn vertices(&self) -> [f64; 5] {
        [self.lo, self.a, self.c, self.b, self.hi]
    }

    /// MF `k` (0 = VS … 4 = VL) as `[left foot, peak, right foot]`.
    ///
    /// # Panics
    /// If `k > 4`.
    pub fn triangle(&self, k: usize) -> [f64; 3] {
        let v = self.vertices();
        [v[k.saturating_sub(1)], v[k], v[(k + 1).min(4)]]
    }

    /// Locates `x`: returns `(j, t)` such that the memberships are `1 − t` for MF `j`, `t` for
    /// MF `j + 1` and 0 for the others, with `j ∈ 0..=3` and `t ∈ [0, 1]`.
    ///
    /// `j` is the first non-degenerate interval `[v[j], v[j+1]]` (`v[j+1] > v[j]`) containing
    /// the clamped `x`. Because `v` is sorted, the first interval whose right end is `≥ x` is
    /// `j = #{k ∈ 1..=3 : x > v[k]}`; for `j ≥ 1` it satisfies `v[j] < x ≤ v[j+1]`, so it is
    /// non-degenerate. Only `j = 0` can be degenerate, and only when `a = lo` and `x = lo`;
    /// then the next interval `[a, c]` (non-degenerate because `c > lo`) is used.
    #[inline]
    fn locate(&self, x: f64) -> (usize, f64) {
        // Clamp into the range; written so that NaN lands on `lo` (NaN fails `x >= lo`).
        let x = if x >= self.lo {
            x.min(self.hi)
        } else {
            self.lo
        };
        let v = self.vertices();
        let j = usize::from(x > v[1]) + usize::from(x > v[2]) + usize::from(x > v[3]);
        let j = j.max(usize::from(v[1] <= v[0]));
        // Division rather than a precomputed reciprocal: at x = v[j+1] numerator and
        // denominator are the same subtraction, so t is exactly 1 and the falling MF exactly 0.
        let t = (x - v[j]) / (v[j + 1] - v[j]);
        (j, t)
    }

    /// Degrees of membership of `x` in VS, S, M, L, VL.
    ///
    /// At most two entries are non-zero (adjacent labels) and the entries sum to 1 (exactly, in
    /// floating point: `(1 − t) + t` rounds to 1 for every `t ∈ [0, 1]`). Conventions:
    ///
    /// * `x` is clamped to `[lo, hi]`: below `lo` it is treated as `lo`, above `hi` as `hi`,
    ///   NaN as `lo` (callers pass finite, already clamped inputs; this only keeps the result a
    ///   valid partition).
    /// * `x` is placed in the *first* non-degenerate interval `[v[j], v[j+1]]` that contains
    ///   it, and the two memberships are linear there. Hence at an ordinary vertex `v[k]` MF `k`
    ///   is exactly 1, and where vertices coincide the zero-width interval is skipped:
    ///   - `a = lo`: VS has zero width and is never active; `x = lo` gives S = 1 (the limit
    ///     from inside the range, so the FIS output is continuous at `x = lo`);
    ///   - `b = hi`: likewise VL is never active; `x = hi` gives L = 1;
    ///   - `a = c` (or `b = c`): at `x = c` the left interval wins, so S = 1 (or M = 1). The
    ///     partition itself jumps there (S drops from 1 to 0 as M rises from 0 to 1), so any
    ///     choice is a convention for a single point.
    ///
    /// Without coincident vertices this is exactly the triangles of the type documentation,
    /// with VS = 1 for `x ≤ lo` and VL = 1 for `x ≥ hi`.
    #[inline]
    pub fn memberships(&self, x: f64) -> [f64; 5] {
        let (j, t) = self.locate(x);
        let mut mu = [0.0; 5];
        mu[j] = 1.0 - t;
        mu[j + 1] = t;
        mu
    }
}

/// A two-input (e, ė), one-output Mamdani FIS with 25 rules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fis {
    /// Partition of the error input `e` (range [`E_RANGE`]).
    pub e: Partition5,
    /// Partition of the error-rate input `ė` (range [`EDOT_RANGE`]).
    pub edot: Partition5,
    /// Partition of the output `u` (range [`OUT_RANGE`]).
    pub out: Partition5,
    /// `rules[i_e][i_edot]` is the output label index (0 = VS … 4 = VL) of the rule
    /// "IF e is label i_e AND ė is label i_edot". Every entry must be ≤ 4.
    pub rules: [[u8; 5]; 5],
}

impl Fis {
    /// Aggregated firing strength `w_k` of each output label for the inputs `(e, edot)`.
    ///
    /// Rule strength is `min(μ_e[i_e], μ_ė[i_edot])` (AND = min); `w_k` is the max over the
    /// rules whose consequent is label `k` (aggregation = max). Only the ≤ 4 rules whose input
    /// memberships can be non-zero are evaluated. Inputs are clamped as in
    /// [`Partition5::memberships`].
    ///
    /// # Panics
    /// If a `rules` entry is greater than 4 (a [`Genome`](crate::genome::Genome) never builds
    /// such a table).
    #[inline]
    pub fn strengths(&self, e: f64, edot: f64) -> [f64; 5] {
        let (je, te) = self.e.locate(e);
        let (jd, td) = self.edot.locate(edot);
        let mu_e = [(je, 1.0 - te), (je + 1, te)];
        let mu_d = [(jd, 1.0 - td), (jd + 1, td)];
        let mut w = [0.0_f64; 5];
        for &(ie, me) in &mu_e {
            let row = &self.rules[ie];
            for &(id, md) in &mu_d {
                let k = usize::from(row[id]);
                w[k] = max_num(w[k], min_num(me, md));
            }
        }
        w
    }

    /// The crisp output `u ∈ [out.lo, out.hi]` for the inputs `(e, edot)`: the exact centroid
    /// (see [`centroid`]) of the output MFs clipped at [`strengths`](Self::strengths).
    ///
    /// # Panics
    /// If a `rules` entry is greater than 4.
    #[inline]
    pub fn infer(&self, e: f64, edot: f64) -> f64 {
        // Strengths are mins of memberships, so already in [0, 1]: skip the sanitising.
        centroid_of_valid(&self.out, &self.strengths(e, edot))
    }
}

/// Exact centroid of `f(x) = max_k min(w_k, μ_k(x))` over the range of `out`, the Mamdani
/// output of label strengths `w` (implication = min, aggregation = max).
///
/// Strengths are read as clamped to `[0, 1]` (a strength above 1 clips nothing since μ ≤ 1;
/// a negative or NaN strength counts as "not fired"). The result always lies in
/// `[out.lo, out.hi]`. When `f` has zero area:
///
/// * no label fired (all `w_k = 0`; impossible with inputs located by a Ruspini partition, but
///   defined): the centre `c` of the output range;
/// * only zero-width MFs fired (VS with `a = lo`, VL with `b = hi`, M with `a = c = b`): the
///   strength-weighted mean of their peaks. This is the limit of the centroid as those MFs
///   shrink to zero width (a lone fired MF's clipped area collapses onto its peak); returning
///   `c` instead would make the output jump when a GA pushes a vertex onto its bound.
///
/// # Derivation
///
/// `f` is piecewise linear, so its area and first moment have closed forms; nothing is sampled.
/// Only non-degenerate intervals `[v_j, v_{j+1}]` (width `h > 0`) of the vertex list carry area.
/// Write `x = v_j + h t`, `t ∈ [0, 1]`. There only MF `j` (`μ_j = 1 − t`) and MF `j+1`
/// (`μ_{j+1} = t`) are non-zero, so with `p = w_j`, `q = w_{j+1}`
///
/// ```text
///     f(t) = max(g₁(t), g₂(t)),   g₁ = min(p, 1 − t),   g₂ = min(q, t).
/// ```
///
/// **Kinks.** Each `min` is linear except at its own kink (`t = 1 − p`, resp. `t = q`); the
/// `max` adds kinks only where a piece of one meets a piece of the other: `t = p`, `t = 1 − q`,
/// `t = 1/2` (`p = q` is constant against constant: no kink). So `f` is linear between
/// consecutive points of `{0, 1} ∪ ({1 − p, q, p, 1 − q, 1/2} ∩ (0, 1))`; the tests integrate
/// exactly that construction (sorted candidates, trapezoid/Simpson per piece) as an oracle.
///
/// **Order of the kinks.** `g₁` is non-increasing and `g₂` non-decreasing, with
/// `g₁(0) − g₂(0) = p ≥ 0 ≥ −q = g₁(1) − g₂(1)`, so they cross once, at `t*`, and `f = g₁`
/// on `[0, t*]`, `f = g₂` on `[t*, 1]`. Since `f_{p,q}(t) = f_{q,p}(1 − t)`, take `p ≤ q`
/// first. Then `t* = s := min(p, 1/2)` (`p = t` if `p ≤ 1/2`, else `1 − t = t`; for `p = q`
/// `f` is constant around `t*`, so this choice is as good as any), `g₁`'s kink `1 − p` matters
/// only if below `s`, and `g₂`'s kink `q ≥ p ≥ s` always lies after `t*`. With
/// `k = min(1 − p, s)`:
///
/// ```text
///     f = p on [0, k],   1 − t on [k, s],   t on [s, q],   q on [q, 1].
/// ```
///
/// **Integrals** (each piece integrated exactly):
///
/// ```text
///     2A = 2∫f dt   = 2pk + [(1 − k)² − (1 − s)²] + (q² − s²) + 2q(1 − q)
///                   = 2pk + 2(s − k) + k² − 2s² + 2q − q²
///     6T = 6∫t f dt = 3pk² + [3(s² − k²) − 2(s³ − k³)] + 2(q³ − s³) + 3q(1 − q²)
///                   = 3pk² + 3(s² − k²) + 2k³ − 4s³ + 3q − q³
/// ```
///
/// For `p > q`, reflect: `A(p, q) = A(q, p)` and `T(p, q) = A(q, p) − T(q, p)`.
///
/// **Back to x.** With `dx = h dt` and `x = v_j + h t`: `∫f dx = h A`,
/// `∫x f dx = h (v_j A + h T)`. Summing over the four intervals gives the area and the first
/// moment; the centroid is their ratio, `Σ h (3 v_j 2A + h 6T) / (3 Σ h 2A)`. Zero-width
/// intervals (`h = 0`) and unfired pairs (`p = q = 0`, where all of `s, k` vanish) contribute
/// exactly 0, so all four intervals are summed unconditionally: a fixed, branch-free
/// computation that the compiler vectorises, faster than predicting which intervals to skip.
pub fn centroid(out: &Partition5, w: &[f64; 5]) -> f64 {
    // Not `clamp`, which would keep NaN: here NaN fails `wk > 0.0` and becomes 0.
    let w = w.map(|wk| if wk > 0.0 { min_num(wk, 1.0) } else { 0.0 });
    centroid_of_valid(out, &w)
}

/// [`centroid`] for strengths already in `[0, 1]` (as [`Fis::strengths`] returns).
#[inline]
fn centroid_of_valid(out: &Partition5, w: &[f64; 5]) -> f64 {
    let v = out.vertices();
    // Per-interval 2·area and 6·moment, summed as a tree to keep the dependency chain short.
    let mut area2 = [0.0; 4];
    let mut moment6 = [0.0; 4];
    for j in 0..4 {
        let h = v[j + 1] - v[j];
        let (a2, t6) = unit_interval_integrals(w[j], w[j + 1]);
        area2[j] = h * a2;
        moment6[j] = h * (3.0 * v[j] * a2 + h * t6);
    }
    let area2 = (area2[0] + area2[1]) + (area2[2] + area2[3]);
    let moment6 = (moment6[0] + moment6[1]) + (moment6[2] + moment6[3]);
    if area2 > 0.0 {
        // centroid = (moment6 / 6) / (area2 / 2). Rounding could put the ratio an ulp outside
        // the range; the true value is inside.
        return max_num(min_num(moment6 / (3.0 * area2), out.hi), out.lo);
    }
    zero_area_centroid(out, w)
}

/// The defined result when `f` has zero area; see [`centroid`]. Kept out of line: it is never
/// reached with a valid FIS whose fired output MFs have non-zero width.
#[cold]
#[inline(never)]
fn zero_area_centroid(out: &Partition5, w: &[f64; 5]) -> f64 {
    let total: f64 = w.iter().sum();
    if total > 0.0 {
        let weighted: f64 = w.iter().zip(out.vertices()).map(|(wk, vk)| wk * vk).sum();
        (weighted / total).clamp(out.lo, out.hi)
    } else {
        out.c
    }
}

/// `(2A, 6T)` with `A = ∫₀¹ f dt`, `T = ∫₀¹ t f dt` for
/// `f(t) = max(min(p, 1 − t), min(q, t))`, `p = w_fall, q = w_rise ∈ [0, 1]`; see [`centroid`]
/// for the derivation. (The factors 2 and 6 are divided out once, by the caller.)
#[inline]
fn unit_interval_integrals(w_fall: f64, w_rise: f64) -> (f64, f64) {
    // Solve the case p ≤ q on (lo, hi) = (min, max), then reflect if p > q.
    let p = min_num(w_fall, w_rise);
    let q = max_num(w_fall, w_rise);
    let s = min_num(p, 0.5); // the crossing t*
    let k = min_num(1.0 - p, s); // g₁'s kink, if before t*
    let (k2, s2, q2) = (k * k, s * s, q * q);
    let a2 = 2.0 * p * k + 2.0 * (s - k) + k2 - 2.0 * s2 + 2.0 * q - q2;
    let t6 = 3.0 * p * k2 + 3.0 * (s2 - k2) + 2.0 * k2 * k - 4.0 * s2 * s + 3.0 * q - q2 * q;
    // Reflection, written as arithmetic rather than a branch (the comparison is data-dependent
    // and unpredictable); exact, since `keep` is 0 or 1 and both terms are finite.
    let keep = f64::from(u8::from(w_fall <= w_rise));
    let t6 = keep * t6 + (1.0 - keep) * (3.0 * a2 - t6);
    (a2, t6)
}

/// `min` for the hot path, whose operands are never NaN (inputs are clamped with NaN mapped to
/// `lo`, strengths sanitised on entry): compiles to a single `minsd`, where `f64::min` must
/// also handle NaN. (With a NaN operand the result would be `b`.)
#[inline(always)]
fn min_num(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// `max` for operands that are never NaN; see [`min_num`].
#[inline(always)]
fn max_num(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Independent generic triangle `tri(x; l, p, r)` (feet `l`, `r`, peak `p`), written without
    /// the partition code. Zero-width sides are handled by the strict comparisons: with `l = p`
    /// the rising branch is never taken, with `p = r` the falling one.
    fn tri(x: f64, l: f64, p: f64, r: f64) -> f64 {
        if x < l || x > r {
            0.0
        } else if x < p {
            (x - l) / (p - l)
        } else if x > p {
            (r - x) / (r - p)
        } else {
            1.0
        }
    }

    /// The five triangles written out by hand from the vertices (not via `Partition5`).
    fn hand_triangles(lo: f64, a: f64, b: f64, hi: f64) -> [[f64; 3]; 5] {
        let c = 0.5 * (lo + hi);
        [[lo, lo, a], [lo, a, c], [a, c, b], [c, b, hi], [b, hi, hi]]
    }

    /// Midpoint-rule centroid of `max_k min(w_k, tri_k(x))` with `n` samples; `None` when the
    /// sampled area is (numerically) zero.
    fn numeric_centroid(lo: f64, a: f64, b: f64, hi: f64, w: &[f64; 5], n: usize) -> Option<f64> {
        let tris = hand_triangles(lo, a, b, hi);
        let dx = (hi - lo) / n as f64;
        let (mut area, mut moment) = (0.0, 0.0);
        for i in 0..n {
            let x = lo + (i as f64 + 0.5) * dx;
            let mut f = 0.0_f64;
            for k in 0..5 {
                let [l, p, r] = tris[k];
                f = f.max(w[k].min(tri(x, l, p, r)));
            }
            area += f * dx;
            moment += x * f * dx;
        }
        (area > 1e-9).then(|| moment / area)
    }

    /// A random free vertex in `[lo, hi]`, often exactly on one of the bounds to exercise the
    /// degenerate cases.
    fn vertex(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
        match rng.gen_range(0..5) {
            0 => lo,
            1 => hi,
            _ => rng.gen_range(lo..=hi),
        }
    }

    fn random_partition(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> Partition5 {
        let c = 0.5 * (lo + hi);
        let a = vertex(rng, lo, c);
        let b = vertex(rng, c, hi);
        Partition5::new(lo, hi, a, b)
    }

    fn random_fis(rng: &mut ChaCha8Rng) -> Fis {
        let mut rules = [[0_u8; 5]; 5];
        for row in &mut rules {
            for cell in row {
                *cell = rng.gen_range(0..5);
            }
        }
        Fis {
            e: random_partition(rng, E_RANGE[0], E_RANGE[1]),
            edot: random_partition(rng, EDOT_RANGE[0], EDOT_RANGE[1]),
            out: random_partition(rng, OUT_RANGE[0], OUT_RANGE[1]),
            rules,
        }
    }

    /// A random input over a range slightly wider than `[lo, hi]`, often exactly on a vertex.
    fn random_input(rng: &mut ChaCha8Rng, p: &Partition5) -> f64 {
        match rng.gen_range(0..4) {
            0 => p.vertices()[rng.gen_range(0..5)],
            _ => {
                let margin = 0.1 * (p.hi() - p.lo());
                rng.gen_range(p.lo() - margin..=p.hi() + margin)
            }
        }
    }

    fn assert_close(got: f64, want: f64, tol: f64, what: &str) {
        assert!(
            (got - want).abs() <= tol,
            "{what}: got {got}, want {want} (tolerance {tol})"
        );
    }

    /// The general construction of [`centroid`]'s derivation, kept as an oracle for the closed
    /// form: collect every candidate kink inside (0, 1), sort, integrate each linear piece
    /// (trapezoid for ∫f, Simpson for ∫t f, both exact on linear pieces).
    fn unit_integrals_by_sorting(w_fall: f64, w_rise: f64) -> (f64, f64) {
        let mut ts = vec![0.0, 1.0];
        for cand in [1.0 - w_fall, w_rise, w_fall, 1.0 - w_rise, 0.5] {
            if cand > 0.0 && cand < 1.0 {
                ts.push(cand);
            }
        }
        ts.sort_by(f64::total_cmp);
        let f = |t: f64| (1.0 - t).min(w_fall).max(t.min(w_rise));
        let (mut area, mut moment) = (0.0, 0.0);
        for pair in ts.windows(2) {
            let (t0, t1) = (pair[0], pair[1]);
            let (f0, f1) = (f(t0), f(t1));
            area += (t1 - t0) * (f0 + f1) / 2.0;
            moment += (t1 - t0) / 6.0 * (t0 * (2.0 * f0 + f1) + t1 * (f0 + 2.0 * f1));
        }
        (area, moment)
    }

    #[test]
    fn unit_integrals_match_the_sorting_construction() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let special = [0.0, 0.25, 0.5, 0.75, 1.0];
        for _ in 0..20_000 {
            let mut pick = || match rng.gen_range(0..10) {
                0..=2 => special[rng.gen_range(0..5)],
                3 => rng.gen_range(0.0..=1e-9), // tiny strengths: relative accuracy
                _ => rng.gen_range(0.0..=1.0),
            };
            let (p, q) = (pick(), pick());
            let (a2, t6) = unit_interval_integrals(p, q);
            let (a, t) = (a2 / 2.0, t6 / 6.0);
            let (a_ref, t_ref) = unit_integrals_by_sorting(p, q);
            let what = format!("w = ({p}, {q})");
            assert_close(a, a_ref, 1e-15, &format!("area, {what}"));
            assert_close(t, t_ref, 1e-15, &format!("moment, {what}"));
            // For weights ≤ 1/2 the integrals are simple enough to write down directly; this
            // checks relative accuracy for tiny strengths, where the oracle's breakpoints near
            // 1 (1 − p) lose digits but the closed form must not.
            if p <= 0.5 && q <= 0.5 {
                let (lo, hi) = (p.min(q), p.max(q));
                let a_direct = lo * lo / 2.0 + hi - hi * hi / 2.0;
                let t_rising = (lo * lo * lo - hi * hi * hi) / 6.0 + hi / 2.0;
                let t_direct = if p <= q {
                    t_rising
                } else {
                    a_direct - t_rising
                };
                assert_close(a, a_direct, 1e-14 * a_direct, &format!("area, {what}"));
                assert_close(t, t_direct, 1e-14 * t_direct, &format!("moment, {what}"));
            }
        }
    }

    #[test]
    fn labels_index_names_and_serde() {
        for (i, label) in Label::ALL.into_iter().enumerate() {
            assert_eq!(label.index(), i);
            assert_eq!(Label::from_index(i), Some(label));
            assert_eq!(label.as_str(), LABELS[i]);
            assert_eq!(label.to_string(), LABELS[i]);
            assert_eq!(Label::from_name(LABELS[i]), Some(label));
            let json = serde_json::to_string(&label).expect("serialize label");
            assert_eq!(json, format!("\"{}\"", LABELS[i]));
            let back: Label = serde_json::from_str(&json).expect("deserialize label");
            assert_eq!(back, label);
        }
        assert_eq!(Label::from_index(5), None);
        assert_eq!(Label::from_name("XL"), None);
        assert_eq!(Label::from_name("vs"), None);
    }

    #[test]
    fn partition_vertices_and_triangles() {
        let p = Partition5::new(-1.0, 1.0, -0.3, 0.6);
        assert_eq!(
            p.vertices().map(f64::to_bits),
            [-1.0, -0.3, 0.0, 0.6, 1.0].map(f64::to_bits)
        );
        let want = hand_triangles(-1.0, -0.3, 0.6, 1.0);
        for (k, t) in want.iter().enumerate() {
            assert_eq!(
                p.triangle(k).map(f64::to_bits),
                t.map(f64::to_bits),
                "MF {k}"
            );
        }
    }

    #[test]
    fn memberships_sum_to_one_and_match_triangles() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..5000 {
            let (lo, hi) = if rng.gen_bool(0.5) {
                (0.0, 1.0)
            } else {
                (-1.0, 1.0)
            };
            let p = random_partition(&mut rng, lo, hi);
            let x = random_input(&mut rng, &p);
            let mu = p.memberships(x);
            assert_close(mu.iter().sum(), 1.0, 1e-12, "sum of memberships");
            assert!(mu.iter().all(|m| (0.0..=1.0).contains(m)), "{mu:?}");
            assert!(mu.iter().filter(|m| **m > 0.0).count() <= 2, "{mu:?}");
            // Away from vertices (where coincident vertices need a convention) and inside the
            // range, the memberships are the triangles themselves.
            let v = p.vertices();
            if x > lo && x < hi && v.iter().all(|vk| (x - vk).abs() > 1e-9) {
                let tris = hand_triangles(lo, p.a(), p.b(), hi);
                for k in 0..5 {
                    let [l, pk, r] = tris[k];
                    assert_close(mu[k], tri(x, l, pk, r), 1e-12, "membership vs tri");
                }
            }
        }
    }

    #[test]
    fn memberships_at_vertices_and_outside() {
        let p = Partition5::new(0.0, 1.0, 0.2, 0.7);
        for (k, x) in p.vertices().into_iter().enumerate() {
            let mu = p.memberships(x);
            for (i, m) in mu.iter().enumerate() {
                let want: f64 = if i == k { 1.0 } else { 0.0 };
                assert_eq!(m.to_bits(), want.to_bits(), "x = {x}, MF {i}: {mu:?}");
            }
        }
        assert_eq!(p.memberships(-3.0)[0].to_bits(), 1.0_f64.to_bits());
        assert_eq!(
            p.memberships(f64::NEG_INFINITY)[0].to_bits(),
            1.0_f64.to_bits()
        );
        assert_eq!(p.memberships(7.0)[4].to_bits(), 1.0_f64.to_bits());
        assert_eq!(p.memberships(f64::INFINITY)[4].to_bits(), 1.0_f64.to_bits());
        // NaN is treated like lo.
        assert_eq!(p.memberships(f64::NAN)[0].to_bits(), 1.0_f64.to_bits());
        // Halfway between S's peak and M's peak.
        let mu = p.memberships(0.35);
        assert_close(mu[1], 0.5, 1e-15, "S at 0.35");
        assert_close(mu[2], 0.5, 1e-15, "M at 0.35");
    }

    #[test]
    fn memberships_degenerate_conventions() {
        let one = 1.0_f64.to_bits();
        // a = lo: VS has zero width; lo (and anything below) belongs to S.
        let p = Partition5::new(0.0, 1.0, 0.0, 0.75);
        assert_eq!(p.memberships(0.0)[1].to_bits(), one);
        assert_eq!(p.memberships(-1.0)[1].to_bits(), one);
        assert_eq!(p.memberships(0.25)[0].to_bits(), 0.0_f64.to_bits());
        // b = hi: hi belongs to L.
        let p = Partition5::new(-1.0, 1.0, -0.5, 1.0);
        assert_eq!(p.memberships(1.0)[3].to_bits(), one);
        assert_eq!(p.memberships(2.0)[3].to_bits(), one);
        // a = c: at c the left interval wins (S = 1); just right of c, M takes over.
        let p = Partition5::new(0.0, 1.0, 0.5, 0.75);
        assert_eq!(p.memberships(0.5)[1].to_bits(), one);
        assert!(p.memberships(0.5 + 1e-9)[2] > 0.99);
        // b = c: at c the left interval wins (M = 1).
        let p = Partition5::new(0.0, 1.0, 0.25, 0.5);
        assert_eq!(p.memberships(0.5)[2].to_bits(), one);
        assert!(p.memberships(0.5 + 1e-9)[3] > 0.99);
        // Everything collapsed onto the bounds and the centre.
        let p = Partition5::new(0.0, 1.0, 0.0, 1.0);
        assert_close(p.memberships(0.25)[1], 0.5, 1e-15, "S");
        assert_close(p.memberships(0.25)[2], 0.5, 1e-15, "M");
    }

    #[test]
    fn strengths_match_brute_force_over_all_rules() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..2000 {
            let fis = random_fis(&mut rng);
            let e = random_input(&mut rng, &fis.e);
            let edot = random_input(&mut rng, &fis.edot);
            let (mu_e, mu_d) = (fis.e.memberships(e), fis.edot.memberships(edot));
            let mut want = [0.0_f64; 5];
            for (row, me) in fis.rules.iter().zip(mu_e) {
                for (&k, md) in row.iter().zip(mu_d) {
                    let k = usize::from(k);
                    want[k] = want[k].max(me.min(md));
                }
            }
            let got = fis.strengths(e, edot);
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits));
        }
    }

    #[test]
    fn outputs_stay_in_range() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let fis = random_fis(&mut rng);
            let e = random_input(&mut rng, &fis.e);
            let edot = random_input(&mut rng, &fis.edot);
            let u = fis.infer(e, edot);
            assert!(
                (0.0..=1.0).contains(&u),
                "u = {u} for {fis:?}, e = {e}, edot = {edot}"
            );
        }
    }

    #[test]
    fn exact_centroid_matches_dense_numerical_centroid() {
        const SAMPLES: usize = 100_000;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut compared = 0;
        let mut worst = 0.0_f64;
        for case in 0..200 {
            let out = random_partition(&mut rng, 0.0, 1.0);
            // Two thirds from real inference (≤ 4 rules, strengths summing like a partition),
            // one third arbitrary strength vectors (any subset of labels, ties, w = 1).
            let w = if case % 3 == 0 {
                let mut w = [0.0; 5];
                for wk in &mut w {
                    *wk = match rng.gen_range(0..4) {
                        0 => 0.0,
                        1 => 1.0,
                        _ => rng.gen_range(0.0..=1.0),
                    };
                }
                w
            } else {
                let mut fis = random_fis(&mut rng);
                fis.out = out;
                let e = random_input(&mut rng, &fis.e);
                let edot = random_input(&mut rng, &fis.edot);
                fis.strengths(e, edot)
            };
            let exact = centroid(&out, &w);
            if let Some(numeric) = numeric_centroid(0.0, out.a(), out.b(), 1.0, &w, SAMPLES) {
                assert_close(
                    exact,
                    numeric,
                    1e-6,
                    &format!("centroid for {out:?}, w = {w:?}"),
                );
                worst = worst.max((exact - numeric).abs());
                compared += 1;
            }
        }
        assert!(compared > 150, "only {compared} cases had a non-zero area");
        eprintln!("worst |exact - numeric| over {compared} cases: {worst:e}");
    }

    #[test]
    fn exact_centroid_with_degenerate_vertices() {
        const SAMPLES: usize = 100_000;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let degenerate = [
            (0.0, 0.7), // a = lo
            (0.5, 0.8), // a = c
            (0.3, 0.5), // b = c
            (0.2, 1.0), // b = hi
            (0.0, 1.0), // a = lo, b = hi
            (0.5, 0.5), // a = b = c: M has zero width
            (0.0, 0.5), // a = lo, b = c
            (0.5, 1.0), // a = c, b = hi
        ];
        for &(a, b) in &degenerate {
            let out = Partition5::new(0.0, 1.0, a, b);
            for _ in 0..10 {
                let w: [f64; 5] = std::array::from_fn(|_| {
                    if rng.gen_bool(0.3) {
                        0.0
                    } else {
                        rng.gen_range(0.0..=1.0)
                    }
                });
                let exact = centroid(&out, &w);
                if let Some(numeric) = numeric_centroid(0.0, a, b, 1.0, &w, SAMPLES) {
                    assert_close(
                        exact,
                        numeric,
                        1e-6,
                        &format!("a = {a}, b = {b}, w = {w:?}"),
                    );
                }
            }
        }
    }

    #[test]
    fn centroid_hand_examples() {
        let sym = Partition5::new(0.0, 1.0, 0.25, 0.75);
        // Only M, at full strength or clipped: symmetric about c.
        assert_close(
            centroid(&sym, &[0.0, 0.0, 1.0, 0.0, 0.0]),
            0.5,
            1e-12,
            "M at 1",
        );
        assert_close(
            centroid(&sym, &[0.0, 0.0, 0.3, 0.0, 0.0]),
            0.5,
            1e-12,
            "M at 0.3",
        );
        // VS and VL equally: symmetric again.
        assert_close(
            centroid(&sym, &[0.6, 0.0, 0.0, 0.0, 0.6]),
            0.5,
            1e-12,
            "VS + VL",
        );
        // Only VL = tri(0.75, 1, 1): right triangle, centroid 2/3 of the way to its peak.
        let want = 0.75 + 2.0 / 3.0 * 0.25;
        assert_close(
            centroid(&sym, &[0.0, 0.0, 0.0, 0.0, 1.0]),
            want,
            1e-12,
            "VL at 1",
        );
        // Only S = tri(0, 0.25, 0.5) clipped at 0.5: symmetric trapezoid about 0.25.
        assert_close(
            centroid(&sym, &[0.0, 0.5, 0.0, 0.0, 0.0]),
            0.25,
            1e-12,
            "S at 0.5",
        );
        // VS = tri(0, 0, 0.25) and S = tri(0, 0.25, 0.5), both at 1. On [0, 0.25]
        // f = max(1 − 4x, 4x), a V dipping to 0.5 at 0.125: area 0.1875, symmetric about 0.125.
        // On [0.25, 0.5] f is S's falling side: area 0.125, centroid 0.25 + 0.25/3.
        let want = (0.1875 * 0.125 + 0.125 * (0.25 + 0.25 / 3.0)) / (0.1875 + 0.125);
        assert_close(
            centroid(&sym, &[1.0, 1.0, 0.0, 0.0, 0.0]),
            want,
            1e-12,
            "VS + S",
        );
    }

    #[test]
    fn centroid_zero_area_cases() {
        let sym = Partition5::new(0.0, 1.0, 0.25, 0.75);
        // No rule fired: the centre.
        assert_eq!(centroid(&sym, &[0.0; 5]).to_bits(), 0.5_f64.to_bits());
        // Negative and NaN strengths count as not fired.
        assert_eq!(
            centroid(&sym, &[-1.0, f64::NAN, 0.0, 0.0, 0.0]).to_bits(),
            0.5_f64.to_bits()
        );
        // Only a zero-width VS (a = lo) fired: its peak, the limit as its width shrinks.
        let squashed = Partition5::new(0.0, 1.0, 0.0, 1.0);
        assert_eq!(
            centroid(&squashed, &[0.7, 0.0, 0.0, 0.0, 0.0]).to_bits(),
            0.0_f64.to_bits()
        );
        assert_eq!(
            centroid(&squashed, &[0.0, 0.0, 0.0, 0.0, 0.4]).to_bits(),
            1.0_f64.to_bits()
        );
        assert_close(
            centroid(&squashed, &[0.3, 0.0, 0.0, 0.0, 0.1]),
            0.25,
            1e-15,
            "VS + VL",
        );
        let tiny = Partition5::new(0.0, 1.0, 1e-9, 1.0);
        assert_close(
            centroid(&tiny, &[0.7, 0.0, 0.0, 0.0, 0.0]),
            0.0,
            1e-9,
            "limit",
        );
    }

    #[test]
    fn fis_with_all_medium_rules_outputs_the_centre() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let fis = Fis {
            e: Partition5::new(0.0, 1.0, 0.1, 0.9),
            edot: Partition5::new(-1.0, 1.0, -0.2, 0.3),
            out: Partition5::new(0.0, 1.0, 0.2, 0.8),
            rules: [[2; 5]; 5],
        };
        for _ in 0..200 {
            let e = rng.gen_range(-0.5..=1.5);
            let edot = rng.gen_range(-1.5..=1.5);
            assert_close(fis.infer(e, edot), 0.5, 1e-12, "all-M FIS");
        }
    }

    #[test]
    fn fis_single_rule_example() {
        // e = 0 (VS, with a > lo) and edot = 0 (M): only rule (VS, M) fires, at strength 1.
        let mut rules = [[0_u8; 5]; 5];
        rules[0][2] = 4; // IF e is VS AND edot is M THEN u is VL
        let fis = Fis {
            e: Partition5::new(0.0, 1.0, 0.25, 0.75),
            edot: Partition5::new(-1.0, 1.0, -0.5, 0.5),
            out: Partition5::new(0.0, 1.0, 0.25, 0.75),
            rules,
        };
        assert_eq!(
            fis.strengths(0.0, 0.0).map(f64::to_bits),
            [0.0, 0.0, 0.0, 0.0, 1.0].map(f64::to_bits)
        );
        assert_close(fis.infer(0.0, 0.0), 0.75 + 0.25 * 2.0 / 3.0, 1e-12, "VL");
    }
}
