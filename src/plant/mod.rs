//! Plants in the normal form (1):
//! `x_i(k+1) = x_{i+1}(k)` for `i < r`,
//! `x_r(k+1) = f(xi, eta) + g(xi, eta) u(k) + d_gain * d(k)`,
//! `eta(k+1) = p(xi, eta)`, `y = x_1`.
//!
//! A [`Plant`] supplies `f`, `g`, `p` and the gain with which the physical
//! disturbance `d(k)` enters the `x_r` equation. Models have named parameters
//! ([`NamedParams`]) so studies can perturb them by name.

mod callback;
mod expression;
mod internal_benchmark;
mod manipulator;
mod named_values;
mod non_minimum_phase;
mod ship;
mod state_space;

pub use callback::{CallbackPlant, PlantCallbacks, MAX_CALLBACK_DIM};
pub use expression::ExpressionPlant;
pub use internal_benchmark::InternalBenchmark;
pub use manipulator::Manipulator;
pub use non_minimum_phase::NonMinimumPhase;
pub use ship::ShipCourse;
pub use state_space::{Integration, StateSpaceEquations, StateSpacePlant, MAX_LETS, MAX_STATES};

use crate::error::{Error, Result};
use crate::lanes::Real;

/// A discrete-time SISO plant in the normal form (1), evaluated over `V`: one run
/// (`f64`) or a batch of runs in lock-step ([`crate::lanes::Lanes`]).
pub trait Plant<V: Real = f64> {
    /// Relative degree `r >= 1` (length of `xi`).
    fn r(&self) -> usize;
    /// Dimension `n - r >= 0` of the internal state `eta`.
    fn eta_dim(&self) -> usize;
    /// The known drift `f(xi, eta)` and input gain `g(xi, eta)` of the `x_r` equation (1).
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V);
    /// `false` for every plant type whose `x_r` equation is always affine in the input, so
    /// that the laws' test of [`Plant::linearised`] vanishes at compile time for those.
    const MAY_LINEARISE: bool = false;
    /// `true` for a model whose `x_r` equation is not affine in the input: its `f`, `g`
    /// are those of the equation linearised at an input ([`Plant::drift_gain_at`]), and
    /// the law iterates the linearisation (docs/theory.md, Section 12.6).
    fn linearised(&self) -> bool {
        false
    }
    /// `f`, `g` of the `x_r` equation linearised at the input `at`
    /// (`x_r(k+1) = f + g u + O((u - at)^2)`); [`Plant::drift_gain`] for a model affine
    /// in the input.
    #[inline(always)]
    fn drift_gain_at(&self, xi: &[V], eta: &[V], at: V) -> (V, V) {
        let _ = at;
        self.drift_gain(xi, eta)
    }
    /// The internal dynamics `eta(k+1) = p(xi, eta)` (1), written into `eta_next`.
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]);
    /// The gain with which the physical disturbance `d(k)` enters `x_r(k+1)`.
    fn disturbance_gain(&self) -> V;
    /// `true` if `g` does not depend on `xi` or `eta` (then a law may compute what it
    /// needs of `g` once per run instead of every step).
    fn gain_is_constant(&self) -> bool {
        false
    }
    /// `true` if the plant evaluates its lanes one run at a time through calls out of
    /// the engine ([`CallbackPlant`]), so that evaluating a run that has stopped costs a
    /// call and may fail: the step loop then tells it which runs are live
    /// ([`Plant::set_live`]) and tests each state before the controller's model is
    /// evaluated at it.
    fn evaluates_per_run(&self) -> bool {
        false
    }
    /// Which lanes are still running (`live[l]` for lane `l`). A plant that
    /// [`evaluates_per_run`](Plant::evaluates_per_run) evaluates only those from now on
    /// (the other lanes' values are NaN); the others ignore it.
    fn set_live(&self, live: &[bool]) {
        let _ = live;
    }
    /// `false` for every plant type that never [`advances_itself`](Plant::advances_itself),
    /// so that the engine's test of it vanishes at compile time for those.
    const MAY_ADVANCE_ITSELF: bool = false;
    /// `true` for a plant in its own coordinates ([`StateSpacePlant`]): the engine's `eta`
    /// is then the plant's state `x`, `xi` its normal-form coordinates `xi(x)`
    /// ([`Plant::coordinates`]), and [`Plant::advance`] moves both over a sample in place
    /// of the normal form's shift (the true plant's, and a horizon law's model's in its
    /// rollout, docs/theory.md, Section 11.5).
    fn advances_itself(&self) -> bool {
        false
    }
    /// The normal-form coordinates `xi(x)` of a plant that
    /// [`advances_itself`](Plant::advances_itself), written into `xi`; others leave `xi` as it is.
    fn coordinates(&self, x: &[V], xi: &mut [V]) {
        let _ = (x, xi);
    }
    /// The length of the scratch [`Plant::advance`] needs (allocated by its caller once).
    fn scratch_len(&self) -> usize {
        self.eta_dim()
    }
    /// One sample of a plant that [`advances_itself`](Plant::advances_itself): `x` becomes
    /// `x(k+1)` under `u(k)` and `d(k)`, `xi` becomes `xi(x(k+1))`; `scratch` has
    /// [`Plant::scratch_len`] entries. Never called for other plants (the engine shifts
    /// their chain).
    fn advance(&self, xi: &mut [V], x: &mut [V], scratch: &mut [V], u: V, d: V) {
        let _ = (xi, x, scratch, u, d);
    }
}

/// The sizes of a model that a law's buffers depend on: its `eta`, and the scratch of
/// [`Plant::advance`] for a plant that [advances itself](Plant::advances_itself) (whose
/// state a horizon law then rolls forward by its own map, docs/theory.md, Section 11.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModelSize {
    /// [`Plant::eta_dim`].
    pub eta_dim: usize,
    /// [`Plant::scratch_len`] if the plant advances itself, else `None`.
    pub advance_scratch: Option<usize>,
}

impl ModelSize {
    /// The sizes of `model`.
    pub fn of<V: Real, P: Plant<V>>(model: &P) -> Self {
        ModelSize {
            eta_dim: model.eta_dim(),
            advance_scratch: (P::MAY_ADVANCE_ITSELF && model.advances_itself())
                .then(|| model.scratch_len()),
        }
    }
}

/// One parameter of a built-in model, as its struct declares it (`named_params!`): what
/// the bindings build the Python class's signature and `Parameters` section from, so
/// that its name and default are written once, here in the core.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// The parameter's name (its field's).
    pub name: &'static str,
    /// Its value in the model's `Default`.
    pub default: f64,
    /// Its field's doc comment (what it is, its unit), a line per `///` line as rustdoc
    /// has them (each with its leading space).
    pub doc: &'static str,
}

/// Named, validated model parameters (perturbed by name in robustness studies).
pub trait NamedParams: Sized + Clone {
    /// The model's name, as users see it.
    const KIND: &'static str;
    /// The parameters (name, default, doc), in declaration order.
    const PARAMS: &'static [ParamSpec];
    /// Parameter values, in the order of [`NamedParams::PARAMS`].
    fn values(&self) -> Vec<f64>;
    /// Sets one parameter without validation; `false` if there is no such name.
    fn set(&mut self, name: &str, value: f64) -> bool;
    /// Checks every parameter's range.
    fn validate(&self) -> Result<()>;

    /// Parameter names, in declaration order.
    fn names() -> Vec<&'static str> {
        Self::PARAMS.iter().map(|p| p.name).collect()
    }

    /// A copy with the given parameters changed, validated.
    fn with_params(&self, changes: &[(&str, f64)]) -> Result<Self> {
        let mut out = self.clone();
        for &(name, value) in changes {
            if !out.set(name, value) {
                return Err(Error::UnknownParameter {
                    plant: Self::KIND.to_owned(),
                    name: name.to_owned(),
                    allowed: Self::names().join(", "),
                });
            }
        }
        out.validate()?;
        Ok(out)
    }
}

/// Declares a built-in model's struct of named parameters from one list in which each
/// parameter is written once, with its doc comment and its default: the struct (over
/// any number type, `f64` by default; its kind is its name), its `Default`,
/// [`NamedParams`] (whose [`NamedParams::PARAMS`] the Python classes are built from) and
/// `map_values`, which builds the model over any number type from its own parameters
/// (per-lane parameters for batched runs). `validate` checks a value of the struct.
macro_rules! named_params {
    (
        $(#[$meta:meta])*
        pub struct $ty:ident {
            $( $(#[doc = $doc:literal])+ $field:ident = $default:literal ),+ $(,)?
        }
        validate = $validate:expr $(,)?
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $ty<V = f64> {
            $( $(#[doc = $doc])+ pub $field: V, )+
        }
        impl Default for $ty {
            /// The defaults of [`NamedParams::PARAMS`](crate::plant::NamedParams::PARAMS).
            fn default() -> Self {
                $ty { $($field: $default),+ }
            }
        }
        impl $ty {
            /// The model over `V` with parameter `j` (in declaration order) set to
            /// `value(j, nominal_j)`: a value for every field, so it always fits.
            pub fn map_values<V>(&self, mut value: impl FnMut(usize, f64) -> V) -> $ty<V> {
                let mut j = 0;
                let mut next = |nominal: f64| {
                    j += 1;
                    value(j - 1, nominal)
                };
                // Fields are evaluated in the order written, which is declaration order.
                $ty { $($field: next(self.$field)),+ }
            }
        }
        impl $crate::plant::NamedParams for $ty {
            const KIND: &'static str = stringify!($ty);
            const PARAMS: &'static [$crate::plant::ParamSpec] = &[$(
                $crate::plant::ParamSpec {
                    name: stringify!($field),
                    default: $default,
                    doc: concat!($($doc, "\n"),+),
                }
            ),+];
            fn values(&self) -> Vec<f64> {
                vec![$(self.$field),+]
            }
            fn set(&mut self, name: &str, value: f64) -> bool {
                match name {
                    $(stringify!($field) => { self.$field = value; true })+
                    _ => false,
                }
            }
            fn validate(&self) -> $crate::error::Result<()> {
                let check: fn(&$ty) -> $crate::error::Result<()> = $validate;
                check(self)
            }
        }
    };
}
pub(crate) use named_params;

/// Checks `value > 0` and finite, naming it as `Kind.name`.
pub(crate) fn positive(kind: &str, name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::out_of_range(
            &format!("{kind}.{name}"),
            "a finite number > 0",
            value,
        ))
    }
}

/// Checks that `count` values were given for the parameters `names` of plant `kind`.
pub(crate) fn check_count<S: AsRef<str>>(kind: &str, names: &[S], count: usize) -> Result<()> {
    if count == names.len() {
        return Ok(());
    }
    let names: Vec<&str> = names.iter().map(AsRef::as_ref).collect();
    Err(Error::Mismatch(format!(
        "parameter values must be one per parameter of {kind} ({}): {} expected, got {count}",
        if names.is_empty() {
            "none".to_owned()
        } else {
            names.join(", ")
        },
        names.len(),
    )))
}

/// `value(j, values[j])` for every `j`: a plant's parameters over another number type.
pub(crate) fn mapped<V>(values: &[f64], mut value: impl FnMut(usize, f64) -> V) -> Vec<V> {
    values
        .iter()
        .enumerate()
        .map(|(j, &v)| value(j, v))
        .collect()
}

/// `values` (of the parameters `names`, in order) with the named `changes` applied; an
/// `UnknownParameter` error naming plant `kind` for a name it does not have.
pub(crate) fn changed_values(
    kind: &str,
    names: &[String],
    values: &[f64],
    changes: &[(&str, f64)],
) -> Result<Vec<f64>> {
    let mut out = values.to_vec();
    for &(name, value) in changes {
        let j = names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| Error::UnknownParameter {
                plant: kind.to_owned(),
                name: name.to_owned(),
                allowed: names.join(", "),
            })?;
        out[j] = value;
    }
    Ok(out)
}

/// Checks that `value` is finite, naming it as `Kind.name`.
pub(crate) fn finite_param(kind: &str, name: &str, value: f64) -> Result<()> {
    // The name is formatted only for the error: engines validate every run's draw.
    if value.is_finite() {
        Ok(())
    } else {
        crate::error::finite(&format!("{kind}.{name}"), value).map(|_| ())
    }
}

/// Declares [`BuiltinPlant`], one variant per model plus `Expression`, and everything
/// that must list every model (construction by kind name, per-kind dispatch), once.
macro_rules! builtin_plants {
    ($($model:ident),+ $(,)?) => {
        /// The plants the engine runs, as one type: the built-in models, user-defined
        /// expression plants and callback plants. Over `f64` it is one plant with
        /// validated named parameters; over lanes, a batch of plants of one kind with
        /// per-run parameters.
        #[derive(Debug, Clone, PartialEq)]
        pub enum BuiltinPlant<V = f64> {
            $(
                /// A built-in model (the variant's name is its kind).
                $model($model<V>),
            )+
            /// A plant given by expression strings (kind `"Expression"`).
            Expression(ExpressionPlant<V>),
            /// A plant given by host-language callbacks (kind `"PythonPlant"`).
            Callback(CallbackPlant<V>),
            /// A plant given by state-space equations (kind `"StateSpace"`).
            StateSpace(StateSpacePlant<V>),
        }

        /// Dispatches a method call to the wrapped model.
        macro_rules! dispatch {
            ($self:ident, $m:ident => $e:expr) => {
                match $self {
                    $(BuiltinPlant::$model($m) => $e,)+
                    BuiltinPlant::Expression($m) => $e,
                    BuiltinPlant::Callback($m) => $e,
                    BuiltinPlant::StateSpace($m) => $e,
                }
            };
        }

        impl BuiltinPlant {
            /// The built-in kinds [`BuiltinPlant::new`] accepts.
            pub const KINDS: &'static [&'static str] = &[$($model::KIND),+];

            /// Each built-in kind with its parameters (name, default, doc), in the order of
            /// [`BuiltinPlant::KINDS`]: what the bindings build the Python classes from.
            pub const MODELS: &'static [(&'static str, &'static [ParamSpec])] =
                &[$(($model::KIND, $model::PARAMS)),+];

            /// The built-in plant `kind` with its default parameters changed by `params`.
            pub fn new(kind: &str, params: &[(&str, f64)]) -> Result<Self> {
                let plant = match kind {
                    $($model::KIND => BuiltinPlant::$model($model::default()),)+
                    _ => {
                        return Err(Error::UnknownPlant {
                            kind: kind.to_owned(),
                            allowed: Self::KINDS.join(", "),
                        })
                    }
                };
                plant.with_params(params)
            }

            /// The model's name (`"ShipCourse"`, ..., `"Expression"`, `"PythonPlant"`).
            pub fn kind(&self) -> &'static str {
                match self {
                    $(BuiltinPlant::$model(_) => $model::KIND,)+
                    BuiltinPlant::Expression(_) => "Expression",
                    BuiltinPlant::Callback(_) => "PythonPlant",
                    BuiltinPlant::StateSpace(_) => "StateSpace",
                }
            }

            /// Parameter names, in declaration order.
            pub fn param_names(&self) -> Vec<&str> {
                match self {
                    $(BuiltinPlant::$model(_) => $model::names(),)+
                    BuiltinPlant::Expression(p) => p.param_names(),
                    BuiltinPlant::Callback(p) => p.param_names(),
                    BuiltinPlant::StateSpace(p) => p.param_names(),
                }
            }

            /// Parameter values, in the order of [`BuiltinPlant::param_names`].
            pub fn param_values(&self) -> Vec<f64> {
                match self {
                    $(BuiltinPlant::$model(p) => p.values(),)+
                    BuiltinPlant::Expression(p) => p.param_values(),
                    BuiltinPlant::Callback(p) => p.param_values(),
                    BuiltinPlant::StateSpace(p) => p.param_values(),
                }
            }

            /// The sampling period the time metrics (`settling_time`, `iae`) are in: a
            /// state-space plant's `ts`, else the parameter `ts` if the plant has one, else 1
            /// (times in steps).
            pub fn sample_time(&self) -> f64 {
                if let BuiltinPlant::StateSpace(p) = self {
                    return p.equations().ts;
                }
                let names = self.param_names();
                names
                    .iter()
                    .position(|n| *n == "ts")
                    .map_or(1.0, |j| self.param_values()[j])
            }

            /// This plant over `V` with parameter `j` (in the order of
            /// [`BuiltinPlant::param_names`]) set to `value(j, nominal_j)`: e.g.
            /// `|_, v| Lanes::splat(v)`, or one drawn value per lane. The plant enumerates
            /// its parameters, so each gets exactly one value. Not validated: see
            /// [`BuiltinPlant::validate_values`].
            pub fn map_values<V: Real>(&self, value: impl FnMut(usize, f64) -> V) -> BuiltinPlant<V> {
                match self {
                    $(BuiltinPlant::$model(p) => BuiltinPlant::$model(p.map_values(value)),)+
                    BuiltinPlant::Expression(p) => BuiltinPlant::Expression(p.map_values(value)),
                    BuiltinPlant::Callback(p) => BuiltinPlant::Callback(p.map_values(value)),
                    BuiltinPlant::StateSpace(p) => BuiltinPlant::StateSpace(p.map_values(value)),
                }
            }

            /// Validates a full set of parameter values (one per parameter, in declaration
            /// order) for this kind; a `Mismatch` error if the count is wrong.
            pub fn validate_values(&self, values: &[f64]) -> Result<()> {
                match self {
                    $(BuiltinPlant::$model(p) => {
                        check_count($model::KIND, &$model::names(), values.len())?;
                        p.map_values(|j, _| values[j]).validate()
                    })+
                    BuiltinPlant::Expression(p) => p.validate_values(values),
                    BuiltinPlant::Callback(p) => p.validate_values(values),
                    BuiltinPlant::StateSpace(p) => p.validate_values(values),
                }
            }

            /// A copy with the given parameters changed, validated.
            pub fn with_params(&self, changes: &[(&str, f64)]) -> Result<Self> {
                Ok(match self {
                    $(BuiltinPlant::$model(p) => BuiltinPlant::$model(p.with_params(changes)?),)+
                    BuiltinPlant::Expression(p) => BuiltinPlant::Expression(p.with_params(changes)?),
                    BuiltinPlant::Callback(p) => BuiltinPlant::Callback(p.with_params(changes)?),
                    BuiltinPlant::StateSpace(p) => BuiltinPlant::StateSpace(p.with_params(changes)?),
                })
            }
        }
    };
}

builtin_plants!(ShipCourse, Manipulator, InternalBenchmark, NonMinimumPhase);

impl<V: Real> Plant<V> for BuiltinPlant<V> {
    fn r(&self) -> usize {
        dispatch!(self, p => Plant::<V>::r(p))
    }
    fn eta_dim(&self) -> usize {
        dispatch!(self, p => Plant::<V>::eta_dim(p))
    }
    #[inline(always)]
    fn drift_gain(&self, xi: &[V], eta: &[V]) -> (V, V) {
        dispatch!(self, p => p.drift_gain(xi, eta))
    }
    #[inline(always)]
    fn internal(&self, xi: &[V], eta: &[V], eta_next: &mut [V]) {
        dispatch!(self, p => p.internal(xi, eta, eta_next))
    }
    #[inline(always)]
    fn disturbance_gain(&self) -> V {
        dispatch!(self, p => p.disturbance_gain())
    }
    fn gain_is_constant(&self) -> bool {
        dispatch!(self, p => Plant::<V>::gain_is_constant(p))
    }
    const MAY_LINEARISE: bool = true;
    fn linearised(&self) -> bool {
        matches!(self, BuiltinPlant::StateSpace(p) if Plant::<V>::linearised(p))
    }
    #[inline(always)]
    fn drift_gain_at(&self, xi: &[V], eta: &[V], at: V) -> (V, V) {
        dispatch!(self, p => p.drift_gain_at(xi, eta, at))
    }
    fn evaluates_per_run(&self) -> bool {
        dispatch!(self, p => Plant::<V>::evaluates_per_run(p))
    }
    fn set_live(&self, live: &[bool]) {
        dispatch!(self, p => Plant::<V>::set_live(p, live))
    }
    const MAY_ADVANCE_ITSELF: bool = true;
    fn advances_itself(&self) -> bool {
        matches!(self, BuiltinPlant::StateSpace(_))
    }
    fn scratch_len(&self) -> usize {
        dispatch!(self, p => Plant::<V>::scratch_len(p))
    }
    #[inline(always)]
    fn coordinates(&self, x: &[V], xi: &mut [V]) {
        if let BuiltinPlant::StateSpace(p) = self {
            p.coordinates(x, xi);
        }
    }
    #[inline(always)]
    fn advance(&self, xi: &mut [V], x: &mut [V], scratch: &mut [V], u: V, d: V) {
        if let BuiltinPlant::StateSpace(p) = self {
            p.advance(xi, x, scratch, u, d);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_params_changes_by_name_and_validates() {
        let ship = BuiltinPlant::new("ShipCourse", &[("K", 0.07)]).unwrap();
        assert_eq!(ship.param_names(), &["ts", "T", "K", "alpha"]);
        assert_eq!(ship.param_values(), vec![0.1, 114.64, 0.07, 30.0]);
        let err = ship.with_params(&[("Q", 1.0)]).unwrap_err();
        assert!(err.to_string().contains("no parameter \"Q\""), "{err}");
        let err = ship.with_params(&[("T", -1.0)]).unwrap_err();
        assert!(
            err.to_string()
                .contains("ShipCourse.T must be a finite number > 0"),
            "{err}"
        );
        let err = BuiltinPlant::new("Boat", &[]).unwrap_err();
        assert!(
            err.to_string()
                .contains("ShipCourse, Manipulator, InternalBenchmark, NonMinimumPhase"),
            "{err}"
        );
    }

    #[test]
    fn a_wrong_number_of_values_is_an_error_and_map_values_fits_by_construction() {
        let ship = BuiltinPlant::new("ShipCourse", &[("K", 0.07)]).unwrap();
        for count in [0, 3, 5] {
            let err = ship.validate_values(&vec![1.0; count]).unwrap_err();
            assert_eq!(
                err,
                Error::Mismatch(format!(
                    "parameter values must be one per parameter of ShipCourse (ts, T, K, alpha): \
                     4 expected, got {count}"
                ))
            );
        }
        assert!(ship.validate_values(&[0.1, 114.64, 0.07, 30.0]).is_ok());
        let expr = BuiltinPlant::Expression(
            ExpressionPlant::new(
                1,
                0,
                "a*x1",
                "b",
                &[],
                "1",
                vec![("a".into(), 2.0), ("b".into(), 3.0)],
                &[],
            )
            .unwrap(),
        );
        let err = expr.validate_values(&[1.0]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "parameter values must be one per parameter of Expression (a, b): 2 expected, got 1"
        );
        let none = BuiltinPlant::Expression(
            ExpressionPlant::new(1, 0, "x1", "1", &[], "1", vec![], &[]).unwrap(),
        );
        assert_eq!(
            none.validate_values(&[1.0]).unwrap_err().to_string(),
            "parameter values must be one per parameter of Expression (none): 0 expected, got 1"
        );
        // Each parameter gets its own value, in declaration order, on every kind.
        for plant in [ship, expr] {
            let nominal = plant.param_values();
            let seen: Vec<(usize, f64)> = {
                let mut seen = Vec::new();
                let _ = plant.map_values(|j, v| {
                    seen.push((j, v));
                    v
                });
                seen
            };
            assert_eq!(
                seen,
                nominal.iter().copied().enumerate().collect::<Vec<_>>()
            );
            let doubled = plant.map_values(|_, v| 2.0 * v);
            let want: Vec<f64> = nominal.iter().map(|v| 2.0 * v).collect();
            assert_eq!(doubled.param_values(), want);
        }
    }
}
