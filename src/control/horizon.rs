//! The horizon law (docs/theory.md, Section 11): at every step, the plan
//! `v_0 .. v_{N-1}` minimising the N-step cost (12') under the box and the rate limits,
//! by sequential quadratic programming (Gauss-Newton) on the model rolled forward,
//! warm started from the previous plan shifted by one sample; the first input is applied.
//!
//! The model is evaluated over the engine's number type `V` (all lanes of a batch at
//! once: the rollout and the finite-difference derivatives); the linear algebra runs per
//! lane in `f64` ([`super::qp`]), in a per-thread workspace. Each lane iterates until its
//! own plan has converged, so a run's result does not depend on its batch.

use std::cell::RefCell;

use super::qp::{dot, BoxRateQp, QpStatus, QpWorkspace};
use super::Observation;
use crate::lanes::Real;
use crate::plant::Plant;
use crate::surface::SlidingSurface;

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
pub struct Horizon {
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
#[derive(Debug, Clone, PartialEq)]
struct Rollout<V> {
    residual: Vec<V>,
    gain: Vec<V>,
    jacobian: Vec<V>,
    pending: Vec<bool>,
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
    jac_row: Vec<f64>,
    sens: Vec<f64>,
    sens_next: Vec<f64>,
    ds: Vec<f64>,
    ds_prev: Vec<f64>,
    a: Vec<f64>,
    h: Vec<f64>,
    q: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    v: Vec<f64>,
    v_old: Vec<f64>,
    /// The plan to improve is the previous step's shifted (the step's first solve): the
    /// QP tries the previous plan's working set first ([`BoxRateQp::solve_shifted`]).
    shifted: bool,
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
    /// lanes (compiled with the caller's CPU features), the linear algebra per lane.
    #[inline(always)]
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
        for solve in 0..solves {
            self.rollout(model, obs, s, s_bar, &memory.plan, sc);
            LANE_WORK.with_borrow_mut(|work| {
                work.resize(n, r + m);
                work.shifted = solve == 0;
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
        let (r, m) = (obs.xi.len(), obs.eta.len());
        let nz = r + m;
        sc.x.copy_from_slice(obs.xi);
        sc.eta.copy_from_slice(obs.eta);
        sc.tilde.copy_from_slice(obs.xi_tilde);
        let correction = s_bar * self.sigma; // sigma s_bar(k), held over the horizon (9')
        let mut s_prev = s;
        for (j, &v) in plan.iter().enumerate() {
            if j >= 1 {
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
        for c in 0..nz {
            let base = if c < r { sc.x[c] } else { sc.eta[c - r] };
            let delta = base.abs().max(V::splat(1.0)) * FD_STEP;
            let (plus, minus) = (base + delta, base - delta);
            let mut eval = |value: V, p_out: &mut Vec<V>| {
                sc.x_pert.copy_from_slice(&sc.x);
                sc.eta_pert.copy_from_slice(&sc.eta);
                if c < r {
                    sc.x_pert[c] = value;
                } else {
                    sc.eta_pert[c - r] = value;
                }
                model.internal(&sc.x_pert, &sc.eta_pert, p_out);
                let (f, g) = model.drift_gain(&sc.x_pert, &sc.eta_pert);
                g.mul_add(v, f)
            };
            let mut p_plus = std::mem::take(&mut sc.p_plus);
            let mut p_minus = std::mem::take(&mut sc.p_minus);
            let (fp, fm) = (eval(plus, &mut p_plus), eval(minus, &mut p_minus));
            let width = plus - minus;
            sc.jacobian[at + c] = (fp - fm) / width;
            for e in 0..m {
                sc.jacobian[at + (1 + e) * nz + c] = (p_plus[e] - p_minus[e]) / width;
            }
            sc.p_plus = p_plus;
            sc.p_minus = p_minus;
        }
    }

    /// One Gauss-Newton step of lane `lane`: the QP (11.3) at its current plan, solved from
    /// it; how far the plan moved, relative to `1 + max |v|`, or `None` when the lane cannot
    /// go on (its data are not finite: its plan becomes NaN; or the QP was singular). Like the
    /// engine's loop, also compiled with AVX2 and chosen at run time: plain additions and
    /// multiplications in a fixed order (no fused operations), so the same bits.
    fn solve_lane<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        plan: &mut [V],
        w: &mut LaneWork,
    ) -> Option<f64> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.solve_lane_avx2(lane, sc, u_prev, plan, w) };
            }
        }
        self.solve_lane_portable(lane, sc, u_prev, plan, w)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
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
        let status = if w.shifted {
            qp.solve_shifted(&mut w.v, &mut w.qp)
        } else {
            qp.solve(&mut w.v, &mut w.qp)
        };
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
    #[inline(always)]
    fn linearised_cost<V: Real>(
        &self,
        lane: usize,
        sc: &Rollout<V>,
        u_prev: f64,
        w: &mut LaneWork,
    ) -> bool {
        let n = self.n;
        let r = self.coeffs.len();
        let m = sc.eta.len();
        let nz = r + m;
        // Sensitivities dz(k+j)/dv_i (row c, column i), propagated along the horizon;
        // A is stored by columns: a[i * n + j] = d e_{j+1} / dv_i
        // = ds^(k+j+1)/dv_i + gamma ds^(k+j)/dv_i, zero for i > j.
        w.a.fill(0.0);
        for j in 0..n {
            if j >= 1 {
                // Columns i < j: dz(k+j+1)/dv_i = F_j dz(k+j)/dv_i (the shift, then the rows).
                let at = j * (1 + m) * nz;
                for c in 0..r - 1 {
                    w.sens_next[c * n..c * n + j]
                        .copy_from_slice(&w.sens[(c + 1) * n..(c + 1) * n + j]);
                }
                for row in 0..=m {
                    let target = if row == 0 { r - 1 } else { r + row - 1 };
                    for (c, x) in w.jac_row.iter_mut().enumerate() {
                        *x = sc.jacobian[at + row * nz + c].lane(lane);
                    }
                    let out = &mut w.sens_next[target * n..target * n + j];
                    out.fill(0.0);
                    for (c, &d) in w.jac_row.iter().enumerate() {
                        for (o, x) in out.iter_mut().zip(&w.sens[c * n..c * n + j]) {
                            *o += d * x;
                        }
                    }
                }
            }
            // Column j: v_j enters x_r(k+j+1) with the gain g(k+j), nothing else.
            for c in 0..nz {
                w.sens_next[c * n + j] = 0.0;
            }
            w.sens_next[(r - 1) * n + j] = sc.gain[j].lane(lane);
            w.ds[..=j].fill(0.0);
            for (c, coeff) in self.coeffs.iter().enumerate() {
                for (d, x) in w.ds[..=j]
                    .iter_mut()
                    .zip(&w.sens_next[c * n..c * n + j + 1])
                {
                    *d += coeff * x;
                }
            }
            // ds^(k+j)/dv_j = 0: v_j acts from k+j+1 on.
            for i in 0..j {
                w.a[i * n + j] = w.ds[i] + self.gamma * w.ds_prev[i];
            }
            w.a[j * n + j] = w.ds[j];
            std::mem::swap(&mut w.ds, &mut w.ds_prev);
            std::mem::swap(&mut w.sens, &mut w.sens_next);
        }
        // H = A^T A + lambda I + rho D^T D,  q = A^T (e - A v0) - rho u(k-1) e_0, with
        // (A^T A)_{ab} = sum over j >= max(a, b) of A_ja A_jb: a dot product of columns.
        w.ds.fill(0.0); // A v0
        for (i, &vi) in w.v_old.iter().enumerate() {
            for (o, x) in w.ds[i..].iter_mut().zip(&w.a[i * n + i..(i + 1) * n]) {
                *o += x * vi;
            }
        }
        for (j, t) in w.ds.iter_mut().enumerate() {
            *t = sc.residual[j].lane(lane) - *t;
        }
        for a in 0..n {
            let col_a = &w.a[a * n + a..(a + 1) * n];
            w.q[a] = dot(col_a, &w.ds[a..]);
            for b in 0..=a {
                w.h[a * n + b] = dot(col_a, &w.a[b * n + a..(b + 1) * n]);
            }
        }
        for a in 0..n {
            let end = if a + 1 < n { 2.0 } else { 1.0 };
            w.h[a * n + a] += self.weight + self.rate_weight * end;
            if a + 1 < n {
                w.h[(a + 1) * n + a] -= self.rate_weight;
            }
            for b in 0..a {
                w.h[b * n + a] = w.h[a * n + b];
            }
        }
        w.q[0] -= self.rate_weight * u_prev;
        let scale = (0..n).fold(0.0f64, |s, i| s.max(w.h[i * n + i]));
        if !(scale.is_finite() && scale > 0.0 && u_prev.is_finite()) {
            return false;
        }
        let inv = 1.0 / scale;
        w.h.iter_mut().for_each(|x| *x *= inv);
        w.q.iter_mut().for_each(|x| *x *= inv);
        w.h.iter()
            .chain(&w.q)
            .chain(&w.v_old)
            .all(|x| x.is_finite())
    }
}

impl<V> Default for Rollout<V> {
    fn default() -> Self {
        Rollout {
            residual: Vec::new(),
            gain: Vec::new(),
            jacobian: Vec::new(),
            pending: Vec::new(),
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
            (&mut self.jac_row, nz),
            (&mut self.sens, nz * n),
            (&mut self.sens_next, nz * n),
            (&mut self.ds, n),
            (&mut self.ds_prev, n),
            (&mut self.a, n * n),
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

    /// The portable and the AVX2 build of the per-lane algebra give the same bits.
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
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut wide = memory.plan.clone();
                // SAFETY: the CPU supports AVX2, checked just above.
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
