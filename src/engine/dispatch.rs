//! The builds of the batch for the CPU it runs on. On x86-64 the same code is also
//! compiled with AVX2 + FMA and with AVX-512 enabled, and the widest the CPU has is
//! chosen at run time. All builds do the same IEEE operations in the same order: fused
//! multiply-adds are written out (`Real::mul_add`, correctly rounded everywhere; the
//! portable build calls libm's `fma`) and the compiler forms none of its own (Rust does
//! not contract `a * b + c`), so the results are identical. Everything the loop calls
//! is `#[inline(always)]`: a function compiled on its own, for the baseline CPU, would
//! turn each multiply-add into a library call.

use super::{batch, BatchOutput, Study, Trajectory};
use crate::control::Controller;

/// Advances the runs `runs` (one per lane) through the whole scenario in lock-step, in
/// the widest build the CPU has (see the module doc). `recorders[l]`, when given,
/// receives lane `l`'s trajectory.
pub fn run_batch<C: Controller, const L: usize>(
    study: &Study<C>,
    runs: &[u64; L],
    recorders: &mut [Option<&mut Trajectory>; L],
) -> BatchOutput<L> {
    #[cfg(target_arch = "x86_64")]
    {
        // 512-bit registers only pay for batches that fill them; a single run (simulate)
        // is latency-bound and measured slower with them.
        if L >= 8
            && std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512vl")
        {
            // SAFETY: the CPU supports these AVX-512 subsets, checked just above.
            return unsafe { run_batch_avx512(study, runs, recorders) };
        }
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU supports AVX2 and FMA, checked just above.
            return unsafe { run_batch_avx2(study, runs, recorders) };
        }
    }
    run_batch_portable(study, runs, recorders)
}

/// One function per build, each [`batch::run`] compiled with the given attributes.
macro_rules! builds {
    ($($(#[$attr:meta])* fn $name:ident;)*) => {$(
        $(#[$attr])*
        pub(super) fn $name<C: Controller, const L: usize>(
            study: &Study<C>,
            runs: &[u64; L],
            recorders: &mut [Option<&mut Trajectory>; L],
        ) -> BatchOutput<L> {
            batch::run(study, runs, recorders)
        }
    )*};
}

builds! {
    /// The baseline CPU's build (inlined into [`run_batch`]).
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
