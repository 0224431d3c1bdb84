//! Long computations without the GIL: the work runs on a thread of its own while the calling
//! thread waits with the GIL released, waking every 50 ms to check for Ctrl-C (Python's
//! signal handlers run only there) and to call the progress callback. On Ctrl-C, or when the
//! callback returns `False`, the work is asked to stop through phyllo's progress hook and the
//! call raises once it has.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::Duration;

use phyllo::progress::Progress;
use pyo3::prelude::*;

use crate::errors::{self, Kind};

/// How often the waiting thread wakes.
const POLL: Duration = Duration::from_millis(50);

/// What the worker reports and the caller reads: phyllo's [`Progress`] on shared state.
#[derive(Default)]
pub(crate) struct Tracker {
    cancel: AtomicBool,
    stage: Mutex<(String, u64)>,
    done: AtomicU64,
    finished: Mutex<bool>,
    wake: Condvar,
}

impl Progress for Tracker {
    fn stage(&self, name: &str, total: u64) {
        *self.stage.lock().unwrap_or_else(PoisonError::into_inner) = (name.to_owned(), total);
        self.done.store(0, Ordering::Relaxed);
    }

    fn advance(&self, steps: u64) {
        self.done.fetch_add(steps, Ordering::Relaxed);
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

impl Tracker {
    /// Waits up to [`POLL`] for the work to finish; whether it has.
    fn wait(&self) -> bool {
        let done = self.finished.lock().unwrap_or_else(PoisonError::into_inner);
        let (done, _) = self
            .wake
            .wait_timeout_while(done, POLL, |d| !*d)
            .unwrap_or_else(PoisonError::into_inner);
        *done
    }

    fn finish(&self) {
        *self.finished.lock().unwrap_or_else(PoisonError::into_inner) = true;
        self.wake.notify_all();
    }

    fn snapshot(&self) -> (String, u64, u64) {
        let (name, total) = self
            .stage
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        (name, self.done.load(Ordering::Relaxed), total)
    }
}

/// Marks the work finished when dropped, so that a panic wakes the caller too.
struct Finish<'a>(&'a Tracker);

impl Drop for Finish<'_> {
    fn drop(&mut self) {
        self.0.finish();
    }
}

/// Runs `work` without the GIL (see the module). `callback(stage, done, total)` is called
/// whenever the progress changed, from the calling thread; a `False` return cancels.
pub(crate) fn detached<T: Send>(
    py: Python<'_>,
    callback: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&Tracker) -> phyllo::Result<T> + Send,
) -> PyResult<T> {
    let tracker = Tracker::default();
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| {
            let _finish = Finish(&tracker);
            work(&tracker)
        });
        let mut stop: Option<PyErr> = None;
        let mut last = None;
        loop {
            let finished = py.detach(|| tracker.wait());
            if stop.is_none() {
                if let Err(e) = py.check_signals() {
                    tracker.cancel.store(true, Ordering::Relaxed);
                    stop = Some(e);
                } else if let Some(cb) = callback {
                    let now = tracker.snapshot();
                    if last.as_ref() != Some(&now) && !now.0.is_empty() {
                        match cb.call1(now.clone()) {
                            Ok(r) if r.is(pyo3::types::PyBool::new(py, false)) => {
                                tracker.cancel.store(true, Ordering::Relaxed);
                            }
                            Ok(_) => {}
                            Err(e) => {
                                tracker.cancel.store(true, Ordering::Relaxed);
                                stop = Some(e);
                            }
                        }
                        last = Some(now);
                    }
                }
            }
            if finished {
                break;
            }
        }
        let outcome = py.detach(|| worker.join());
        match (stop, outcome) {
            (Some(e), _) => Err(e),
            (None, Ok(Ok(v))) => Ok(v),
            (None, Ok(Err(e))) => Err(errors::to_py(py, &e)),
            (None, Err(panic)) => {
                let what = panic
                    .downcast_ref::<&str>()
                    .map(|s| (*s).to_owned())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                Err(errors::raise(
                    py,
                    Kind::Other,
                    vec![format!("internal error (please report it): {what}")],
                ))
            }
        }
    })
}
