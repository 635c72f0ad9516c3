//! The core's limits (docs/LIMITS.md lists every one with its reason) and the generic checks
//! every layer applies to new fields: [`check_range`] for a finite number in a closed range,
//! [`check_count`] for an integer count, and [`strict_array`] / [`strict_matrix`], serde
//! deserializers of fixed-length arrays that refuse a wrong length in every format (the `toml`
//! crate, unlike `serde_json`, silently drops the extra elements of a `[T; N]`).

use crate::error::{EnvError, Result};
use serde::de::{Deserialize, Deserializer, Error as _, IgnoredAny, SeqAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;

pub use crate::error::{check_positive, check_range, fmt_num};

/// Shortest and longest link of the arm (m): a millimetre to 10 m. Outside it the dynamics are
/// ill-conditioned (a 1e10 m link gives infinite torques and a `null` fitness).
pub const LINK_LENGTH_M: (f64, f64) = (1e-3, 10.0);
/// Lightest and heaviest point mass of the arm (kg): a gram to 100 kg (the payload's cap).
/// Heavier masses overflow the effort integral to infinity.
pub const MASS_KG: (f64, f64) = (1e-3, 100.0);
/// Joint limits lie within ±2π rad (one turn either way); a range is at least 1 mrad wide, so the
/// normalized joint position of eq. 14 stays finite.
pub const JOINT_LIMIT_RAD: (f64, f64) = (-2.0 * std::f64::consts::PI, 2.0 * std::f64::consts::PI);
/// Narrowest joint range (rad), see [`JOINT_LIMIT_RAD`].
pub const MIN_JOINT_RANGE_RAD: f64 = 1e-3;
/// Most Monte Carlo trajectories (50× the paper's 200): each costs one episode per evaluated
/// solution and about 6 KB when listed (`gfsclik scenarios --all --json`), so the largest set
/// lists in ~60 MB and is evaluated in minutes, where 10⁶ needed more than 6 GB.
pub const MAX_MONTE_CARLO: usize = 10_000;
/// Range of the scheduler's normalisation constants `e_norm_m` and `edot_norm_mps`.
pub const NORM_RANGE: (f64, f64) = (1e-6, 1e3);
/// Largest magnitude of each component of a state, acceleration or torque handed to the arm's
/// model functions from outside (`gfsclik.Arm`: `q` rad, `dq` rad/s, `ddq` rad/s², `tau` N·m):
/// 10¹². Every model output stays finite inside it for every accepted arm (the Coriolis terms
/// grow with q̇², the energy with m·l²·q̇²; `dq = 1e160` gave NaN and `energy` inf), with
/// hundreds of orders of magnitude to spare; it is far beyond any physical joint (the plant's
/// divergence speed is at most 10⁹). See [`crate::arm::check_joint_vector`].
pub const ARM_INPUT_MAX: f64 = 1e12;

/// Checks that an integer `value` named `name` is in `lo..=hi` (any integer type: a negative or
/// too large value is refused before it is converted). The error carries the value as given.
pub fn check_count<T>(name: &str, value: T, lo: usize, hi: usize) -> Result<usize>
where
    T: TryInto<usize> + fmt::Display + Copy,
{
    value
        .try_into()
        .ok()
        .filter(|n| (lo..=hi).contains(n))
        .ok_or_else(|| EnvError::InvalidParameter {
            name: name.to_string(),
            value: value.to_string(),
            expected: format!("an integer in {lo}..={hi}"),
        })
}

/// A `[T; N]` that deserializes only from a sequence of exactly `N` elements (see
/// [`strict_array`]).
struct Strict<T, const N: usize>([T; N]);

struct StrictVisitor<T, const N: usize>(PhantomData<T>);

impl<'de, T: Deserialize<'de>, const N: usize> Visitor<'de> for StrictVisitor<T, N> {
    type Value = Strict<T, N>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of length {N}")
    }

    fn visit_seq<A: SeqAccess<'de>>(
        self,
        mut seq: A,
    ) -> std::result::Result<Self::Value, A::Error> {
        let mut items = Vec::with_capacity(N);
        while items.len() < N {
            match seq.next_element::<T>()? {
                Some(item) => items.push(item),
                None => break,
            }
        }
        // Count (without keeping) what follows, so the message gives the length as written.
        let mut given = items.len();
        while seq.next_element::<IgnoredAny>()?.is_some() {
            given += 1;
        }
        if given != N {
            return Err(A::Error::invalid_length(given, &self));
        }
        let array: [T; N] = items
            .try_into()
            .map_err(|_| A::Error::invalid_length(given, &self))?;
        Ok(Strict(array))
    }
}

impl<'de, T: Deserialize<'de>, const N: usize> Deserialize<'de> for Strict<T, N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        d.deserialize_seq(StrictVisitor(PhantomData))
    }
}

/// Deserializes a `[T; N]` field from exactly `N` elements: `#[serde(deserialize_with =
/// "gfsclik_env::limits::strict_array")]`. Too few or too many give the same error in every
/// format, "invalid length {given}, expected an array of length {N}" (the readers of
/// `gfsclik-study` prefix it with the key).
pub fn strict_array<'de, D, T, const N: usize>(d: D) -> std::result::Result<[T; N], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Strict::<T, N>::deserialize(d).map(|s| s.0)
}

/// [`strict_array`] for a `[[T; C]; R]` field: both the rows and each row are checked.
pub fn strict_matrix<'de, D, T, const R: usize, const C: usize>(
    d: D,
) -> std::result::Result<[[T; C]; R], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    Strict::<Strict<T, C>, R>::deserialize(d).map(|s| s.0.map(|row| row.0))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    // Exact values are the point: the parser must not change them.
    #![allow(clippy::float_cmp)]
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    struct Doc {
        #[serde(deserialize_with = "strict_array")]
        v: [f64; 3],
        #[serde(deserialize_with = "strict_matrix", default)]
        m: [[f64; 2]; 2],
    }

    #[test]
    fn strict_arrays_refuse_every_wrong_length() {
        let ok: Doc = serde_json::from_str(r#"{"v": [1, 2, 3], "m": [[1, 2], [3, 4]]}"#).unwrap();
        assert_eq!(ok.v, [1.0, 2.0, 3.0]);
        assert_eq!(ok.m, [[1.0, 2.0], [3.0, 4.0]]);
        for (text, given, n) in [
            (r#"{"v": [1, 2, 3, 4]}"#, 4, 3),
            (r#"{"v": [1, 2]}"#, 2, 3),
            (r#"{"v": []}"#, 0, 3),
            (r#"{"v": [1, 2, 3], "m": [[1, 2], [3, 4], [5, 6]]}"#, 3, 2),
            (r#"{"v": [1, 2, 3], "m": [[1, 2], [3, 4, 5]]}"#, 3, 2),
        ] {
            let e = serde_json::from_str::<Doc>(text).unwrap_err().to_string();
            let want = format!("invalid length {given}, expected an array of length {n}");
            assert!(e.contains(&want), "{text}: {e}");
        }
    }

    #[test]
    fn counts_are_checked_in_any_integer_type() {
        assert_eq!(check_count("n", 5u64, 1, 10).unwrap(), 5);
        let e = check_count("n", -1i64, 1, 10).unwrap_err().to_string();
        assert!(e.contains("`n` = -1") && e.contains("1..=10"), "{e}");
        assert!(check_count("n", u64::MAX, 1, 10).is_err());
        assert!(check_count("n", 0usize, 1, 10).is_err());
    }
}
