//! How numbers read in reports, boards, figures and progress messages.

/// `v` with about 6 significant digits: fixed notation for moderate magnitudes, scientific
/// otherwise (e.g. penalties of 10¹⁵).
pub fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor();
    if !(-4.0..6.0).contains(&mag) {
        return format!("{v:.5e}");
    }
    let decimals = (5.0 - mag).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `n` and the noun, singular for one: `counted(1, "thread")` is "1 thread", `counted(2,
/// "thread")` "2 threads".
pub fn counted(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_read_in_the_singular_for_one() {
        assert_eq!(counted(1, "thread"), "1 thread");
        assert_eq!(counted(0, "thread"), "0 threads");
        assert_eq!(counted(2, "thread"), "2 threads");
    }

    #[test]
    fn numbers_are_readable() {
        assert_eq!(num(0.0), "0");
        assert_eq!(num(73.012345678), "73.0123");
        assert_eq!(num(0.00721234567), "0.00721235");
        assert_eq!(num(4.0), "4");
        assert_eq!(num(1e15), "1.00000e15");
        assert_eq!(num(-2.5), "-2.5");
        assert_eq!(num(123456.7), "123457");
    }
}
