//! Per lane, in `f64`: the QP (11.3) of one Gauss-Newton step, condensed from the
//! rollout's linearisation by the model's recursion, and its solve ([`super::qp`]), in
//! a per-thread workspace.

use std::cell::RefCell;

use super::qp::{dot, largest_finite, BoxRateQp, QpStatus, QpWorkspace};
use super::rollout::Rollout;
use super::scaling::QpScale;
use super::Horizon;
use crate::cpu::{widest_build, Build};
use crate::lanes::Real;
use crate::memory::heap_bytes;

/// Per-lane buffers of the linear algebra (grown once per thread, then reused).
#[derive(Default)]
pub(super) struct LaneWork {
    /// The surface's coefficients on `z = (xi, eta)`.
    c: Vec<f64>,
    /// `F_j`, row-major `nz x nz` each, and `g(k+j)`.
    f: Vec<f64>,
    gain: Vec<f64>,
    sens: Vec<f64>,
    sens_next: Vec<f64>,
    dz: Vec<f64>,
    dz_next: Vec<f64>,
    /// `r = e - A v0`.
    res: Vec<f64>,
    p: Vec<f64>,
    p_next: Vec<f64>,
    fp: Vec<f64>,
    rho: Vec<f64>,
    rho_next: Vec<f64>,
    mu: Vec<f64>,
    /// A row of `H` below the diagonal.
    row: Vec<f64>,
    h: Vec<f64>,
    q: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    v: Vec<f64>,
    v_old: Vec<f64>,
    qp: QpWorkspace,
}

thread_local! {
    pub(super) static LANE_WORK: RefCell<LaneWork> = RefCell::new(LaneWork::default());
}

impl Horizon {
    /// One Gauss-Newton step of lane `lane`: the QP (11.3) at its current plan, solved from
    /// it; how far the plan moved, relative to the QP's scale
    /// ([`BoxRateQp::scale`]: the largest finite limit plus `max |v|`), or `None` when the lane cannot
    /// go on (its data are not finite: its plan becomes NaN; or the QP was singular). Like the
    /// engine's loop, also compiled with AVX2 + FMA and chosen at run time by the crate's
    /// policy ([`crate::cpu::widest_build`] for one lane: the algebra is scalar, so never
    /// AVX-512): plain additions and multiplications in a fixed order (no fused
    /// operations), so the same bits.
    pub(super) fn solve_lane<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        plan: &mut [V],
        w: &mut LaneWork,
    ) -> Option<f64> {
        match widest_build(1) {
            // SAFETY: `widest_build` chose this build because the CPU supports it.
            #[cfg(target_arch = "x86_64")]
            Build::Avx2 | Build::Avx512 => unsafe {
                self.solve_lane_avx2(lane, sc, u_prev, plan, w)
            },
            _ => self.solve_lane_portable(lane, sc, u_prev, plan, w),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn solve_lane_avx2<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        plan: &mut [V],
        w: &mut LaneWork,
    ) -> Option<f64> {
        self.solve_lane_portable(lane, sc, u_prev, plan, w)
    }

    #[inline(always)]
    pub(super) fn solve_lane_portable<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        plan: &mut [V],
        w: &mut LaneWork,
    ) -> Option<f64> {
        let n = self.n;
        let s = self.qp_scale(lane, sc, u_prev, plan);
        for (x, p) in w.v_old.iter_mut().zip(plan.iter()) {
            *x = s.scaled_input(p.lane(lane));
        }
        let u_prev = s.scaled_input(u_prev);
        let (down, up) = (s.scaled_input(self.down), s.scaled_input(self.up));
        if !self.linearised_cost(lane, sc, u_prev, s, w) {
            for p in plan.iter_mut() {
                p.set_lane(lane, f64::NAN);
            }
            return None;
        }
        let (u_min, u_max) = (s.scaled_input(self.u_min), s.scaled_input(self.u_max));
        for j in 0..n {
            let reach = (j + 1) as f64;
            w.lo[j] = u_min.min(u_prev + reach * up);
            w.hi[j] = u_max.max(u_prev + reach * down);
        }
        w.v.copy_from_slice(&w.v_old);
        let qp = BoxRateQp {
            h: &w.h,
            q: &w.q,
            lo: &w.lo,
            hi: &w.hi,
            down,
            up,
            u_prev,
        };
        let status = qp.solve(&mut w.v, &mut w.qp);
        let moved =
            w.v.iter()
                .zip(&w.v_old)
                .fold(0.0f64, |m, (v, old)| m.max((v - old).abs()));
        let size = qp.scale(&w.v);
        for (p, &v) in plan.iter_mut().zip(&w.v) {
            p.set_lane(lane, s.unscaled_input(v));
        }
        (status != QpStatus::Singular).then_some(if moved == 0.0 { 0.0 } else { moved / size })
    }

    /// Lane `lane`'s scaling of the QP ([`QpScale`]): from its largest input column entry
    /// over the horizon, the larger weight and the size of its inputs (the largest finite
    /// limit, `u(k-1)` and the plan).
    #[inline(always)]
    fn qp_scale<V: Real>(&self, lane: usize, sc: &Rollout<V>, u_prev: f64, plan: &[V]) -> QpScale {
        let columns = sc.gain.iter().chain(&sc.column);
        let gain_max = columns.fold(0.0f64, |g, b| largest_finite(g, b.lane(lane)));
        let limits = [self.u_min, self.u_max, self.down, self.up, u_prev];
        let inputs = plan.iter().map(|v| v.lane(lane)).chain(limits);
        QpScale::of(
            gain_max,
            self.weight.max(self.rate_weight),
            inputs.fold(0.0, largest_finite),
        )
    }

    /// `H` and `q` of the QP (11.3) for lane `lane`, linearised at its plan `w.v_old`,
    /// scaled by `H`'s largest diagonal entry; `false` if the lane's data are not finite.
    ///
    /// `H = A^T A` and `A^T r` (`A = de/dv`, `r = e - A v0`) are condensed by the model's
    /// recursion instead of forming `A` (`O(N^2 nz)` instead of `O(N^3)`). With
    /// `F_j = dz(k+j+1)/dz(k+j)`, `b_j = g(k+j) e_r` (with the state's entries `dPhi/du` of
    /// a model that advances itself, 11.5), `c` the surface's coefficients on `z`
    /// and `S_a = dz(k+a)/dv` (columns `b < a`), every `e_{j+1} = c^T z(k+j+1) + gamma
    /// c^T z(k+j) + ...` sums into, backwards from `P_N = c c^T`, `rho_N = c r_{N-1}`:
    ///
    /// ```text
    /// H_aa = b_a^T P_{a+1} b_a,   q_a = b_a^T rho_{a+1},   H_ab = mu_a^T S_a[:, b]  (b < a),
    /// mu_a = F_a^T P_{a+1} b_a + gamma (c^T b_a) c,
    /// P_a = (1 + gamma^2) c c^T + F_a^T P_{a+1} F_a + gamma (F_a^T c c^T + c c^T F_a),
    /// rho_a = c r_{a-1} + F_a^T rho_{a+1} + gamma c r_a.
    /// ```
    #[inline(always)]
    fn linearised_cost<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        s: QpScale,
        w: &mut LaneWork,
    ) -> bool {
        // The small loops over the state unroll for the common sizes (the same arithmetic
        // in the same order: the same bits).
        match self.coeffs.len() + sc.eta.len() {
            2 => self.condensed_cost(lane, sc, u_prev, s, w, 2),
            3 => self.condensed_cost(lane, sc, u_prev, s, w, 3),
            4 => self.condensed_cost(lane, sc, u_prev, s, w, 4),
            nz => self.condensed_cost(lane, sc, u_prev, s, w, nz),
        }
    }

    /// [`linearised_cost`](Self::linearised_cost) for a state of size `nz`.
    #[inline(always)]
    fn condensed_cost<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        s: QpScale,
        w: &mut LaneWork,
        nz: usize,
    ) -> bool {
        let n = self.n;
        let r = self.coeffs.len();
        let m = nz - r;
        let gamma = self.gamma;
        // A model that advances itself (11.5): the input column also has the entries
        // `b_j[r + e] = col(j, e)` in the state's rows (else `b_j = g(k+j) e_r`).
        let advances = !sc.column.is_empty();
        let col = |j: usize, e: usize| s.column(sc.column[j * m + e].lane(lane));
        let (weight, rate_weight) = (s.weight(self.weight), s.weight(self.rate_weight));
        let c = &mut w.c;
        c.fill(0.0);
        c[..r].copy_from_slice(&self.coeffs);
        // F_j (row-major nz x nz, j >= 1): the shift x_i <- x_{i+1}, then the rows of the
        // rollout's Jacobian (x_r, then eta); and g(k+j).
        for j in 0..n {
            w.gain[j] = s.column(sc.gain[j].lane(lane));
            if j == 0 {
                continue;
            }
            let f = &mut w.f[j * nz * nz..(j + 1) * nz * nz];
            f.fill(0.0);
            for i in 0..r - 1 {
                f[i * nz + i + 1] = 1.0;
            }
            let at = j * (1 + m) * nz;
            for row in 0..=m {
                let target = if row == 0 { r - 1 } else { r + row - 1 };
                for (x, d) in f[target * nz..(target + 1) * nz]
                    .iter_mut()
                    .zip(&sc.jacobian[at + row * nz..at + (row + 1) * nz])
                {
                    *x = d.lane(lane);
                }
            }
        }
        // r = e - A v0: the linearised response to v0, forwards.
        let (dz, dz_next) = (&mut w.dz, &mut w.dz_next);
        dz.fill(0.0);
        for j in 0..n {
            let f = &w.f[j * nz * nz..(j + 1) * nz * nz];
            for (i, x) in dz_next.iter_mut().enumerate() {
                *x = if j == 0 {
                    0.0
                } else {
                    dot(&f[i * nz..(i + 1) * nz], dz)
                };
            }
            dz_next[r - 1] += w.gain[j] * w.v_old[j];
            if advances {
                for e in 0..m {
                    dz_next[r + e] += col(j, e) * w.v_old[j];
                }
            }
            let av = dot(c, dz_next) + gamma * dot(c, dz);
            w.res[j] = s.residual(sc.residual[j].lane(lane)) - av;
            std::mem::swap(dz, dz_next);
        }
        // Backwards: H_aa, q_a, mu_a, then P_a and rho_a.
        let (p, p_next, fp) = (&mut w.p, &mut w.p_next, &mut w.fp);
        let (rho, rho_next) = (&mut w.rho, &mut w.rho_next);
        for i in 0..nz {
            for k in 0..nz {
                p[i * nz + k] = c[i] * c[k];
            }
            rho[i] = c[i] * w.res[n - 1];
        }
        for a in (0..n).rev() {
            let g = w.gain[a];
            let end = if a + 1 < n { 2.0 } else { 1.0 };
            // b_a^T P_{a+1} b_a and b_a^T rho_{a+1}.
            let (mut bpb, mut brho) = (g * g * p[(r - 1) * nz + r - 1], g * rho[r - 1]);
            if advances {
                for e in 0..m {
                    let mut pb = 2.0 * g * p[(r + e) * nz + r - 1];
                    for e2 in 0..m {
                        pb += p[(r + e) * nz + r + e2] * col(a, e2);
                    }
                    bpb += col(a, e) * pb;
                    brho += col(a, e) * rho[r + e];
                }
            }
            w.h[a * n + a] = bpb + weight + rate_weight * end;
            w.q[a] = brho;
            if a == 0 {
                break;
            }
            let f = &w.f[a * nz * nz..(a + 1) * nz * nz];
            let mu = &mut w.mu[a * nz..(a + 1) * nz];
            // fp = F_a^T P_{a+1} (row i: column i of F against P's rows), F_a^T c in dz.
            for i in 0..nz {
                for k in 0..nz {
                    let mut x = 0.0;
                    for l in 0..nz {
                        x += f[l * nz + i] * p[l * nz + k];
                    }
                    fp[i * nz + k] = x;
                }
                let mut fc = 0.0;
                let mut frho = 0.0;
                for l in 0..nz {
                    fc += f[l * nz + i] * c[l];
                    frho += f[l * nz + i] * rho[l];
                }
                dz[i] = fc;
                let mut fpb = g * fp[i * nz + r - 1];
                if advances {
                    for e in 0..m {
                        fpb += fp[i * nz + r + e] * col(a, e);
                    }
                }
                mu[i] = fpb + gamma * g * c[r - 1] * c[i];
                rho_next[i] = c[i] * w.res[a - 1] + frho + gamma * c[i] * w.res[a];
            }
            for i in 0..nz {
                for k in 0..nz {
                    let mut x = 0.0;
                    for l in 0..nz {
                        x += fp[i * nz + l] * f[l * nz + k];
                    }
                    p_next[i * nz + k] = (1.0 + gamma * gamma) * (c[i] * c[k])
                        + x
                        + gamma * (dz[i] * c[k] + c[i] * dz[k]);
                }
            }
            std::mem::swap(p, p_next);
            std::mem::swap(rho, rho_next);
        }
        w.q[0] -= rate_weight * u_prev;
        // Scaled by the largest diagonal entry (the rows below are scaled as they are made).
        let scale = (0..n).fold(0.0f64, |s, i| s.max(w.h[i * n + i]));
        if !(scale.is_finite() && scale > 0.0 && u_prev.is_finite()) {
            return false;
        }
        let inv = 1.0 / scale;
        for i in 0..n {
            w.h[i * n + i] *= inv;
        }
        w.q.iter_mut().for_each(|x| *x *= inv);
        // Forwards: S_a (row i, column b in sens[i * n + b]) and the rows H_ab = mu_a^T S_a
        // (b < a), mirrored into column a.
        w.sens[..nz * n].fill(0.0);
        w.sens[(r - 1) * n] = w.gain[0]; // S_1 = b_0 e_0^T
        if advances {
            for e in 0..m {
                w.sens[(r + e) * n] = col(0, e);
            }
        }
        for a in 1..n {
            let row = &mut w.row[..a];
            let mu = &w.mu[a * nz..(a + 1) * nz];
            row.fill(0.0);
            for (i, &mi) in mu.iter().enumerate() {
                for (h, s) in row.iter_mut().zip(&w.sens[i * n..i * n + a]) {
                    *h += mi * s;
                }
            }
            row[a - 1] -= rate_weight;
            row.iter_mut().for_each(|x| *x *= inv);
            w.h[a * n..a * n + a].copy_from_slice(row);
            for (column, &y) in w.h.chunks_exact_mut(n).zip(row.iter()) {
                column[a] = y;
            }
            if a + 1 == n {
                break;
            }
            // S_{a+1} = F_a S_a + b_a e_a^T: the shift rows copied, the others by F's rows.
            let f = &w.f[a * nz * nz..(a + 1) * nz * nz];
            for i in 0..nz {
                let out = &mut w.sens_next[i * n..i * n + a + 1];
                if i < r - 1 {
                    out[..a].copy_from_slice(&w.sens[(i + 1) * n..(i + 1) * n + a]);
                } else {
                    out[..a].fill(0.0);
                    for (l, &fl) in f[i * nz..(i + 1) * nz].iter().enumerate() {
                        for (o, s) in out[..a].iter_mut().zip(&w.sens[l * n..l * n + a]) {
                            *o += fl * s;
                        }
                    }
                }
                out[a] = if i == r - 1 {
                    w.gain[a]
                } else if advances && i >= r {
                    col(a, i - r)
                } else {
                    0.0
                };
            }
            std::mem::swap(&mut w.sens, &mut w.sens_next);
        }
        all_finite(&w.h) && all_finite(&w.q) && all_finite(&w.v_old)
    }
}

/// No entry of `x` is infinite or NaN (`x * 0` is `0` exactly for the others), in four
/// independent lanes.
#[inline(always)]
fn all_finite(x: &[f64]) -> bool {
    let mut acc = [0.0f64; 4];
    let chunks = x.chunks_exact(4);
    let tail = chunks.remainder().iter().fold(0.0, |t, v| t + v * 0.0);
    for ch in chunks {
        for (a, v) in acc.iter_mut().zip(ch) {
            *a += v * 0.0;
        }
    }
    (acc[0] + acc[1] + acc[2] + acc[3] + tail) == 0.0
}

impl LaneWork {
    /// The lengths [`LaneWork::resize`] gives the buffers, in the order of its list, for a
    /// horizon `n` and a state of size `nz`.
    fn lengths(n: usize, nz: usize) -> [usize; 21] {
        let (nn, zz) = (n * n, nz * nz);
        [
            nz,
            n * zz,
            n,
            nz * n,
            nz * n,
            nz,
            nz,
            n,
            zz,
            zz,
            zz,
            nz,
            nz,
            n * nz,
            n,
            nn,
            n,
            n,
            n,
            n,
            n,
        ]
    }

    /// The heap bytes a thread's workspace holds once grown for a horizon `n` and a state
    /// of size `nz` (allocator's share included: [`heap_bytes`]).
    pub(super) fn bytes(n: usize, nz: usize) -> usize {
        let values: usize = Self::lengths(n, nz)
            .into_iter()
            .map(heap_bytes::<f64>)
            .sum();
        values + QpWorkspace::bytes(n)
    }

    pub(super) fn resize(&mut self, n: usize, nz: usize) {
        let buffers = [
            &mut self.c,
            &mut self.f,
            &mut self.gain,
            &mut self.sens,
            &mut self.sens_next,
            &mut self.dz,
            &mut self.dz_next,
            &mut self.res,
            &mut self.p,
            &mut self.p_next,
            &mut self.fp,
            &mut self.rho,
            &mut self.rho_next,
            &mut self.mu,
            &mut self.row,
            &mut self.h,
            &mut self.q,
            &mut self.lo,
            &mut self.hi,
            &mut self.v,
            &mut self.v_old,
        ];
        for (buf, len) in buffers.into_iter().zip(Self::lengths(n, nz)) {
            buf.resize(len, 0.0);
        }
    }
}
