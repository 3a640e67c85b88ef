//! The QP solver against brute force on small problems and a long ADMM solve on large
//! ones, and its edge cases.

use super::*;
use nalgebra::{DMatrix, DVector};

/// A small deterministic generator (tests only).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

struct Problem {
    h: Vec<f64>,
    q: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    down: f64,
    up: f64,
    u_prev: f64,
}

impl Problem {
    fn random(rng: &mut Lcg, n: usize) -> Self {
        // H = B^T B + 0.01 I with B random: positive definite, moderately conditioned.
        let b = DMatrix::from_fn(n, n, |_, _| rng.range(-1.0, 1.0));
        let h = b.transpose() * &b + DMatrix::identity(n, n) * 0.01;
        let lo_box = -rng.range(0.2, 1.0);
        let hi_box = rng.range(0.2, 1.0);
        Problem {
            h: h.transpose().as_slice().to_vec(),
            q: (0..n).map(|_| rng.range(-3.0, 3.0)).collect(),
            lo: vec![lo_box; n],
            hi: vec![hi_box; n],
            down: -rng.range(0.05, 0.5),
            up: rng.range(0.05, 0.5),
            u_prev: rng.range(lo_box, hi_box),
        }
    }
    fn qp(&self) -> BoxRateQp<'_> {
        BoxRateQp {
            h: &self.h,
            q: &self.q,
            lo: &self.lo,
            hi: &self.hi,
            down: self.down,
            up: self.up,
            u_prev: self.u_prev,
        }
    }
    fn cost(&self, v: &[f64]) -> f64 {
        let n = v.len();
        let mut c = 0.0;
        for i in 0..n {
            c += self.q[i] * v[i];
            for j in 0..n {
                c += 0.5 * v[i] * self.h[i * n + j] * v[j];
            }
        }
        c
    }
    /// Feasible to `tol`.
    fn feasible(&self, v: &[f64], tol: f64) -> bool {
        let mut prev = self.u_prev;
        v.iter().enumerate().all(|(j, &x)| {
            let ok = x >= self.lo[j] - tol
                && x <= self.hi[j] + tol
                && x - prev >= self.down - tol
                && x - prev <= self.up + tol;
            prev = x;
            ok
        })
    }
    /// The constraint rows `c^T v` and their bounds: `v_j` in the box, `v_j - v_{j-1}`
    /// in the rate interval (the `u_prev` term moved into the bounds).
    fn rows(&self, n: usize) -> Vec<(Vec<f64>, f64, f64)> {
        let mut rows = Vec::new();
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            rows.push((e, self.lo[j], self.hi[j]));
            let mut d = vec![0.0; n];
            d[j] = 1.0;
            let shift = if j == 0 { self.u_prev } else { 0.0 };
            if j > 0 {
                d[j - 1] = -1.0;
            }
            rows.push((d, self.down + shift, self.up + shift));
        }
        rows
    }
}

/// The minimum by brute force: every assignment of the 2n constraints to lower, upper
/// or inactive, each equality problem solved from its KKT system; the least cost among
/// the feasible solutions is the minimum (the minimiser solves its own active set's
/// equality problem).
fn enumerate(p: &Problem, n: usize) -> f64 {
    let rows = p.rows(n);
    let h = DMatrix::from_row_slice(n, n, &p.h);
    let mut best = f64::INFINITY;
    for code in 0..3usize.pow(2 * n as u32) {
        let mut c = code;
        let mut active: Vec<(Vec<f64>, f64)> = Vec::new();
        for (row, lo, hi) in &rows {
            match c % 3 {
                1 => active.push((row.clone(), *lo)),
                2 => active.push((row.clone(), *hi)),
                _ => {}
            }
            c /= 3;
        }
        let k = active.len();
        let mut kkt = DMatrix::zeros(n + k, n + k);
        let mut rhs = DVector::zeros(n + k);
        kkt.view_mut((0, 0), (n, n)).copy_from(&h);
        for i in 0..n {
            rhs[i] = -p.q[i];
        }
        for (a, (row, bound)) in active.iter().enumerate() {
            for i in 0..n {
                kkt[(n + a, i)] = row[i];
                kkt[(i, n + a)] = row[i];
            }
            rhs[n + a] = *bound;
        }
        if let Some(x) = kkt.lu().solve(&rhs) {
            let v: Vec<f64> = x.iter().take(n).copied().collect();
            if v.iter().all(|x| x.is_finite()) && p.feasible(&v, 1e-12) {
                best = best.min(p.cost(&v));
            }
        }
    }
    best
}

#[test]
fn small_problems_reach_the_brute_force_minimum() {
    let mut rng = Lcg(1);
    let mut active = 0;
    for trial in 0..300 {
        let n = 1 + trial % 3;
        let p = Problem::random(&mut rng, n);
        let mut v = vec![p.u_prev; n];
        let mut ws = QpWorkspace::default();
        assert_eq!(p.qp().solve(&mut v, &mut ws), QpStatus::Optimal);
        assert!(p.feasible(&v, 1e-12), "{v:?}");
        let want = enumerate(&p, n);
        assert!(
            (p.cost(&v) - want).abs() <= 1e-10 * (1.0 + want.abs()),
            "trial {trial}: {} vs {want}",
            p.cost(&v)
        );
        let mut free = v.clone();
        let h = DMatrix::from_row_slice(n, n, &p.h);
        let x = h.lu().solve(&-DVector::from_vec(p.q.clone())).unwrap();
        free.copy_from_slice(x.as_slice());
        if !p.feasible(&free, 0.0) {
            active += 1;
        }
    }
    assert!(active > 100, "constraints active in {active} of 300 trials");
}

/// A reference solve by ADMM (the OSQP iteration, run long): the active-set solution
/// agrees with it on large problems, from a cold start and from a poor warm start.
#[test]
fn large_problems_agree_with_a_long_admm_solve() {
    let mut rng = Lcg(2);
    for _ in 0..3 {
        let n = 24;
        let p = Problem::random(&mut rng, n);
        let reference = admm(&p, n, 20_000);
        for start in [vec![p.u_prev; n], reference.iter().map(|x| -x).collect()] {
            let mut v = start;
            let mut ws = QpWorkspace::default();
            assert_eq!(p.qp().solve(&mut v, &mut ws), QpStatus::Optimal);
            assert!(p.feasible(&v, 1e-12));
            let gap = p.cost(&v) - p.cost(&reference);
            assert!(gap <= 1e-8, "cost above the reference by {gap}");
            let dist = v
                .iter()
                .zip(&reference)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(dist < 1e-5, "{dist}");
        }
    }
}

fn admm(p: &Problem, n: usize, iters: usize) -> Vec<f64> {
    let rows = p.rows(n);
    let c = DMatrix::from_fn(2 * n, n, |i, j| rows[i].0[j]);
    let (rho, sigma) = (1.0, 1e-6);
    let h = DMatrix::from_row_slice(n, n, &p.h);
    let k = (&h + DMatrix::identity(n, n) * sigma + c.transpose() * &c * rho)
        .cholesky()
        .unwrap();
    let q = DVector::from_vec(p.q.clone());
    let ct = c.transpose();
    let (mut x, mut z, mut y) = (
        DVector::zeros(n),
        DVector::zeros(2 * n),
        DVector::zeros(2 * n),
    );
    for _ in 0..iters {
        x = k.solve(&(&x * sigma - &q + &ct * (&z * rho - &y)));
        let cx = &c * &x;
        for i in 0..2 * n {
            z[i] = (cx[i] + y[i] / rho).clamp(rows[i].1, rows[i].2);
        }
        y += (&cx - &z) * rho;
    }
    x.iter().copied().collect()
}

#[test]
fn out_of_box_start_moves_at_the_full_rate_and_unbounded_sides_work() {
    // u_prev above a box whose upper bounds are relaxed to what the rate reaches.
    let n = 5;
    let (down, up, u_prev) = (-0.1, 0.1, 1.0);
    let hi: Vec<f64> = (0..n)
        .map(|j| 0.5f64.max(u_prev + (j + 1) as f64 * down))
        .collect();
    let lo = vec![-0.5; n];
    let h: Vec<f64> = (0..n * n)
        .map(|i| if i % (n + 1) == 0 { 1.0 } else { 0.0 })
        .collect();
    let q = vec![-10.0; n]; // wants v = 10: held at the relaxed upper bounds
    let qp = BoxRateQp {
        h: &h,
        q: &q,
        lo: &lo,
        hi: &hi,
        down,
        up,
        u_prev,
    };
    let mut v = vec![0.0; n];
    assert_eq!(
        qp.solve(&mut v, &mut QpWorkspace::default()),
        QpStatus::Optimal
    );
    for (j, x) in v.iter().enumerate() {
        assert!((x - hi[j]).abs() < 1e-12, "{v:?}");
    }
    // No box at all, no lower rate: the unconstrained minimiser when it is feasible.
    let inf = vec![f64::INFINITY; n];
    let qp = BoxRateQp {
        lo: &inf.iter().map(|x| -x).collect::<Vec<_>>(),
        hi: &inf,
        down: f64::NEG_INFINITY,
        up: 100.0,
        u_prev: 0.0,
        h: &h,
        q: &q,
    };
    let mut v = vec![0.0; n];
    assert_eq!(
        qp.solve(&mut v, &mut QpWorkspace::default()),
        QpStatus::Optimal
    );
    assert!(v.iter().all(|x| (x - 10.0).abs() < 1e-12), "{v:?}");
}
