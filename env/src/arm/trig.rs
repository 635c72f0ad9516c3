//! sin and cos of one angle together, in one range reduction.
//!
//! The standard library evaluates `sin` and `cos` as two separate libm calls; the arm needs both
//! for each of its three absolute link angles, five times per control step (controller + four
//! RK4 stages), which makes them the largest cost of a step. This evaluates the pair with one
//! Cody–Waite reduction modulo π/2 and the fdlibm kernel polynomials (Sun Microsystems,
//! `k_sin.c`/`k_cos.c`, error < 1 ulp on [−π/4, π/4]). Angles beyond ±2²⁰·π/2 and non-finite
//! values fall back to the standard library, so results stay correct everywhere.

// The constants are written as fdlibm prints them, to be checkable against its source.
#![allow(clippy::excessive_precision)]

/// π/2 split into three parts for the reduction (fdlibm `pio2_1`, `pio2_2`, `pio2_3`): the first
/// two have 33 significant bits, so k·part is exact for |k| < 2²⁰.
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;

const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// (sin x, cos x).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // Round to nearest by the 1.5·2⁵² trick: `f64::round` is a libm call on baseline x86-64.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let y = x * TWO_OVER_PI;
    if y.is_nan() || y.abs() >= 1_048_576.0 {
        return x.sin_cos();
    }
    let kf = (y + SHIFTER) - SHIFTER;
    let r = ((x - kf * PIO2_1) - kf * PIO2_2) - kf * PIO2_3;
    let z = r * r;
    let z2 = z * z;
    let z4 = z2 * z2;
    // Estrin's scheme: the same polynomials as fdlibm's Horner form, with a shorter dependency
    // chain (this is latency-bound).
    let sp = (S1 + z * S2) + z2 * (S3 + z * S4) + z4 * (S5 + z * S6);
    let s = r + r * z * sp;
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let poly = z2 * ((C1 + z * C2) + z2 * (C3 + z * C4) + z4 * (C5 + z * C6));
    // fdlibm's compensated form of 1 − z/2 + z²·poly.
    let c = w + (((1.0 - w) - hz) + poly);
    match (kf as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / f64::EPSILON / b.abs().max(f64::MIN_POSITIVE).max(1e-300)
    }

    #[test]
    fn agrees_with_the_standard_library_to_a_few_ulp() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut worst_abs: f64 = 0.0;
        for i in 0..200_000 {
            let x = match i % 3 {
                0 => rng.gen_range(-7.0..7.0),
                1 => rng.gen_range(-100.0..100.0),
                _ => rng.gen_range(-1e5..1e5),
            };
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst_abs = worst_abs.max((s - s0).abs()).max((c - c0).abs());
            // Relative accuracy where the value is not tiny.
            if s0.abs() > 1e-3 {
                assert!(ulps(s, s0) < 4.0, "sin({x}) = {s} vs {s0}");
            }
            if c0.abs() > 1e-3 {
                assert!(ulps(c, c0) < 4.0, "cos({x}) = {c} vs {c0}");
            }
        }
        assert!(
            worst_abs < 4.0 * f64::EPSILON * 8.0,
            "worst absolute error {worst_abs:e}"
        );
    }

    #[test]
    fn exact_points_and_fallbacks() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(std::f64::consts::FRAC_PI_2);
        assert!((s - 1.0).abs() < 1e-16 && c.abs() < 1e-16);
        let (s, c) = sin_cos(1e300);
        let (s0, c0) = 1e300f64.sin_cos();
        assert_eq!((s.to_bits(), c.to_bits()), (s0.to_bits(), c0.to_bits()));
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, _) = sin_cos(f64::INFINITY);
        assert!(s.is_nan());
    }
}
