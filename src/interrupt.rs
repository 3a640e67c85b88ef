//! Stopping a long computation from outside (Ctrl-C, a cancel button). The engine's step
//! loop and a batched law ask an [`Interrupt`] between chunks of work, about every
//! [`POLL_LANE_STEPS`] lane-steps, never inside a step: one indirect call per chunk. Who
//! answers and how (a flag set by another thread, a look at Python's signals) is the
//! caller's business; the core only stops, reports [`crate::Error::Interrupted`] or a
//! cancelled study, and keeps no partial result.

/// Lane-steps between two polls of an [`Interrupt`]: a chunk of 1024 steps of one run or
/// 32 steps of a 32-lane batch. A chunk of the ship under the paper's law takes about
/// 20 us (the poll's cost is lost in it); of the N = 25 horizon law, the slowest built-in
/// law, about 25 ms (the wait it adds to a Ctrl-C).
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

    /// Whether to stop now.
    #[inline(always)]
    pub fn requested(&self) -> bool {
        self.0.is_some_and(ask)
    }
}

/// The poll, out of line and marked cold: the loops that ask keep their state in
/// registers across the (rare) call.
#[cold]
#[inline(never)]
fn ask(poll: &(dyn Fn() -> bool + Sync)) -> bool {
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
