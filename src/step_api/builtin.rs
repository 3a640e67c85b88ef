//! [`BuiltinLaw`]: a [`BoundLaw`] of any built-in controller, or of the law its parameters
//! select, declared from the controller registry's list
//! ([`crate::control::registry`]), and the [`BoundLaw`] methods on it.

use super::{BoundLaw, LawId, LawState, Preview};
use crate::control::registry::for_each_controller;
use crate::control::{ControlStep, Controller, ReachingLawSmc, SmpcHorizon, SmpcPaper, SmpcRate};
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;
use crate::plant::{BuiltinPlant, Plant};

/// Declares, from the registry, [`BuiltinLaw`] and `with_law!`.
macro_rules! declare_laws {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident($ty:ident, $config:ident) as $py:ident => $($law:ident)|+ {
            $( $(#[doc = $pdoc:literal])* $name:ident : $pty:ty ),* ;
            $( $(#[doc = $xdoc:literal])* $xname:ident : $xty:ty = $xdefault:tt ),* $(,)?
        }
    )+) => {
        /// A [`BoundLaw`] of any built-in law (the step API): the law a built-in
        /// controller's parameters selected.
        #[derive(Debug, Clone)]
        pub enum BuiltinLaw {
            $($(
                #[doc = concat!("[`", stringify!($law), "`], a law of `", stringify!($py), "`.")]
                $law(BoundLaw<$law>),
            )+)+
        }

        impl BuiltinLaw {
            /// `controller`'s law bound to `model` for `lanes` loops (see
            /// [`BoundLaw::new`]).
            pub fn new(
                controller: crate::control::BuiltinController,
                model: BuiltinPlant,
                lanes: usize,
            ) -> Result<Self> {
                Ok(match controller {
                    $($(crate::control::BuiltinController::$law(c) => {
                        BuiltinLaw::$law(BoundLaw::new(c, model, lanes)?)
                    })+)+
                })
            }

            /// The law's name (`SmpcPaper`, `SmpcHorizon`, ..).
            pub fn kind(&self) -> &'static str {
                match self {
                    $($(BuiltinLaw::$law(_) => stringify!($law),)+)+
                }
            }
        }

        /// Runs `$body` with `$l` bound to the concrete bound law inside `$law` (a
        /// `&BuiltinLaw` or `&mut BuiltinLaw`).
        macro_rules! with_law {
            ($any:expr, $l:ident => $body:expr) => {
                match $any {
                    $($(BuiltinLaw::$law($l) => $body,)+)+
                }
            };
        }
    };
}

for_each_controller!(declare_laws);

/// The [`BoundLaw`] methods on a law of any built-in controller.
impl BuiltinLaw {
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
    /// See [`BoundLaw::step_until`].
    pub fn step_until(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        reference: Preview,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        with_law!(self, law => law.step_until(xi, eta, reference, u, stop_now))
    }
    /// See [`BoundLaw::step_observed`].
    pub fn step_observed(
        &mut self,
        xi: &[f64],
        eta: &[f64],
        disturbance: Option<&[f64]>,
        reference: Preview,
        u: &mut [f64],
        stop_now: Interrupt<'_>,
    ) -> Result<()> {
        with_law!(self, law => law.step_observed(xi, eta, disturbance, reference, u, stop_now))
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
    /// A step's cost in lane-steps of the paper's law, about: the lanes times
    /// [`Controller::step_cost`].
    pub fn step_cost(&self) -> usize {
        with_law!(self, law => law.lanes().saturating_mul(law.controller().step_cost()))
    }
    /// See [`BoundLaw::last`].
    pub fn last(&self) -> &[ControlStep<f64>] {
        with_law!(self, law => law.last())
    }
    /// Which law this is, as its checkpoints say.
    pub fn id(&self) -> LawId {
        LawId {
            kind: self.kind().to_owned(),
            r: self.r(),
            eta_dim: self.eta_dim(),
            memory_len: with_law!(self, law => law.memory_len()),
        }
    }
    /// See [`BoundLaw::state`]; the state names this law ([`LawId`]).
    pub fn state(&self) -> LawState {
        LawState {
            law: Some(self.id()),
            ..with_law!(self, law => law.state())
        }
    }
    /// See [`BoundLaw::set_state`]; a state of another law ([`LawId`]) is a
    /// [`Error::Mismatch`] naming both.
    pub fn set_state(&mut self, state: &LawState) -> Result<()> {
        let id = self.id();
        if let Some(saved) = state.law.as_ref().filter(|&saved| *saved != id) {
            return Err(Error::Mismatch(format!(
                "state was saved from a law {saved}, but this law is {id}: a checkpoint \
                 continues only a law of the same kind, memory and model shape"
            )));
        }
        with_law!(self, law => law.set_state(state))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::registry::fixtures::selection_cases;
    use crate::control::BuiltinController;

    /// The step API binds the law SMPC's parameters select (the registry's tests pin the
    /// selection itself).
    #[test]
    fn binds_the_selected_law() {
        let model = BuiltinPlant::new("ShipCourse", &[]).unwrap();
        for (c, want) in selection_cases() {
            let law = BuiltinLaw::new(BuiltinController::from(c), model.clone(), 1).unwrap();
            let bound = match law {
                BuiltinLaw::SmpcPaper(_) => "SmpcPaper",
                BuiltinLaw::SmpcRate(_) => "SmpcRate",
                BuiltinLaw::SmpcHorizon(_) => "SmpcHorizon",
                BuiltinLaw::ReachingLawSmc(_) => "ReachingLawSmc",
            };
            assert_eq!(bound, want);
        }
    }
}
