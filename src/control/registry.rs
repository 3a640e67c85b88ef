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

use super::{Controller, ParamValue, ReachingLawSmc, Smpc};

/// Calls `$callback! { .. }` with the list of every built-in controller. An entry reads
/// `Variant(CoreType, ParamsType) as PythonName { param: Type = default, .. }`; a
/// parameter without a default is required. Defaults are single tokens (`0.5`, `None`,
/// or a parenthesised expression).
macro_rules! for_each_controller {
    ($callback:ident) => {
        $callback! {
            /// The paper's sliding-mode predictive controller, eqs. (6)-(14): sliding
            /// surface (6), prediction model (7), feedback correction (8)-(9) and the
            /// one-step receding-horizon law (13) (law (14) for `weight = 0`), clipped to
            /// the input bounds.
            Smpc(Smpc, SmpcParams) as SMPC {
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
                u_max: Option<f64> = None,
            }
            /// Discrete SMC with Gao's reaching law `s(k+1) = (1 - q ts) s(k) - eps ts
            /// sgn(s(k))` by equivalent control on the same surface and model as SMPC;
            /// with a boundary layer `phi`, `sgn(s)` becomes `sat(s / phi)` (the Python
            /// class `BoundaryLayerSMC` is this with `phi` required).
            ReachingLaw(ReachingLawSmc, ReachingLawParams) as ReachingLawSMC {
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
                phi: Option<f64> = None,
            }
        }
    };
}
#[cfg_attr(not(feature = "python"), allow(unused_imports))]
pub(crate) use for_each_controller;

/// Declares, from the registry, each controller's parameter struct,
/// [`BuiltinController`] and [`with_controller!`].
macro_rules! declare_controllers {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident($ty:ident, $params:ident) as $py:ident {
            $( $(#[doc = $pdoc:literal])* $name:ident : $pty:ty $(= $default:tt)? ),* $(,)?
        }
    )+) => {
        $(
            #[doc = concat!("The parameters of [`", stringify!($ty), "`] (Python: `smpc_rs.", stringify!($py), "`), as given to its constructor.")]
            #[derive(Debug, Clone, PartialEq)]
            pub struct $params {
                $( $(#[doc = $pdoc])* pub $name: $pty, )*
            }

            impl $params {
                /// Parameter names, in declaration order (the constructor's order).
                pub const NAMES: &'static [&'static str] = &[$(stringify!($name)),*];

                /// Every parameter's name and value, in declaration order.
                pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
                    vec![$((stringify!($name), ParamValue::from(self.$name.clone()))),*]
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

        /// A [`BoundLaw`](super::BoundLaw) of any built-in controller (the step API).
        #[derive(Debug, Clone)]
        pub enum BuiltinLaw {
            $( $(#[doc = $doc])* $variant(super::BoundLaw<$ty>), )+
        }

        impl BuiltinLaw {
            /// `controller` bound to `model` for `lanes` loops (see [`BoundLaw::new`](super::BoundLaw::new)).
            pub fn new(
                controller: BuiltinController,
                model: crate::plant::BuiltinPlant,
                lanes: usize,
            ) -> crate::error::Result<Self> {
                Ok(match controller {
                    $(BuiltinController::$variant(c) => {
                        BuiltinLaw::$variant(super::BoundLaw::new(c, model, lanes)?)
                    })+
                })
            }
        }

        /// Runs `$body` with `$l` bound to the concrete bound law inside `$law` (a
        /// `&BuiltinLaw` or `&mut BuiltinLaw`).
        macro_rules! with_law {
            ($law:expr, $l:ident => $body:expr) => {
                match $law {
                    $($crate::control::BuiltinLaw::$variant($l) => $body,)+
                }
            };
        }
        pub(crate) use with_law;

        /// Runs `$body` with `$c` bound to the concrete controller inside `$any` (a
        /// `&BuiltinController`): the code in `$body` is compiled once per controller.
        macro_rules! with_controller {
            ($any:expr, $c:ident => $body:expr) => {
                match $any {
                    $($crate::control::BuiltinController::$variant($c) => $body,)+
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

#[cfg(test)]
mod tests {
    use super::*;

    fn smpc() -> Smpc {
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

    /// The generated lists agree with each other and with the constructors' arguments.
    #[test]
    fn kinds_names_and_values_come_from_one_list() {
        assert_eq!(BuiltinController::KINDS, ["SMPC", "ReachingLawSMC"]);
        let c = BuiltinController::from(smpc());
        assert_eq!(c.kind(), "SMPC");
        assert_eq!(c.r(), 2);
        let names: Vec<&str> = c.params().iter().map(|(n, _)| *n).collect();
        assert_eq!(names, SmpcParams::NAMES);
        assert_eq!(
            c.describe(),
            "SMPC(lam=[-0.5], gamma=0.5, sigma=0.25, weight=0.0, u_min=None, u_max=0.6)"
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
        assert_eq!(
            c.params().last(),
            Some(&("phi", ParamValue::Optional(Some(0.05))))
        );
        assert_eq!(ReachingLawParams::NAMES.len(), rl.params().values().len());
    }
}
