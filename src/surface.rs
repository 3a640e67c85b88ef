//! The sliding surface (discrete filter) of eqs. (3) and (6):
//! `s(k) = e(k) = [Lambda^T 1] xi_tilde(k)
//!       = y~(k+r-1) + lambda_{r-1} y~(k+r-2) + ... + lambda_1 y~(k)`,
//! with `Lambda` chosen so that `H(z) = z^{r-1} + lambda_{r-1} z^{r-2} + ... + lambda_1`
//! is Schur: on `s = 0` the tracking error then decays.

use nalgebra::{Complex, DMatrix, DVector};

use crate::error::{all_finite, Error, Result};
use crate::lanes::Real;

/// The longest `lam` accepted: its Schur-Cohn test costs `len(lam)^2 / 2` multiply-adds.
pub const MAX_LAM: usize = 1024;

/// The highest degree of `H(z)` whose roots an error message locates (the eigenvalues of
/// its companion matrix cost `O(degree^3)`: milliseconds here, seconds at degree 500).
const MAX_ROOT_DEGREE: usize = 64;

/// The most `lam` entries (and `H(z)` terms) an error message writes out; of a longer
/// `lam` it shows the first `SHOWN_HEAD` and the last two.
const MAX_SHOWN: usize = 16;
const SHOWN_HEAD: usize = 4;

/// `[Lambda^T 1]` of eq. (6), for a plant of relative degree `r = lam.len() + 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingSurface {
    lam: Vec<f64>,
}

impl SlidingSurface {
    /// Builds the surface, rejecting a non-finite or over-long `lam` (see [`MAX_LAM`]) or
    /// one whose `H(z)` is not Schur. An empty `lam` is the `r = 1` surface `s = y~(k)`.
    pub fn new(lam: Vec<f64>) -> Result<Self> {
        if lam.len() > MAX_LAM {
            return Err(Error::Length {
                name: "lam".to_owned(),
                expected: format!(
                    "lam may have at most {MAX_LAM} entries (relative degree r <= {})",
                    MAX_LAM + 1
                ),
                got: lam.len(),
            });
        }
        all_finite("lam", &lam)?;
        if !is_schur(&lam) {
            return Err(Error::NotSchur {
                lam: lam.clone(),
                poly: h_polynomial(&lam),
                root: offending_root(&lam),
            });
        }
        Ok(SlidingSurface { lam })
    }

    /// `Lambda = [lambda_1 ... lambda_{r-1}]`.
    pub fn lam(&self) -> &[f64] {
        &self.lam
    }

    /// The relative degree this surface is built for.
    pub fn r(&self) -> usize {
        self.lam.len() + 1
    }

    /// `s(k) = [Lambda^T 1] xi_tilde(k)`, eq. (6). `xi_tilde` has length `r`.
    /// (Always inlined, as everything the step loop calls: compiled on its own, for the
    /// baseline CPU, its multiply-adds would be library calls.)
    #[inline(always)]
    pub fn value<V: Real>(&self, xi_tilde: &[V]) -> V {
        let r = self.r();
        dot(&self.lam, &xi_tilde[..r - 1], xi_tilde[r - 1])
    }

    /// `offset + [0 Lambda^T] xi_tilde(k) = offset + sum_i lambda_i y~(k+i)`, `i = 1..r-1`:
    /// the part of `s(k+1)` already known at step `k` (eqs. (4), (7)), plus `offset`.
    #[inline(always)]
    pub fn shifted<V: Real>(&self, xi_tilde: &[V], offset: V) -> V {
        dot(&self.lam, &xi_tilde[1..], offset)
    }

    /// The roots of `H(z)` (the poles of the error dynamics on `s = 0`), from the
    /// eigenvalues of its companion matrix: `O(len(lam)^3)` work (milliseconds at degree
    /// 64, seconds at the longest `lam`). An `Internal` error if the QR iteration does
    /// not converge (see [`h_roots`]).
    pub fn roots(&self) -> Result<Vec<Complex<f64>>> {
        h_roots(&self.lam).ok_or_else(|| {
            Error::Internal(format!(
                "the roots of H(z) (degree {}) were not found: the QR iteration did not converge",
                self.lam.len()
            ))
        })
    }
}

/// `init + sum_i lam[i] * x[i]`, accumulated left to right with fused multiply-adds.
#[inline(always)]
fn dot<V: Real>(lam: &[f64], x: &[V], init: V) -> V {
    let mut acc = init;
    for (l, v) in lam.iter().zip(x) {
        acc = v.mul_add(V::splat(*l), acc);
    }
    acc
}

/// Schur-Cohn test of `H(z)` (exact recursion on the coefficients, no root finding,
/// so a root on the unit circle is rejected rather than rounded inside).
/// `p(z)` of degree `m` is Schur iff `|p_0| < |p_m|` and `(p_m p(z) - p_0 z^m p(1/z)) / z` is.
pub fn is_schur(lam: &[f64]) -> bool {
    // Coefficients of H, lowest degree first: lambda_1, ..., lambda_{r-1}, 1.
    let mut c: Vec<f64> = lam.iter().copied().chain(std::iter::once(1.0)).collect();
    let mut next = Vec::with_capacity(c.len());
    while c.len() > 1 {
        rescale(&mut c);
        let m = c.len() - 1;
        let (c0, cm) = (c[0], c[m]);
        // `>=` is false for NaN, but lam is checked finite before this is called.
        if c0.abs() >= cm.abs() {
            return false;
        }
        next.clear();
        next.extend((0..m).map(|i| cm * c[i + 1] - c0 * c[m - 1 - i]));
        std::mem::swap(&mut c, &mut next);
    }
    true
}

/// Multiplies `c` by the power of two that brings its largest magnitude into `[1, 2)`.
/// Exact, and each step of the recursion is homogeneous, so the test decides as it
/// would without it; but the coefficients, whose scale squares at every step, no
/// longer underflow to zero (which rejected `z^21 + 0.5`) or overflow.
fn rescale(c: &mut [f64]) {
    let largest = c.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if largest == 0.0 || !largest.is_finite() {
        return;
    }
    let exponent = (largest.log2().floor() as i64).clamp(-1022, 1022);
    let factor = f64::from_bits(((1023 - exponent) as u64) << 52);
    for v in c {
        *v *= factor;
    }
}

/// Roots of `H(z)`: eigenvalues of its companion matrix. The QR iteration stalls on
/// some companion matrices (`z^m + a` for about half of all `m` up to 64: the shifts
/// from its trailing block are zero), so where it gives up the roots are the
/// eigenvalues of the companion matrix reflected by a fixed Householder transform
/// (the same eigenvalues, a matrix the shifts do not stall on). `None` if neither
/// converges.
pub fn h_roots(lam: &[f64]) -> Option<Vec<Complex<f64>>> {
    let m = lam.len();
    if lam.iter().all(|&l| l == 0.0) {
        // H(z) = z^m; nalgebra's QR iteration does not converge on the zero matrix.
        return Some(vec![Complex::new(0.0, 0.0); m]);
    }
    eigenvalues(companion(lam)).or_else(|| eigenvalues(reflected(companion(lam))))
}

/// Companion matrix of `z^m + lam[m-1] z^{m-1} + ... + lam[0]`: ones on the subdiagonal,
/// minus the coefficients in the last column.
fn companion(lam: &[f64]) -> DMatrix<f64> {
    let m = lam.len();
    let mut companion = DMatrix::<f64>::zeros(m, m);
    for i in 1..m {
        companion[(i, i - 1)] = 1.0;
    }
    for (i, &l) in lam.iter().enumerate() {
        companion[(i, m - 1)] = -l;
    }
    companion
}

/// `P c P` with the reflection `P = I - 2 v v^T` (its own inverse) for a fixed unit `v`
/// with unequal entries (`1 + frac(i phi)`, `phi` the golden ratio), so that the result
/// is reproducible: `O(m^2)`, as a rank-two update
/// `c - 2 v (v^T c) - 2 (c v) v^T + 4 (v^T c v) v v^T`.
fn reflected(c: DMatrix<f64>) -> DMatrix<f64> {
    let m = c.nrows();
    let v = DVector::<f64>::from_fn(m, |i, _| 1.0 + (i as f64 * 0.618_033_988_749_895).fract())
        .normalize();
    let cv = &c * &v;
    let vtc = v.transpose() * &c;
    let vcv = v.dot(&cv);
    let mut p = c;
    p -= 2.0 * &v * vtc;
    p -= 2.0 * cv * v.transpose();
    p += (4.0 * vcv) * &v * v.transpose();
    p
}

/// The eigenvalues of `a` by the QR iteration, `None` if it does not converge.
fn eigenvalues(a: DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let schur = nalgebra::linalg::Schur::try_new(a, 1e-14, 10_000)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

/// The clause of the not-Schur message naming the largest root of `H(z)`.
fn offending_root(lam: &[f64]) -> String {
    if lam.len() > MAX_ROOT_DEGREE {
        return format!(
            "a root lies on or outside the unit circle (roots are located up to degree \
             {MAX_ROOT_DEGREE}; this H(z) has degree {})",
            lam.len()
        );
    }
    let largest = h_roots(lam).and_then(|roots| {
        roots
            .into_iter()
            .max_by(|a, b| a.norm().total_cmp(&b.norm()))
    });
    match largest {
        Some(z) => format!(
            "its root z = {} has |z| = {:.6}",
            format_complex(z),
            z.norm()
        ),
        None => "a root lies on or outside the unit circle (the root finder did not converge)"
            .to_owned(),
    }
}

fn format_complex(z: Complex<f64>) -> String {
    if z.im == 0.0 {
        format!("{:.6}", z.re)
    } else {
        format!("{:.6}{:+.6}i", z.re, z.im)
    }
}

/// `lam` for error messages: whole if short, else its first and last entries.
pub(crate) fn shown(lam: &[f64]) -> String {
    if lam.len() <= MAX_SHOWN {
        return format!("{lam:?}");
    }
    let (head, tail) = (&lam[..SHOWN_HEAD], &lam[lam.len() - 2..]);
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "[{}, ..., {}] ({} entries)",
        list(head),
        list(tail),
        lam.len()
    )
}

/// `H(z)` written out, for error messages (the middle terms elided for long `lam`).
fn h_polynomial(lam: &[f64]) -> String {
    let m = lam.len();
    let mut out = match m {
        0 => "1".to_owned(),
        1 => "z".to_owned(),
        _ => format!("z^{m}"),
    };
    for (power, &l) in lam.iter().enumerate().rev() {
        if m > MAX_SHOWN && (2..m - SHOWN_HEAD).contains(&power) {
            if power == 2 {
                out.push_str(" + ...");
            }
            continue;
        }
        let sign = if l < 0.0 { '-' } else { '+' };
        let term = match power {
            0 => format!("{}", l.abs()),
            1 => format!("{}*z", l.abs()),
            _ => format!("{}*z^{power}", l.abs()),
        };
        out.push_str(&format!(" {sign} {term}"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Independent check: Schur iff every root has modulus < 1 (away from the boundary).
    fn schur_by_roots(lam: &[f64]) -> bool {
        h_roots(lam).unwrap().iter().all(|z| z.norm() < 1.0)
    }

    #[test]
    fn r1_has_empty_lambda_and_is_schur() {
        let s = SlidingSurface::new(vec![]).unwrap();
        assert_eq!(s.r(), 1);
        assert_eq!(s.value(&[0.3]), 0.3);
        assert_eq!(s.shifted(&[0.3], 0.25), 0.25);
    }

    #[test]
    fn first_order_filter_root_is_minus_lambda() {
        assert!(is_schur(&[-0.5]));
        assert!(is_schur(&[0.999]));
        assert!(!is_schur(&[-1.0]), "root z = 1 is on the circle");
        assert!(!is_schur(&[1.0]));
        assert!(!is_schur(&[-1.5]));
        let roots = h_roots(&[-0.5]).unwrap();
        assert_eq!(roots.len(), 1);
        assert!((roots[0] - Complex::new(0.5, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn surface_value_and_shift_follow_eq_6() {
        let s = SlidingSurface::new(vec![0.06, -0.5]).unwrap(); // H = z^2 - 0.5 z + 0.06 = (z-0.2)(z-0.3)
        let xt = [1.0, 2.0, 3.0];
        let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
        assert!(close(s.value(&xt), 0.06 * 1.0 - 0.5 * 2.0 + 3.0));
        assert!(close(s.shifted(&xt, 0.0), 0.06 * 2.0 - 0.5 * 3.0));
        assert!(close(s.shifted(&xt, 1.5), 0.06 * 2.0 - 0.5 * 3.0 + 1.5));
        let mut roots: Vec<f64> = s.roots().unwrap().iter().map(|z| z.re).collect();
        roots.sort_by(f64::total_cmp);
        assert!((roots[0] - 0.2).abs() < 1e-12 && (roots[1] - 0.3).abs() < 1e-12);
    }

    #[test]
    fn schur_cohn_agrees_with_roots_on_a_grid() {
        // Second and third order: compare the exact test with root moduli, skipping
        // polynomials within 1e-6 of the boundary where root finding rounds.
        let grid: Vec<f64> = (-25..=25).map(|i| i as f64 * 0.1).collect();
        let mut checked = 0;
        let mut check = |lam: &[f64]| {
            let max = h_roots(lam)
                .unwrap()
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            if (max - 1.0).abs() > 1e-6 {
                assert_eq!(is_schur(lam), schur_by_roots(lam), "lam = {lam:?}");
                checked += 1;
            }
        };
        for &a in &grid {
            for &b in &grid {
                check(&[a, b]);
                for &c in grid.iter().step_by(5) {
                    check(&[a, b, c]);
                }
            }
        }
        assert!(checked > 10_000, "{checked}");
    }

    #[test]
    fn double_root_on_the_circle_is_rejected() {
        // (z - 1)^2 = z^2 - 2 z + 1: root finding may land just inside; Schur-Cohn does not.
        assert!(!is_schur(&[1.0, -2.0]));
        // (z + 0.9)(z - 0.9)(z - 0.5) is Schur.
        let lam = [0.405, -0.81, -0.5]; // z^3 - 0.5 z^2 - 0.81 z + 0.405
        assert!(is_schur(&lam));
    }

    #[test]
    fn not_schur_error_names_the_root() {
        let err = SlidingSurface::new(vec![-1.5]).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("z = 1.500000"), "{msg}");
        assert!(msg.contains("|z| = 1.500000"), "{msg}");
        assert!(msg.contains("H(z) = z - 1.5"), "{msg}");
        let err = SlidingSurface::new(vec![f64::NAN]).unwrap_err();
        assert!(err.to_string().contains("lam must be finite"), "{err}");
    }

    /// The coefficients `lambda_1 .. lambda_m` of `prod (z - root)`, lowest degree first.
    fn lam_of_roots(roots: &[f64]) -> Vec<f64> {
        let mut c = vec![1.0]; // highest degree last, monic
        for &r in roots {
            let mut next = vec![0.0; c.len() + 1];
            for (i, &v) in c.iter().enumerate() {
                next[i + 1] += v;
                next[i] -= r * v;
            }
            c = next;
        }
        c.pop();
        c
    }

    #[test]
    fn high_degrees_are_decided_without_underflow() {
        // z^m + a: every root has |z| = |a|^(1/m), Schur iff |a| < 1. Without rescaling
        // the recursion's coefficients underflowed to zero from m = 21 on.
        for m in (1..=200).chain([500, MAX_LAM]) {
            let mut lam = vec![0.0; m];
            lam[0] = 0.5;
            assert!(is_schur(&lam), "z^{m} + 0.5");
            lam[0] = -1.0;
            assert!(!is_schur(&lam), "z^{m} - 1");
            lam[0] = 1.5;
            assert!(!is_schur(&lam), "z^{m} + 1.5");
        }
        // Products of known real roots, one of them moved outside.
        for m in [5, 20, 60, 120] {
            let mut roots: Vec<f64> = (0..m).map(|i| 0.9 * (i as f64 / m as f64) - 0.45).collect();
            assert!(is_schur(&lam_of_roots(&roots)), "m = {m}");
            roots[m / 2] = 1.05;
            assert!(!is_schur(&lam_of_roots(&roots)), "m = {m}");
        }
    }

    #[test]
    fn roots_are_found_where_the_qr_iteration_stalls() {
        // z^m + a: the plain QR iteration gives up on about half of these (the roots were
        // reported as none); every root is an m-th root of -a. (A failing iteration costs
        // its 10,000 sweeps before the fallback: few degrees, as tests run unoptimised.)
        let mut stalled = 0;
        let cases = (1..=12).flat_map(|m| [(m, 0.5), (m, -0.5), (m, 1.5)]);
        for (m, a) in cases.chain([(MAX_ROOT_DEGREE, 0.5), (MAX_ROOT_DEGREE, 1.5)]) {
            let mut lam = vec![0.0; m];
            lam[0] = a;
            if m <= 12 && eigenvalues(companion(&lam)).is_none() {
                stalled += 1;
            }
            let roots = h_roots(&lam).unwrap();
            assert_eq!(roots.len(), m);
            let modulus = f64::abs(a).powf(1.0 / m as f64);
            for z in &roots {
                assert!((z.norm() - modulus).abs() < 1e-13, "m = {m}, a = {a}: {z}");
                // |z^m + a| = |a| |(1 + dz/z)^m - 1| ~ |a| m |dz|: relative to |a| m.
                let residual = (z.powu(m as u32) + a).norm() / (a.abs() * m as f64);
                assert!(
                    residual < 1e-13,
                    "m = {m}, a = {a}: |z^m + a| / (|a| m) = {residual:e}"
                );
            }
            if a > 1.0 {
                // Not Schur: the message names a root of modulus 1.5^(1/m).
                let msg = SlidingSurface::new(lam).unwrap_err().to_string();
                assert!(msg.contains(&format!("|z| = {modulus:.6}")), "{msg}");
            } else if m <= 12 {
                assert_eq!(SlidingSurface::new(lam).unwrap().roots().unwrap(), roots);
            }
        }
        assert!(stalled >= 10, "{stalled}");
    }

    #[test]
    fn long_lam_is_bounded_in_cost_and_message() {
        let mut lam = vec![0.0; MAX_LAM + 1];
        lam[0] = 1.5;
        let msg = SlidingSurface::new(lam).unwrap_err().to_string();
        assert_eq!(
            msg,
            "lam has length 1025, but lam may have at most 1024 entries (relative degree r <= 1025)"
        );
        // Not Schur, past the degree whose roots are located: the message is short.
        let mut lam = vec![0.0; MAX_LAM];
        lam[0] = 1.5;
        let start = std::time::Instant::now();
        let msg = SlidingSurface::new(lam).unwrap_err().to_string();
        assert!(start.elapsed().as_secs_f64() < 1.0);
        assert!(msg.len() < 350, "{msg}");
        assert!(
            msg.starts_with(
                "lam = [1.5, 0.0, 0.0, 0.0, ..., 0.0, 0.0] (1024 entries) gives H(z) = z^1024 \
                 + 0*z^1023 + 0*z^1022 + 0*z^1021 + 0*z^1020 + ... + 0*z + 1.5, which"
            ),
            "{msg}"
        );
        assert!(msg.contains("is not Schur: a root lies on or outside the unit circle (roots are located up to degree 64; this H(z) has degree 1024)"), "{msg}");
        // Up to degree 64 the root is named.
        let mut roots: Vec<f64> = (0..MAX_ROOT_DEGREE)
            .map(|i| 0.01 * i as f64 - 0.3)
            .collect();
        roots[10] = 1.05;
        let msg = SlidingSurface::new(lam_of_roots(&roots))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("its root z = 1.050000 has |z| = 1.050000"),
            "{msg}"
        );
    }
}
