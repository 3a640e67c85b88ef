//! A controller bound to its nominal model and stepped one sample at a time by the
//! caller: the step API for a user's own loop, simulator or hardware. It runs the same
//! [`Controller::step`] as the engine, with the same observation (`xi`, `eta`,
//! `xi_tilde(k) = xi(k) - xi_d(k)`, `y_d(k + r)`), so fed the engine's states it returns
//! the engine's inputs bit for bit. A law holds `lanes` independent copies of the
//! controller's memory advanced in lock-step (one for a single loop, many for batched
//! loops); each lane computes exactly what a single law fed that lane's data computes.
//! A batch runs in groups of [`GROUP`] lanes over [`Lanes`] (the engine's vector
//! arithmetic: the same operations per lane, so the same bits), the lanes left over
//! one at a time.

mod builtin;

pub use builtin::BuiltinLaw;

use crate::control::{ControlStep, Controller, MemoryState, Observation};
use crate::cpu::{widest_build, Build};
use crate::error::{Error, Result};
use crate::interrupt::{self, Interrupt};
use crate::lanes::{Lanes, Real};
use crate::memory::filled;
use crate::plant::{BuiltinPlant, Plant};
use crate::scenario::check_lam_fits;

/// Lanes per vector group of a batched law (one 512-bit register per value).
pub const GROUP: usize = 8;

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

/// The memories of a law's lanes: full groups of [`GROUP`] lanes, then single lanes.
#[derive(Debug, Clone)]
struct Memories<C: Controller> {
    groups: Vec<C::Memory<Lanes<GROUP>>>,
    singles: Vec<C::Memory<f64>>,
}

impl<C: Controller> Memories<C>
where
    C::Memory<f64>: MemoryState<f64>,
    C::Memory<Lanes<GROUP>>: MemoryState<Lanes<GROUP>>,
{
    /// Every lane at `k = 0` ([`Error::OutOfMemory`] naming `batch` if the lanes do not fit).
    fn fresh(controller: &C, lanes: usize) -> Result<Self> {
        let bytes = lanes as u128 * std::mem::size_of::<C::Memory<f64>>() as u128;
        let what = || format!("batch = {lanes} (the lanes' memories)");
        Ok(Memories {
            groups: filled(
                lanes / GROUP,
                controller.memory(),
                what,
                bytes,
                Interrupt::NEVER,
            )?,
            singles: filled(
                lanes % GROUP,
                controller.memory(),
                what,
                bytes,
                Interrupt::NEVER,
            )?,
        })
    }

    /// Lane by lane, the memories as numbers.
    fn save(&self) -> Vec<Vec<f64>> {
        let grouped = self
            .groups
            .iter()
            .flat_map(|g| (0..GROUP).map(|l| g.save(l)));
        grouped
            .chain(self.singles.iter().map(|m| m.save(0)))
            .collect()
    }

    /// The memories from [`Memories::save`]'s numbers (one entry per lane).
    fn load(controller: &C, saved: &[Vec<f64>]) -> Option<Self> {
        let (grouped, singles) = saved.split_at(saved.len() / GROUP * GROUP);
        let (fresh_group, fresh_single) = (controller.memory(), controller.memory());
        Some(Memories {
            groups: grouped
                .chunks(GROUP)
                .map(|g| MemoryState::load(&fresh_group, g))
                .collect::<Option<_>>()?,
            singles: singles
                .chunks(1)
                .map(|l| MemoryState::load(&fresh_single, l))
                .collect::<Option<_>>()?,
        })
    }
}

/// A lane group's inputs gathered from the row-major arrays (allocated once).
#[derive(Debug, Clone)]
struct GroupInputs {
    xi: Vec<Lanes<GROUP>>,
    eta: Vec<Lanes<GROUP>>,
    /// A shared preview `y_d(k) .. y_d(k + r)` as vectors.
    yd: Vec<Lanes<GROUP>>,
}

/// A controller with its nominal model and the memory of `lanes` loops.
#[derive(Debug, Clone)]
pub struct BoundLaw<C: Controller> {
    controller: C,
    model: BuiltinPlant,
    /// The model over lane groups (its parameters shared by every lane).
    group_model: BuiltinPlant<Lanes<GROUP>>,
    lanes: usize,
    k: u64,
    memory: Memories<C>,
    /// Per lane, the last step; meaningful when `has_last`.
    last: Vec<ControlStep<f64>>,
    has_last: bool,
    /// The memories and steps a step computes, committed only when every lane succeeded.
    next: Memories<C>,
    next_last: Vec<ControlStep<f64>>,
    /// `xi_tilde` of a single lane and of a group, and a group's inputs.
    xi_tilde: Vec<f64>,
    group_xi_tilde: Vec<Lanes<GROUP>>,
    group: GroupInputs,
}

impl<C: Controller> BoundLaw<C>
where
    C::Memory<f64>: MemoryState<f64>,
    C::Memory<Lanes<GROUP>>: MemoryState<Lanes<GROUP>>,
{
    /// Binds `controller` to `model` (the `f`, `g` it predicts with) for `lanes >= 1`
    /// loops. The controller must fit the model's relative degree.
    pub fn new(controller: C, model: BuiltinPlant, lanes: usize) -> Result<Self> {
        check_lam_fits(controller.r(), Plant::<f64>::r(&model), "the model")?;
        if lanes == 0 {
            return Err(Error::out_of_range("batch", "an integer >= 1", lanes));
        }
        let (r, m) = (controller.r(), Plant::<f64>::eta_dim(&model));
        let nan = ControlStep {
            u: f64::NAN,
            s: f64::NAN,
            s_bar: f64::NAN,
            g: f64::NAN,
        };
        let zeros = |n: usize| vec![Lanes::splat(0.0); n];
        let steps = || {
            let bytes = lanes as u128 * std::mem::size_of::<ControlStep<f64>>() as u128;
            let what = || format!("batch = {lanes} (the lanes' last steps)");
            filled(lanes, nan, what, bytes, Interrupt::NEVER)
        };
        Ok(BoundLaw {
            memory: Memories::fresh(&controller, lanes)?,
            next: Memories::fresh(&controller, lanes)?,
            last: steps()?,
            has_last: false,
            next_last: steps()?,
            xi_tilde: vec![0.0; r],
            group: GroupInputs {
                xi: zeros(r),
                eta: zeros(m),
                yd: zeros(r + 1),
            },
            group_xi_tilde: zeros(r),
            group_model: model.map_values(|_, v| Lanes::splat(v)),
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
        let (group, single) = (self.controller.memory(), self.controller.memory());
        self.memory.groups.fill(group);
        self.memory.singles.fill(single);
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
        self.step_until(xi, eta, reference, u, Interrupt::NEVER)
    }

    /// [`BoundLaw::step`], asking `stop_now` between chunks of lanes
    /// ([`crate::interrupt`]); a step it stops is [`Error::Interrupted`] and changes
    /// nothing but `u`'s entries, as any error.
    pub fn step_until(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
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
        self.step_lanes(xi, eta, reference, u, stop_now)?;
        std::mem::swap(&mut self.memory, &mut self.next);
        std::mem::swap(&mut self.last, &mut self.next_last);
        self.has_last = true;
        self.k += 1;
        Ok(())
    }

    /// Every lane's step into `next`, `next_last` and `u` (inputs checked by the caller).
    /// Like the engine's loop, also compiled with AVX-512 and with AVX2 + FMA and chosen
    /// at run time: the same IEEE operations (fused multiply-adds written out), so the
    /// same bits on every build.
    fn step_lanes(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        let io = (xi, eta, reference);
        match widest_build(self.lanes) {
            // SAFETY: `widest_build` chose these builds because the CPU supports them.
            #[cfg(target_arch = "x86_64")]
            Build::Avx512 => unsafe { self.step_lanes_avx512(io, u, stop_now) },
            #[cfg(target_arch = "x86_64")]
            Build::Avx2 => unsafe { self.step_lanes_avx2(io, u, stop_now) },
            _ => self.step_lanes_portable(io, u, stop_now),
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
    fn step_lanes_avx512(
        &mut self,
        io: Inputs<'_>,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        self.step_lanes_portable(io, u, stop_now)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn step_lanes_avx2(
        &mut self,
        io: Inputs<'_>,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        self.step_lanes_portable(io, u, stop_now)
    }

    /// The groups, then the single lanes. The ship's model enters with its coefficients
    /// computed once per step ([`crate::plant::ShipKernel`]: the same operations, the same
    /// bits), as in the engine's loop.
    #[inline(always)]
    fn step_lanes_portable(
        &mut self,
        io: Inputs<'_>,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        let grouped = self.memory.groups.len() * GROUP;
        let (group_last, single_last) = self.next_last.split_at_mut(grouped);
        let groups = Work {
            first: 0,
            memory: &self.memory.groups,
            next: &mut self.next.groups,
            last: group_last,
            xi_tilde: &mut self.group_xi_tilde,
        };
        let singles = Work {
            first: grouped,
            memory: &self.memory.singles,
            next: &mut self.next.singles,
            last: single_last,
            xi_tilde: &mut self.xi_tilde,
        };
        let (c, group) = (&self.controller, &mut self.group);
        match (&self.model, &self.group_model) {
            (BuiltinPlant::ShipCourse(ship), _) => {
                step_group_lanes(c, &ship.splat_kernel(), groups, group, io, u, stop_now)?;
                step_single_lanes(c, &ship.kernel(), singles, io, u)
            }
            (model, group_model) => {
                step_group_lanes(c, group_model, groups, group, io, u, stop_now)?;
                step_single_lanes(c, model, singles, io, u)
            }
        }
    }

    /// The law's state, for [`BoundLaw::set_state`] (checkpoint and resume).
    pub fn state(&self) -> LawState {
        LawState {
            k: self.k,
            memory: self.memory.save(),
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
        self.memory = Memories::load(&self.controller, &state.memory).ok_or_else(|| {
            Error::Mismatch("state memory does not hold this controller's memory".to_owned())
        })?;
        self.has_last = !state.last.is_empty();
        if self.has_last {
            self.last.copy_from_slice(&state.last);
        }
        self.k = state.k;
        Ok(())
    }
}

/// The lanes of one kind (the groups over `V = Lanes<GROUP>`, or the single lanes over
/// `V = f64`): where they read their memories and write their results. Unit `i` (a group
/// or a lane) starts at law lane `first + i * V::WIDTH`.
struct Work<'a, M, V> {
    first: usize,
    memory: &'a [M],
    next: &'a mut [M],
    last: &'a mut [ControlStep<f64>],
    xi_tilde: &'a mut [V],
}

/// A step's inputs: `xi` `(lanes, r)` and `eta` `(lanes, eta_dim)` row-major, the preview.
type Inputs<'a> = (&'a [f64], &'a [f64], Preview<'a>);

/// The lane groups' steps: each group's inputs gathered from the row-major arrays into
/// [`Lanes`], one vector step of the law, the per-lane checks, the results scattered;
/// `stop_now` asked between chunks of groups.
#[inline(always)]
fn step_group_lanes<C: Controller, M: Plant<Lanes<GROUP>>>(
    controller: &C,
    model: &M,
    work: Work<'_, C::Memory<Lanes<GROUP>>, Lanes<GROUP>>,
    group: &mut GroupInputs,
    (xi, eta, reference): Inputs<'_>,
    u: &mut [f64],
    stop_now: Interrupt<'_>,
) -> Result<()> {
    let GroupInputs {
        xi: gxi,
        eta: geta,
        yd: gyd,
        ..
    } = group;
    let (r, m) = (controller.r(), model.eta_dim());
    // A preview shared by every lane enters as vectors, once per step.
    let shared: Option<&[Lanes<GROUP>]> = match reference {
        Preview::PerLane { .. } => None,
        _ => {
            for (j, y) in gyd.iter_mut().enumerate() {
                *y = Lanes::splat(reference.at(0, j));
            }
            Some(gyd)
        }
    };
    let chunk = interrupt::chunk(GROUP);
    for (i, memory) in work.memory.iter().enumerate() {
        if i > 0 && i % chunk == 0 && stop_now.requested() {
            return Err(Error::Interrupted);
        }
        let base = work.first + i * GROUP;
        // Each component gathered into a local vector, then stored whole: lane-by-lane
        // stores into the buffer, read back as one vector, stall the load
        // (`array::from_fn` is not inlined into the feature-specific builds).
        for (j, x) in gxi.iter_mut().enumerate() {
            *x = gather(xi, base, r, j);
        }
        for (j, e) in geta.iter_mut().enumerate() {
            *e = gather(eta, base, m, j);
        }
        let yd_ahead = match shared {
            Some(yd) => {
                for j in 0..r {
                    work.xi_tilde[j] = gxi[j] - yd[j];
                }
                yd[r]
            }
            None => {
                let mut ahead = Lanes([0.0; GROUP]);
                for l in 0..GROUP {
                    for (j, (t, x)) in work.xi_tilde.iter_mut().zip(gxi.iter()).enumerate() {
                        t.0[l] = x.0[l] - reference.at(base + l, j);
                    }
                    ahead.0[l] = reference.at(base + l, r);
                }
                ahead
            }
        };
        let obs = Observation {
            xi: gxi,
            eta: geta,
            xi_tilde: work.xi_tilde,
            yd_ahead,
        };
        let next = &mut work.next[i];
        next.clone_from(memory);
        let step = controller.step(model, next, &obs);
        // One test for the group; the lane is looked for only when it fails.
        let bad = (0..GROUP).fold(false, |bad, l| {
            let (g, u) = (step.g.0[l], step.u.0[l]);
            bad | !(g.is_finite() & (g != 0.0) & u.is_finite())
        });
        for l in 0..GROUP {
            let lane = base + l;
            let one = ControlStep {
                u: step.u.0[l],
                s: step.s.0[l],
                s_bar: step.s_bar.0[l],
                g: step.g.0[l],
            };
            if bad {
                let lanes = work.last.len() + work.first;
                let state = (
                    &xi[lane * r..(lane + 1) * r],
                    &eta[lane * m..(lane + 1) * m],
                );
                acceptable(&one, lanes, lane, state.0, state.1)?;
            }
            work.last[lane - work.first] = one;
            u[lane] = one.u;
        }
    }
    Ok(())
}

/// Component `j` of lanes `base .. base + GROUP` of a row-major `(lanes, width)` array.
#[inline(always)]
fn gather(values: &[f64], base: usize, width: usize, j: usize) -> Lanes<GROUP> {
    let mut v = Lanes([0.0; GROUP]);
    for (l, slot) in v.0.iter_mut().enumerate() {
        *slot = values[(base + l) * width + j];
    }
    v
}

/// The single lanes' steps (a law of one lane, or what is left after the groups).
#[inline(always)]
fn step_single_lanes<C: Controller, M: Plant<f64>>(
    controller: &C,
    model: &M,
    work: Work<'_, C::Memory<f64>, f64>,
    (xi, eta, reference): Inputs<'_>,
    u: &mut [f64],
) -> Result<()> {
    let (r, m) = (controller.r(), model.eta_dim());
    let lanes = work.first + work.memory.len();
    for (i, memory) in work.memory.iter().enumerate() {
        let lane = work.first + i;
        let (xi, eta) = (
            &xi[lane * r..(lane + 1) * r],
            &eta[lane * m..(lane + 1) * m],
        );
        for (j, t) in work.xi_tilde.iter_mut().enumerate() {
            *t = xi[j] - reference.at(lane, j);
        }
        let obs = Observation {
            xi,
            eta,
            xi_tilde: work.xi_tilde,
            yd_ahead: reference.at(lane, r),
        };
        // Into the lane's slot of `next` (kept only if every lane succeeds), reusing its
        // buffers: a memory with a plan allocates nothing after the first step.
        let next = &mut work.next[i];
        next.clone_from(memory);
        let step = controller.step(model, next, &obs);
        acceptable(&step, lanes, lane, xi, eta)?;
        work.last[i] = step;
        u[lane] = step.u;
    }
    Ok(())
}

/// A step's gain must be finite and nonzero and its input finite; else the error names
/// the lane (of `lanes`) and its state.
#[inline(always)]
fn acceptable(
    step: &ControlStep<f64>,
    lanes: usize,
    lane: usize,
    xi: &[f64],
    eta: &[f64],
) -> Result<()> {
    if !(step.g.is_finite() && step.g != 0.0) {
        return Err(Error::InvalidGain {
            g: step.g,
            at: describe_state(lanes, lane, xi, eta),
        });
    }
    if !step.u.is_finite() {
        return Err(Error::NonFiniteInput {
            u: step.u,
            at: describe_state(lanes, lane, xi, eta),
        });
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{Smpc, SmpcParams};

    fn smpc() -> Smpc {
        Smpc::new(SmpcParams {
            lam: vec![-0.6],
            gamma: 0.4,
            sigma: 0.3,
            weight: 0.01,
            u_min: Some(-2.0),
            u_max: Some(2.0),
        })
        .unwrap()
    }

    /// Lane `l` of a batch (groups of 8 and single lanes) is a single law fed lane `l`'s
    /// data, bit for bit; a checkpoint continues the batch exactly.
    #[test]
    fn batch_lanes_are_single_laws_and_checkpoints_continue() {
        let model = BuiltinPlant::new("InternalBenchmark", &[]).unwrap();
        let n = 2 * GROUP + 3;
        let mut batch = BoundLaw::new(smpc(), model.clone(), n).unwrap();
        let mut singles: Vec<_> = (0..n)
            .map(|_| BoundLaw::new(smpc(), model.clone(), 1).unwrap())
            .collect();
        let data = |k: usize, i: usize| ((k * 31 + i * 7) % 23) as f64 / 23.0 - 0.5;
        let mut saved = None;
        for k in 0..12 {
            let xi: Vec<f64> = (0..2 * n).map(|i| 0.3 * data(k, i)).collect();
            let eta: Vec<f64> = (0..2 * n).map(|i| 0.2 * data(k + 5, i)).collect();
            let preview: Vec<f64> = (0..3 * n).map(|i| 0.1 * data(k + 9, i)).collect();
            let mut u = vec![0.0; n];
            batch
                .step(
                    &xi,
                    &eta,
                    Preview::PerLane {
                        samples: &preview,
                        stride: 3,
                    },
                    &mut u,
                )
                .unwrap();
            for (l, law) in singles.iter_mut().enumerate() {
                let mut one = [0.0];
                let p = Preview::Shared(&preview[3 * l..3 * l + 3]);
                law.step(&xi[2 * l..2 * l + 2], &eta[2 * l..2 * l + 2], p, &mut one)
                    .unwrap();
                assert_eq!(u[l].to_bits(), one[0].to_bits(), "step {k} lane {l}");
                assert_eq!(batch.last()[l], law.last()[0]);
            }
            if k == 5 {
                saved = Some(batch.state());
            }
        }
        let mut resumed = BoundLaw::new(smpc(), model, n).unwrap();
        resumed.set_state(saved.as_ref().unwrap()).unwrap();
        assert_eq!(resumed.k(), 6);
        assert_eq!(resumed.state(), *saved.as_ref().unwrap());
    }
}
