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
/// with them). Detected once; then one load (it is asked per evaluated program).
#[inline]
pub(crate) fn widest_build(lanes: usize) -> Build {
    static BUILDS: std::sync::OnceLock<[Build; 2]> = std::sync::OnceLock::new();
    BUILDS.get_or_init(|| [detect(1), detect(8)])[usize::from(lanes >= 8)]
}

/// [`widest_build`]'s answer, from the CPU's features.
fn detect(lanes: usize) -> Build {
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

/// Compiles `$inner` (an `#[inline(always)]` function) once per build, each build its own
/// function (`$portable`, and on x86-64 `$avx2` and `$avx512`), and defines `$name`,
/// which takes the [`Build`] first and calls that build's function. One function per
/// build and instance, never one holding many instances: the optimiser's loop passes
/// cost more than linearly in a function's size (`benchmarks/RESULTS.md`, "Build time").
/// `$name` is `unsafe`: the CPU must support the build it is given.
macro_rules! per_build {
    (
        $(#[$doc:meta])*
        $vis:vis fn $name:ident [$portable:ident, $avx2:ident, $avx512:ident]
        <$($g:ident: $bound:path),* $(; $(const $c:ident: $cty:ty),*)?>
        ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $inner:ident;
    ) => {
        $(#[$doc])*
        /// # Safety
        /// The CPU must support `build` (as [`crate::cpu::widest_build`] guarantees).
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        $vis unsafe fn $name<$($g: $bound,)* $($(const $c: $cty,)*)?>(
            build: $crate::cpu::Build,
            $($arg: $ty),*
        ) -> $ret {
            match build {
                // SAFETY: the caller's guarantee.
                #[cfg(target_arch = "x86_64")]
                $crate::cpu::Build::Avx512 => unsafe {
                    $avx512::<$($g,)* $($($c,)*)?>($($arg),*)
                },
                #[cfg(target_arch = "x86_64")]
                $crate::cpu::Build::Avx2 => unsafe { $avx2::<$($g,)* $($($c,)*)?>($($arg),*) },
                _ => $portable::<$($g,)* $($($c,)*)?>($($arg),*),
            }
        }

        /// The baseline CPU's build (see [`crate::cpu::per_build`]).
        #[inline(never)]
        #[allow(clippy::too_many_arguments)]
        $vis fn $portable<$($g: $bound,)* $($(const $c: $cty,)*)?>($($arg: $ty),*) -> $ret {
            $inner::<$($g,)* $($($c,)*)?>($($arg),*)
        }

        /// 256-bit vectors with FMA (4 lanes of f64 per register).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        #[allow(clippy::too_many_arguments)]
        $vis unsafe fn $avx2<$($g: $bound,)* $($(const $c: $cty,)*)?>($($arg: $ty),*) -> $ret {
            $inner::<$($g,)* $($($c,)*)?>($($arg),*)
        }

        /// 512-bit vectors (8 lanes of f64 per register).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
        #[allow(clippy::too_many_arguments)]
        $vis unsafe fn $avx512<$($g: $bound,)* $($(const $c: $cty,)*)?>($($arg: $ty),*) -> $ret {
            $inner::<$($g,)* $($($c,)*)?>($($arg),*)
        }
    };
}
pub(crate) use per_build;
