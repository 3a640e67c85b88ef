//! The controller classes, generated from the core's registry
//! ([`crate::control::registry`]): for each controller a Python class with the
//! constructor (its parameters and defaults, each converted by [`super::args`]), a
//! getter per parameter, `r`, `params`,
//! `surface_roots`, `__repr__` and pickling; and [`AnyController`], the conversion of any
//! of them to the core's [`BuiltinController`].

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use super::args::Arg;
use crate::control::registry::for_each_controller;
use crate::control::{BuiltinController, Controller, ParamValue};

/// A parameter list as the Python dict `{name: value}` (the constructor's keywords).
fn params_dict<'py>(
    py: Python<'py>,
    params: &[(&'static str, ParamValue)],
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (name, value) in params {
        match value {
            ParamValue::Real(v) => dict.set_item(name, v)?,
            ParamValue::Reals(v) => dict.set_item(name, v)?,
            ParamValue::Optional(v) => dict.set_item(name, v)?,
            ParamValue::Integer(v) => dict.set_item(name, v)?,
        }
    }
    Ok(dict)
}

/// `(smpc_rs._pickle.rebuild, (cls, kwargs))`: rebuilds `cls(**kwargs)` on unpickling,
/// for the controller classes and their Python subclasses alike.
fn reduce_by_kwargs<'py>(
    slf: &Bound<'py, PyAny>,
    params: &[(&'static str, ParamValue)],
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
    let py = slf.py();
    let rebuild = py.import("smpc_rs._pickle")?.getattr("rebuild")?;
    let args = PyTuple::new(
        py,
        [
            slf.get_type().into_any(),
            params_dict(py, params)?.into_any(),
        ],
    )?;
    Ok((rebuild, args))
}

/// `Name(param=value, ...)` with the Python class's own name (subclasses included).
fn repr(slf: &Bound<'_, PyAny>, params: &[(&'static str, ParamValue)]) -> PyResult<String> {
    let name = slf.get_type().name()?;
    Ok(crate::control::registry::describe(
        &name.to_string(),
        params,
    ))
}

/// Declares the Python class of every registered controller and [`AnyController`].
macro_rules! python_controllers {
    ($(
        $(#[doc = $doc:literal])*
        $variant:ident($ty:ident, $config:ident) as $py:ident => $($law:ident)|+ {
            $( $(#[doc = $pdoc:literal])* $name:ident : $pty:ty ),* ;
            $( $(#[doc = $xdoc:literal])* $xname:ident : $xty:ty = $xdefault:tt ),* $(,)?
        }
    )+) => {
        $(
            /// The constructor's conversion of each parameter, named as the parameter (by the
            /// rules of [`super::args`]: a bool or a string is no number).
            #[allow(non_snake_case)]
            mod $variant {
                use super::*;
                $(
                    pub(super) fn $name(ob: &Bound<'_, PyAny>) -> PyResult<$pty> {
                        <$pty as Arg>::from_arg(stringify!($name), ob)
                    }
                )*
                $(
                    pub(super) fn $xname(ob: &Bound<'_, PyAny>) -> PyResult<$xty> {
                        <$xty as Arg>::from_arg(stringify!($xname), ob)
                    }
                )*
            }

            $(#[doc = $doc])*
            #[pyclass(module = "smpc_rs", frozen, subclass)]
            #[allow(clippy::upper_case_acronyms)]
            pub struct $py {
                inner: crate::control::$ty,
            }

            #[pymethods]
            impl $py {
                #[new]
                #[pyo3(signature = ($($name,)* $($xname = $xdefault,)*))]
                #[allow(clippy::too_many_arguments)]
                fn new(
                    $(#[pyo3(from_py_with = $variant::$name)] $name: $pty,)*
                    $(#[pyo3(from_py_with = $variant::$xname)] $xname: $xty,)*
                ) -> PyResult<Self> {
                    let params = crate::control::$config { $($name,)* $($xname,)* };
                    Ok($py { inner: crate::control::$ty::new(params)? })
                }

                $(
                    $(#[doc = $pdoc])*
                    #[getter]
                    fn $name(&self) -> $pty {
                        self.inner.params().$name.clone()
                    }
                )*
                $(
                    $(#[doc = $xdoc])*
                    #[getter]
                    fn $xname(&self) -> $xty {
                        self.inner.params().$xname.clone()
                    }
                )*

                /// The relative degree this controller is built for (`len(lam) + 1`).
                #[getter]
                fn r(&self) -> usize {
                    self.inner.r()
                }

                /// Roots of `H(z)` of the sliding surface, eq. (3), as `(re, im)` pairs
                /// (all inside the unit circle): the eigenvalues of its companion matrix,
                /// `O(len(lam)^3)` work, milliseconds up to `len(lam) = 64` and seconds
                /// at the longest `lam` (1024). Computed on a thread of its own without the
                /// GIL, so other Python threads run meanwhile and Ctrl-C is answered at once.
                fn surface_roots(&self, py: Python<'_>) -> PyResult<Vec<(f64, f64)>> {
                    let surface = self.inner.surface().clone();
                    let roots = super::signals::interruptible(py, move || surface.roots())??;
                    Ok(roots.iter().map(|z| (z.re, z.im)).collect())
                }

                /// This controller bound to its nominal `model` (any `smpc_rs.models` plant)
                /// for your own loop: a `BoundLaw` stepped one sample at a time, or with
                /// `batch=n` a `BatchLaw` of `n` loops in lock-step. With `estimator` (an
                /// `smpc_rs.estimation.EKF` on the model) `step` takes the measured output and
                /// the law runs on the filter's estimate (docs/theory.md, section 16).
                #[pyo3(signature = (model, batch = None, estimator = None))]
                fn bind<'py>(
                    slf: &Bound<'py, Self>,
                    model: &Bound<'py, PyAny>,
                    batch: Option<&Bound<'py, PyAny>>,
                    estimator: Option<&Bound<'py, PyAny>>,
                ) -> PyResult<Bound<'py, PyAny>> {
                    let core = slf.get().inner.clone().into();
                    super::step_api::bind(slf.as_any(), core, model, batch, estimator)
                }

                /// The constructor's arguments, by name (`type(c)(**c.params)` rebuilds `c`).
                #[getter]
                fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                    params_dict(py, &self.inner.params().values())
                }

                /// Pickling (for process pools and Dask): rebuild from the constructor's arguments.
                fn __reduce__<'py>(
                    slf: &Bound<'py, Self>,
                ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
                    reduce_by_kwargs(slf.as_any(), &slf.get().inner.params().values())
                }

                fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
                    repr(slf.as_any(), &slf.get().inner.params().values())
                }
            }
        )+

        /// Any registered controller object (or an instance of a Python subclass).
        #[derive(FromPyObject)]
        pub(super) enum AnyController<'py> {
            $($variant(PyRef<'py, $py>),)+
        }

        impl AnyController<'_> {
            /// The core controller (a copy of its parameters: the engine is then
            /// monomorphised for it by `with_controller!`).
            pub(super) fn builtin(&self) -> BuiltinController {
                match self {
                    $(AnyController::$variant(c) => c.inner.clone().into(),)+
                }
            }
        }

        /// Adds every controller class to the module.
        pub(super) fn add_classes(m: &Bound<'_, PyModule>) -> PyResult<()> {
            $(m.add_class::<$py>()?;)+
            Ok(())
        }
    };
}

for_each_controller!(python_controllers);
