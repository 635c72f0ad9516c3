//! A value axis that is linear or logarithmic, with its own tick positions (plotters' log axis
//! gives no ticks on ranges narrower than a decade), plus clipping of polylines to a chart box
//! (plotters does not clip).

use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use std::ops::Range;

/// A linear or base-10 logarithmic axis over `[lo, hi]` (`0 < lo` when logarithmic).
#[derive(Debug, Clone)]
pub(super) struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
    major: Vec<f64>,
    minor: Vec<f64>,
}

impl Axis {
    /// A linear axis over `lo..hi` (made non-empty if needed).
    pub(super) fn linear(lo: f64, hi: f64) -> Self {
        let (lo, hi) = non_empty(lo, hi);
        let step = nice_step((hi - lo) / 6.0);
        let major = multiples(lo, hi, step);
        let minor = multiples(lo, hi, step / 5.0);
        Self {
            lo,
            hi,
            log: false,
            major,
            minor,
        }
    }

    /// A logarithmic axis over `lo..hi`, `0 < lo < hi` (repaired if not).
    pub(super) fn log(lo: f64, hi: f64) -> Self {
        let lo = if lo > 0.0 && lo.is_finite() {
            lo
        } else {
            1e-12
        };
        let hi = if hi > lo && hi.is_finite() {
            hi
        } else {
            lo * 10.0
        };
        let (k0, k1) = (lo.log10().ceil() as i32, hi.log10().floor() as i32);
        let decades: Vec<i32> = (k0..=k1).collect();
        let (major, minor) = if decades.len() >= 3 {
            let stride = decades.len().div_ceil(8).max(1);
            let major: Vec<f64> = decades
                .iter()
                .enumerate()
                .filter(|(i, _)| i % stride == 0)
                .map(|(_, &k)| 10f64.powi(k))
                .collect();
            let minor = if stride == 1 && decades.len() <= 7 {
                mantissa_ticks(lo, hi, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0])
            } else {
                decades.iter().map(|&k| 10f64.powi(k)).collect()
            };
            (major, minor)
        } else {
            let one_two_five = mantissa_ticks(lo, hi, &[1.0, 2.0, 5.0]);
            let all = mantissa_ticks(lo, hi, &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]);
            if one_two_five.len() >= 3 {
                (one_two_five, all)
            } else if all.len() >= 3 {
                (all.clone(), all)
            } else {
                // Narrower than a decade or so: nice linear ticks, placed logarithmically.
                let step = nice_step((hi - lo) / 5.0);
                (multiples(lo, hi, step), multiples(lo, hi, step / 5.0))
            }
        };
        Self {
            lo,
            hi,
            log: true,
            major,
            minor,
        }
    }

    /// An axis covering `values` (finite ones): logarithmic when no value is negative and the
    /// positive ones span more than `log_decades` decades; linear otherwise.
    /// Padded by `pad` of the span (a factor on log axes) on each side. Values at or below zero
    /// on a log axis are drawn at its floor (see [`Axis::clamp`]).
    pub(super) fn auto(values: &[f64], log_decades: f64, pad: f64) -> Self {
        let finite = || values.iter().copied().filter(|v| v.is_finite());
        // Not `super::bounds`, which drops absurd values: here 10¹⁵ penalties must show.
        let Some((lo, hi)) = finite().fold(None, |acc: Option<(f64, f64)>, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        }) else {
            return Self::linear(0.0, 1.0);
        };
        let min_pos = finite().filter(|&v| v > 0.0).fold(f64::INFINITY, f64::min);
        if lo >= 0.0 && min_pos.is_finite() && hi / min_pos > 10f64.powf(log_decades) {
            let factor = (hi / min_pos).powf(pad);
            Self::log(min_pos / factor, hi * factor)
        } else {
            let r = super::padded(lo, hi, pad);
            Self::linear(r.start, r.end)
        }
    }

    /// Whether the axis is logarithmic.
    pub(super) fn is_log(&self) -> bool {
        self.log
    }

    /// The lower end of the axis.
    pub(super) fn lo(&self) -> f64 {
        self.lo
    }

    /// The upper end of the axis.
    pub(super) fn hi(&self) -> f64 {
        self.hi
    }

    /// `v` in the axis's own linear space (log10 on a log axis; the floor for v ≤ 0).
    fn fwd(&self, v: f64) -> f64 {
        if self.log {
            if v > 0.0 {
                v.log10()
            } else {
                self.lo.log10()
            }
        } else {
            v
        }
    }

    fn inv(&self, u: f64) -> f64 {
        if self.log {
            10f64.powf(u)
        } else {
            u
        }
    }

    /// `v` clamped into the axis range.
    pub(super) fn clamp(&self, v: f64) -> f64 {
        if v.is_nan() {
            self.lo
        } else {
            v.clamp(self.lo, self.hi)
        }
    }
}

/// Tick label: up to 4 significant digits, scientific notation outside 10⁻³…10⁵.
pub(super) fn sci(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return if v == 0.0 { "0".into() } else { format!("{v}") };
    }
    let mag = v.abs().log10().floor();
    if (-3.0..5.0).contains(&mag) {
        let decimals = (3.0 - mag).max(0.0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{v:.1e}");
        // "1.0e15" → "1e15"
        s.replace(".0e", "e")
    }
}

impl Ranged for Axis {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        let (a, b) = (self.fwd(self.lo), self.fwd(self.hi));
        let t = (self.fwd(*value) - a) / (b - a);
        let t = if t.is_finite() {
            t.clamp(-10.0, 10.0)
        } else {
            0.0
        };
        (f64::from(limit.0) + t * f64::from(limit.1 - limit.0)).round() as i32
    }

    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            let mut all = self.major.clone();
            all.extend(&self.minor);
            all
        } else {
            self.major.clone()
        }
    }

    fn range(&self) -> Range<f64> {
        self.lo..self.hi
    }
}

/// `lo..hi` made non-empty and finite.
fn non_empty(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi > lo {
        (lo, hi)
    } else {
        let r = super::padded(lo, lo, 0.0);
        (r.start, r.end)
    }
}

/// 1, 2, 2.5 or 5 × 10ᵏ, the smallest not below `raw`.
fn nice_step(raw: f64) -> f64 {
    if !(raw > 0.0 && raw.is_finite()) {
        return 1.0;
    }
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * p)
}

/// The multiples of `step` within `[lo, hi]` (at most 200).
fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    if step.is_nan() || step <= 0.0 {
        return Vec::new();
    }
    let first = (lo / step).ceil();
    (0..200)
        .map(|i| (first + f64::from(i)) * step)
        .take_while(|&v| v <= hi + step * 1e-9)
        .map(|v| if v.abs() < step * 1e-9 { 0.0 } else { v })
        .collect()
}

/// m × 10ᵏ for every m of `mantissas` and every k, within `[lo, hi]`.
fn mantissa_ticks(lo: f64, hi: f64, mantissas: &[f64]) -> Vec<f64> {
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mut out = Vec::new();
    for k in k0..=k1 {
        for m in mantissas {
            let v = m * 10f64.powi(k);
            if v >= lo * (1.0 - 1e-12) && v <= hi * (1.0 + 1e-12) {
                out.push(v);
            }
        }
    }
    out
}

/// The parts of the polyline `points` inside the box of the axes, each a polyline (in data
/// coordinates; clipped in the axes' own linear/log space).
pub(super) fn clip_polyline(points: &[(f64, f64)], xa: &Axis, ya: &Axis) -> Vec<Vec<(f64, f64)>> {
    let bx = (xa.fwd(xa.lo), xa.fwd(xa.hi));
    let by = (ya.fwd(ya.lo), ya.fwd(ya.hi));
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let to_data = |(u, v): (f64, f64)| (xa.inv(u), ya.inv(v));
    if points.len() == 1 {
        let p = (xa.fwd(points[0].0), ya.fwd(points[0].1));
        if inside(p, bx, by) {
            return vec![vec![points[0]]];
        }
        return Vec::new();
    }
    for w in points.windows(2) {
        let a = (xa.fwd(w[0].0), ya.fwd(w[0].1));
        let b = (xa.fwd(w[1].0), ya.fwd(w[1].1));
        match clip_segment(a, b, bx, by) {
            Some((ca, cb)) => {
                if ca != a || current.is_empty() {
                    if !current.is_empty() {
                        pieces.push(std::mem::take(&mut current));
                    }
                    current.push(if ca == a { w[0] } else { to_data(ca) });
                }
                current.push(if cb == b { w[1] } else { to_data(cb) });
                if cb != b {
                    pieces.push(std::mem::take(&mut current));
                }
            }
            None => {
                if !current.is_empty() {
                    pieces.push(std::mem::take(&mut current));
                }
            }
        }
    }
    if !current.is_empty() {
        pieces.push(current);
    }
    pieces
}

fn inside((x, y): (f64, f64), bx: (f64, f64), by: (f64, f64)) -> bool {
    (bx.0..=bx.1).contains(&x) && (by.0..=by.1).contains(&y)
}

/// Liang–Barsky clipping of the segment a–b to the box.
#[allow(clippy::type_complexity)]
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    bx: (f64, f64),
    by: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - bx.0),
        (dx, bx.1 - a.0),
        (-dy, a.1 - by.0),
        (dy, by.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
    Some((
        if t0 > 0.0 { at(t0) } else { a },
        if t1 < 1.0 { at(t1) } else { b },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axis_has_ticks_on_narrow_and_wide_ranges() {
        for (lo, hi) in [
            (55.0, 70.0),
            (30.0, 900.0),
            (10.0, 1e16),
            (1e-4, 1e-3),
            (1.0, 1.0001),
        ] {
            let a = Axis::log(lo, hi);
            assert!(a.major.len() >= 2, "{lo}..{hi}: {:?}", a.major);
            assert!(a.major.len() <= 12, "{lo}..{hi}: {:?}", a.major);
            assert!(a.major.iter().all(|&v| v >= lo * 0.999 && v <= hi * 1.001));
        }
    }

    #[test]
    fn auto_handles_zeros_identical_and_wide() {
        assert!(!Axis::auto(&[0.0, 0.0], 2.0, 0.05).is_log());
        assert!(!Axis::auto(&[5.0, 5.0], 2.0, 0.05).is_log());
        assert!(!Axis::auto(&[], 2.0, 0.05).is_log());
        let wide = Axis::auto(&[0.0, 1e-3, 10.0], 2.0, 0.05);
        assert!(wide.is_log());
        assert!(wide.lo() > 0.0 && wide.lo() < 1e-3);
        assert!(!Axis::auto(&[-1.0, 1e-3, 10.0], 2.0, 0.05).is_log());
    }

    #[test]
    fn clipping_keeps_inside_parts() {
        let xa = Axis::linear(0.0, 10.0);
        let ya = Axis::log(1.0, 100.0);
        let pieces = clip_polyline(
            &[(0.0, 1e15), (2.0, 1e15), (2.0, 50.0), (9.0, 50.0)],
            &xa,
            &ya,
        );
        assert_eq!(pieces.len(), 1);
        let p = &pieces[0];
        assert!((p[0].0 - 2.0).abs() < 1e-9 && (p[0].1 - 100.0).abs() < 1e-6);
        assert_eq!(p.last().copied(), Some((9.0, 50.0)));
    }

    #[test]
    fn labels() {
        assert_eq!(sci(1e15), "1e15");
        assert_eq!(sci(60.0), "60");
        assert_eq!(sci(0.0123), "0.0123");
        assert_eq!(sci(2.5e-5), "2.5e-5");
    }
}
