//! The sliding surface (discrete filter) of eqs. (3) and (6):
//! `s(k) = e(k) = [Lambda^T 1] xi_tilde(k)
//!       = y~(k+r-1) + lambda_{r-1} y~(k+r-2) + ... + lambda_1 y~(k)`,
//! with `Lambda` chosen so that `H(z) = z^{r-1} + lambda_{r-1} z^{r-2} + ... + lambda_1`
//! is Schur: on `s = 0` the tracking error then decays.

use nalgebra::{Complex, DMatrix};

use crate::error::{all_finite, Error, Result};
use crate::lanes::Real;

/// `[Lambda^T 1]` of eq. (6), for a plant of relative degree `r = lam.len() + 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingSurface {
    lam: Vec<f64>,
}

impl SlidingSurface {
    /// Builds the surface, rejecting a non-finite `lam` or one whose `H(z)` is not Schur.
    /// An empty `lam` is the `r = 1` surface `s = y~(k)`.
    pub fn new(lam: Vec<f64>) -> Result<Self> {
        all_finite("lam", &lam)?;
        if !is_schur(&lam) {
            let (root, modulus) = match largest_root(&lam) {
                Some(z) => (format_complex(z), z.norm()),
                None => ("(root finder did not converge)".to_owned(), f64::NAN),
            };
            return Err(Error::NotSchur {
                poly: h_polynomial(&lam),
                lam,
                root,
                modulus,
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

    /// The roots of `H(z)` (the poles of the error dynamics on `s = 0`).
    pub fn roots(&self) -> Vec<Complex<f64>> {
        h_roots(&self.lam).unwrap_or_default()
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
    while c.len() > 1 {
        let m = c.len() - 1;
        let (c0, cm) = (c[0], c[m]);
        // `>=` is false for NaN, but lam is checked finite before this is called.
        if c0.abs() >= cm.abs() {
            return false;
        }
        c = (0..m).map(|i| cm * c[i + 1] - c0 * c[m - 1 - i]).collect();
    }
    true
}

/// Roots of `H(z)`: eigenvalues of its companion matrix. `None` if the QR iteration
/// does not converge (it always does for the small degrees used here).
pub fn h_roots(lam: &[f64]) -> Option<Vec<Complex<f64>>> {
    let m = lam.len();
    if lam.iter().all(|&l| l == 0.0) {
        // H(z) = z^m; nalgebra's QR iteration does not converge on the zero matrix.
        return Some(vec![Complex::new(0.0, 0.0); m]);
    }
    // Companion matrix of z^m + lam[m-1] z^{m-1} + ... + lam[0]: ones on the subdiagonal,
    // minus the coefficients in the last column.
    let mut companion = DMatrix::<f64>::zeros(m, m);
    for i in 1..m {
        companion[(i, i - 1)] = 1.0;
    }
    for (i, &l) in lam.iter().enumerate() {
        companion[(i, m - 1)] = -l;
    }
    let schur = nalgebra::linalg::Schur::try_new(companion, 1e-14, 10_000)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

fn largest_root(lam: &[f64]) -> Option<Complex<f64>> {
    h_roots(lam)?
        .into_iter()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
}

fn format_complex(z: Complex<f64>) -> String {
    if z.im == 0.0 {
        format!("{:.6}", z.re)
    } else {
        format!("{:.6}{:+.6}i", z.re, z.im)
    }
}

/// `H(z)` written out, for error messages.
fn h_polynomial(lam: &[f64]) -> String {
    let m = lam.len();
    let mut out = match m {
        0 => "1".to_owned(),
        1 => "z".to_owned(),
        _ => format!("z^{m}"),
    };
    for (power, &l) in lam.iter().enumerate().rev() {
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
        let mut roots: Vec<f64> = s.roots().iter().map(|z| z.re).collect();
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
}
