//! The optimizer layer's limits (docs/LIMITS.md): the largest batch one `ask` may return, and
//! the generic count check the bundled optimizers apply to their sizes.

/// Most candidates one `ask` may return (2¹⁶ = 65 536): ~32 MiB of a 62-gene batch, copied
/// once by the host, far above any useful population (the paper's GA uses 20, CMA-ES's default
/// for 62 genes is 16). The host refuses a larger count before it reads or allocates anything
/// (the C ABI cannot tell it how large the plugin's buffer really is), and every bundled
/// optimizer refuses a configuration whose batches would be larger.
pub const MAX_BATCH: usize = 1 << 16;

/// Most variables of a search space (2¹⁶; the genome has 62): with [`MAX_BATCH`] it bounds a
/// batch to 2³² values, and a space to ~1.5 MiB of bounds.
pub const MAX_DIMENSION: usize = 1 << 16;

/// The time one plugin call (`create`, `ask`, `tell`, `status_json`, `destroy`) is expected to
/// return within (60 s; the bundled optimizers' calls take milliseconds at every accepted
/// configuration). A call still running past it is reported as not responding
/// ([`crate::host::calls_in_progress`]): by `gfsclik train` at Ctrl-C, instead of promising
/// a partial result that may never come.
pub const PLUGIN_CALL_LIMIT: std::time::Duration = std::time::Duration::from_secs(60);

/// Checks that the integer `value` of the configuration field `field` is in `lo..=hi`; the
/// message names the field, its value and the range, like every optimizer configuration error.
///
/// # Errors
/// `"{field} = {value} is invalid: expected an integer in {lo}..={hi}"`.
pub fn check_count<T>(field: &str, value: T, lo: usize, hi: usize) -> Result<usize, String>
where
    T: TryInto<usize> + std::fmt::Display + Copy,
{
    value
        .try_into()
        .ok()
        .filter(|n| (lo..=hi).contains(n))
        .ok_or_else(|| format!("{field} = {value} is invalid: expected an integer in {lo}..={hi}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_outside_the_range_are_named() {
        assert_eq!(check_count("batch_size", 3usize, 1, MAX_BATCH), Ok(3));
        let e = check_count("batch_size", 100_000_000usize, 1, MAX_BATCH).unwrap_err();
        assert_eq!(
            e,
            "batch_size = 100000000 is invalid: expected an integer in 1..=65536"
        );
        assert!(check_count("n", -1i64, 1, 2).is_err());
    }
}
