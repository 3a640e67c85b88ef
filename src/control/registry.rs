//! The registry of built-in controllers: every controller's core type, its Python
//! class name and its parameters (name, type, default, doc), listed once in
//! `for_each_controller!`. The core builds from the list each controller's
//! parameter struct, [`BuiltinController`] and the dispatch to the engine
//! (`with_controller!`); the bindings build the Python classes from the same list
//! (constructor with its defaults, getters, `params`, `__repr__`, pickling).
//!
//! Adding a controller: write its file (the type, `new(params)` with the validation,
//! and its [`Controller`] implementation; see that trait's doc),
//! then add its entry below.
//!
//! An entry may end its head with `| Law | ..`: other controller types that the entry's
//! parameters can select ([`SelectedLaw`]; `SMPC(du_max=..)` selects [`SmpcRate`],
//! `SMPC(horizon=N)` [`SmpcHorizon`]), at most one for any parameters. They have no
//! Python class of their own: `with_controller!` and the step API's `BuiltinLaw`
//! (generated from the same list in `crate::step_api`) run the selected one in place of
//! the entry's type, compiled as an engine instance of its own, so that each
//! loop carries only its own law's memory and code.
//!
//! Each controller has two parameter structs: `*Params`, the parameters it had when it
//! was first released, and `*Config`, all of them (what the type is built from and
//! reports). A parameter added later goes after the `;` of its entry, with a default:
//! it joins `*Config` only, and `From<*Params>` fills it with that default, so struct
//! literals of `*Params` in users' code keep compiling and keep their meaning.

use super::{Controller, ParamValue, ReachingLawSmc, Smpc};
// The laws an entry selects, named in the docs (the code names them by path).
#[cfg(doc)]
use super::{SmpcHorizon, SmpcRate};

/// A law that a registered controller's parameters select instead of the controller's
/// own (an entry's `| Law` in `for_each_controller!`; see the module doc).
pub trait SelectedLaw<C>: Controller + Sized {
    /// The law `c`'s parameters select, or `None` when `c` runs as itself.
    fn selected_by(c: &C) -> Option<Self>;
}

/// Calls `$callback! { .. }` with the list of every built-in controller. An entry reads
/// `Variant(CoreType, ParamsType, ConfigType) as PythonName [| SelectedType ..] { param: Type =
/// default, ..; added: Type = default, .. }`; a parameter without a default is required,
/// the ones after `;` (added since the first release) all have one. Defaults are single tokens
/// (`0.5`, `None`, `1`, or a parenthesised expression).
macro_rules! for_each_controller {
    ($callback:ident) => {
        $callback! {
            /// The paper's sliding-mode predictive controller, eqs. (6)-(14): sliding
            /// surface (6), prediction model (7), feedback correction (8)-(9) and the
            /// one-step receding-horizon law (13) (law (14) for `weight = 0`), clipped to
            /// the input bounds and, with `du_max`/`du_min`, to the rate limits; with
            /// `horizon = N > 1`, the N-step law planned under the limits (the laws with the
            /// rate and the horizon run as [`SmpcRate`] and [`SmpcHorizon`]).
            Smpc(Smpc, SmpcParams, SmpcConfig) as SMPC | SmpcRate | SmpcHorizon {
                /// `Lambda = [lambda_1 ... lambda_{r-1}]` of the sliding surface (6);
                /// `H(z)` of eq. (3) must be Schur.
                lam: Vec<f64>,
                /// Reaching rate `gamma` of the prediction model (7), in (-1, 1).
                gamma: f64 = 0.5,
                /// Feedback-correction rate `sigma` of (8), in [0, 1).
                sigma: f64 = 0.5,
                /// Input weight `lambda >= 0` of the cost (11).
                weight: f64 = 0.0,
                /// Lower input bound (`None`: open).
                u_min: Option<f64> = None,
                /// Upper input bound (`None`: open).
                u_max: Option<f64> = None;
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
            ReachingLaw(ReachingLawSmc, ReachingLawParams, ReachingLawConfig) as ReachingLawSMC {
                /// `Lambda = [lambda_1 ... lambda_{r-1}]` of the sliding surface (6).
                lam: Vec<f64>,
                /// Exponential reaching rate `q > 0` (with `1 - q ts > 0`).
                q: f64,
                /// Switching gain `eps >= 0`.
                eps: f64,
                /// Sampling period `ts > 0` of the reaching law.
                ts: f64,
                /// Lower input bound (`None`: open).
                u_min: Option<f64> = None,
                /// Upper input bound (`None`: open).
                u_max: Option<f64> = None,
                /// Boundary-layer width `phi > 0` (`None`: the pure `sgn` law).
                phi: Option<f64> = None;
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

/// Declares, from the registry, each controller's parameter structs,
/// [`BuiltinController`] and [`with_controller!`].
macro_rules! declare_controllers {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident($ty:ident, $params:ident, $config:ident) as $py:ident $(| $alt:ident)* {
            $( $(#[doc = $pdoc:literal])* $name:ident : $pty:ty $(= $default:tt)? ),* ;
            $( $(#[doc = $xdoc:literal])* $xname:ident : $xty:ty = $xdefault:tt ),* $(,)?
        }
    )+) => {
        $(
            #[doc = concat!("The parameters [`", stringify!($ty), "`] was first released with (Python: `smpc_rs.", stringify!($py), "`); the ones added since take their defaults (see [`", stringify!($config), "`]).")]
            #[derive(Debug, Clone, PartialEq)]
            pub struct $params {
                $( $(#[doc = $pdoc])* pub $name: $pty, )*
            }

            #[doc = concat!("All the parameters of [`", stringify!($ty), "`] (Python: `smpc_rs.", stringify!($py), "`), as given to its constructor.")]
            #[derive(Debug, Clone, PartialEq)]
            pub struct $config {
                $( $(#[doc = $pdoc])* pub $name: $pty, )*
                $( $(#[doc = $xdoc])* pub $xname: $xty, )*
            }

            impl $config {
                /// Parameter names, in declaration order (the constructor's order).
                pub const NAMES: &'static [&'static str] =
                    &[$(stringify!($name),)* $(stringify!($xname),)*];

                /// Every parameter's name and value, in declaration order.
                pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
                    vec![
                        $((stringify!($name), ParamValue::from(self.$name.clone())),)*
                        $((stringify!($xname), ParamValue::from(self.$xname.clone())),)*
                    ]
                }
            }

            /// The parameters added since the first release take their defaults.
            impl From<$params> for $config {
                fn from(p: $params) -> Self {
                    $config {
                        $($name: p.$name,)*
                        $($xname: $xdefault,)*
                    }
                }
            }

            impl From<$ty> for BuiltinController {
                fn from(c: $ty) -> Self {
                    BuiltinController::$variant(c)
                }
            }
        )+

        /// Every built-in controller, as one type. The engine is monomorphised for each
        /// (see `with_controller!`), so the enum never enters the step loop.
        #[derive(Debug, Clone, PartialEq)]
        pub enum BuiltinController {
            $( $(#[doc = $doc])* $variant($ty), )+
        }

        impl BuiltinController {
            /// The controllers' kinds: their Python class names.
            pub const KINDS: &'static [&'static str] = &[$(stringify!($py)),+];

            /// This controller's kind (its Python class name).
            pub fn kind(&self) -> &'static str {
                match self {
                    $(BuiltinController::$variant(_) => stringify!($py),)+
                }
            }

            /// Parameter names and values, in the constructor's order.
            pub fn params(&self) -> Vec<(&'static str, ParamValue)> {
                match self {
                    $(BuiltinController::$variant(c) => c.params().values(),)+
                }
            }
        }

        /// Runs `$body` with `$c` bound to the concrete controller inside `$any` (a
        /// `&BuiltinController`), or to the law its parameters select: the code in
        /// `$body` is compiled once per controller and selected law.
        macro_rules! with_controller {
            ($any:expr, $c:ident => $body:expr) => {
                match $any {
                    $($crate::control::BuiltinController::$variant(c) => {
                        $(
                            if let Some(law) = <$crate::control::$alt as $crate::control::SelectedLaw<_>>::selected_by(c) {
                                let $c = &law;
                                $body
                            } else
                        )*
                        {
                            let $c = c;
                            $body
                        }
                    })+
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
    use super::{SmpcConfig, SmpcParams};
    use crate::control::Smpc;

    /// An SMPC for relative degree 2 with an upper input bound, the paper's law.
    pub(crate) fn smpc() -> Smpc {
        Smpc::new(SmpcParams {
            lam: vec![-0.5],
            gamma: 0.5,
            sigma: 0.25,
            weight: 0.0,
            u_min: None,
            u_max: Some(0.6),
        })
        .unwrap()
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
            (with(None, 0.0, 1), "Smpc"),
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
    use crate::control::{SmpcHorizon, SmpcRate};

    /// A `*Params` literal (the first release's parameters) builds the controller with the
    /// added parameters at their defaults.
    #[test]
    fn first_release_params_take_the_added_defaults() {
        let config = SmpcConfig::from(SmpcParams {
            lam: vec![-0.5],
            gamma: 0.5,
            sigma: 0.25,
            weight: 0.0,
            u_min: None,
            u_max: Some(0.6),
        });
        assert_eq!(&config, smpc().params());
        assert_eq!(
            (config.lam, config.sigma, config.u_max),
            (vec![-0.5], 0.25, Some(0.6))
        );
        assert_eq!(
            (config.du_max, config.du_min, config.u_prev0),
            (None, None, 0.0)
        );
        assert_eq!((config.horizon, config.rate_weight), (1, 0.0));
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
        let rl = ReachingLawSmc::new(ReachingLawParams {
            lam: vec![-0.5],
            q: 2.0,
            eps: 0.01,
            ts: 0.1,
            u_min: None,
            u_max: None,
            phi: Some(0.05),
        })
        .unwrap();
        let c = BuiltinController::from(rl.clone());
        assert_eq!(c.kind(), "ReachingLawSMC");
        assert_eq!(c.params()[6], ("phi", ParamValue::Optional(Some(0.05))));
        assert_eq!(ReachingLawConfig::NAMES.len(), rl.params().values().len());
    }

    /// SMPC's parameters select one law ([`selection_cases`]).
    #[test]
    fn smpc_parameters_select_one_law() {
        for (c, want) in selection_cases() {
            let rate = SmpcRate::selected_by(&c).is_some();
            let horizon = SmpcHorizon::selected_by(&c).is_some();
            let selected = match (rate, horizon) {
                (false, false) => "Smpc",
                (true, false) => "SmpcRate",
                (false, true) => "SmpcHorizon",
                (true, true) => "both",
            };
            assert_eq!(selected, want, "{:?}", c.params());
        }
    }

    /// `Smpc` runs only the paper's law: parameters that select another law make it refuse
    /// to start a run instead of silently dropping the rate limit.
    #[test]
    #[should_panic(expected = "Smpc runs the paper's law")]
    fn smpc_refuses_the_laws_it_selects() {
        let limited = Smpc::new(SmpcConfig {
            du_max: Some(0.1),
            ..smpc().params().clone()
        })
        .unwrap();
        let _ = limited.memory::<f64>();
    }
}
