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
//!
//! The rooms: this file (the bound law, its memories and checkpoints), `preview` (the
//! reference a step reads), `lane_steps` (one step of the groups and the single lanes),
//! `builtin` ([`BuiltinLaw`], a bound law of any registered controller) and `states` (the
//! coordinates of a state-space model's state, for a law stepped with it).

mod builtin;
mod estimated;
mod lane_steps;
mod preview;
mod states;

pub use builtin::BuiltinLaw;
pub use estimated::Estimator;
pub use preview::Preview;
pub use states::state_coordinates;

use crate::control::{ControlStep, Controller, MemoryState};
use crate::cpu::widest_build;
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;
use crate::lanes::{Lanes, Real};
use crate::memory::filled;
use crate::plant::{BuiltinPlant, ModelSize, Plant};
use crate::scenario::check_lam_fits;
use lane_steps::{group_lanes_in, single_lanes_in, Inputs, Work};

/// Lanes per vector group of a batched law (one 512-bit register per value).
pub const GROUP: usize = 8;

/// What a law can be saved as and restored from (checkpoint and resume): the law it
/// belongs to, the step count, each lane's memory as numbers ([`MemoryState`]) and the
/// last step's values.
#[derive(Debug, Clone, PartialEq)]
pub struct LawState {
    /// The law it was saved from ([`BuiltinLaw::state`] writes it); `None` in a state
    /// written without it (before checkpoints named their law), whose values are still
    /// checked.
    pub law: Option<LawId>,
    /// Steps taken since the start (or the last reset).
    pub k: u64,
    /// Per lane, the controller's memory.
    pub memory: Vec<Vec<f64>>,
    /// Per lane, the last step (empty before the first).
    pub last: Vec<ControlStep<f64>>,
}

/// Which law a checkpoint belongs to: what gives its numbers their meaning. Restoring it
/// into a law of another kind, another shape of memory (a horizon, a rate limit) or
/// another model shape would read one number as another (`s_m` as `u(k-1)`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LawId {
    /// The law the controller's parameters select ([`BuiltinLaw::kind`]).
    pub kind: String,
    /// The model's relative degree (and the controller's).
    pub r: usize,
    /// The model's internal states.
    pub eta_dim: usize,
    /// The numbers each lane's memory holds at `k = 0` (what the memory-shaping
    /// parameters, such as `horizon` and the rate limits, make of it).
    pub memory_len: usize,
}

impl std::fmt::Display for LawId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} with r = {}, eta_dim = {} and {} memory number(s) per lane at k = 0",
            self.kind, self.r, self.eta_dim, self.memory_len
        )
    }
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

    /// The bytes of `lanes` lanes' memories once stepped with a model of the sizes
    /// `model`: the values and what they hold on the heap
    /// ([`Controller::memory_heap_bytes`]).
    fn bytes(controller: &C, lanes: usize, model: ModelSize) -> u128 {
        let each = |size: usize, heap: usize| (size + heap) as u128;
        let group = each(
            std::mem::size_of::<C::Memory<Lanes<GROUP>>>(),
            controller.memory_heap_bytes::<Lanes<GROUP>>(model),
        );
        let single = each(
            std::mem::size_of::<C::Memory<f64>>(),
            controller.memory_heap_bytes::<f64>(model),
        );
        (lanes / GROUP) as u128 * group + (lanes % GROUP) as u128 * single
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
        // Everything the lanes will hold (two sets of memories and of last steps, and the
        // law's workspace), counted before any is made: the memories' plans are
        // allocated as they are made and in the first two steps, infallibly. The
        // allocator's holes beside the plans' aligned blocks depend on the heap's state
        // (the same N = 25 lanes grew the resident memory by 2,976 to 3,128 bytes each
        // for 3,064 counted, on two machines of one kind): a sixteenth on top.
        let size = ModelSize::of::<f64, _>(&model);
        let memories = 2 * Memories::bytes(&controller, lanes, size);
        let bytes = memories
            + memories / 16
            + 2 * lanes as u128 * std::mem::size_of::<ControlStep<f64>>() as u128
            + controller.workspace_bytes(m) as u128;
        if !crate::memory::fits(bytes) {
            return Err(Error::OutOfMemory {
                what: format!("batch = {lanes} (the lanes' memories)"),
                bytes,
            });
        }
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
        self.step_observed(xi, eta, None, reference, u, stop_now)
    }

    /// [`BoundLaw::step_until`] at an estimate: `disturbance`, when given, is each lane's
    /// `w^(k) = d_gain d^(k|k)`, added to the model's prediction (docs/theory.md, eq. (16.1)).
    pub fn step_observed(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        disturbance: Option<&[f64]>,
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
        if let Some(w) = disturbance {
            check_len("disturbance", w.len(), n, rows("disturbance estimates", 1))?;
            crate::error::all_finite("disturbance", w)?;
        }
        reference.validate(n, r)?;
        // A law that cut a step short (stopped inside it) left a step to discard.
        let (stepped, cut) =
            stop_now.scope(|| self.step_lanes((xi, eta, reference, disturbance), u, stop_now));
        stepped?;
        if cut {
            return Err(Error::Interrupted);
        }
        std::mem::swap(&mut self.memory, &mut self.next);
        std::mem::swap(&mut self.last, &mut self.next_last);
        self.has_last = true;
        self.k += 1;
        Ok(())
    }

    /// Every lane's step into `next`, `next_last` and `u` (inputs checked by the caller):
    /// the groups, then the single lanes. Like the engine's loop, also compiled with
    /// AVX-512 and with AVX2 + FMA and chosen at run time: the same IEEE operations
    /// (fused multiply-adds written out), so the same bits on every build. The ship's
    /// model enters with its coefficients computed once per step
    /// ([`crate::plant::ShipKernel`]: the same operations, the same bits), as in the
    /// engine's loop.
    fn step_lanes(&mut self, io: Inputs<'_>, u: &mut [f64], stop_now: Interrupt<'_>) -> Result<()> {
        let build = widest_build(self.lanes);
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
        // SAFETY: `widest_build` chose the build because the CPU supports it.
        unsafe {
            match (&self.model, &self.group_model) {
                (BuiltinPlant::ShipCourse(ship), _) => {
                    let kernel = ship.splat_kernel();
                    group_lanes_in(build, c, &kernel, groups, group, io, u, stop_now)?;
                    single_lanes_in(build, c, &ship.kernel(), singles, io, u)
                }
                (model, group_model) => {
                    group_lanes_in(build, c, group_model, groups, group, io, u, stop_now)?;
                    single_lanes_in(build, c, model, singles, io, u)
                }
            }
        }
    }

    /// The law's state, for [`BoundLaw::set_state`] (checkpoint and resume); which law it
    /// belongs to is [`BuiltinLaw::state`]'s to say.
    pub fn state(&self) -> LawState {
        LawState {
            law: None,
            k: self.k,
            memory: self.memory.save(),
            last: self.last().to_vec(),
        }
    }

    /// The numbers each lane's memory holds at `k = 0`.
    pub fn memory_len(&self) -> usize {
        self.controller.memory::<f64>().save(0).len()
    }

    /// Continues from a saved state: the next step is the one that followed it. Its
    /// numbers must be finite and a `u(k-1)` within the law's box (or on the way into it
    /// from `u_prev0`, the input before the first step): else a [`Error::NonFinite`] or
    /// [`Error::OutOfRange`] naming the lane, and nothing changes.
    pub fn set_state(&mut self, state: &LawState) -> Result<()> {
        check_len("state memory", state.memory.len(), self.lanes, || {
            "one memory per lane".into()
        })?;
        if !state.last.is_empty() {
            check_len("state last", state.last.len(), self.lanes, || {
                "one last step per lane, or none".into()
            })?;
        }
        for (lane, numbers) in state.memory.iter().enumerate() {
            crate::error::all_finite(&format!("state[\"memory\"][{lane}]"), numbers)?;
        }
        for (lane, s) in state.last.iter().enumerate() {
            crate::error::all_finite(
                &format!("state[\"last\"][{lane}]"),
                &[s.u, s.s, s.s_bar, s.g],
            )?;
        }
        let memory = Memories::load(&self.controller, &state.memory).ok_or_else(|| {
            Error::Mismatch("state memory does not hold this controller's memory".to_owned())
        })?;
        self.check_previous_inputs(&memory)?;
        self.memory = memory;
        self.has_last = !state.last.is_empty();
        if self.has_last {
            self.last.copy_from_slice(&state.last);
        }
        self.k = state.k;
        Ok(())
    }
}

impl<C: Controller> BoundLaw<C>
where
    C::Memory<f64>: MemoryState<f64>,
    C::Memory<Lanes<GROUP>>: MemoryState<Lanes<GROUP>>,
{
    /// Every lane's `u(k-1)` in `memory` lies in the law's box, or on the way from its
    /// `u_prev0` into the box (a rate limit walks an input from a `u_prev0` outside).
    fn check_previous_inputs(&self, memory: &Memories<C>) -> Result<()> {
        let Some(limits) = self.controller.limits() else {
            return Ok(());
        };
        let (bounds, u0) = (limits.bounds(), limits.u_prev0());
        let (lo, hi) = (
            bounds.lower().unwrap_or(f64::NEG_INFINITY).min(u0),
            bounds.upper().unwrap_or(f64::INFINITY).max(u0),
        );
        let grouped = memory
            .groups
            .iter()
            .flat_map(|g| (0..GROUP).map(|l| g.previous_input(l)));
        let inputs = grouped.chain(memory.singles.iter().map(|m| m.previous_input(0)));
        for (lane, u) in inputs.enumerate() {
            match u {
                Some(u) if !(lo..=hi).contains(&u) => {
                    return Err(Error::out_of_range(
                        &format!("state[\"memory\"][{lane}]'s u(k-1)"),
                        &format!(
                            "in [{}, {}] (the law's box [u_min, u_max], and the way into it from \
                             u_prev0 = {}, the input before the first step)",
                            crate::error::number(lo),
                            crate::error::number(hi),
                            crate::error::number(u0)
                        ),
                        u,
                    ))
                }
                _ => {}
            }
        }
        Ok(())
    }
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

#[cfg(test)]
mod tests;
