//! Long native work that Ctrl-C can stop: [`interruptible`] runs it on a worker thread with the
//! interpreter released and looks for signals while it runs, so a `KeyboardInterrupt` is raised
//! within about one episode (the work checks the stop flag before each episode) instead of
//! when the whole batch is done.

use crate::errors::GfsClikError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// How often the interpreter looks for a signal while native work runs.
const POLL: Duration = Duration::from_millis(20);

/// Runs `work(stop)` with the interpreter released and checks for signals every [`POLL`]. On a
/// signal (Ctrl-C: `KeyboardInterrupt`, or whatever the signal handler raises) `stop` is raised,
/// the work is waited for (it must return soon after `stop`: within about one episode) and the
/// handler's exception is returned; its result is dropped. `work` returns `None` only when it
/// was stopped. The result does not depend on the polling: the work runs exactly as it would
/// without it.
pub fn interruptible<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&AtomicBool) -> Option<T> + Send,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let done = (Mutex::new(false), Condvar::new());
    std::thread::scope(|scope| {
        let handle = scope.spawn(|| {
            // Marks the work finished when it returns or panics, so no wait below can hang.
            let _finished = Finished(&done);
            work(&stop)
        });
        let mut raised: Option<PyErr> = None;
        loop {
            let finished = py.detach(|| {
                let (lock, signal) = &done;
                let guard = lock
                    .lock()
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                let (guard, _) = signal
                    .wait_timeout_while(guard, POLL, |finished| !*finished)
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
                *guard
            });
            if finished || handle.is_finished() {
                break;
            }
            if let Err(e) = py.check_signals() {
                stop.store(true, Ordering::Relaxed);
                raised = Some(e);
                // Wait for the work to notice (it looks at `stop` before every episode).
                py.detach(|| {
                    let (lock, signal) = &done;
                    let guard = lock
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner);
                    drop(
                        signal
                            .wait_while(guard, |finished| !*finished)
                            .unwrap_or_else(std::sync::PoisonError::into_inner),
                    );
                });
                break;
            }
        }
        let out = py.detach(|| handle.join()).map_err(|_| {
            GfsClikError::new_err("the native evaluation panicked (a bug): no result")
        })?;
        match (raised, out) {
            (Some(e), _) => Err(e),
            (None, Some(v)) => Ok(v),
            // Stopped without a signal seen here cannot happen; say so rather than guess.
            (None, None) => Err(GfsClikError::new_err(
                "the native evaluation stopped without a signal (a bug): no result",
            )),
        }
    })
}

/// Sets the flag of [`interruptible`] and wakes the interpreter's thread when dropped.
struct Finished<'a>(&'a (Mutex<bool>, Condvar));

impl Drop for Finished<'_> {
    fn drop(&mut self) {
        let (lock, signal) = self.0;
        *lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner) = true;
        signal.notify_all();
    }
}
