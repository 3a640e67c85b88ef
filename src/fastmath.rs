//! Branch-free `ln` and `cos(2 pi u)` for the Gaussian sampler, written in plain
//! arithmetic so that the compiler vectorises them over lanes (libm calls do not
//! vectorise) and so that their results are the same on every platform.
//! Accuracy: a few ulps over the sampler's domain (tested against `std`).

const TWO_POW_52: f64 = 4_503_599_627_370_496.0;

/// `ln(x)` for finite `x > 0` (normal numbers; the sampler's uniforms are in (2^-54, 1)).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let bits = x.to_bits();
    // x = m 2^e with m in [sqrt(1/2), sqrt(2)). The exponent is turned into a double
    // without an integer conversion (AVX2 has no vector i64 -> f64): 2^52 + e_bits has
    // e_bits in its mantissa, and subtracting 2^52 + 1023 is exact.
    let mut e =
        f64::from_bits(0x4330_0000_0000_0000 | ((bits >> 52) & 0x7ff)) - (TWO_POW_52 + 1023.0);
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1.0;
    }
    // ln(m) = 2 atanh(f), f = (m - 1) / (m + 1), |f| < 0.1716, as 2 f + f z R(z), z = f^2,
    // with fdlibm's minimax R (error below 2^-58; R(z) ~ 2/3 + 2z/5 + 2z^2/7 + ...).
    const LG: [u64; 7] = [
        0x3FC2_F112_DF3E_5244,
        0x3FC3_9A09_D078_C69F,
        0x3FC7_4664_96CB_03DE,
        0x3FCC_71C5_1D8E_78AF,
        0x3FD2_4924_9422_9359,
        0x3FD9_9999_9997_FA04,
        0x3FE5_5555_5555_5593,
    ];
    let f = (m - 1.0) / (m + 1.0);
    let z = f * f;
    let mut r = f64::from_bits(LG[0]);
    for k in &LG[1..] {
        r = r.mul_add(z, f64::from_bits(*k));
    }
    let ln_m = (f * z).mul_add(r, 2.0 * f);
    e.mul_add(LN2_HI, e.mul_add(LN2_LO, ln_m))
}

/// `cos(2 pi u)` for `u` in [0, 1].
#[inline(always)]
pub fn cos_2pi(u: f64) -> f64 {
    sincos_2pi(u).0
}

/// `(cos(2 pi u), sin(2 pi u))` for `u` in [0, 1], from one range reduction; the
/// cosine is the same double as [`cos_2pi`] gives.
#[inline(always)]
pub fn sincos_2pi(u: f64) -> (f64, f64) {
    // sin is odd about 1/2 and symmetric about 1/4 on [0, 1/2].
    let sin_sign = if u > 0.5 { -1.0 } else { 1.0 };
    // Fold to v in [0, 1/4] with a sign: cos(2 pi u) = s cos(2 pi v).
    let t = if u > 0.5 { 1.0 - u } else { u }; // cos is even about 1/2
    let (v, sign) = if t > 0.25 { (0.5 - t, -1.0) } else { (t, 1.0) };
    // cos(2 pi v) for v <= 1/8, else sin(2 pi (1/4 - v)); arguments <= pi/4.
    let use_sin = v > 0.125;
    let x = std::f64::consts::TAU * if use_sin { 0.25 - v } else { v };
    let x2 = x * x;
    // fdlibm's minimax kernels on [-pi/4, pi/4] (error below 2^-58):
    // sin x = x + x z S(z), cos x = 1 + z (-1/2 + z C(z)), z = x^2.
    const S: [u64; 6] = [
        0x3DE5_D93A_5ACF_D57C,
        0xBE5A_E5E6_8A2B_9CEB,
        0x3EC7_1DE3_57B1_FE7D,
        0xBF2A_01A0_19C1_61D5,
        0x3F81_1111_1110_F8A6,
        0xBFC5_5555_5555_5549,
    ];
    const C: [u64; 6] = [
        0xBDA8_FAE9_BE88_38D4,
        0x3E21_EE9E_BDB4_B1C4,
        0xBE92_7E4F_809C_52AD,
        0x3EFA_01A0_19CB_1590,
        0xBF56_C16C_16C1_5177,
        0x3FA5_5555_5555_554C,
    ];
    let (mut ps, mut pc) = (f64::from_bits(S[0]), f64::from_bits(C[0]));
    for (ks, kc) in S[1..].iter().zip(&C[1..]) {
        ps = ps.mul_add(x2, f64::from_bits(*ks));
        pc = pc.mul_add(x2, f64::from_bits(*kc));
    }
    let sin_x = (x * x2).mul_add(ps, x);
    let cos_x = x2.mul_add(x2.mul_add(pc, -0.5), 1.0);
    if use_sin {
        (sign * sin_x, sin_sign * cos_x)
    } else {
        (sign * cos_x, sin_sign * sin_x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> f64 {
        ((a - b) / (b.abs().max(f64::MIN_POSITIVE) * f64::EPSILON)).abs()
    }

    #[test]
    fn ln_is_within_a_few_ulps_of_std() {
        let mut worst: f64 = 0.0;
        for i in 1..200_000u64 {
            let x = (i as f64) / 200_000.0;
            let y = x * x * x; // also tiny arguments
            for v in [x, y, 1.0 - x * 1e-9, 2.0f64.powi(-54)] {
                let want = v.ln();
                let err = if want == 0.0 {
                    (ln(v) - want).abs() / f64::EPSILON
                } else {
                    ulps(ln(v), want)
                };
                worst = worst.max(err);
            }
        }
        assert!(worst < 4.0, "worst {worst} ulps");
    }

    #[test]
    fn sincos_2pi_is_accurate_to_1e_15_and_its_cosine_is_cos_2pi() {
        let mut worst: f64 = 0.0;
        for i in 0..=400_000u64 {
            let u = i as f64 / 400_000.0;
            let (c, s) = sincos_2pi(u);
            assert_eq!(c.to_bits(), cos_2pi(u).to_bits());
            worst = worst.max((s - (std::f64::consts::TAU * u).sin()).abs());
            worst = worst.max((c - (std::f64::consts::TAU * u).cos()).abs());
        }
        assert!(worst < 1e-15, "worst abs error {worst}");
    }

    #[test]
    fn cos_2pi_is_accurate_to_1e_15() {
        let mut worst: f64 = 0.0;
        for i in 0..=400_000u64 {
            let u = i as f64 / 400_000.0;
            worst = worst.max((cos_2pi(u) - (std::f64::consts::TAU * u).cos()).abs());
        }
        assert!(worst < 1e-15, "worst abs error {worst}");
    }
}
