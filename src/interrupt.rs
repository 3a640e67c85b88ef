//! Stopping a long computation from outside (Ctrl-C, a cancel button). The engine's step
//! loop and a batched law ask an [`Interrupt`] between chunks of work, about every
//! [`POLL_LANE_STEPS`] lane-steps, never inside a step: one indirect call per chunk. A law
//! whose single step may take long (the horizon law's plans: a cold `N = 256` plan is
//! about 50-90 ms per lane, a 32-lane step seconds) also asks inside its step, through
//! [`cut_short`], by units of work: the loop that steps it runs under
//! [`Interrupt::scope`], and discards the step a law cut short. Who answers and how (a
//! flag set by another thread, a look at Python's signals) is the caller's business; the
//! core only stops, reports [`crate::Error::Interrupted`] or a cancelled study, and keeps
//! no partial result.

use std::cell::Cell;

/// Lane-steps between two polls of an [`Interrupt`]: a chunk of 1024 steps of one run or
/// 32 steps of a 32-lane batch. A chunk of the ship under the paper's law takes about
/// 20 us (the poll's cost is lost in it). It is also the unit of [`cut_short`]'s work: a
/// costly law asks about every `POLL_LANE_STEPS` lane-steps' worth of its own work.
pub const POLL_LANE_STEPS: usize = 1024;

/// Asked between chunks of work whether to stop (see the module doc).
#[derive(Clone, Copy)]
pub struct Interrupt<'a>(Option<&'a (dyn Fn() -> bool + Sync)>);

impl<'a> Interrupt<'a> {
    /// Never stops: the computation runs to its end.
    pub const NEVER: Interrupt<'static> = Interrupt(None);

    /// Stops as soon as `poll` returns true (it is called from the computing threads).
    pub fn new(poll: &'a (dyn Fn() -> bool + Sync)) -> Self {
        Interrupt(Some(poll))
    }

    /// Whether to stop now (also once a law stepped under this thread's
    /// [`Interrupt::scope`] has cut a step short).
    #[inline(always)]
    pub fn requested(&self) -> bool {
        self.0.is_some_and(ask)
    }

    /// Runs `work` with this interrupt as the one [`cut_short`] asks on this thread (a
    /// scope of its own, also for [`Interrupt::NEVER`]: a computation nested in another,
    /// such as a law stepped by a Python callable of a study, is not cut by the outer
    /// one's stop); returns what `work` returned and whether a law cut a step short
    /// (then the steps since are not what the law computes: the caller discards them).
    pub(crate) fn scope<T>(self, work: impl FnOnce() -> T) -> (T, bool) {
        let scope = Scope {
            // SAFETY: the poll is called only by `cut_short` while this scope is the
            // thread's, that is inside `work`, while `self`'s borrow of it lives; the
            // guard puts the outer scope back also when `work` unwinds.
            poll: self.0.map(|p| unsafe { erase(p) }),
            budget: POLL_LANE_STEPS,
            cut: false,
        };
        let outer = Restore(SCOPE.with(|s| s.replace(scope)));
        let out = work();
        let cut = SCOPE.with(|s| s.get().cut);
        drop(outer);
        (out, cut)
    }
}

/// The poll, out of line and marked cold: the loops that ask keep their state in
/// registers across the (rare) call.
#[cold]
#[inline(never)]
fn ask(poll: &(dyn Fn() -> bool + Sync)) -> bool {
    SCOPE.with(|s| s.get().cut) || poll()
}

/// A poll with its borrow's lifetime erased (see [`Interrupt::scope`]).
type ErasedPoll = *const (dyn Fn() -> bool + Sync + 'static);

/// # Safety
/// The pointer must not be called after `poll`'s borrow ends.
unsafe fn erase<'a>(poll: &'a (dyn Fn() -> bool + Sync + 'a)) -> ErasedPoll {
    // SAFETY: a fat pointer to the same object; only the lifetime bound changes.
    unsafe { std::mem::transmute::<*const (dyn Fn() -> bool + Sync + 'a), ErasedPoll>(poll) }
}

/// The interrupt of the computation running on this thread ([`Interrupt::scope`]).
#[derive(Clone, Copy)]
struct Scope {
    poll: Option<ErasedPoll>,
    /// Units of work left before [`cut_short`] asks the poll.
    budget: usize,
    /// The poll said stop: every later [`cut_short`] in this scope says so at once.
    cut: bool,
}

thread_local! {
    static SCOPE: Cell<Scope> = const {
        Cell::new(Scope {
            poll: None,
            budget: POLL_LANE_STEPS,
            cut: false,
        })
    };
}

/// Puts the outer scope back when a scope ends (or unwinds).
struct Restore(Scope);

impl Drop for Restore {
    fn drop(&mut self) {
        SCOPE.with(|s| s.set(self.0));
    }
}

/// Asked by a law inside a step that may take long, between pieces of its work: counts
/// `units` of work (lane-steps of the paper's law, about 20 ns each, roughly) and, each
/// time [`POLL_LANE_STEPS`] of them have passed, asks the interrupt of this thread's
/// [`Interrupt::scope`]. True once it said stop, and ever after in that scope: the law
/// then ends its step at once with what it has (finite values), and the loop that set
/// the scope discards the step. Outside a scope, or under [`Interrupt::NEVER`], false.
#[inline]
pub(crate) fn cut_short(units: usize) -> bool {
    SCOPE.with(|s| {
        let mut scope = s.get();
        if scope.cut {
            return true;
        }
        let Some(poll) = scope.poll else {
            return false;
        };
        if scope.budget > units {
            scope.budget -= units;
            s.set(scope);
            return false;
        }
        // SAFETY: the scope is this thread's, so its poll is alive (see `scope`).
        let stop = poll_now(unsafe { &*poll });
        // (the poll may have run code that set and put back scopes of its own)
        s.set(Scope {
            budget: POLL_LANE_STEPS,
            cut: stop,
            ..scope
        });
        stop
    })
}

/// [`cut_short`]'s call of the poll, out of line.
#[cold]
#[inline(never)]
fn poll_now(poll: &(dyn Fn() -> bool + Sync)) -> bool {
    poll()
}

impl std::fmt::Debug for Interrupt<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "Interrupt(poll)"
        } else {
            "Interrupt::NEVER"
        })
    }
}

/// Steps per chunk of a loop over `lanes` lanes (or lane groups per chunk, `lanes` lanes
/// each): a power of two for a power-of-two `lanes`, so that `k % chunk` is a mask.
#[inline(always)]
pub(crate) const fn chunk(lanes: usize) -> usize {
    let steps = POLL_LANE_STEPS / lanes;
    if steps > 1 {
        steps
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// `cut_short` asks the scope's poll once per `POLL_LANE_STEPS` units, says stop from
    /// the first yes on (without asking again), and the scope reports it; outside a scope,
    /// under `NEVER` and after the scope ends it never stops.
    #[test]
    fn cut_short_asks_by_units_of_work_and_latches() {
        let polls = AtomicUsize::new(0);
        let third = || polls.fetch_add(1, Ordering::Relaxed) == 2;
        let (answers, cut) =
            Interrupt::new(&third).scope(|| (0..40).map(|_| cut_short(100)).collect::<Vec<bool>>());
        // 1024 units: the 11th call of 100 asks (1), the 22nd (2), the 33rd says stop (3)
        let first_stop = answers.iter().position(|&a| a).unwrap();
        assert_eq!(first_stop, 32);
        assert!(answers[first_stop..].iter().all(|&a| a) && cut);
        assert_eq!(polls.load(Ordering::Relaxed), 3);
        assert!(!cut_short(usize::MAX));
        let (stopped, cut) = Interrupt::NEVER.scope(|| cut_short(usize::MAX));
        assert!(!stopped && !cut);
    }

    /// A scope nested in another has its own poll and latch, and the outer one is back
    /// after it (also when the inner work unwinds); a cut makes `requested` say stop.
    #[test]
    fn scopes_nest_and_the_outer_one_comes_back() {
        let yes = || true;
        let ((inner, outer_after), cut) = Interrupt::new(&yes).scope(|| {
            let inner = Interrupt::NEVER.scope(|| cut_short(usize::MAX));
            let unwound =
                std::panic::catch_unwind(|| Interrupt::NEVER.scope(|| panic!("inner work fails")));
            assert!(unwound.is_err());
            (inner, cut_short(usize::MAX))
        });
        assert_eq!(inner, (false, false));
        assert!(outer_after && cut);
        let no = || false;
        let (asked, _) = Interrupt::new(&no).scope(|| {
            let before = Interrupt::new(&no).requested();
            let _ = Interrupt::new(&yes).scope(|| cut_short(usize::MAX));
            (before, Interrupt::new(&no).requested())
        });
        assert_eq!(asked, (false, false));
        let (after_cut, _) = Interrupt::new(&yes).scope(|| {
            cut_short(usize::MAX);
            Interrupt::new(&no).requested()
        });
        assert!(after_cut);
    }
}
