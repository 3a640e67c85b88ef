//! The builds of the step loop for the CPU it runs on. On x86-64 each instance of the
//! loop is also compiled with AVX2 + FMA and with AVX-512 enabled, and the widest the CPU
//! has is chosen at run time by the crate's one policy ([`crate::cpu::widest_build`]).
//! All builds do the same IEEE operations in the same order: fused multiply-adds are
//! written out (`Real::mul_add`, correctly rounded everywhere; the portable build calls
//! libm's `fma`) and the compiler forms none of its own (Rust does not contract
//! `a * b + c`), so the results are identical. Everything the loop calls is
//! `#[inline(always)]`: a function compiled on its own, for the baseline CPU, would turn
//! each multiply-add into a library call.
//!
//! A batch is one function per build ([`batch_in`]) with the ship's loop instances
//! inlined (W1's path, measured slower out of line); every other instance is a function
//! of its own per build ([`step_loop_in`]), not part of the batch's: the optimiser's loop
//! passes cost more than linearly in a function's size, and one function holding all of
//! them made the release build ten times longer (`benchmarks/RESULTS.md`, "Build time").

use super::checks::LaneState;
use super::state::Buf;
use super::step_loop::step_loop;
use super::{batch, BatchOutput, RunMetrics, Study, Trajectory};
use crate::control::Controller;
use crate::cpu::{widest_build, Build};
use crate::interrupt::Interrupt;
use crate::lanes::Lanes;
use crate::metrics::{Accumulate, MetricValues};
use crate::plant::Plant;

/// Advances the runs `runs` (one per lane) through the whole scenario in lock-step, in
/// the widest build the CPU has (see the module doc). `recorders[l]`, when given,
/// receives lane `l`'s trajectory. A lane whose run is also an earlier lane's is a
/// spare (a partial batch fills its lanes by repeating its last run): it is not run,
/// and its metrics are NaN with no divergence.
pub fn run_batch<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) -> BatchOutput<L> {
    run_batch_until(study, runs, recorders, Interrupt::NEVER)
}

/// [`run_batch`], asking `stop_now` between chunks of steps
/// ([`crate::interrupt::chunk`]) and, through a costly law, inside a step
/// ([`crate::interrupt::cut_short`]); a batch it stops is marked
/// [`BatchOutput::interrupted`].
pub fn run_batch_until<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    stop_now: Interrupt<'_>,
) -> BatchOutput<L> {
    // SAFETY: `widest_build` chose the build because the CPU supports it.
    unsafe { run_batch_in(widest_build(L), study, runs, recorders, stop_now) }
}

/// [`run_batch_until`] in the build `build`.
///
/// # Safety
/// The CPU must support `build` (as [`widest_build`] guarantees for what it returns).
pub(super) unsafe fn run_batch_in<C: Controller, const L: usize>(
    build: Build,
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    stop_now: Interrupt<'_>,
) -> BatchOutput<L> {
    // SAFETY: the caller's guarantee.
    let (out, cut) =
        stop_now.scope(|| unsafe { batch_in(build, build, study, runs, recorders, stop_now) });
    // A law that cut a step short (stopped inside it) left steps to discard.
    if cut && !out.interrupted {
        return BatchOutput {
            metrics: [RunMetrics::default(); L],
            interrupted: true,
            ..out
        };
    }
    out
}

crate::cpu::per_build! {
    /// A batch in the build `build`, with the ship's loop instances inlined (the
    /// workload studies are made of; the other instances are functions of their own,
    /// [`step_loop_in`]).
    fn batch_in[batch_portable, batch_avx2, batch_avx512]
    <C: Controller; const L: usize>
    (
        in_build: Build,
        study: &Study<C>,
        runs: &[u64; L],
        recorders: &mut [Option<&mut Trajectory>; L],
        stop_now: Interrupt<'_>,
    ) -> BatchOutput<L> = run_batch_lanes;
}

/// [`batch::run`] as [`batch_in`]'s body.
#[inline(always)]
fn run_batch_lanes<C: Controller, const L: usize>(
    in_build: Build,
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
    stop_now: Interrupt<'_>,
) -> BatchOutput<L> {
    // SAFETY: `batch_in`'s caller guarantees the CPU supports `in_build`.
    unsafe { batch::run(in_build, study, runs, recorders, stop_now) }
}

crate::cpu::per_build! {
    /// The step loop of one instance (its types) in the build `build`; the portable
    /// build is also the only build of the loop with an estimator (`ESTIMATE`: the
    /// filters' steps cost microseconds a lane, the law nanoseconds).
    pub(super) fn step_loop_in[step_loop_portable, step_loop_avx2, step_loop_avx512]
    <C: Controller, P: Plant<Lanes<L>>, M: Plant<Lanes<L>>, X: Buf<L>, E: Buf<L>,
     A: Accumulate<Lanes<L>>; const L: usize, const RECORD: bool, const ESTIMATE: bool>
    (
        study: &Study<C>,
        runs: &[u64; L],
        recorders: &mut [Option<&mut Trajectory>; L],
        plant: &P,
        model: &M,
        lanes: LaneState<'_, L>,
        stop_now: Interrupt<'_>,
    ) -> Option<MetricValues<Lanes<L>>> = step_loop;
}
