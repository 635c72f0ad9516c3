//! The study layer's limits (docs/LIMITS.md), checked in one place for the CLI, study files and
//! the Python package: seeds, budgets, worker threads ([`init_threads`], the one thread rule of
//! every entry point) and batch sizes. File-size caps are in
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

/// The longest `gfsclik bench` waits for the loading of a study in the process that checks it
/// first (2 min): loading opens the plugin libraries the study names and creates each entry's
/// optimizer; a library whose initializer or `create` never returns is refused past it.
/// Loading the committed leaderboard's study takes well under a second.
pub const LOAD_TIMEOUT_S: u64 = 120;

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

/// Most genomes one evaluation call takes (Python `evaluate_batch`, `evaluate_task`,
/// `evaluate_task_instances`): the optimizers' batch cap [`gfsclik_optimizer::MAX_BATCH`]
/// (65 536, ~32 MiB of genes); a larger batch is refused, naming its size, before it is
/// converted.
pub const MAX_EVALUATION_BATCH: usize = gfsclik_optimizer::MAX_BATCH;

/// Most per-instance results one `evaluate_task_instances` call returns (genomes × instances):
/// 2²⁰, each a Python dict of five metrics (~300 bytes), so at most ~0.3 GB.
pub const MAX_INSTANCE_RESULTS: usize = 1 << 20;

/// Checks the size of an evaluation batch (`what` names the argument) against
/// at most [`MAX_EVALUATION_BATCH`] genomes (an empty batch is an empty answer).
///
/// # Errors
/// An error naming `what`, the size and the cap.
pub fn check_batch(what: &str, genomes: usize) -> Result<usize> {
    if genomes > MAX_EVALUATION_BATCH {
        return Err(StudyError::value(
            what,
            format!("{genomes} genomes"),
            format!(
                "at most {MAX_EVALUATION_BATCH} genomes per call (docs/LIMITS.md): split the batch"
            ),
        ));
    }
    Ok(genomes)
}

/// The environment variable rayon reads for the size of its global pool.
pub const THREADS_ENV: &str = "RAYON_NUM_THREADS";

/// The worker-thread count asked for by `RAYON_NUM_THREADS`, checked against
/// 1..=[`MAX_THREADS`]: `None` when it is unset, empty or `0` (rayon's "one thread per core").
/// Anything else that is not an integer in the range is refused (rayon alone would silently
/// use one thread per core for `abc`, and spawn 100 000 threads for `100000`).
///
/// # Errors
/// An error naming `RAYON_NUM_THREADS`, its value and the range (`300`, `100000`, `abc`).
pub fn threads_from_env() -> Result<Option<usize>> {
    let Some(value) = std::env::var_os(THREADS_ENV) else {
        return Ok(None);
    };
    let text = value.to_string_lossy();
    let text = text.trim();
    match text.parse::<i128>() {
        _ if text.is_empty() => Ok(None),
        Ok(0) => Ok(None),
        Ok(n) => check_threads(THREADS_ENV, n).map(Some),
        Err(_) => Err(StudyError::value(
            THREADS_ENV,
            text,
            format!("an integer in 1..={MAX_THREADS}"),
        )),
    }
}

/// **The one thread rule** of every entry point (each CLI command, the Python package on
/// import): `threads` (`--threads`, already checked by the caller) or else
/// [`threads_from_env`], checked before any thread starts, then rayon's global pool is built
/// with that many threads (one per core when neither asks). Building it here, once, means no
/// later read of the environment can size it differently.
///
/// # Errors
/// The bound's error of [`check_threads`] / [`threads_from_env`]; an error when the pool cannot
/// be started, or was already started with another size.
pub fn init_threads(threads: Option<usize>) -> Result<usize> {
    let threads = match threads {
        Some(n) => Some(check_threads("--threads", n as i128)?),
        None => threads_from_env()?,
    };
    let built = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build_global();
    let running = rayon::current_num_threads();
    match (built, threads) {
        (Ok(()), _) => Ok(running),
        // Built before (by an earlier call in this process): fine if it has the size asked for.
        (Err(_), None) => Ok(running),
        (Err(_), Some(n)) if n == running => Ok(running),
        (Err(e), Some(n)) => Err(StudyError::invalid(format!(
            "cannot start {n} worker threads: {e} (the pool has {running})"
        ))),
    }
}

/// The one integer range check of the study layer: `value` in `lo..=hi`, else an error naming
/// `key`, the value as given and the range.
///
/// # Errors
/// [`StudyError`] naming `key`.
pub fn check_integer(key: &str, value: i128, lo: u128, hi: u128) -> Result<u128> {
    let signed = |b: u128| i128::try_from(b).unwrap_or(i128::MAX);
    check_integer_in(key, value, signed(lo), signed(hi)).map(|v| v.unsigned_abs())
}

/// [`check_integer`] for a range that may include negative integers (an integer inside a
/// Python config dict: any 64-bit integer).
///
/// # Errors
/// [`integer_error`] naming `key`.
pub fn check_integer_in(key: &str, value: i128, lo: i128, hi: i128) -> Result<i128> {
    if (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(integer_error(key, value, lo, hi))
    }
}

/// The message of every integer out of its range, or not an integer at all (`given` is the
/// value as written: `2.0 (a float)`): `` `key` = given: expected an integer in lo..=hi``.
pub fn integer_error(key: &str, given: impl std::fmt::Display, lo: i128, hi: i128) -> StudyError {
    StudyError::value(key, given, format!("an integer in {lo}..={hi}"))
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
        assert_eq!(check_batch("genomes", 65_536).unwrap(), 65_536);
        let e = check_batch("genomes", 65_537).unwrap_err().to_string();
        assert!(
            e.contains("`genomes` = 65537 genomes") && e.contains("65536"),
            "{e}"
        );
    }

    #[test]
    fn the_thread_variable_is_checked_before_any_thread_starts() {
        // The only test of this crate that touches the variable (tests share the process):
        // rayon's pool is started first, so no other test can read a value set here.
        let _ = rayon::current_num_threads();
        let with = |v: Option<&str>| {
            match v {
                Some(v) => std::env::set_var(THREADS_ENV, v),
                None => std::env::remove_var(THREADS_ENV),
            }
            let r = threads_from_env();
            std::env::remove_var(THREADS_ENV);
            r
        };
        let huge = "9".repeat(60);
        for bad in ["300", "100000", "257", "-1", "abc", "2.0", huge.as_str()] {
            let e = with(Some(bad)).unwrap_err().to_string();
            assert_eq!(
                e,
                format!("`RAYON_NUM_THREADS` = {bad}: expected an integer in 1..=256"),
                "{bad}"
            );
        }
        assert_eq!(with(Some("256")).unwrap(), Some(256));
        assert_eq!(with(Some(" 3 ")).unwrap(), Some(3));
        for default in [None, Some(""), Some(" "), Some("0")] {
            assert_eq!(with(default).unwrap(), None, "{default:?}");
        }
        // The pool rule refuses a bad --threads before building anything.
        assert!(init_threads(Some(0)).is_err());
        assert!(init_threads(Some(100_000)).is_err());
    }
}
