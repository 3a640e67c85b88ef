//! The builds of the batch for the CPU it runs on. On x86-64 the same code is also
//! compiled with AVX2 + FMA and with AVX-512 enabled, and the widest the CPU has is
//! chosen at run time by the crate's one policy ([`crate::cpu::widest_build`]). All
//! builds do the same IEEE operations in the same order: fused multiply-adds are written
//! out (`Real::mul_add`, correctly rounded everywhere; the portable build calls libm's
//! `fma`) and the compiler forms none of its own (Rust does not contract `a * b + c`), so
//! the results are identical. Everything the loop calls is `#[inline(always)]`: a
//! function compiled on its own, for the baseline CPU, would turn each multiply-add into
//! a library call.

use super::{batch, BatchOutput, RunMetrics, Study, Trajectory};
use crate::control::Controller;
use crate::cpu::{widest_build, Build};
use crate::interrupt::Interrupt;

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
    let (out, cut) = stop_now.scope(|| match widest_build(L) {
        // A study with an estimator runs its one (portable) build: the filters' steps cost
        // microseconds a lane, the law nanoseconds, and one build of that loop instead of
        // three keeps the release build's time down. The same bits on every build.
        _ if study.scenario.estimator.is_some() => {
            batch::run::<C, L, true>(study, runs, recorders, stop_now)
        }
        // SAFETY: `widest_build` chose these builds because the CPU supports them.
        #[cfg(target_arch = "x86_64")]
        Build::Avx512 => unsafe { run_batch_avx512(study, runs, recorders, stop_now) },
        #[cfg(target_arch = "x86_64")]
        Build::Avx2 => unsafe { run_batch_avx2(study, runs, recorders, stop_now) },
        _ => run_batch_portable(study, runs, recorders, stop_now),
    });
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

/// One function per build, each [`batch::run`] compiled with the given attributes.
macro_rules! builds {
    ($($(#[$attr:meta])* fn $name:ident;)*) => {$(
        $(#[$attr])*
        pub(super) fn $name<C: Controller, const L: usize>(
            study: &Study<C>,
            runs: &[u64; L],
            recorders: &mut [Option<&mut Trajectory>; L],
            stop_now: Interrupt<'_>,
        ) -> BatchOutput<L> {
            batch::run::<C, L, false>(study, runs, recorders, stop_now)
        }
    )*};
}

builds! {
    /// The baseline CPU's build (inlined into [`run_batch_until`]).
    #[inline(always)]
    fn run_batch_portable;
    /// 256-bit vectors with FMA (4 lanes of f64 per register).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_batch_avx2;
    /// 512-bit vectors (8 lanes of f64 per register).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn run_batch_avx512;
}
