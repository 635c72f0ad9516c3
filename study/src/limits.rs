//! The study layer's limits (docs/LIMITS.md), checked in one place for the CLI, study files and
//! the Python package: seeds, budgets and worker threads. File-size caps are in
//! [`crate::files`] ([`crate::files::MAX_DOCUMENT_BYTES`], [`crate::files::MAX_RECORDS_BYTES`]).

use crate::error::{Result, StudyError};

/// Most seeds a study may list or count (a typo guard: 10 000 runs per entry and scenario).
pub const MAX_SEEDS: u64 = 10_000;

/// Most closed-loop episodes one run may budget (10⁸, about a week of episodes on one core):
/// a run only keeps one curve point per batch, so the bound is on time, not memory.
pub const MAX_BUDGET: u64 = 100_000_000;

/// Most worker threads (`--threads`, `RAYON_NUM_THREADS`): 256, 128× this machine's 2 cores.
/// Results never depend on the count; 100 000 threads spent over a minute being spawned.
pub const MAX_THREADS: usize = 256;

/// The default per-run time limit of a study run of a plugin library (`gfsclik bench
/// --run-timeout`): 4 h, ~27× the longest run of the committed leaderboard (~9 min). Such a
/// run executes in a process of its own; past the limit the process is ended and the run
/// recorded as failed.
pub const DEFAULT_RUN_TIMEOUT_S: u64 = 4 * 3600;

/// The longest per-run time limit `--run-timeout` accepts (30 days; a typo guard).
pub const MAX_RUN_TIMEOUT_S: u64 = 30 * 24 * 3600;

/// Checks a per-run time limit in seconds against 1..=[`MAX_RUN_TIMEOUT_S`].
///
/// # Errors
/// An error naming `key`, the value and the range.
pub fn check_run_timeout(key: &str, seconds: i128) -> Result<u64> {
    check_integer(key, seconds, 1, u128::from(MAX_RUN_TIMEOUT_S)).map(|s| s as u64)
}

/// Checks an evaluation budget (`--budget`, a study's `budget`) against 1..=[`MAX_BUDGET`].
///
/// # Errors
/// [`StudyError::Value`]-style error naming `key` and the range.
pub fn check_budget(key: &str, budget: i128) -> Result<u64> {
    check_integer(key, budget, 1, u128::from(MAX_BUDGET)).map(|b| b as u64)
}

/// Checks a number of worker threads (`key` names where it came from) against
/// 1..=[`MAX_THREADS`].
///
/// # Errors
/// An error naming `key`, the value and the range.
pub fn check_threads(key: &str, threads: i128) -> Result<usize> {
    check_integer(key, threads, 1, MAX_THREADS as u128).map(|t| t as usize)
}

/// The one integer range check of the study layer: `value` in `lo..=hi`, else an error naming
/// `key`, the value as given and the range.
///
/// # Errors
/// [`StudyError`] naming `key`.
pub fn check_integer(key: &str, value: i128, lo: u128, hi: u128) -> Result<u128> {
    match u128::try_from(value) {
        Ok(n) if (lo..=hi).contains(&n) => Ok(n),
        _ => Err(StudyError::value(
            key,
            value,
            format!("an integer in {lo}..={hi}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn ranges_name_the_key_and_the_bounds() {
        assert_eq!(check_threads("--threads", 2).unwrap(), 2);
        let e = check_threads("--threads", 100_000).unwrap_err().to_string();
        assert!(
            e.contains("--threads") && e.contains("100000") && e.contains("1..=256"),
            "{e}"
        );
        assert!(check_budget("budget", 0).is_err());
        assert!(check_budget("budget", -1).is_err());
        assert_eq!(check_budget("budget", 40).unwrap(), 40);
    }
}
