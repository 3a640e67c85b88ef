//! Buffers sized by user input (runs, steps, recorded runs, lanes) are allocated
//! fallibly: a request the system refuses becomes [`Error::OutOfMemory`] naming what was
//! asked and how many bytes, never an abort of the process. The footprint of a study's
//! results, measured (`benchmarks/RESULTS.md`; per run, `engine::core_bytes_per_run`),
//! lets callers refuse up front what cannot fit.

use crate::error::{Error, Result};
use crate::interrupt::Interrupt;

/// An empty vector with room for `n` values; `what` (a phrase naming the request, e.g.
/// `runs = 100`) and `bytes` (all the request needs) describe the error if the
/// allocation is refused.
pub(crate) fn with_capacity<T>(
    n: usize,
    what: impl FnOnce() -> String,
    bytes: u128,
) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| Error::OutOfMemory {
        what: what(),
        bytes,
    })?;
    Ok(v)
}

/// The bytes the allocator takes for a buffer of `len` values of `T`, as glibc's `malloc`
/// does: the values and its 8-byte header rounded up to 16 bytes (32 at the least), plus,
/// for a type aligned beyond 16 bytes, twice the alignment (the pieces an aligned request
/// leaves beside its block, too small for the other aligned requests: measured, the
/// `N = 25` horizon law's lanes grow the resident memory by 3,043 bytes each, 2,920 were
/// counted with none and 2,984 with one alignment); 0 for an empty buffer. What a law's memories will allocate is counted
/// with it before they are made ([`crate::control::Controller::memory_heap_bytes`]).
pub(crate) const fn heap_bytes<T>(len: usize) -> usize {
    let bytes = len * std::mem::size_of::<T>();
    if bytes == 0 {
        return 0;
    }
    let chunk = (bytes + 8).next_multiple_of(16);
    let align = std::mem::align_of::<T>();
    (if chunk > 32 { chunk } else { 32 }) + if align > 16 { 2 * align } else { 0 }
}

/// Whether `bytes` can be allocated now (reserved once and freed): the up-front check of
/// a request whose parts are allocated later, some of them infallibly (a law's plans).
pub(crate) fn fits(bytes: u128) -> bool {
    usize::try_from(bytes).ok().is_some_and(|b| {
        let mut probe = Vec::<u8>::new();
        let fits = probe.try_reserve_exact(b).is_ok();
        // Kept observable, so that the allocation is not optimised away.
        std::hint::black_box(&mut probe);
        fits
    })
}

/// Values written between two polls of the interrupt while filling a buffer (512 kB of
/// floats: filling gigabytes is page faults, seconds on a loaded machine).
const FILL_CHUNK: usize = 1 << 16;

/// `n` copies of `value` (see [`with_capacity`]), written in chunks with `stop_now` asked
/// between them ([`Error::Interrupted`] if it stops the filling).
pub(crate) fn filled<T: Clone>(
    n: usize,
    value: T,
    what: impl FnOnce() -> String,
    bytes: u128,
    stop_now: Interrupt<'_>,
) -> Result<Vec<T>> {
    let mut v = with_capacity(n, what, bytes)?;
    while v.len() < n {
        if !v.is_empty() && stop_now.requested() {
            return Err(Error::Interrupted);
        }
        v.resize(n.min(v.len() + FILL_CHUNK), value.clone());
    }
    Ok(v)
}

/// Bytes per step of a recorded run: `y, u, s, s_bar, y_ref, d, y_hat, d_hat`, `xi` (`r`)
/// and `eta` (`eta_dim`).
pub fn trajectory_bytes_per_step(r: usize, eta_dim: usize) -> usize {
    8 * (8 + r + eta_dim)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_request_is_an_error_naming_it() {
        let never = Interrupt::NEVER;
        let err = filled(usize::MAX / 2, 0.0f64, || "runs = 7".into(), 1 << 70, never).unwrap_err();
        assert_eq!(
            err.to_string(),
            "runs = 7 needs 1180591620717411303424 bytes (1099511627776.0 GiB), which could not be allocated"
        );
        assert_eq!(
            filled(3, 1.5, String::new, 24, never).unwrap(),
            vec![1.5; 3]
        );
    }

    #[test]
    fn filling_asks_the_interrupt_between_chunks() {
        let polls = std::sync::atomic::AtomicUsize::new(0);
        let stop_at_third = || polls.fetch_add(1, std::sync::atomic::Ordering::Relaxed) == 2;
        let n = 5 * FILL_CHUNK + 1;
        let err = filled(n, 0u8, String::new, 0, Interrupt::new(&stop_at_third)).unwrap_err();
        assert_eq!(err, Error::Interrupted);
        assert_eq!(polls.into_inner(), 3);
        let full = filled(n, 7u8, String::new, 0, Interrupt::new(&|| false)).unwrap();
        assert!(full.len() == n && full.iter().all(|&v| v == 7));
    }
}
