//! A controller bound to its nominal model and stepped one sample at a time by the
//! caller: the step API for a user's own loop, simulator or hardware. It runs the same
//! [`Controller::step`] as the engine, with the same observation (`xi`, `eta`,
//! `xi_tilde(k) = xi(k) - xi_d(k)`, `y_d(k + r)`), so fed the engine's states it returns
//! the engine's inputs bit for bit. A law holds `lanes` independent copies of the
//! controller's memory advanced in lock-step (one for a single loop, many for batched
//! loops); each lane computes exactly what a single law fed that lane's data computes.

use super::registry::with_law;
use super::{ControlStep, Controller, MemoryState, Observation};
use crate::error::{Error, Result};
use crate::plant::{BuiltinPlant, Plant};
use crate::scenario::check_lam_fits;

/// The reference preview of one step: `y_d(k), ..., y_d(k + r)` (what the law needs:
/// `xi_d(k)` and `y_d(k + r)`); longer previews are allowed, extra samples ignored.
#[derive(Debug, Clone, Copy)]
pub enum Preview<'a> {
    /// A constant reference.
    Constant(f64),
    /// One preview for every lane.
    Shared(&'a [f64]),
    /// One preview per lane: lane `l`'s is `samples[l * stride .. l * stride + stride]`.
    PerLane {
        /// Row-major `(lanes, stride)`.
        samples: &'a [f64],
        /// Samples per lane (`>= r + 1`).
        stride: usize,
    },
}

impl Preview<'_> {
    /// `y_d(k + j)` of lane `lane`.
    #[inline(always)]
    fn at(&self, lane: usize, j: usize) -> f64 {
        match *self {
            Preview::Constant(v) => v,
            Preview::Shared(s) => s[j],
            Preview::PerLane { samples, stride } => samples[lane * stride + j],
        }
    }

    /// Checks the preview has `r + 1` finite samples per lane.
    fn validate(&self, lanes: usize, r: usize) -> Result<()> {
        let short = |got: usize| Error::Length {
            name: "reference".to_owned(),
            expected: format!(
                "the law needs the preview y_d(k) .. y_d(k + r), r + 1 = {} samples",
                r + 1
            ),
            got,
        };
        match *self {
            Preview::Constant(v) => crate::error::finite("reference", v).map(|_| ()),
            Preview::Shared(s) if s.len() <= r => Err(short(s.len())),
            Preview::Shared(s) => crate::error::all_finite("reference", &s[..=r]),
            Preview::PerLane { stride, .. } if stride <= r => Err(short(stride)),
            Preview::PerLane { samples, stride } => {
                if samples.len() != lanes * stride {
                    return Err(Error::Length {
                        name: "reference".to_owned(),
                        expected: format!("one preview row per lane ({lanes} rows of {stride})"),
                        got: samples.len() / stride.max(1),
                    });
                }
                (0..lanes).try_for_each(|l| {
                    crate::error::all_finite("reference", &samples[l * stride..l * stride + r + 1])
                })
            }
        }
    }
}

/// What a law can be saved as and restored from (checkpoint and resume): the step count,
/// each lane's memory as numbers ([`MemoryState`]) and the last step's values.
#[derive(Debug, Clone, PartialEq)]
pub struct LawState {
    /// Steps taken since the start (or the last reset).
    pub k: u64,
    /// Per lane, the controller's memory.
    pub memory: Vec<Vec<f64>>,
    /// Per lane, the last step (empty before the first).
    pub last: Vec<ControlStep<f64>>,
}

/// A controller with its nominal model and the memory of `lanes` loops.
#[derive(Debug, Clone)]
pub struct BoundLaw<C: Controller> {
    controller: C,
    model: BuiltinPlant,
    lanes: usize,
    k: u64,
    memory: Vec<C::Memory<f64>>,
    /// Per lane, the last step; meaningful when `has_last`.
    last: Vec<ControlStep<f64>>,
    has_last: bool,
    /// The memories and steps a step computes, committed only when every lane succeeded.
    next: Vec<C::Memory<f64>>,
    next_last: Vec<ControlStep<f64>>,
    /// `xi_tilde` of the lane being computed.
    xi_tilde: Vec<f64>,
}

impl<C: Controller> BoundLaw<C>
where
    C::Memory<f64>: MemoryState,
{
    /// Binds `controller` to `model` (the `f`, `g` it predicts with) for `lanes >= 1`
    /// loops. The controller must fit the model's relative degree.
    pub fn new(controller: C, model: BuiltinPlant, lanes: usize) -> Result<Self> {
        check_lam_fits(controller.r(), Plant::<f64>::r(&model), "the model")?;
        if lanes == 0 {
            return Err(Error::out_of_range("batch", "an integer >= 1", 0.0));
        }
        let memory = vec![controller.memory::<f64>(); lanes];
        let nan = ControlStep {
            u: f64::NAN,
            s: f64::NAN,
            s_bar: f64::NAN,
            g: f64::NAN,
        };
        Ok(BoundLaw {
            xi_tilde: vec![0.0; controller.r()],
            next: memory.clone(),
            memory,
            last: vec![nan; lanes],
            has_last: false,
            next_last: vec![nan; lanes],
            controller,
            model,
            lanes,
            k: 0,
        })
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }
    /// The nominal model.
    pub fn model(&self) -> &BuiltinPlant {
        &self.model
    }
    /// The number of loops stepped together.
    pub fn lanes(&self) -> usize {
        self.lanes
    }
    /// Steps taken since the start (or the last reset).
    pub fn k(&self) -> u64 {
        self.k
    }
    /// Per lane, the last step's `u, s, s_bar, g` (empty before the first step).
    pub fn last(&self) -> &[ControlStep<f64>] {
        if self.has_last {
            &self.last
        } else {
            &[]
        }
    }

    /// Back to `k = 0`: every lane's memory as at the start (`s_bar(0) = 0`).
    pub fn reset(&mut self) {
        let fresh = self.controller.memory::<f64>();
        self.memory.iter_mut().for_each(|m| *m = fresh.clone());
        self.has_last = false;
        self.k = 0;
    }

    /// One step of every lane: `xi` row-major `(lanes, r)`, `eta` `(lanes, eta_dim)`,
    /// the reference preview; writes `u(k)` of lane `l` to `u[l]`. On an error (a wrong
    /// length, a non-finite measurement or reference, a zero or non-finite model gain, a
    /// non-finite input) nothing changes but `u`'s entries, so the caller can go on with the
    /// next sample.
    pub fn step(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
    ) -> Result<()> {
        let (r, m, n) = (
            self.controller.r(),
            Plant::<f64>::eta_dim(&self.model),
            self.lanes,
        );
        let rows = |what: &'static str, want: usize| {
            move || format!("the law has {n} lane(s) of {want} {what}")
        };
        check_len(
            "xi",
            xi.len(),
            n * r,
            rows("states xi = [y(k) .. y(k+r-1)]", r),
        )?;
        check_len("eta", eta.len(), n * m, rows("internal states eta", m))?;
        check_len("u", u.len(), n, rows("inputs", 1))?;
        crate::error::all_finite("xi", xi)?;
        crate::error::all_finite("eta", eta)?;
        reference.validate(n, r)?;
        self.step_lanes(xi, eta, reference, u)?;
        std::mem::swap(&mut self.memory, &mut self.next);
        std::mem::swap(&mut self.last, &mut self.next_last);
        self.has_last = true;
        self.k += 1;
        Ok(())
    }

    /// Every lane's step into `next`, `next_last` and `u` (inputs checked by the caller).
    /// Like the engine's loop, also compiled with AVX2 + FMA and chosen at run time: the
    /// same IEEE operations (fused multiply-adds written out), so the same bits.
    fn step_lanes(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
    ) -> Result<()> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                return unsafe { self.step_lanes_avx2(xi, eta, reference, u) };
            }
        }
        self.step_lanes_portable(xi, eta, reference, u)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn step_lanes_avx2(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
    ) -> Result<()> {
        self.step_lanes_portable(xi, eta, reference, u)
    }

    /// The ship's model enters with its coefficients computed once per step instead of
    /// once per lane ([`crate::plant::ShipKernel`]: the same operations, the same bits), as
    /// in the engine's loop.
    #[inline(always)]
    fn step_lanes_portable(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
    ) -> Result<()> {
        let work = Work {
            memory: &self.memory,
            next: &mut self.next,
            next_last: &mut self.next_last,
            xi_tilde: &mut self.xi_tilde,
        };
        match &self.model {
            BuiltinPlant::ShipCourse(ship) => step_each(
                &self.controller,
                &ship.kernel(),
                work,
                xi,
                eta,
                reference,
                u,
            ),
            model => step_each(&self.controller, model, work, xi, eta, reference, u),
        }
    }

    /// The law's state, for [`BoundLaw::set_state`] (checkpoint and resume).
    pub fn state(&self) -> LawState {
        LawState {
            k: self.k,
            memory: self.memory.iter().map(MemoryState::save).collect(),
            last: self.last().to_vec(),
        }
    }

    /// Continues from a saved state: the next step is the one that followed it.
    pub fn set_state(&mut self, state: &LawState) -> Result<()> {
        check_len("state memory", state.memory.len(), self.lanes, || {
            "one memory per lane".into()
        })?;
        if !state.last.is_empty() {
            check_len("state last", state.last.len(), self.lanes, || {
                "one last step per lane, or none".into()
            })?;
        }
        let fresh = self.controller.memory::<f64>();
        let memory = state
            .memory
            .iter()
            .map(|saved| C::Memory::<f64>::load(&fresh, saved))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| {
                Error::Mismatch("state memory does not hold this controller's memory".to_owned())
            })?;
        self.memory = memory;
        self.has_last = !state.last.is_empty();
        if self.has_last {
            self.last.copy_from_slice(&state.last);
        }
        self.k = state.k;
        Ok(())
    }
}

/// Where a step's lanes read the memories and write their results.
struct Work<'a, C: Controller> {
    memory: &'a [C::Memory<f64>],
    next: &'a mut [C::Memory<f64>],
    next_last: &'a mut [ControlStep<f64>],
    xi_tilde: &'a mut [f64],
}

/// The lanes' steps over `model`: lane `l` reads `xi[l * r ..]`, `eta[l * m ..]` and its
/// preview, and writes its memory, step and `u[l]`; the first lane whose gain or input is
/// not acceptable stops it with an error.
#[inline(always)]
fn step_each<C: Controller, M: Plant<f64>>(
    controller: &C,
    model: &M,
    work: Work<'_, C>,
    xi: &[f64],
    eta: &[f64],
    reference: Preview,
    u: &mut [f64],
) -> Result<()> {
    let (r, m, n) = (controller.r(), model.eta_dim(), u.len());
    for l in 0..n {
        let (xi, eta) = (&xi[l * r..(l + 1) * r], &eta[l * m..(l + 1) * m]);
        for (j, t) in work.xi_tilde.iter_mut().enumerate() {
            *t = xi[j] - reference.at(l, j);
        }
        let obs = Observation {
            xi,
            eta,
            xi_tilde: work.xi_tilde,
            yd_ahead: reference.at(l, r),
        };
        // Into the lane's slot of `next` (kept only if every lane succeeds), reusing its
        // buffers: a memory with a plan allocates nothing after the first step.
        let memory = &mut work.next[l];
        memory.clone_from(&work.memory[l]);
        let step = controller.step(model, memory, &obs);
        if !(step.g.is_finite() && step.g != 0.0) {
            return Err(Error::InvalidGain {
                g: step.g,
                at: describe_state(n, l, xi, eta),
            });
        }
        if !step.u.is_finite() {
            return Err(Error::NonFiniteInput {
                u: step.u,
                at: describe_state(n, l, xi, eta),
            });
        }
        work.next_last[l] = step;
        u[l] = step.u;
    }
    Ok(())
}

/// `got == want`, else a length error whose explanation `why` is formatted only then
/// (the step path allocates nothing).
fn check_len(name: &str, got: usize, want: usize, why: impl FnOnce() -> String) -> Result<()> {
    if got == want {
        Ok(())
    } else {
        Err(Error::Length {
            name: name.to_owned(),
            expected: format!("{} ({want} values)", why()),
            got,
        })
    }
}

/// `xi = [..], eta = [..]`, with the lane when there are several.
fn describe_state(lanes: usize, lane: usize, xi: &[f64], eta: &[f64]) -> String {
    let state = format!("xi = {xi:?}, eta = {eta:?}");
    if lanes > 1 {
        format!("lane {lane} ({state})")
    } else {
        state
    }
}

/// The [`BoundLaw`] methods on a law of any built-in controller.
impl super::BuiltinLaw {
    /// See [`BoundLaw::step`].
    pub fn step(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
    ) -> Result<()> {
        with_law!(self, law => law.step(xi, eta, reference, u))
    }
    /// See [`BoundLaw::reset`].
    pub fn reset(&mut self) {
        with_law!(self, law => law.reset())
    }
    /// See [`BoundLaw::k`].
    pub fn k(&self) -> u64 {
        with_law!(self, law => law.k())
    }
    /// See [`BoundLaw::lanes`].
    pub fn lanes(&self) -> usize {
        with_law!(self, law => law.lanes())
    }
    /// The relative degree `r` (length of `xi`).
    pub fn r(&self) -> usize {
        with_law!(self, law => law.controller().r())
    }
    /// The model's `eta_dim` (length of `eta`).
    pub fn eta_dim(&self) -> usize {
        with_law!(self, law => Plant::<f64>::eta_dim(law.model()))
    }
    /// See [`BoundLaw::last`].
    pub fn last(&self) -> &[ControlStep<f64>] {
        with_law!(self, law => law.last())
    }
    /// See [`BoundLaw::state`].
    pub fn state(&self) -> LawState {
        with_law!(self, law => law.state())
    }
    /// See [`BoundLaw::set_state`].
    pub fn set_state(&mut self, state: &LawState) -> Result<()> {
        with_law!(self, law => law.set_state(state))
    }
}
