//! The model rolled forward along a plan over the engine's number type (all lanes at
//! once): the residuals of the cost (12'), the predicted gains, and the rows of the
//! linearised model by central differences.

use super::{Horizon, PlanStart};
use crate::control::Observation;
use crate::lanes::Real;
use crate::memory::heap_bytes;
use crate::plant::Plant;

/// Relative step of the central differences of `f`, `g`, `p` (about `eps^(1/3)`).
const FD_STEP: f64 = 6e-6;

/// What one rollout of the model along the plan gives, for every lane: the residuals
/// `e_j = s~_m(k+j)` (9'), the predicted gains `g(k+j)`, and the rows of the
/// linearised model that are not shifts (`d(f + g v_j)/dz` and `dp/dz` at step `j`).
#[derive(Debug, PartialEq)]
pub(super) struct Rollout<V> {
    pub(super) residual: Vec<V>,
    pub(super) gain: Vec<V>,
    pub(super) jacobian: Vec<V>,
    pub(super) pending: Vec<bool>,
    /// The previous plan as it was, a candidate warm start.
    pub(super) previous: Vec<V>,
    pub(super) x: Vec<V>,
    pub(super) eta: Vec<V>,
    pub(super) eta_next: Vec<V>,
    pub(super) tilde: Vec<V>,
    pub(super) x_pert: Vec<V>,
    pub(super) eta_pert: Vec<V>,
    pub(super) p_plus: Vec<V>,
    pub(super) p_minus: Vec<V>,
    /// A model that advances itself (11.5): the input's entries in the state's rows,
    /// `dPhi/du` at step `j` from `j * m`, the coordinates its advance writes (unused) and
    /// its scratch; empty for the others.
    pub(super) column: Vec<V>,
    pub(super) coords: Vec<V>,
    pub(super) model_scratch: Vec<V>,
}

impl Horizon {
    /// Rolls the model forward along `plan` from the observation (11.1): residuals,
    /// gains and the linearisation's rows into `sc`.
    #[inline(always)]
    pub(super) fn rollout<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        start: PlanStart<V>,
        plan: &[V],
        sc: &mut Rollout<V>,
    ) {
        self.roll_forward(model, obs, start, plan, sc, true);
    }

    /// [`rollout`](Self::rollout), the linearisation only with `linearise`.
    #[inline(always)]
    pub(super) fn roll_forward<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        obs: &Observation<V>,
        start: PlanStart<V>,
        plan: &[V],
        sc: &mut Rollout<V>,
        linearise: bool,
    ) {
        let PlanStart { s, s_bar, .. } = start;
        let (r, m) = (obs.xi.len(), obs.eta.len());
        let nz = r + m;
        // A model in its own coordinates moves its state by its own map (11.5).
        let advances = M::MAY_ADVANCE_ITSELF && model.advances_itself();
        let d_model = if advances {
            model_disturbance(model, start.disturbance)
        } else {
            V::splat(0.0)
        };
        sc.x.copy_from_slice(obs.xi);
        sc.eta.copy_from_slice(obs.eta);
        sc.tilde.copy_from_slice(obs.xi_tilde);
        let correction = s_bar * self.sigma; // sigma s_bar(k), held over the horizon (9')
        let mut s_prev = s;
        for (j, &v) in plan.iter().enumerate() {
            if linearise && advances {
                self.linearise_advancing(model, v, d_model, j, sc);
            } else if linearise && j >= 1 {
                self.linearise(model, v, j * (1 + m) * nz, sc);
            }
            let (f, g) = drift_gain(model, &sc.x, &sc.eta, v);
            sc.gain[j] = g;
            // x_r(k+j+1), with the offset-free law's estimate held over the horizon (7'').
            let next = match start.disturbance {
                None => g.mul_add(v, f),
                Some(d) => g.mul_add(v, f) + d,
            };
            if advances {
                model.advance(
                    &mut sc.coords,
                    &mut sc.eta,
                    &mut sc.model_scratch,
                    v,
                    d_model,
                );
            } else {
                model.internal(&sc.x, &sc.eta, &mut sc.eta_next);
                std::mem::swap(&mut sc.eta, &mut sc.eta_next);
            }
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

    /// [`linearise`](Self::linearise) for a model that advances itself (11.5), at step
    /// `j`: for `j >= 1` row `r` (`d(f + g v)/dz`) and the state's rows `dPhi/dz` (zero in
    /// the `xi` columns: `Phi` reads the state only), and at every step the input column's
    /// entries `dPhi/du` in the state's rows. One loop over the columns with one call of
    /// each model function (each is inlined where it is called).
    #[inline(always)]
    fn linearise_advancing<V: Real, M: Plant<V>>(
        &self,
        model: &M,
        v: V,
        d: V,
        j: usize,
        sc: &mut Rollout<V>,
    ) {
        let (r, m) = (sc.x.len(), sc.eta.len());
        let nz = r + m;
        let at = j * (1 + m) * nz;
        sc.x_pert.copy_from_slice(&sc.x);
        sc.eta_pert.copy_from_slice(&sc.eta);
        // Columns `0 .. nz` of z (from j = 1 on), then column `nz`, the input.
        let first = if j >= 1 { 0 } else { nz };
        for c in first..=nz {
            let base = if c < r {
                sc.x[c]
            } else if c < nz {
                sc.eta[c - r]
            } else {
                v
            };
            let delta = base.abs().max(V::splat(1.0)) * FD_STEP;
            let (plus, minus) = (base + delta, base - delta);
            let mut drift = [V::splat(0.0); 2];
            for (side, value) in [plus, minus].into_iter().enumerate() {
                let u = if c < nz {
                    Self::perturbed_entry(c, sc, value);
                    drift[side] = Self::drift_at(model, v, sc);
                    v
                } else {
                    value
                };
                if c >= r {
                    let out = if side == 0 {
                        &mut sc.p_plus
                    } else {
                        &mut sc.p_minus
                    };
                    out.copy_from_slice(&sc.eta_pert);
                    model.advance(&mut sc.coords, out, &mut sc.model_scratch, u, d);
                }
            }
            let width = plus - minus;
            if c == nz {
                for e in 0..m {
                    sc.column[j * m + e] = (sc.p_plus[e] - sc.p_minus[e]) / width;
                }
                continue;
            }
            Self::perturbed_entry(c, sc, base);
            sc.jacobian[at + c] = (drift[0] - drift[1]) / width;
            for e in 0..m {
                sc.jacobian[at + (1 + e) * nz + c] = if c >= r {
                    (sc.p_plus[e] - sc.p_minus[e]) / width
                } else {
                    V::splat(0.0)
                };
            }
        }
    }

    /// `f + g v` at the perturbed state.
    #[inline(always)]
    fn drift_at<V: Real, M: Plant<V>>(model: &M, v: V, sc: &Rollout<V>) -> V {
        let (f, g) = drift_gain(model, &sc.x_pert, &sc.eta_pert, v);
        g.mul_add(v, f)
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
        Self::drift_at(model, v, sc)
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
}

/// The model's `f`, `g` at `(x, eta)` for the planned input `v`: a model not affine in the
/// input linearised at `v` itself, so that `f + g v` is its `x_r` and `g` its derivative in
/// `v` (docs/theory.md 12.6); the others' `f`, `g`, which do not depend on `v`.
#[inline(always)]
fn drift_gain<V: Real, M: Plant<V>>(model: &M, x: &[V], eta: &[V], v: V) -> (V, V) {
    if M::MAY_LINEARISE && model.linearised() {
        model.drift_gain_at(x, eta, v)
    } else {
        model.drift_gain(x, eta)
    }
}

/// The disturbance a model that advances itself is rolled forward with (11.5): the held
/// estimate `d` (in the units of `x_r`) over the model's gain of a matched `d`, lane by
/// lane; 0 without an estimate or where the gain is 0 (`d` unmatched or absent).
#[inline(always)]
fn model_disturbance<V: Real, M: Plant<V>>(model: &M, d: Option<V>) -> V {
    let mut out = V::splat(0.0);
    if let Some(d) = d {
        let gain = model.disturbance_gain();
        for lane in 0..V::WIDTH {
            let g = gain.lane(lane);
            if g != 0.0 {
                out.set_lane(lane, d.lane(lane) / g);
            }
        }
    }
    out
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
            column: self.column.clone(),
            coords: self.coords.clone(),
            model_scratch: self.model_scratch.clone(),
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
        self.column.clone_from(&source.column);
        self.coords.clone_from(&source.coords);
        self.model_scratch.clone_from(&source.model_scratch);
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
            column: Vec::new(),
            coords: Vec::new(),
            model_scratch: Vec::new(),
        }
    }
}

impl<V: Real> Rollout<V> {
    /// The lengths [`Rollout::resize`] gives the buffers of [`Rollout::buffers`], for a
    /// horizon `n`, a model of relative degree `r` and `m` internal states, and the
    /// scratch of its advance if it advances itself.
    fn lengths(n: usize, r: usize, m: usize, advance: Option<usize>) -> [usize; 15] {
        let (column, coords, scratch) = advance.map_or((0, 0, 0), |len| (n * m, r, len));
        [
            n,
            n,
            n * (1 + m) * (r + m),
            n,
            r,
            m,
            m,
            r,
            r,
            m,
            m,
            m,
            column,
            coords,
            scratch,
        ]
    }

    /// The buffers over `V`, in the order of [`Rollout::lengths`].
    fn buffers(&mut self) -> [&mut Vec<V>; 15] {
        [
            &mut self.residual,
            &mut self.gain,
            &mut self.jacobian,
            &mut self.previous,
            &mut self.x,
            &mut self.eta,
            &mut self.eta_next,
            &mut self.tilde,
            &mut self.x_pert,
            &mut self.eta_pert,
            &mut self.p_plus,
            &mut self.p_minus,
            &mut self.column,
            &mut self.coords,
            &mut self.model_scratch,
        ]
    }

    /// The heap bytes [`Rollout::resize`] allocates, allocator's share included
    /// ([`heap_bytes`]), for a horizon `n`, relative degree `r`, `m` internal states and
    /// the scratch of the model's advance if it advances itself.
    pub(super) fn bytes(n: usize, r: usize, m: usize, advance: Option<usize>) -> usize {
        let values: usize = Self::lengths(n, r, m, advance)
            .into_iter()
            .map(heap_bytes::<V>)
            .sum();
        values + heap_bytes::<bool>(V::WIDTH)
    }

    pub(super) fn resize(
        &mut self,
        n: usize,
        r: usize,
        m: usize,
        advance: Option<usize>,
        lanes: usize,
    ) {
        let zero = V::splat(0.0);
        for (buf, len) in self
            .buffers()
            .into_iter()
            .zip(Self::lengths(n, r, m, advance))
        {
            buf.resize(len, zero);
        }
        self.pending.resize(lanes, true);
    }
}
