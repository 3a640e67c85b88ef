//! The one CPU-dispatch policy: which build of a hot loop runs on this CPU. On x86-64
//! the lane loops (the engine's batch, the step API's lanes) and the horizon planner's
//! per-lane algebra are also compiled with AVX2 + FMA and with AVX-512 enabled, and
//! [`widest_build`] chooses among them at run time. All builds do the same IEEE
//! operations in the same order (fused multiply-adds written out, `Real::mul_add`,
//! correctly rounded everywhere; Rust contracts no `a * b + c` of its own), so the
//! choice changes the speed only, never a bit of the results.

/// The builds a hot loop is compiled in (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Build {
    /// 512-bit vectors (x86-64 with AVX-512F/DQ/VL).
    Avx512,
    /// 256-bit vectors with FMA (x86-64 with AVX2 and FMA).
    Avx2,
    /// The baseline CPU of the target.
    Portable,
}

/// The widest build this CPU runs, for a loop over `lanes` lanes: 512-bit registers only
/// pay for batches that fill them (a single run is latency-bound and measured slower
/// with them).
#[inline]
pub(crate) fn widest_build(lanes: usize) -> Build {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if lanes >= 8 && has!("avx512f") && has!("avx512dq") && has!("avx512vl") {
            return Build::Avx512;
        }
        if has!("avx2") && has!("fma") {
            return Build::Avx2;
        }
    }
    let _ = lanes;
    Build::Portable
}
