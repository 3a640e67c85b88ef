//! The horizon law (docs/theory.md, Section 11): at every step, the plan
//! `v_0 .. v_{N-1}` minimising the N-step cost (12') under the box and the rate limits,
//! by sequential quadratic programming (Gauss-Newton) on the model rolled forward,
//! warm started from the previous plan shifted by one sample or as it was (the one of
//! lower cost); the first input is applied.
//!
//! The model is evaluated over the engine's number type `V` (all lanes of a batch at
//! once: the rollout and the finite-difference derivatives); the linear algebra runs per
//! lane in `f64` ([`qp`]), in a per-thread workspace. Each lane iterates until its
//! own plan has converged, so a run's result does not depend on its batch.

use std::cell::RefCell;

pub mod qp;

use crate::control::Observation;
use crate::cpu::{widest_build, Build};
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;
use qp::{dot, BoxRateQp, QpStatus, QpWorkspace};

/// The longest horizon accepted (the QP is dense: `O(N^2)` memory, up to `O(N^3)` time).
pub const MAX_HORIZON: usize = 256;
/// Quadratic programs solved per step at most (Gauss-Newton iterations).
pub const SQP_MAX_SOLVES: usize = 4;
/// The plan has converged when a solve moves it by at most this times `1 + max |v|`.
pub const SQP_TOLERANCE: f64 = 1e-10;
/// Relative step of the central differences of `f`, `g`, `p` (about `eps^(1/3)`).
const FD_STEP: f64 = 6e-6;

/// The horizon law's fixed data.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Horizon {
    n: usize,
    gamma: f64,
    sigma: f64,
    weight: f64,
    rate_weight: f64,
    /// `[Lambda^T 1]` of (6).
    coeffs: Vec<f64>,
    u_min: f64,
    u_max: f64,
    down: f64,
    up: f64,
}

/// The horizon law's part of the controller's memory: the plan made at the previous step
/// shifted by one sample (its last input repeated), and buffers over `V` for the rollout.
#[derive(Debug, PartialEq)]
pub struct HorizonMemory<V> {
    plan: Vec<V>,
    scratch: Rollout<V>,
}

impl<V: Clone> Clone for HorizonMemory<V> {
    fn clone(&self) -> Self {
        HorizonMemory {
            plan: self.plan.clone(),
            scratch: self.scratch.clone(),
        }
    }
    /// Reuses the buffers (the step API clones a memory every step).
    fn clone_from(&mut self, source: &Self) {
        self.plan.clone_from(&source.plan);
        self.scratch.clone_from(&source.scratch);
    }
}

impl<V> HorizonMemory<V> {
    /// The shifted plan.
    pub fn plan(&self) -> &[V] {
        &self.plan
    }
}

impl<V: Real> HorizonMemory<V> {
    /// The same memory with `plan` as its plan; `None` if the length differs.
    pub fn with_plan(&self, plan: Vec<V>) -> Option<Self> {
        (plan.len() == self.plan.len()).then(|| HorizonMemory {
            plan,
            scratch: Rollout::default(),
        })
    }
}

/// What one rollout of the model along the plan gives, for every lane: the residuals
/// `e_j = s~_m(k+j)` (9'), the predicted gains `g(k+j)`, and the rows of the
/// linearised model that are not shifts (`d(f + g v_j)/dz` and `dp/dz` at step `j`).
#[derive(Debug, PartialEq)]
struct Rollout<V> {
    residual: Vec<V>,
    gain: Vec<V>,
    jacobian: Vec<V>,
    pending: Vec<bool>,
    /// The previous plan as it was, a candidate warm start.
    previous: Vec<V>,
    x: Vec<V>,
    eta: Vec<V>,
    eta_next: Vec<V>,
    tilde: Vec<V>,
    x_pert: Vec<V>,
    eta_pert: Vec<V>,
    p_plus: Vec<V>,
    p_minus: Vec<V>,
}

/// Per-lane buffers of the linear algebra (grown once per thread, then reused).
#[derive(Default)]
struct LaneWork {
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
    static LANE_WORK: RefCell<LaneWork> = RefCell::new(LaneWork::default());
}

impl Horizon {
    /// The law for `n >= 2` steps; the limits as the actuator has them (`inf` when open).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        n: usize,
        surface: &SlidingSurface,
        gamma: f64,
        sigma: f64,
        weight: f64,
        rate_weight: f64,
        (u_min, u_max): (f64, f64),
        (down, up): (f64, f64),
    ) -> Self {
        let mut coeffs = surface.lam().to_vec();
        coeffs.push(1.0);
        Horizon {
            n,
            gamma,
            sigma,
            weight,
            rate_weight,
            coeffs,
            u_min,
            u_max,
            down,
            up,
        }
    }

    /// The memory at `k = 0`: the constant plan `u(-1)`.
    pub(crate) fn memory<V: Real>(&self, u_prev0: f64) -> HorizonMemory<V> {
        HorizonMemory {
            plan: vec![V::splat(u_prev0); self.n],
            scratch: Rollout::default(),
        }
    }

    /// The first input of the plan minimising (12') from the observation (with `s(k)`,
    /// `s_bar(k)` and `u(k-1)` per lane); the memory's plan becomes the new plan shifted
    /// by one sample. A lane whose data are not finite gets NaN (the engine then stops it).
    #[inline(always)]
    pub(crate) fn step<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        s: V,
        s_bar: V,
        u_prev: V,
        memory: &mut HorizonMemory<V>,
    ) -> V {
        self.plan(
            model,
            obs,
            (s, s_bar, u_prev),
            memory,
            SQP_MAX_SOLVES,
            SQP_TOLERANCE,
        );
        let u = memory.plan[0];
        memory.plan.copy_within(1.., 0);
        u
    }

    /// The memory's plan improved by at most `solves` Gauss-Newton steps, each lane until
    /// its plan moves by at most `tolerance (1 + max |v|)`. The rollouts run here, over all
    /// lanes (compiled with the caller's CPU features), the linear algebra per lane. A
    /// test build keeps it out of line: inlined unoptimised into the engine's batch loop,
    /// its locals overflow a test thread's stack (the same arithmetic either way).
    #[cfg_attr(not(debug_assertions), inline(always))]
    #[cfg_attr(debug_assertions, inline(never))]
    fn plan<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        (s, s_bar, u_prev): (V, V, V),
        memory: &mut HorizonMemory<V>,
        solves: usize,
        tolerance: f64,
    ) {
        let (n, r, m) = (self.n, obs.xi.len(), obs.eta.len());
        let sc = &mut memory.scratch;
        sc.resize(n, r, m, V::WIDTH);
        sc.pending.fill(true);
        self.choose_start(model, obs, (s, s_bar, u_prev), memory);
        let sc = &mut memory.scratch;
        for _ in 0..solves {
            self.rollout(model, obs, s, s_bar, &memory.plan, sc);
            LANE_WORK.with_borrow_mut(|work| {
                work.resize(n, r + m);
                for lane in 0..V::WIDTH {
                    if sc.pending[lane] {
                        let up = u_prev.lane(lane);
                        let moved = self.solve_lane(lane, sc, up, &mut memory.plan, work);
                        sc.pending[lane] = moved.is_some_and(|moved| moved > tolerance);
                    }
                }
            });
            if !sc.pending.iter().any(|&p| p) {
                break;
            }
        }
    }

    /// Each lane's warm start: the memory's plan (the previous plan shifted by one sample,
    /// its last input repeated) or the previous plan as it was (`u(k-1)` and the shifted
    /// plan's first `N - 1` inputs), whichever has the lower cost (12'). While the plan
    /// moves along the horizon (a manoeuvre), the shifted one is the better guess; at a
    /// steady state under an active limit the plan keeps meeting the limit the same number
    /// of samples ahead, the previous plan is the new one to rounding, and the first
    /// solve confirms it. Either way the iteration converges to the same plan.
    #[inline(always)]
    fn choose_start<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        (s, s_bar, u_prev): (V, V, V),
        memory: &mut HorizonMemory<V>,
    ) {
        let n = self.n;
        let sc = &mut memory.scratch;
        let mut previous = std::mem::take(&mut sc.previous);
        previous[0] = u_prev;
        previous[1..].copy_from_slice(&memory.plan[..n - 1]);
        let mut costs = [V::splat(0.0); 2]; // shifted, previous
        for (i, cost) in costs.iter_mut().enumerate() {
            let plan = if i == 0 { &memory.plan } else { &previous };
            self.roll_forward(model, obs, (s, s_bar), plan, sc, false);
            *cost = self.cost(plan, u_prev, &sc.residual);
        }
        for lane in 0..V::WIDTH {
            if costs[1].lane(lane) < costs[0].lane(lane) {
                for (p, q) in memory.plan.iter_mut().zip(&previous) {
                    p.set_lane(lane, q.lane(lane));
                }
            }
        }
        sc.previous = previous;
    }

    /// The cost (12') of `plan` from its rollout's residuals: `sum e_j^2 + lambda sum v_j^2
    /// + rho sum (v_j - v_{j-1})^2` (`v_{-1} = u(k-1)`).
    #[inline(always)]
    fn cost<V: Real>(&self, plan: &[V], u_prev: V, residual: &[V]) -> V {
        let (mut e2, mut v2, mut dv2) = (V::splat(0.0), V::splat(0.0), V::splat(0.0));
        let mut before = u_prev;
        for (&v, &e) in plan.iter().zip(residual) {
            e2 = e2 + e * e;
            v2 = v2 + v * v;
            dv2 = dv2 + (v - before) * (v - before);
            before = v;
        }
        e2 + v2 * self.weight + dv2 * self.rate_weight
    }

    /// Rolls the model forward along `plan` from the observation (11.1): residuals,
    /// gains and the linearisation's rows into `sc`.
    #[inline(always)]
    fn rollout<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        s: V,
        s_bar: V,
        plan: &[V],
        sc: &mut Rollout<V>,
    ) {
        self.roll_forward(model, obs, (s, s_bar), plan, sc, true);
    }

    /// [`rollout`](Self::rollout), the linearisation only with `linearise`.
    #[inline(always)]
    fn roll_forward<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        (s, s_bar): (V, V),
        plan: &[V],
        sc: &mut Rollout<V>,
        linearise: bool,
    ) {
        let (r, m) = (obs.xi.len(), obs.eta.len());
        let nz = r + m;
        sc.x.copy_from_slice(obs.xi);
        sc.eta.copy_from_slice(obs.eta);
        sc.tilde.copy_from_slice(obs.xi_tilde);
        let correction = s_bar * self.sigma; // sigma s_bar(k), held over the horizon (9')
        let mut s_prev = s;
        for (j, &v) in plan.iter().enumerate() {
            if linearise && j >= 1 {
                self.linearise(model, v, j * (1 + m) * nz, sc);
            }
            let (f, g) = model.drift_gain(&sc.x, &sc.eta);
            sc.gain[j] = g;
            let next = g.mul_add(v, f);
            model.internal(&sc.x, &sc.eta, &mut sc.eta_next);
            std::mem::swap(&mut sc.eta, &mut sc.eta_next);
            sc.x.copy_within(1.., 0);
            sc.x[r - 1] = next;
            // xi_tilde(k+j+1): the reference is held at y_d(k+r) beyond the preview.
            sc.tilde.copy_within(1.., 0);
            sc.tilde[r - 1] = next - obs.yd_ahead;
            let mut s_next = V::splat(0.0);
            for (c, t) in self.coeffs.iter().zip(&sc.tilde) {
                s_next = t.mul_add(V::splat(*c), s_next);
            }
            sc.residual[j] = s_prev.mul_add(V::splat(self.gamma), s_next) + correction; // (7'), (9')
            s_prev = s_next;
        }
    }

    /// The rows of `dz(k+j+1)/dz(k+j)` that are not shifts, at the rolled-out state and
    /// input `v`, by central differences: row `r` (`d(f + g v)/dz`), then `dp/dz`.
    #[inline(always)]
    fn linearise<V: Real, M: Plant<V>>(&self, model: &M, v: V, at: usize, sc: &mut Rollout<V>) {
        let (r, m) = (sc.x.len(), sc.eta.len());
        let nz = r + m;
        sc.x_pert.copy_from_slice(&sc.x);
        sc.eta_pert.copy_from_slice(&sc.eta);
        let mut p_plus = std::mem::take(&mut sc.p_plus);
        let mut p_minus = std::mem::take(&mut sc.p_minus);
        for c in 0..nz {
            let base = if c < r { sc.x[c] } else { sc.eta[c - r] };
            let delta = base.abs().max(V::splat(1.0)) * FD_STEP;
            let (plus, minus) = (base + delta, base - delta);
            let fp = Self::perturbed(model, v, c, plus, sc, &mut p_plus);
            let fm = Self::perturbed(model, v, c, minus, sc, &mut p_minus);
            Self::perturbed_entry(c, sc, base);
            let width = plus - minus;
            sc.jacobian[at + c] = (fp - fm) / width;
            for e in 0..m {
                sc.jacobian[at + (1 + e) * nz + c] = (p_plus[e] - p_minus[e]) / width;
            }
        }
        sc.p_plus = p_plus;
        sc.p_minus = p_minus;
    }

    /// `f + g v` (and `p` into `p_out`) at the perturbed state with entry `c` set to
    /// `value` (a method rather than a closure: closures do not inherit the caller's CPU
    /// features, and `mul_add` would become a library call).
    #[inline(always)]
    fn perturbed<V: Real, M: Plant<V>>(
        model: &M,
        v: V,
        c: usize,
        value: V,
        sc: &mut Rollout<V>,
        p_out: &mut [V],
    ) -> V {
        Self::perturbed_entry(c, sc, value);
        model.internal(&sc.x_pert, &sc.eta_pert, p_out);
        let (f, g) = model.drift_gain(&sc.x_pert, &sc.eta_pert);
        g.mul_add(v, f)
    }

    /// Sets entry `c` of the perturbed state `(x, eta)`.
    #[inline(always)]
    fn perturbed_entry<V: Real>(c: usize, sc: &mut Rollout<V>, value: V) {
        let r = sc.x_pert.len();
        if c < r {
            sc.x_pert[c] = value;
        } else {
            sc.eta_pert[c - r] = value;
        }
    }

    /// One Gauss-Newton step of lane `lane`: the QP (11.3) at its current plan, solved from
    /// it; how far the plan moved, relative to `1 + max |v|`, or `None` when the lane cannot
    /// go on (its data are not finite: its plan becomes NaN; or the QP was singular). Like the
    /// engine's loop, also compiled with AVX2 + FMA and chosen at run time by the crate's
    /// policy ([`crate::cpu::widest_build`] for one lane: the algebra is scalar, so never
    /// AVX-512): plain additions and multiplications in a fixed order (no fused
    /// operations), so the same bits.
    fn solve_lane<V: Real>(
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
    unsafe fn solve_lane_avx2<V: Real>(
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
    fn solve_lane_portable<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        plan: &mut [V],
        w: &mut LaneWork,
    ) -> Option<f64> {
        let n = self.n;
        for (x, p) in w.v_old.iter_mut().zip(plan.iter()) {
            *x = p.lane(lane);
        }
        if !self.linearised_cost(lane, sc, u_prev, w) {
            for p in plan.iter_mut() {
                p.set_lane(lane, f64::NAN);
            }
            return None;
        }
        for j in 0..n {
            let reach = (j + 1) as f64;
            w.lo[j] = self.u_min.min(u_prev + reach * self.up);
            w.hi[j] = self.u_max.max(u_prev + reach * self.down);
        }
        w.v.copy_from_slice(&w.v_old);
        let qp = BoxRateQp {
            h: &w.h,
            q: &w.q,
            lo: &w.lo,
            hi: &w.hi,
            down: self.down,
            up: self.up,
            u_prev,
        };
        let status = qp.solve(&mut w.v, &mut w.qp);
        let (mut moved, mut size) = (0.0f64, 0.0f64);
        for (j, p) in plan.iter_mut().enumerate() {
            moved = moved.max((w.v[j] - w.v_old[j]).abs());
            size = size.max(w.v[j].abs());
            p.set_lane(lane, w.v[j]);
        }
        (status != QpStatus::Singular).then_some(moved / (1.0 + size))
    }

    /// `H` and `q` of the QP (11.3) for lane `lane`, linearised at its plan `w.v_old`,
    /// scaled by `H`'s largest diagonal entry; `false` if the lane's data are not finite.
    ///
    /// `H = A^T A` and `A^T r` (`A = de/dv`, `r = e - A v0`) are condensed by the model's
    /// recursion instead of forming `A` (`O(N^2 nz)` instead of `O(N^3)`). With
    /// `F_j = dz(k+j+1)/dz(k+j)`, `b_j = g(k+j) e_r`, `c` the surface's coefficients on `z`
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
        w: &mut LaneWork,
    ) -> bool {
        // The small loops over the state unroll for the common sizes (the same arithmetic
        // in the same order: the same bits).
        match self.coeffs.len() + sc.eta.len() {
            2 => self.condensed_cost(lane, sc, u_prev, w, 2),
            3 => self.condensed_cost(lane, sc, u_prev, w, 3),
            4 => self.condensed_cost(lane, sc, u_prev, w, 4),
            nz => self.condensed_cost(lane, sc, u_prev, w, nz),
        }
    }

    /// [`linearised_cost`](Self::linearised_cost) for a state of size `nz`.
    #[inline(always)]
    fn condensed_cost<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        w: &mut LaneWork,
        nz: usize,
    ) -> bool {
        let n = self.n;
        let r = self.coeffs.len();
        let m = nz - r;
        let gamma = self.gamma;
        let c = &mut w.c;
        c.fill(0.0);
        c[..r].copy_from_slice(&self.coeffs);
        // F_j (row-major nz x nz, j >= 1): the shift x_i <- x_{i+1}, then the rows of the
        // rollout's Jacobian (x_r, then eta); and g(k+j).
        for j in 0..n {
            w.gain[j] = sc.gain[j].lane(lane);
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
            let av = dot(c, dz_next) + gamma * dot(c, dz);
            w.res[j] = sc.residual[j].lane(lane) - av;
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
            w.h[a * n + a] = g * g * p[(r - 1) * nz + r - 1] + self.weight + self.rate_weight * end;
            w.q[a] = g * rho[r - 1];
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
                mu[i] = g * fp[i * nz + r - 1] + gamma * g * c[r - 1] * c[i];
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
        w.q[0] -= self.rate_weight * u_prev;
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
        for a in 1..n {
            let row = &mut w.row[..a];
            let mu = &w.mu[a * nz..(a + 1) * nz];
            row.fill(0.0);
            for (i, &mi) in mu.iter().enumerate() {
                for (h, s) in row.iter_mut().zip(&w.sens[i * n..i * n + a]) {
                    *h += mi * s;
                }
            }
            row[a - 1] -= self.rate_weight;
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
                out[a] = if i == r - 1 { w.gain[a] } else { 0.0 };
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

impl<V: Clone> Clone for Rollout<V> {
    fn clone(&self) -> Self {
        Rollout {
            residual: self.residual.clone(),
            gain: self.gain.clone(),
            jacobian: self.jacobian.clone(),
            pending: self.pending.clone(),
            previous: self.previous.clone(),
            x: self.x.clone(),
            eta: self.eta.clone(),
            eta_next: self.eta_next.clone(),
            tilde: self.tilde.clone(),
            x_pert: self.x_pert.clone(),
            eta_pert: self.eta_pert.clone(),
            p_plus: self.p_plus.clone(),
            p_minus: self.p_minus.clone(),
        }
    }
    /// Field by field into the buffers there are (the step API clones a memory every step).
    fn clone_from(&mut self, source: &Self) {
        self.residual.clone_from(&source.residual);
        self.gain.clone_from(&source.gain);
        self.jacobian.clone_from(&source.jacobian);
        self.pending.clone_from(&source.pending);
        self.previous.clone_from(&source.previous);
        self.x.clone_from(&source.x);
        self.eta.clone_from(&source.eta);
        self.eta_next.clone_from(&source.eta_next);
        self.tilde.clone_from(&source.tilde);
        self.x_pert.clone_from(&source.x_pert);
        self.eta_pert.clone_from(&source.eta_pert);
        self.p_plus.clone_from(&source.p_plus);
        self.p_minus.clone_from(&source.p_minus);
    }
}

impl<V> Default for Rollout<V> {
    fn default() -> Self {
        Rollout {
            residual: Vec::new(),
            gain: Vec::new(),
            jacobian: Vec::new(),
            pending: Vec::new(),
            previous: Vec::new(),
            x: Vec::new(),
            eta: Vec::new(),
            eta_next: Vec::new(),
            tilde: Vec::new(),
            x_pert: Vec::new(),
            eta_pert: Vec::new(),
            p_plus: Vec::new(),
            p_minus: Vec::new(),
        }
    }
}

impl<V: Real> Rollout<V> {
    fn resize(&mut self, n: usize, r: usize, m: usize, lanes: usize) {
        let zero = V::splat(0.0);
        let nz = r + m;
        self.residual.resize(n, zero);
        self.gain.resize(n, zero);
        self.jacobian.resize(n * (1 + m) * nz, zero);
        self.pending.resize(lanes, true);
        self.previous.resize(n, zero);
        for (buf, len) in [
            (&mut self.x, r),
            (&mut self.eta, m),
            (&mut self.eta_next, m),
            (&mut self.tilde, r),
            (&mut self.x_pert, r),
            (&mut self.eta_pert, m),
            (&mut self.p_plus, m),
            (&mut self.p_minus, m),
        ] {
            buf.resize(len, zero);
        }
    }
}

impl LaneWork {
    fn resize(&mut self, n: usize, nz: usize) {
        for (buf, len) in [
            (&mut self.c, nz),
            (&mut self.f, n * nz * nz),
            (&mut self.gain, n),
            (&mut self.sens, nz * n),
            (&mut self.sens_next, nz * n),
            (&mut self.dz, nz),
            (&mut self.dz_next, nz),
            (&mut self.res, n),
            (&mut self.p, nz * nz),
            (&mut self.p_next, nz * nz),
            (&mut self.fp, nz * nz),
            (&mut self.rho, nz),
            (&mut self.rho_next, nz),
            (&mut self.mu, n * nz),
            (&mut self.row, n),
            (&mut self.h, n * n),
            (&mut self.q, n),
            (&mut self.lo, n),
            (&mut self.hi, n),
            (&mut self.v, n),
            (&mut self.v_old, n),
        ] {
            buf.resize(len, 0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::BuiltinPlant;

    /// The S2 ship (ts = 1 s) with the rudder's stops and rate, horizon 30.
    fn s2(n: usize) -> Horizon {
        let surface = SlidingSurface::new(vec![-0.9]).unwrap();
        let (box_, rate) = (35f64.to_radians(), 2.32f64.to_radians());
        Horizon::new(
            n,
            &surface,
            0.0,
            0.3,
            0.0,
            1e-8,
            (-box_, box_),
            (-rate, rate),
        )
    }

    struct Case {
        plant: BuiltinPlant,
        xi: Vec<f64>,
        eta: Vec<f64>,
        yd: f64,
        u_prev: f64,
    }

    fn cases() -> Vec<Case> {
        let ship = BuiltinPlant::new("ShipCourse", &[("ts", 1.0)]).unwrap();
        let arm = BuiltinPlant::new("Manipulator", &[("ts", 0.05)]).unwrap();
        let internal = BuiltinPlant::new("InternalBenchmark", &[]).unwrap();
        vec![
            // At rest, 0.2 rad to go: the plan runs into the rate and then the stops.
            Case {
                plant: ship.clone(),
                xi: vec![0.0, 0.0],
                eta: vec![],
                yd: 0.2,
                u_prev: 0.0,
            },
            // Turning toward the course at speed: the plan must counter-steer in time.
            Case {
                plant: ship,
                xi: vec![0.1, 0.115],
                eta: vec![],
                yd: 0.2,
                u_prev: 0.6,
            },
            Case {
                plant: arm,
                xi: vec![1.2, 1.25],
                eta: vec![],
                yd: 0.0,
                u_prev: 0.3,
            },
            Case {
                plant: internal,
                xi: vec![0.5, -0.4],
                eta: vec![0.3, -0.2],
                yd: 0.1,
                u_prev: -0.2,
            },
        ]
    }

    fn observe(c: &Case) -> (Vec<f64>, f64) {
        let tilde: Vec<f64> = c.xi.iter().map(|x| x - c.yd).collect();
        let s = SlidingSurface::new(vec![-0.9]).unwrap().value(&tilde);
        (tilde, s)
    }

    /// Along a closed-loop run (warm started as in the law), each step's plan after at most
    /// SQP_MAX_SOLVES Gauss-Newton steps against the same iteration from the same memory
    /// run to convergence (50 steps, tolerance 0): the input applied agrees to 1e-9 rad, on
    /// the ship and on the more nonlinear manipulator and internal-dynamics plants.
    #[test]
    fn capped_iteration_applies_the_converged_input() {
        for c in cases() {
            let h = s2(30);
            let (mut xi, mut eta) = (c.xi.clone(), c.eta.clone());
            let mut memory = h.memory::<f64>(c.u_prev);
            let mut u_prev = c.u_prev;
            let mut worst = 0.0f64;
            for _ in 0..60 {
                let tilde: Vec<f64> = xi.iter().map(|x| x - c.yd).collect();
                let s = SlidingSurface::new(vec![-0.9]).unwrap().value(&tilde);
                let obs = Observation {
                    xi: &xi,
                    eta: &eta,
                    xi_tilde: &tilde,
                    yd_ahead: c.yd,
                };
                let mut converged = memory.clone();
                h.plan(&c.plant, &obs, (s, 0.0, u_prev), &mut converged, 50, 0.0);
                let u = h.step(&c.plant, &obs, s, 0.0, u_prev, &mut memory);
                assert!(u.is_finite());
                worst = worst.max((u - converged.plan[0]).abs());
                let (f, g) = c.plant.drift_gain(&xi, &eta);
                let mut eta_next = vec![0.0; eta.len()];
                c.plant.internal(&xi, &eta, &mut eta_next);
                xi.rotate_left(1);
                *xi.last_mut().unwrap() = f + g * u;
                eta = eta_next;
                u_prev = u;
            }
            assert!(
                worst <= 1e-9,
                "{}: inputs differ by {worst}",
                c.plant.kind()
            );
        }
    }

    /// The portable and the AVX2 + FMA build of the per-lane algebra give the same bits.
    #[test]
    fn builds_agree_bit_for_bit() {
        for c in cases() {
            let h = s2(30);
            let (tilde, s) = observe(&c);
            let obs = Observation {
                xi: &c.xi,
                eta: &c.eta,
                xi_tilde: &tilde,
                yd_ahead: c.yd,
            };
            let mut memory = h.memory::<f64>(c.u_prev);
            memory.scratch.resize(30, c.xi.len(), c.eta.len(), 1);
            h.rollout(&c.plant, &obs, s, 0.0, &memory.plan, &mut memory.scratch);
            let mut work = LaneWork::default();
            work.resize(30, c.xi.len() + c.eta.len());
            let mut portable = memory.plan.clone();
            let a = h.solve_lane_portable(0, &memory.scratch, c.u_prev, &mut portable, &mut work);
            #[cfg(target_arch = "x86_64")]
            if widest_build(1) != Build::Portable {
                let mut wide = memory.plan.clone();
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                let b = unsafe {
                    h.solve_lane_avx2(0, &memory.scratch, c.u_prev, &mut wide, &mut work)
                };
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&portable), bits(&wide), "{}", c.plant.kind());
            }
        }
    }

    /// Non-finite data make the lane's plan NaN and stop it; nothing panics or loops.
    #[test]
    fn non_finite_lanes_stop() {
        let c = &cases()[0];
        let h = s2(8);
        let xi = [f64::NAN, 0.0];
        let obs = Observation {
            xi: &xi,
            eta: &[],
            xi_tilde: &xi,
            yd_ahead: 0.2,
        };
        let mut memory = h.memory::<f64>(0.0);
        let u = h.step(&c.plant, &obs, f64::NAN, 0.0, 0.0, &mut memory);
        assert!(u.is_nan());
    }
}
