//! Counter-based randomness: every random number is a pure function of
//! `(seed, run, step, stream)`, so a run's draws do not depend on the batch it is
//! in, the thread that runs it, or how runs are split into calls.
//!
//! The generator is Philox4x32-10 (Salmon et al., "Parallel random numbers: as
//! easy as 1, 2, 3", SC 2011), checked against the Random123 known-answer vectors.

use crate::fastmath;
use crate::lanes::Lanes;

/// Philox4x32-10: 128 random bits from a 128-bit counter and a 64-bit key.
#[inline(always)]
pub fn philox4x32(mut ctr: [u32; 4], mut key: [u32; 2]) -> [u32; 4] {
    const M0: u64 = 0xD251_1F53;
    const M1: u64 = 0xCD9E_8D57;
    const W0: u32 = 0x9E37_79B9;
    const W1: u32 = 0xBB67_AE85;
    for round in 0..10 {
        if round > 0 {
            key[0] = key[0].wrapping_add(W0);
            key[1] = key[1].wrapping_add(W1);
        }
        let p0 = M0 * ctr[0] as u64;
        let p1 = M1 * ctr[2] as u64;
        ctr = [
            (p1 >> 32) as u32 ^ ctr[1] ^ key[0],
            p1 as u32,
            (p0 >> 32) as u32 ^ ctr[3] ^ key[1],
            p0 as u32,
        ];
    }
    ctr
}

/// The step value reserved for per-run draws (plant parameters, phases, initial states).
pub const PER_RUN: u32 = u32::MAX;

/// Stream ids: each consumer of randomness has its own, so adding one never shifts another.
pub mod stream {
    /// Per-step noise (and per-run phase) of disturbance term `j`: `DISTURBANCE + j`.
    pub const DISTURBANCE: u32 = 0x100;
    /// Measurement noise on `xi_i`: `MEASUREMENT + i`.
    pub const MEASUREMENT: u32 = 0x200;
    /// Plant parameter `p`'s draw: `PARAMETER + p`.
    pub const PARAMETER: u32 = 0x300;
    /// Initial-state spread of `xi_i` (`X0 + i`) and `eta_i` (`ETA0 + i`).
    pub const X0: u32 = 0x400;
    /// Initial-state spread of `eta_i`: `ETA0 + i` (see [`X0`]).
    pub const ETA0: u32 = 0x500;
}

/// The random source of one study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rng {
    key: [u32; 2],
}

const TWO_POW_M53: f64 = 1.0 / (1u64 << 53) as f64;

const TWO_POW_52: f64 = 4_503_599_627_370_496.0;

/// 53 random bits as a double in the open interval (0, 1): `(bits + 0.5) 2^-53`.
#[inline(always)]
fn open01(hi: u32, lo: u32) -> f64 {
    open01_bits(((hi as u64) << 32) | lo as u64)
}

/// [`open01`] of the 64 bits `w` (its top 53 bits are used). The integer becomes a
/// double without an integer conversion (AVX2 has no vector u64 -> f64): the low 52
/// bits go into the mantissa of 2^52, and the 53rd bit decides whether 2^52 stays.
/// Exact, so the same double as `bits as f64`.
#[inline(always)]
fn open01_bits(w: u64) -> f64 {
    let bits = w >> 11;
    let low = f64::from_bits(0x4330_0000_0000_0000 | (bits & 0x000f_ffff_ffff_ffff));
    let v = low - if bits >> 52 != 0 { 0.0 } else { TWO_POW_52 };
    (v + 0.5) * TWO_POW_M53
}

/// Philox4x32-10 of `L` counters at once, structure of arrays, each 32-bit word in a
/// 64-bit slot (the high half of a slot is don't-care until the end). Written this
/// way the lane loops compile to vector 32x32->64 multiplies (`vpmuludq`) with no
/// packing and unpacking between rounds. Same function as [`philox4x32`].
#[inline(always)]
pub fn philox4x32_lanes<const L: usize>(ctr: [[u64; L]; 4], key: [u32; 2]) -> [[u64; L]; 4] {
    const M0: u64 = 0xD251_1F53;
    const M1: u64 = 0xCD9E_8D57;
    const W0: u32 = 0x9E37_79B9;
    const W1: u32 = 0xBB67_AE85;
    const LO: u64 = 0xffff_ffff;
    let [mut c0, mut c1, mut c2, mut c3] = ctr;
    for round in 0..10u32 {
        let k0 = key[0].wrapping_add(W0.wrapping_mul(round)) as u64;
        let k1 = key[1].wrapping_add(W1.wrapping_mul(round)) as u64;
        for l in 0..L {
            let p0 = M0 * (c0[l] & LO);
            let p1 = M1 * (c2[l] & LO);
            c0[l] = (p1 >> 32) ^ c1[l] ^ k0;
            c1[l] = p1;
            c2[l] = (p0 >> 32) ^ c3[l] ^ k1;
            c3[l] = p0;
        }
    }
    [c0, c1, c2, c3]
}

impl Rng {
    /// The source keyed by a study's `seed` (the 64 bits are Philox's key).
    pub fn new(seed: u64) -> Self {
        Rng {
            key: [seed as u32, (seed >> 32) as u32],
        }
    }

    #[inline(always)]
    fn bits(&self, run: u64, step: u32, stream: u32) -> [u32; 4] {
        philox4x32([run as u32, (run >> 32) as u32, step, stream], self.key)
    }

    /// Two independent uniforms in (0, 1) for `(run, step, stream)`.
    #[inline(always)]
    pub fn uniforms(&self, run: u64, step: u32, stream: u32) -> (f64, f64) {
        let b = self.bits(run, step, stream);
        (open01(b[0], b[1]), open01(b[2], b[3]))
    }

    /// One uniform in (0, 1).
    #[inline(always)]
    pub fn uniform(&self, run: u64, step: u32, stream: u32) -> f64 {
        self.uniforms(run, step, stream).0
    }

    /// One standard normal (Box-Muller on the two uniforms of `(run, step, stream)`),
    /// with branch-free `ln` and `cos` so that it vectorises over lanes.
    #[inline(always)]
    pub fn normal(&self, run: u64, step: u32, stream: u32) -> f64 {
        self.normal_pair(run, step, stream).0
    }

    /// Both Box-Muller normals of `(run, step, stream)`: `r cos(2 pi u2)` (= [`Rng::normal`])
    /// and `r sin(2 pi u2)`, independent standard normals.
    #[inline(always)]
    pub fn normal_pair(&self, run: u64, step: u32, stream: u32) -> (f64, f64) {
        let (u1, u2) = self.uniforms(run, step, stream);
        box_muller(u1, u2)
    }

    /// [`Rng::uniforms`] for the runs `runs` (one per lane) at once: lane `l` of the
    /// result is exactly `uniforms(runs[l], step, stream)`, computed so that it vectorises
    /// (into `Lanes`, whose 64-byte alignment keeps the batch loop's accesses whole).
    #[inline(always)]
    pub fn uniform_pairs<const L: usize>(
        &self,
        runs: &[u64; L],
        step: u32,
        stream: u32,
    ) -> (Lanes<L>, Lanes<L>) {
        // Explicit loops rather than array::from_fn, which the feature-specific builds
        // may leave as a call per step.
        let (mut lo, mut hi) = ([0u64; L], [0u64; L]);
        for l in 0..L {
            (lo[l], hi[l]) = (runs[l] & 0xffff_ffff, runs[l] >> 32);
        }
        let [b0, b1, b2, b3] =
            philox4x32_lanes([lo, hi, [step as u64; L], [stream as u64; L]], self.key);
        let (mut u1, mut u2) = (Lanes([0.0; L]), Lanes([0.0; L]));
        for l in 0..L {
            let m = 0xffff_ffff;
            u1.0[l] = open01_bits(((b0[l] & m) << 32) | (b1[l] & m));
            u2.0[l] = open01_bits(((b2[l] & m) << 32) | (b3[l] & m));
        }
        (u1, u2)
    }

    /// [`Rng::normal_pair`] for the runs `runs` (one per lane) at once: lane `l` of the
    /// result is exactly `normal_pair(runs[l], step, stream)`, computed so that it vectorises.
    #[inline(always)]
    pub fn normal_pairs<const L: usize>(
        &self,
        runs: &[u64; L],
        step: u32,
        stream: u32,
    ) -> (Lanes<L>, Lanes<L>) {
        let (mut c, mut s) = self.uniform_pairs(runs, step, stream);
        for (c, s) in c.0.iter_mut().zip(s.0.iter_mut()) {
            (*c, *s) = box_muller(*c, *s);
        }
        (c, s)
    }
}

/// Box-Muller: two independent standard normals `(r cos(2 pi u2), r sin(2 pi u2))`,
/// `r = sqrt(-2 ln u1)`, from two uniforms in (0, 1); branch-free `ln` and `sincos`,
/// so that it vectorises over lanes.
#[inline(always)]
pub fn box_muller(u1: f64, u2: f64) -> (f64, f64) {
    let r = (-2.0 * fastmath::ln(u1)).sqrt();
    let (c, s) = fastmath::sincos_2pi(u2);
    (r * c, r * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn philox_matches_random123_known_answers() {
        assert_eq!(
            philox4x32([0; 4], [0; 2]),
            [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]
        );
        assert_eq!(
            philox4x32([u32::MAX; 4], [u32::MAX; 2]),
            [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]
        );
        assert_eq!(
            philox4x32(
                [0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344],
                [0xa4093822, 0x299f31d0]
            ),
            [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
        );
    }

    #[test]
    fn normals_have_unit_moments_and_uniforms_stay_open() {
        let rng = Rng::new(42);
        let n = 200_000u64;
        let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
        for run in 0..n {
            let z = rng.normal(run, 7, stream::DISTURBANCE);
            s1 += z;
            s2 += z * z;
            s4 += z * z * z * z;
            let u = rng.uniform(run, 7, stream::X0);
            assert!(u > 0.0 && u < 1.0);
        }
        let (m, v, k) = (s1 / n as f64, s2 / n as f64, s4 / n as f64);
        assert!(m.abs() < 4.0 / (n as f64).sqrt(), "mean {m}");
        assert!((v - 1.0).abs() < 0.02, "variance {v}");
        assert!((k - 3.0).abs() < 0.1, "fourth moment {k}");
    }

    #[test]
    fn lane_philox_and_pairs_match_the_scalar_functions() {
        let rng = Rng::new(0x1234_5678_9abc_def0);
        let runs: [u64; 8] = std::array::from_fn(|l| (l as u64) * 0x1_0000_0001 + 3);
        for step in [0u32, 1, 2, 1000, u32::MAX] {
            let (c, s) = rng.normal_pairs(&runs, step, stream::DISTURBANCE);
            for (l, &run) in runs.iter().enumerate() {
                let (a, b) = rng.normal_pair(run, step, stream::DISTURBANCE);
                assert_eq!(
                    (c.0[l].to_bits(), s.0[l].to_bits()),
                    (a.to_bits(), b.to_bits())
                );
                assert_eq!(
                    a.to_bits(),
                    rng.normal(run, step, stream::DISTURBANCE).to_bits()
                );
            }
        }
        let ctr = [0x243f6a88u32, 0x85a308d3, 0x13198a2e, 0x03707344];
        let key = [0xa4093822, 0x299f31d0];
        let out = philox4x32_lanes::<1>(ctr.map(|c| [c as u64 | 0xdead_0000_0000_0000]), key);
        assert_eq!(out.map(|w| w[0] as u32), philox4x32(ctr, key));
        // open01 through the exact bit trick equals the integer conversion.
        for w in [
            0u64,
            1 << 11,
            u64::MAX,
            0x0010_0000_0000_0000 << 11,
            0xdead_beef_1234_5678,
        ] {
            let bits = w >> 11;
            assert_eq!(open01_bits(w), (bits as f64 + 0.5) * TWO_POW_M53);
        }
    }

    #[test]
    fn both_box_muller_normals_are_standard_and_uncorrelated() {
        let rng = Rng::new(9);
        let n = 200_000u64;
        let (mut s1, mut s2, mut sc) = (0.0, 0.0, 0.0);
        for run in 0..n {
            let (a, b) = rng.normal_pair(run, 4, stream::DISTURBANCE);
            s1 += b;
            s2 += b * b;
            sc += a * b;
        }
        let (m, v, c) = (s1 / n as f64, s2 / n as f64, sc / n as f64);
        assert!(m.abs() < 4.0 / (n as f64).sqrt(), "mean {m}");
        assert!((v - 1.0).abs() < 0.02, "variance {v}");
        assert!(c.abs() < 4.0 / (n as f64).sqrt(), "correlation {c}");
    }

    #[test]
    fn draws_depend_on_every_coordinate() {
        let rng = Rng::new(1);
        let base = rng.uniform(5, 9, 3);
        assert_ne!(base, rng.uniform(6, 9, 3));
        assert_ne!(base, rng.uniform(5, 10, 3));
        assert_ne!(base, rng.uniform(5, 9, 4));
        assert_ne!(base, Rng::new(2).uniform(5, 9, 3));
        assert_eq!(base, rng.uniform(5, 9, 3));
    }
}
