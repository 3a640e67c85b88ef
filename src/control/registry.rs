//! The registry of built-in controllers: every controller's core type, its Python
//! class name, its parameters (name, type, default, doc) and the laws its parameters
//! select, listed once in `for_each_controller!`. The core builds from the list each
//! controller's configuration struct, [`BuiltinController`] and the dispatch to the
//! engine (`with_controller!`); the bindings build the Python classes from the same list
//! (constructor with its defaults, getters, `params`, `__repr__`, pickling).
//!
//! Adding a controller: write its file (the type, `new(config)` with the validation,
//! `params(&self)`, and the [`Controller`] implementation of each law it runs; see that
//! trait's doc), then add its entry below.
//!
//! An entry's head ends with `=> Law | ..`: the laws the controller's parameters select
//! ([`SelectsLaw`]). `SMPC` runs the paper's law [`SmpcPaper`], with rate limits or a rate
//! weight [`SmpcRate`], with `horizon = N > 1` [`SmpcHorizon`]; a controller that runs
//! one law names itself. The law is decided once, when a [`BuiltinController`] is made
//! from the controller ([`SelectsLaw::law`]), and each law is compiled as an engine
//! instance of its own, so that each loop carries only its own law's memory and code.
//!
//! A controller's configuration struct (`*Config`) holds all its parameters;
//! `*Config::new` takes the required ones and gives the others their defaults, so that
//! `SmpcConfig { sigma: 0.25, ..SmpcConfig::new(vec![-0.5]) }` keeps compiling, and keeps
//! its meaning, when a parameter is added with a default.

use super::{Controller, ParamValue, ReachingLawSmc, Smpc};
// The laws an entry selects, named in the docs (the code names them by path).
#[cfg(doc)]
use super::{SmpcHorizon, SmpcPaper, SmpcRate};

/// A registered controller's parameters decide which of its laws runs (an entry's
/// `=> Law | ..` in `for_each_controller!`; see the module doc): decided here, once.
pub trait SelectsLaw {
    /// The law these parameters select, as a [`BuiltinController`].
    fn law(self) -> BuiltinController;
}

/// A law one registered controller `C` may select, got from `C`'s parameters.
pub trait SelectedLaw<C>: Controller + Sized {
    /// The law `c`'s parameters select if it is this one, else `None`.
    fn selected_by(c: &C) -> Option<Self>;
}

/// Calls `$callback! { .. }` with the list of every built-in controller. An entry reads
/// `Variant(CoreType, ConfigType) as PythonName => Law | .. { required: Type, ..; param:
/// Type = default, .. }`: the parameters without a default first, then after the `;` the
/// ones with a default. Defaults are single tokens (`0.5`, `None`, `1`, or a parenthesised
/// expression).
macro_rules! for_each_controller {
    ($callback:ident) => {
        $callback! {
            /// The paper's sliding-mode predictive controller, eqs. (6)-(14): sliding
            /// surface (6), prediction model (7), feedback correction (8)-(9) and the
            /// one-step receding-horizon law (13) (law (14) for `weight = 0`), clipped to
            /// the input bounds and, with `du_max`/`du_min`, to the rate limits; with
            /// `horizon = N > 1`, the N-step law planned under the limits (the laws with the
            /// rate and the horizon run as [`SmpcRate`] and [`SmpcHorizon`]).
            Smpc(Smpc, SmpcConfig) as SMPC => SmpcPaper | SmpcRate | SmpcHorizon {
                /// `Lambda = [lambda_1 ... lambda_{r-1}]` of the sliding surface (6);
                /// `H(z)` of eq. (3) must be Schur.
                lam: Vec<f64>;
                /// Reaching rate `gamma` of the prediction model (7), in (-1, 1).
                gamma: f64 = 0.5,
                /// Feedback-correction rate `sigma` of (8), in [0, 1).
                sigma: f64 = 0.5,
                /// Input weight `lambda >= 0` of the cost (11).
                weight: f64 = 0.0,
                /// Lower input bound (`None`: open).
                u_min: Option<f64> = None,
                /// Upper input bound (`None`: open).
                u_max: Option<f64> = None,
                /// Rate limit: `u(k) - u(k-1) <= du_max` per sample (`None`: open).
                du_max: Option<f64> = None,
                /// Rate limit: `u(k) - u(k-1) >= du_min` per sample (`None`: `-du_max`).
                du_min: Option<f64> = None,
                /// The input `u(-1)` before the first sample, for the rate limits.
                u_prev0: f64 = 0.0,
                /// Steps `N` planned at every sample (1: the paper's one-step law; more:
                /// the horizon law of docs/theory.md, Section 11), at most 256.
                horizon: i64 = 1,
                /// Weight `rho >= 0` of the input steps `(u(k) - u(k-1))^2` in the cost (12').
                rate_weight: f64 = 0.0,
                /// Gain `kappa` in [0, 2) of the disturbance estimate (offset-free tracking,
                /// docs/theory.md, Section 14); 0: the paper's law.
                integral_gain: f64 = 0.0,
            }
            /// Discrete SMC with Gao's reaching law `s(k+1) = (1 - q ts) s(k) - eps ts
            /// sgn(s(k))` by equivalent control on the same surface and model as SMPC;
            /// with a boundary layer `phi`, `sgn(s)` becomes `sat(s / phi)` (the Python
            /// class `BoundaryLayerSMC` is this with `phi` required); clipped to the input
            /// bounds and the rate limits like SMPC.
            ReachingLaw(ReachingLawSmc, ReachingLawConfig) as ReachingLawSMC => ReachingLawSmc {
                /// `Lambda = [lambda_1 ... lambda_{r-1}]` of the sliding surface (6).
                lam: Vec<f64>,
                /// Exponential reaching rate `q > 0` (with `1 - q ts > 0`).
                q: f64,
                /// Switching gain `eps >= 0`.
                eps: f64,
                /// Sampling period `ts > 0` of the reaching law.
                ts: f64;
                /// Lower input bound (`None`: open).
                u_min: Option<f64> = None,
                /// Upper input bound (`None`: open).
                u_max: Option<f64> = None,
                /// Boundary-layer width `phi > 0` (`None`: the pure `sgn` law).
                phi: Option<f64> = None,
                /// Rate limit: `u(k) - u(k-1) <= du_max` per sample (`None`: open).
                du_max: Option<f64> = None,
                /// Rate limit: `u(k) - u(k-1) >= du_min` per sample (`None`: `-du_max`).
                du_min: Option<f64> = None,
                /// The input `u(-1)` before the first sample, for the rate limits.
                u_prev0: f64 = 0.0,
            }
        }
    };
}
pub(crate) use for_each_controller;

/// Declares, from the registry, each controller's configuration struct,
/// [`BuiltinController`] and [`with_controller!`].
macro_rules! declare_controllers {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident($ty:ident, $config:ident) as $py:ident => $($law:ident)|+ {
            $( $(#[doc = $pdoc:literal])* $name:ident : $pty:ty ),* ;
            $( $(#[doc = $xdoc:literal])* $xname:ident : $xty:ty = $xdefault:tt ),* $(,)?
        }
    )+) => {
        $(
            #[doc = concat!("All the parameters of [`", stringify!($ty), "`] (Python: `smpc_rs.", stringify!($py), "`), as given to its constructor; [`", stringify!($config), "::new`] gives those with a default their default.")]
            #[derive(Debug, Clone, PartialEq)]
            pub struct $config {
                $( $(#[doc = $pdoc])* pub $name: $pty, )*
                $( $(#[doc = $xdoc])* pub $xname: $xty, )*
            }

            impl $config {
                /// Parameter names, in declaration order (the constructor's order).
                pub const NAMES: &'static [&'static str] =
                    &[$(stringify!($name),)* $(stringify!($xname),)*];

                /// The required parameters; the others at their defaults.
                pub fn new($($name: $pty),*) -> Self {
                    $config {
                        $($name,)*
                        $($xname: $xdefault,)*
                    }
                }

                /// Every parameter's name and value, in declaration order.
                pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
                    vec![
                        $((stringify!($name), ParamValue::from(self.$name.clone())),)*
                        $((stringify!($xname), ParamValue::from(self.$xname.clone())),)*
                    ]
                }
            }

            /// The law the controller's parameters select ([`SelectsLaw::law`]).
            impl From<$ty> for BuiltinController {
                fn from(c: $ty) -> Self {
                    c.law()
                }
            }
        )+

        /// Every built-in law, as one type: what a registered controller runs, its law
        /// decided when it is made ([`SelectsLaw`]). The engine is monomorphised for each
        /// (see `with_controller!`), so the enum never enters the step loop.
        #[derive(Debug, Clone, PartialEq)]
        pub enum BuiltinController {
            $($(
                #[doc = concat!("[`", stringify!($law), "`], a law of `smpc_rs.", stringify!($py), "`.")]
                $law(super::$law),
            )+)+
        }

        impl BuiltinController {
            /// The controllers' kinds: their Python class names.
            pub const KINDS: &'static [&'static str] = &[$(stringify!($py)),+];

            /// This controller's kind (its Python class name).
            pub fn kind(&self) -> &'static str {
                match self {
                    $($(BuiltinController::$law(_) => stringify!($py),)+)+
                }
            }

            /// The law's name (`SmpcPaper`, `SmpcHorizon`, ..).
            pub fn law_name(&self) -> &'static str {
                match self {
                    $($(BuiltinController::$law(_) => stringify!($law),)+)+
                }
            }

            /// Parameter names and values, in the constructor's order.
            pub fn params(&self) -> Vec<(&'static str, ParamValue)> {
                match self {
                    $($(BuiltinController::$law(c) => c.params().values(),)+)+
                }
            }
        }

        /// Runs `$body` with `$c` bound to the law inside `$any` (a
        /// `&BuiltinController`): the code in `$body` is compiled once per law.
        macro_rules! with_controller {
            ($any:expr, $c:ident => $body:expr) => {
                match $any {
                    $($($crate::control::BuiltinController::$law($c) => $body,)+)+
                }
            };
        }
        pub(crate) use with_controller;
    };
}

for_each_controller!(declare_controllers);

impl BuiltinController {
    /// The relative degree the controller is built for.
    pub fn r(&self) -> usize {
        with_controller!(self, c => c.r())
    }

    /// `kind(name=value, ...)`, the constructor call that rebuilds this controller.
    pub fn describe(&self) -> String {
        describe(self.kind(), &self.params())
    }
}

/// `kind(name=value, ...)` for a parameter list.
pub fn describe(kind: &str, params: &[(&str, ParamValue)]) -> String {
    let args: Vec<String> = params.iter().map(|(n, v)| format!("{n}={v}")).collect();
    format!("{kind}({})", args.join(", "))
}

/// Controllers the tests of the registry, the step API and `sim` share.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::{SelectedLaw, SmpcConfig};
    use crate::control::{Smpc, SmpcPaper};

    /// An SMPC for relative degree 2 with an upper input bound, the paper's law.
    pub(crate) fn smpc() -> Smpc {
        Smpc::new(SmpcConfig {
            sigma: 0.25,
            u_max: Some(0.6),
            ..SmpcConfig::new(vec![-0.5])
        })
        .unwrap()
    }

    /// The paper's law of `smpc` (which must select it).
    pub(crate) fn paper(smpc: &Smpc) -> SmpcPaper {
        SmpcPaper::selected_by(smpc).expect("no rate limits, rate weight or horizon")
    }

    /// [`smpc`] with rate limits, a rate weight or a horizon, and the name of the law
    /// each selects: the paper's without rate or horizon, the law on the input's rate
    /// with rate limits or a rate weight, the horizon law with `N > 1` (whatever the rate).
    pub(crate) fn selection_cases() -> Vec<(Smpc, &'static str)> {
        let with = |du_max: Option<f64>, rate_weight: f64, horizon: i64| {
            Smpc::new(SmpcConfig {
                du_max,
                rate_weight,
                horizon,
                ..smpc().params().clone()
            })
            .unwrap()
        };
        vec![
            (with(None, 0.0, 1), "SmpcPaper"),
            (with(Some(0.1), 0.0, 1), "SmpcRate"),
            (with(None, 0.5, 1), "SmpcRate"),
            (with(None, 0.0, 3), "SmpcHorizon"),
            (with(Some(0.1), 0.5, 3), "SmpcHorizon"),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::fixtures::{selection_cases, smpc};
    use super::*;
    use crate::control::{SmpcHorizon, SmpcPaper, SmpcRate};

    /// `*Config::new` takes the required parameters and gives every other its default,
    /// the Python constructor's (spelt out here field by field).
    #[test]
    fn config_new_gives_the_defaults() {
        let want = SmpcConfig {
            lam: vec![-0.5],
            gamma: 0.5,
            sigma: 0.5,
            weight: 0.0,
            u_min: None,
            u_max: None,
            du_max: None,
            du_min: None,
            u_prev0: 0.0,
            horizon: 1,
            rate_weight: 0.0,
            integral_gain: 0.0,
        };
        assert_eq!(SmpcConfig::new(vec![-0.5]), want);
        let want = ReachingLawConfig {
            lam: vec![-0.5],
            q: 2.0,
            eps: 0.01,
            ts: 0.1,
            u_min: None,
            u_max: None,
            phi: None,
            du_max: None,
            du_min: None,
            u_prev0: 0.0,
        };
        assert_eq!(ReachingLawConfig::new(vec![-0.5], 2.0, 0.01, 0.1), want);
    }

    /// The generated lists agree with each other and with the constructors' arguments.
    #[test]
    fn kinds_names_and_values_come_from_one_list() {
        assert_eq!(BuiltinController::KINDS, ["SMPC", "ReachingLawSMC"]);
        let c = BuiltinController::from(smpc());
        assert_eq!(c.kind(), "SMPC");
        assert_eq!(c.r(), 2);
        let names: Vec<&str> = c.params().iter().map(|(n, _)| *n).collect();
        assert_eq!(names, SmpcConfig::NAMES);
        assert_eq!(
            c.describe(),
            "SMPC(lam=[-0.5], gamma=0.5, sigma=0.25, weight=0.0, u_min=None, u_max=0.6, \
             du_max=None, du_min=None, u_prev0=0.0, horizon=1, rate_weight=0.0, \
             integral_gain=0.0)"
        );
        let rl = ReachingLawSmc::new(ReachingLawConfig {
            phi: Some(0.05),
            ..ReachingLawConfig::new(vec![-0.5], 2.0, 0.01, 0.1)
        })
        .unwrap();
        let c = BuiltinController::from(rl.clone());
        assert_eq!(c.kind(), "ReachingLawSMC");
        assert_eq!(c.params()[6], ("phi", ParamValue::Optional(Some(0.05))));
        assert_eq!(ReachingLawConfig::NAMES.len(), rl.params().values().len());
    }

    /// SMPC's parameters select one law ([`selection_cases`]): the one a
    /// [`BuiltinController`] runs, and the only one whose `selected_by` gives it.
    #[test]
    fn smpc_parameters_select_one_law() {
        for (c, want) in selection_cases() {
            let selected = [
                ("SmpcPaper", SmpcPaper::selected_by(&c).is_some()),
                ("SmpcRate", SmpcRate::selected_by(&c).is_some()),
                ("SmpcHorizon", SmpcHorizon::selected_by(&c).is_some()),
            ];
            let names: Vec<&str> = selected.iter().filter(|s| s.1).map(|s| s.0).collect();
            assert_eq!(names, [want], "{:?}", c.params());
            assert_eq!(BuiltinController::from(c).law_name(), want);
        }
    }

    /// The paper's law is had only from parameters that select it: not from an SMPC with
    /// rate limits, whose law is the one on the input's rate.
    #[test]
    fn the_paper_law_is_not_had_from_parameters_that_select_another() {
        let limited = Smpc::new(SmpcConfig {
            du_max: Some(0.1),
            ..smpc().params().clone()
        })
        .unwrap();
        assert!(SmpcPaper::selected_by(&limited).is_none());
        assert!(SmpcRate::selected_by(&limited).is_some());
        let law = BuiltinController::from(limited);
        assert_eq!((law.kind(), law.law_name()), ("SMPC", "SmpcRate"));
    }
}
