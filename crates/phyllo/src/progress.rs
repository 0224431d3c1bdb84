//! Progress and cancellation: the one hook every workflow's `run` takes.
//!
//! A workflow announces its stages ([`Progress::stage`]) and the steps done in each
//! ([`Progress::advance`]: a pair matched, a capture measured), and asks between steps
//! whether it should stop ([`Progress::cancelled`]); when asked to, it returns
//! [`Error::Cancelled`](crate::Error::Cancelled) without writing anything more. The `phyllo`
//! command drives progress bars with it, the screening platform's workers renew their job
//! leases from it, and the Python package checks for Ctrl-C in it.
//!
//! ```
//! use phyllo::progress::{Cancel, Progress};
//!
//! let cancel = Cancel::default();
//! assert!(!cancel.cancelled());
//! cancel.cancel();
//! assert!(phyllo::progress::checkpoint(&cancel).is_err());
//! ```

use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{Error, Result};

/// Told how a workflow advances; asked whether it should stop. Every method has a default
/// that does nothing, so an implementation overrides only what it needs.
pub trait Progress: Sync {
    /// A new stage begins (`"match"`, `"pairs"`), with `total` steps (0: not known).
    fn stage(&self, name: &str, total: u64) {
        let _ = (name, total);
    }

    /// `steps` more steps of the current stage are done.
    fn advance(&self, steps: u64) {
        let _ = steps;
    }

    /// Whether the caller wants the run to stop. Workflows ask between steps, never inside
    /// an image kernel, so a run stops within one step's time.
    fn cancelled(&self) -> bool {
        false
    }
}

/// No progress reports and no cancellation.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Progress for Quiet {}

/// Cancellation by a flag that another thread (a signal handler, a watchdog) sets.
#[derive(Debug, Default)]
pub struct Cancel(AtomicBool);

impl Cancel {
    /// Asks the run to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

impl Progress for Cancel {
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// [`Error::Cancelled`] when the run should stop, else `Ok`.
pub fn checkpoint(progress: &dyn Progress) -> Result<()> {
    if progress.cancelled() {
        Err(Error::Cancelled)
    } else {
        Ok(())
    }
}
