//! Storage of the loop's per-component state.

use crate::lanes::Lanes;

/// Storage of a per-component state of the loop (`xi`, `eta` and their scratch): a
/// vector for any dimension, or [`Fixed`] when the dimension is known at compile time.
pub(super) trait Buf<const L: usize>:
    std::ops::DerefMut<Target = [Lanes<L>]> + Sized
{
    /// `v` as this storage (`v.len()` must fit it).
    fn from_vec(v: Vec<Lanes<L>>) -> Self;
}

impl<const L: usize> Buf<L> for Vec<Lanes<L>> {
    #[inline(always)]
    fn from_vec(v: Vec<Lanes<L>>) -> Self {
        v
    }
}

/// `N` components in an array: lengths known at compile time, so the compiler keeps
/// them in registers and the per-component loops unroll.
#[derive(Clone, Copy)]
pub(super) struct Fixed<const L: usize, const N: usize>([Lanes<L>; N]);

impl<const L: usize, const N: usize> std::ops::Deref for Fixed<L, N> {
    type Target = [Lanes<L>];
    #[inline(always)]
    fn deref(&self) -> &[Lanes<L>] {
        &self.0
    }
}

impl<const L: usize, const N: usize> std::ops::DerefMut for Fixed<L, N> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [Lanes<L>] {
        &mut self.0
    }
}

impl<const L: usize, const N: usize> Buf<L> for Fixed<L, N> {
    #[inline(always)]
    fn from_vec(v: Vec<Lanes<L>>) -> Self {
        assert_eq!(v.len(), N, "state dimension (checked by the scenario)");
        Fixed(std::array::from_fn(|i| v[i]))
    }
}
