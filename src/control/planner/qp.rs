//! The quadratic program of the horizon law (docs/theory.md, Section 11.4):
//!
//! ```text
//! minimise 1/2 v^T H v + q^T v   over v in R^n,
//! subject to lo_j <= v_j <= hi_j,   down <= v_j - v_{j-1} <= up   (v_{-1} = u_prev),
//! ```
//!
//! `H` symmetric positive definite. Solved exactly by a primal active-set method
//! written for this structure: every constraint bounds one input or the step between
//! two neighbours, so a working set splits the plan into blocks of inputs tied by active
//! rate constraints, each either pinned (by an active box constraint, or by the first
//! rate constraint through `u_prev`) or free with one unknown. The equality-constrained
//! problem of a working set is then a dense system with one row per free block, formed by
//! summing blocks of `H`, and the multipliers are partial sums of the gradient along the
//! blocks. Plain `f64` arithmetic without fused operations: the same bits in every build
//! (everything is inlined into its caller, which is compiled per CPU feature level).

use crate::interrupt::cut_short;
use crate::memory::heap_bytes;

/// A constraint's state in the working set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Free,
    Lower,
    Upper,
}

/// The problem's data (borrowed; `h` row-major `n x n`).
#[derive(Debug, Clone, Copy)]
pub struct BoxRateQp<'a> {
    /// `H`, row-major, symmetric positive definite.
    pub h: &'a [f64],
    /// `q`.
    pub q: &'a [f64],
    /// Per-input lower bounds (may be `-inf`).
    pub lo: &'a [f64],
    /// Per-input upper bounds (may be `inf`).
    pub hi: &'a [f64],
    /// Lower rate limit (`< 0`, may be `-inf`).
    pub down: f64,
    /// Upper rate limit (`> 0`, may be `inf`).
    pub up: f64,
    /// The input before the plan, `v_{-1}`.
    pub u_prev: f64,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// At the minimiser (the KKT conditions hold to rounding).
    Optimal,
    /// The iteration cap was reached, or the solve was stopped from outside
    /// ([`crate::interrupt::cut_short`]); the point is feasible but may not be optimal.
    IterationCap,
    /// A working set's reduced matrix was not positive definite to rounding; the point
    /// is feasible.
    Singular,
}

/// Buffers of a solve, reused from one solve to the next (no allocation once grown).
#[derive(Debug, Default, Clone)]
pub struct QpWorkspace {
    box_side: Vec<Side>,
    rate_side: Vec<Side>,
    /// The working set's blocks: first and last input, free block index or `usize::MAX`.
    blocks: Vec<(usize, usize, usize)>,
    /// The free blocks' first and last inputs, left to right.
    free: Vec<(usize, usize)>,
    w: Vec<f64>,
    /// `H w`.
    hw: Vec<f64>,
    vhat: Vec<f64>,
    step: Vec<f64>,
    reduced: Vec<f64>,
    rhs: Vec<f64>,
    iterations: usize,
}

impl QpWorkspace {
    /// Active-set iterations of the last solve.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The heap bytes [`QpWorkspace::resize`] allocates for `n` inputs (allocator's share
    /// included: [`heap_bytes`]).
    pub(super) fn bytes(n: usize) -> usize {
        2 * heap_bytes::<Side>(n)
            + heap_bytes::<(usize, usize, usize)>(n)
            + heap_bytes::<(usize, usize)>(n)
            + 5 * heap_bytes::<f64>(n)
            + heap_bytes::<f64>(n * n)
    }

    fn resize(&mut self, n: usize) {
        self.box_side.resize(n, Side::Free);
        self.rate_side.resize(n, Side::Free);
        // Emptied first: `reserve` counts from the length.
        self.blocks.clear();
        self.blocks.reserve(n);
        self.free.clear();
        self.free.reserve(n);
        for v in [
            &mut self.w,
            &mut self.hw,
            &mut self.vhat,
            &mut self.step,
            &mut self.rhs,
        ] {
            v.resize(n, 0.0);
        }
        self.reduced.resize(n * n, 0.0);
    }
}

impl BoxRateQp<'_> {
    #[inline(always)]
    fn n(&self) -> usize {
        self.q.len()
    }

    /// `v_j - v_{j-1}` (with `v_{-1} = u_prev`).
    #[inline(always)]
    fn rate_of(&self, v: &[f64], j: usize) -> f64 {
        v[j] - if j == 0 { self.u_prev } else { v[j - 1] }
    }

    /// The rate bound an active rate constraint holds.
    #[inline(always)]
    fn rate_bound(&self, side: Side) -> f64 {
        if side == Side::Upper {
            self.up
        } else {
            self.down
        }
    }

    /// Makes `v` feasible in place, moving it as little as a left-to-right pass can: each
    /// input clipped to its box and to the rate interval around its (already feasible)
    /// predecessor. A feasible `v` is left as it is. The relaxed boxes of an out-of-box
    /// `u_prev` (see the planner, `super`) keep every interval non-empty.
    #[inline(always)]
    pub fn make_feasible(&self, v: &mut [f64]) {
        let mut prev = self.u_prev;
        for (j, x) in v.iter_mut().enumerate() {
            let lo = self.lo[j].max(prev + self.down);
            let hi = self.hi[j].min(prev + self.up);
            *x = if *x < lo {
                lo
            } else if *x > hi {
                hi
            } else {
                *x
            };
            prev = *x;
        }
    }

    /// The size the solve's tolerances are relative to: the largest finite limit (box or
    /// rate) plus `max |v|`. A problem and the same problem in other units of the input
    /// (by a power of two) take the same decisions, so their solutions are the same bits
    /// in those units (docs/theory.md, Section 11.6): a tolerance of `1 + max |v|` treated
    /// inputs of `1e-15` as zero and steered a plant of gain `1e10` the wrong way.
    #[inline(always)]
    pub fn scale(&self, v: &[f64]) -> f64 {
        let rates = [self.down, self.up];
        let limits = rates.iter().chain(self.lo).chain(self.hi).copied();
        let unit = limits.fold(0.0, largest_finite);
        unit + v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// Minimises from the feasible `v` (made feasible first if it is not); `v` holds the
    /// result. At most `3 n + 10` active-set iterations.
    #[inline(always)]
    pub fn solve(&self, v: &mut [f64], ws: &mut QpWorkspace) -> QpStatus {
        let n = self.n();
        ws.resize(n);
        ws.iterations = 0;
        self.make_feasible(v);
        let vscale = self.scale(v);
        let active_tol = 1e-12 * vscale;
        self.initial_working_set(v, ws, active_tol);
        let hscale = (0..n).fold(0.0f64, |m, i| m.max(self.h[i * n + i].abs()));
        let qscale = self.q.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mult_tol = 1e-11 * (qscale + hscale * vscale * n as f64);
        // About an iteration's work in lane-steps of the paper's law (its products with `H`).
        let units = n * n / 16 + 1;
        for _ in 0..3 * n + 10 {
            // Stopped from outside (Ctrl-C): the point is feasible, the solve ends early.
            if cut_short(units) {
                return QpStatus::IterationCap;
            }
            ws.iterations += 1;
            if !self.working_set_minimiser(ws) {
                return QpStatus::Singular;
            }
            let mut moved = 0.0f64;
            for ((p, vhat), x) in ws.step.iter_mut().zip(&ws.vhat).zip(v.iter()) {
                *p = vhat - x;
                moved = moved.max(p.abs());
            }
            if moved > 1e-15 * vscale {
                if let Some((alpha, j, is_rate, side)) = self.blocking(v, ws) {
                    for (x, p) in v.iter_mut().zip(&ws.step) {
                        *x += alpha * p;
                    }
                    if is_rate {
                        ws.rate_side[j] = side;
                    } else {
                        ws.box_side[j] = side;
                    }
                    continue;
                }
            }
            // The full step is feasible: v is the working set's minimiser.
            v.copy_from_slice(&ws.vhat);
            match self.most_negative_multiplier(v, ws, mult_tol) {
                None => return QpStatus::Optimal,
                Some((j, true)) => ws.rate_side[j] = Side::Free,
                Some((j, false)) => ws.box_side[j] = Side::Free,
            }
        }
        QpStatus::IterationCap
    }

    /// The constraints active at `v` (within `tol`), keeping at most one pin per block
    /// (a second one would be linearly dependent on the first).
    #[inline(always)]
    fn initial_working_set(&self, v: &[f64], ws: &mut QpWorkspace, tol: f64) {
        let n = self.n();
        let mut pinned = false;
        for j in 0..n {
            let rate = self.rate_of(v, j);
            ws.rate_side[j] = if rate - self.down <= tol {
                Side::Lower
            } else if self.up - rate <= tol {
                Side::Upper
            } else {
                Side::Free
            };
            if ws.rate_side[j] == Side::Free {
                pinned = false;
            } else if j == 0 {
                pinned = true;
            }
            ws.box_side[j] = if v[j] - self.lo[j] <= tol {
                Side::Lower
            } else if self.hi[j] - v[j] <= tol {
                Side::Upper
            } else {
                Side::Free
            };
            if ws.box_side[j] != Side::Free {
                if pinned {
                    ws.box_side[j] = Side::Free;
                } else {
                    pinned = true;
                }
            }
        }
    }

    /// Splits the plan into the working set's blocks (`ws.blocks`: first and last input,
    /// and the free block's index or `usize::MAX` when pinned) and sets `ws.w` to the
    /// pinned values and the offsets inside free blocks; returns the number of free blocks.
    #[inline(always)]
    fn blocks(&self, ws: &mut QpWorkspace) -> usize {
        let n = self.n();
        ws.blocks.clear();
        let mut free = 0usize;
        let mut s = 0usize;
        while s < n {
            let mut e = s;
            while e + 1 < n && ws.rate_side[e + 1] != Side::Free {
                e += 1;
            }
            let pin = (s..=e).find(|&j| ws.box_side[j] != Side::Free);
            let id = if let Some(p) = pin {
                ws.w[p] = if ws.box_side[p] == Side::Upper {
                    self.hi[p]
                } else {
                    self.lo[p]
                };
                for i in (s..p).rev() {
                    ws.w[i] = ws.w[i + 1] - self.rate_bound(ws.rate_side[i + 1]);
                }
                usize::MAX
            } else if s == 0 && ws.rate_side[0] != Side::Free {
                ws.w[0] = self.u_prev + self.rate_bound(ws.rate_side[0]);
                usize::MAX
            } else {
                ws.w[s] = 0.0;
                free += 1;
                free - 1
            };
            let from = pin.unwrap_or(s);
            for i in from + 1..=e {
                ws.w[i] = ws.w[i - 1] + self.rate_bound(ws.rate_side[i]);
            }
            ws.blocks.push((s, e, id));
            s = e + 1;
        }
        free
    }

    /// The minimiser of the working set's equality-constrained problem into `ws.vhat`;
    /// `false` if its reduced matrix is not positive definite to rounding.
    #[inline(always)]
    fn working_set_minimiser(&self, ws: &mut QpWorkspace) -> bool {
        let n = self.n();
        let m = self.blocks(ws);
        // H w over the inputs where w is not zero (pinned values, offsets inside blocks;
        // H is symmetric, so its rows serve as columns).
        ws.hw.fill(0.0);
        for (k, &wk) in ws.w.iter().enumerate() {
            if wk != 0.0 {
                for (o, x) in ws.hw.iter_mut().zip(&self.h[k * n..(k + 1) * n]) {
                    *o += wk * x;
                }
            }
        }
        // reduced[a][b] (b <= a) = sum of H over rows of free block a and columns of free
        // block b, rhs[a] = -sum of (H w + q) over the rows of a.
        ws.free.clear();
        ws.free.extend(
            ws.blocks
                .iter()
                .filter(|b| b.2 != usize::MAX)
                .map(|&(s, e, _)| (s, e)),
        );
        for (a, &(s, e)) in ws.free.iter().enumerate() {
            let out = &mut ws.reduced[a * m..a * m + a + 1];
            out.fill(0.0);
            let mut rhs = 0.0;
            for i in s..=e {
                let row = &self.h[i * n..(i + 1) * n];
                rhs -= self.q[i] + ws.hw[i];
                for (o, &(sb, eb)) in out.iter_mut().zip(&ws.free) {
                    *o += if sb == eb {
                        row[sb]
                    } else {
                        sum(&row[sb..=eb])
                    };
                }
            }
            ws.rhs[a] = rhs;
        }
        if !cholesky_solve(&mut ws.reduced[..m * m], &mut ws.rhs[..m], m) {
            return false;
        }
        for &(s, e, b) in &ws.blocks {
            let t = if b == usize::MAX { 0.0 } else { ws.rhs[b] };
            for i in s..=e {
                ws.vhat[i] = ws.w[i] + t;
            }
        }
        true
    }

    /// The active constraint with the most negative multiplier below `-tol`, as
    /// `(index, is_rate)`; `None` at a KKT point. Only blocks holding an active constraint
    /// have multipliers: the gradient is needed on their inputs alone.
    #[inline(always)]
    fn most_negative_multiplier(
        &self,
        v: &[f64],
        ws: &mut QpWorkspace,
        tol: f64,
    ) -> Option<(usize, bool)> {
        let n = self.n();
        let mut worst: Option<(f64, usize, bool)> = None;
        let mut consider = |mu: f64, j: usize, is_rate: bool| {
            if mu < -tol && worst.is_none_or(|(w, _, _)| mu < w) {
                worst = Some((mu, j, is_rate));
            }
        };
        let sign = |side: Side| if side == Side::Upper { 1.0 } else { -1.0 };
        for &(s, e, id) in &ws.blocks {
            if s == e && id != usize::MAX {
                continue; // a single free input: no constraint
            }
            // Tail sums T_i of the gradient over the block, right to left, in ws.step.
            let mut tail = 0.0;
            for i in (s..=e).rev() {
                tail += self.q[i] + dot(&self.h[i * n..(i + 1) * n], v);
                ws.step[i] = tail;
            }
            let total = ws.step[s];
            let pin = (s..=e).find(|&j| ws.box_side[j] != Side::Free);
            for i in s + 1..=e {
                let nu = match pin {
                    Some(p) if i <= p => total - ws.step[i],
                    _ => -ws.step[i],
                };
                consider(sign(ws.rate_side[i]) * nu, i, true);
            }
            if let Some(p) = pin {
                consider(sign(ws.box_side[p]) * -total, p, false);
            } else if s == 0 && ws.rate_side[0] != Side::Free {
                consider(sign(ws.rate_side[0]) * -total, 0, true);
            }
        }
        worst.map(|(_, j, is_rate)| (j, is_rate))
    }

    /// The first constraint outside the working set that the step `ws.step` from `v`
    /// reaches, as `(alpha, index, is_rate, side)`; `None` if the full step is feasible.
    #[inline(always)]
    fn blocking(&self, v: &[f64], ws: &QpWorkspace) -> Option<(f64, usize, bool, Side)> {
        let mut best: Option<(f64, usize, bool, Side)> = None;
        let mut test = |value: f64, slope: f64, lo: f64, hi: f64, j: usize, is_rate: bool| {
            let (bound, side) = if slope < 0.0 {
                (lo, Side::Lower)
            } else if slope > 0.0 {
                (hi, Side::Upper)
            } else {
                return;
            };
            if !bound.is_finite() {
                return;
            }
            let alpha = ((bound - value) / slope).max(0.0);
            if alpha < 1.0 && best.is_none_or(|(a, ..)| alpha < a) {
                best = Some((alpha, j, is_rate, side));
            }
        };
        for j in 0..self.n() {
            if ws.box_side[j] == Side::Free {
                test(v[j], ws.step[j], self.lo[j], self.hi[j], j, false);
            }
            if ws.rate_side[j] == Side::Free {
                let slope = ws.step[j] - if j == 0 { 0.0 } else { ws.step[j - 1] };
                test(self.rate_of(v, j), slope, self.down, self.up, j, true);
            }
        }
        best
    }
}

/// `max(m, |x|)`, or `m` for an infinite or NaN `x` (folds the largest finite size).
#[inline(always)]
pub(super) fn largest_finite(m: f64, x: f64) -> f64 {
    if x.is_finite() {
        m.max(x.abs())
    } else {
        m
    }
}

/// Solves `M x = b` in place (`b` becomes `x`) for symmetric positive definite `M`
/// (row-major `m x m`; only its lower triangle is read, and overwritten by the Cholesky
/// factor `L`); `false` if a pivot is not positive to rounding.
#[inline(always)]
fn cholesky_solve(a: &mut [f64], b: &mut [f64], m: usize) -> bool {
    let scale = (0..m).fold(0.0f64, |s, i| s.max(a[i * m + i]));
    for j in 0..m {
        // Column j of L: L_jj from row j, then L_ij = (M_ij - L_i. L_j.) / L_jj for the
        // rows below (independent dot products over two contiguous rows each).
        let (upper, lower) = a.split_at_mut((j + 1) * m);
        let row_j = &mut upper[j * m..j * m + j + 1];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        if d.is_nan() || d <= 1e-14 * scale {
            return false;
        }
        let d = d.sqrt();
        row_j[j] = d;
        let inv = 1.0 / d;
        let row_j = &row_j[..j];
        for row_i in lower.chunks_exact_mut(m) {
            row_i[j] = (row_i[j] - dot(&row_i[..j], row_j)) * inv;
        }
    }
    for i in 0..m {
        let row = &a[i * m..i * m + m];
        b[i] = (b[i] - dot(&row[..i], &b[..i])) / row[i];
    }
    for i in (0..m).rev() {
        let mut x = b[i];
        for k in i + 1..m {
            x -= a[k * m + i] * b[k];
        }
        b[i] = x / a[i * m + i];
    }
    true
}

/// `sum_i a_i b_i` in four interleaved partial sums (a fixed order: the same bits in
/// every build, and four independent additions in flight instead of one chain).
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    for (x, y) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in a
        .chunks_exact(4)
        .remainder()
        .iter()
        .zip(b.chunks_exact(4).remainder())
    {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `sum_i a_i`, in the partial sums of [`dot`].
#[inline(always)]
fn sum(a: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    for x in a.chunks_exact(4) {
        acc[0] += x[0];
        acc[1] += x[1];
        acc[2] += x[2];
        acc[3] += x[3];
    }
    let tail: f64 = a.chunks_exact(4).remainder().iter().sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests;
