//! Ctrl-C during a long call. Python runs its signal handlers only on the main thread
//! and only when asked, so a call that computes for long asks them about every
//! [`CHECK_INTERVAL`]: a study's calling thread from its wait loop
//! (`montecarlo::run_study`), a call computing on the calling thread (`simulate`, a
//! batched law's step) through a [`SignalCheck`] its loop polls between chunks of steps
//! ([`crate::interrupt`]).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use pyo3::prelude::*;

/// How often a long call lets Python run its signal handlers.
pub(super) const CHECK_INTERVAL: Duration = Duration::from_millis(50);

/// Asked between chunks of a computation on the calling thread (GIL released or held):
/// once [`CHECK_INTERVAL`] has passed since the last time, takes the GIL and runs the
/// signal handlers; the first exception one raises (Ctrl-C's `KeyboardInterrupt`) stops
/// the computation and is kept for the call to raise.
pub(super) struct SignalCheck {
    start: Instant,
    /// Nanoseconds after `start` at which to check next.
    next: AtomicU64,
    raised: Mutex<Option<PyErr>>,
}

impl SignalCheck {
    pub(super) fn new() -> Self {
        SignalCheck {
            start: Instant::now(),
            next: AtomicU64::new(CHECK_INTERVAL.as_nanos() as u64),
            raised: Mutex::new(None),
        }
    }

    /// Whether to stop: a signal handler raised (now or before).
    pub(super) fn stop(&self) -> bool {
        let now = self.start.elapsed().as_nanos() as u64;
        if now < self.next.load(Ordering::Relaxed) {
            return false;
        }
        self.next
            .store(now + CHECK_INTERVAL.as_nanos() as u64, Ordering::Relaxed);
        let Ok(mut raised) = self.raised.lock() else {
            return true;
        };
        if raised.is_none() {
            *raised = Python::attach(|py| py.check_signals()).err();
        }
        raised.is_some()
    }

    /// The exception a signal handler raised, if any.
    pub(super) fn take(&self) -> Option<PyErr> {
        self.raised.lock().ok().and_then(|mut e| e.take())
    }
}

/// Runs `work`, which cannot stop midway, on a thread of its own while the calling
/// thread, GIL released, lets Python run its signal handlers every [`CHECK_INTERVAL`]:
/// a `KeyboardInterrupt` is raised at once, and the work finishes on its thread with its
/// result discarded. For a single long computation (`surface_roots()` at high degree);
/// loops over steps ask a [`SignalCheck`] instead.
pub(super) fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, mut rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        // The receiver is gone if the call was interrupted: nothing to deliver.
        let _ = tx.send(work());
    });
    loop {
        // (a `&mut` moves into the closure: a receiver may be sent, not shared)
        let waiting = &mut rx;
        match py.detach(move || waiting.recv_timeout(CHECK_INTERVAL)) {
            Ok(out) => return Ok(out),
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => py.check_signals()?,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                return Err(crate::Error::Internal(
                    "the computing thread stopped without a result".into(),
                )
                .into())
            }
        }
    }
}
