"""The Python layer's argument checks, in one place.

Each function checks one argument: it returns it converted (``int``, ``float``, a
contiguous float64 array) or raises ``ArgumentTypeError`` for a wrong type and
``ParameterError`` for a value out of range, with the message
``"{name} must be {allowed}, got {value}"``. Checks that need the plant or the run
length (``lam`` against ``r``, ``transient < steps``) are the core's; the ones here
check values the Python layer computes with (a run count it splits into chunks) or that
no core function takes. A number or array passed through to the core as given is
checked there only (``src/python/args.rs``: ``simulate``'s scalars, ``monte_carlo``'s
seed, noise, threshold, cut-off and bands, the plants' parameter values, ``drift_gain``'s
and ``internal``'s vectors, ``EKF``'s ``x0``, ``d0`` and the vectors and numbers of its
methods), so that each rule is applied once; a value the Python layer keeps is converted
after the core's check.

The rules, shared with the core's side of the boundary (``src/python/args.rs``): a real
number is a Python or numpy float or integer (any ``numbers.Real``), never a ``bool``,
a string or a complex number; an array of them is a sequence or numpy array of a real
numeric dtype (any layout or byte order; a 0-d array is a number), never one of bools,
complex numbers, strings or other objects. A value is read as numpy reads it
(``numpy.asarray``): real numbers of another shape than wanted (a nested list, a number
for a vector) are a ``ParameterError`` holding the shape, a ragged nesting a type error
naming the first item that is no number (``"a list holding list"``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Callable, Optional, Union

import numpy as np

from . import _core
from .exceptions import ArgumentTypeError, ParameterError

if TYPE_CHECKING:  # only for the annotations (typing.TypeGuard needs Python 3.10)
    from typing_extensions import TypeGuard

__all__ = [
    "I64_MAX",
    "U64_MAX",
    "did_you_mean",
    "flag",
    "function",
    "indices",
    "integer",
    "is_collection",
    "is_integer",
    "is_real",
    "mapping",
    "named",
    "out_of_range",
    "real",
    "reals",
    "shown",
    "signal",
    "size",
    "string",
    "strings",
    "u64",
    "vector",
    "wrong_type",
]

#: The largest seed, run index or ``first_run`` (they are ``u64`` in the core).
U64_MAX = 2**64 - 1
#: The largest step or run count and ``transient`` (``i64`` in the core).
I64_MAX = 2**63 - 1

_FLOAT_RANGE = "a real number within the float range (magnitude below 1.8e308)"


def shown(value: Any) -> str:
    """``repr(value)``, shortened to about 60 characters (a 400-digit ``int`` in a message helps nobody)."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:24]}...{text[-12:]} ({len(text)} characters)"


def did_you_mean(given: Any, names: Iterable[str]) -> str:
    """``"; did you mean 'gamma'?"``: the ``names`` closest to a refused name ``given`` (up to
    three, the closest first, case ignored: ``k`` finds ``K``), for the end of the message
    refusing it; ``""`` when none is close or ``given`` is not a string. The rule is the
    core's (``_core.closest_names``: ``difflib.get_close_matches`` with case ignored), so that
    the core's refusals and these suggest alike. Every refusal of a name on the Python side
    (a parameter, keyword, grid key, metric, file key or command) ends with it."""
    if not isinstance(given, str):
        return ""
    matches = _core.closest_names(given, [str(name) for name in names])
    return f"; did you mean {' or '.join(map(repr, matches))}?" if matches else ""


def out_of_range(name: str, allowed: str, value: Any, names: Iterable[str] = ()) -> ParameterError:
    """The error for ``value`` of ``name`` outside ``allowed``; ``names``: the names ``value``
    could have been (for ``did_you_mean``)."""
    message = f"{name} must be {allowed}, got {shown(value)}{did_you_mean(value, names)}"
    return ParameterError(message, name, allowed, value)


def wrong_type(name: str, allowed: str, value: Any, got: Optional[str] = None) -> ArgumentTypeError:
    """The error for ``value`` of ``name`` not being of the ``allowed`` kind; ``got`` describes
    it (default: its type's name)."""
    got = type(value).__name__ if got is None else got
    return ArgumentTypeError(f"{name} must be {allowed}, got {got}", name, allowed, value)


def _zero_dim(value: Any, kinds: str) -> bool:
    """``value`` is a 0-d numpy array of one of the dtype ``kinds`` (numpy treats it as a number)."""
    return isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in kinds


def is_real(value: Any) -> TypeGuard[numbers.Real]:
    """``value`` is a real number, Python's or numpy's, or a 0-d array of one (a ``bool`` is not one)."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)) or _zero_dim(value, "iuf")


def is_integer(value: Any) -> TypeGuard[numbers.Integral]:
    """``value`` is an integer, Python's or numpy's, or a 0-d array of one (a ``bool`` is not one)."""
    return (isinstance(value, numbers.Integral) and not isinstance(value, bool)) or _zero_dim(value, "iu")


def real(name: str, value: Any) -> float:
    """``value`` as a float; any real number is accepted (the core checks ranges and finiteness)."""
    if not is_real(value):
        raise wrong_type(name, "a real number", value)
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        raise out_of_range(name, _FLOAT_RANGE, value) from None


def optional_real(name: str, value: Any) -> Optional[float]:
    """``None``, or ``value`` as a float (as ``real``)."""
    return None if value is None else real(name, value)


def flag(name: str, value: Any) -> bool:
    """``value`` as a ``bool``: ``True`` or ``False`` (a numpy bool too), nothing else."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise wrong_type(name, "True or False", value)


def finite(name: str, value: Any) -> float:
    """``value`` as a finite float (for checks made in Python, such as ``smpc_rs.analysis``)."""
    x = real(name, value)
    if not math.isfinite(x):
        raise out_of_range(name, "a finite number", x)
    return x


def _integer_range(min: Optional[int], max: Optional[int]) -> str:
    if min is not None and max is not None:
        return f"an integer in [{min}, {max}]"
    return f"an integer >= {min}" if min is not None else f"an integer <= {max}"


def integer(
    name: str, value: Any, *, min: Optional[int] = None, max: Optional[int] = None, allowed: Optional[str] = None
) -> int:
    """``value`` as an ``int`` in ``[min, max]`` (either end may be open); ``allowed``
    replaces the range's description in the message (``"... or None (all cores)"``)."""
    if not is_integer(value):
        raise wrong_type(name, "an integer", value)
    value = int(value)
    if (min is not None and value < min) or (max is not None and value > max):
        raise out_of_range(name, allowed or _integer_range(min, max), value)
    return value


def u64(name: str, value: Any) -> int:
    """A seed or run index: an integer in ``[0, 2**64)``."""
    return integer(name, value, min=0, max=U64_MAX, allowed="an integer in [0, 2**64)")


def size(name: str, value: Any, *, min: int) -> int:
    """A count the core holds as a 64-bit integer (``steps``, ``runs``, ``transient``): an
    integer ``>= min`` and below ``2**63``."""
    n = integer(name, value, min=min)
    if n > I64_MAX:
        raise out_of_range(name, f"an integer in [{min}, 2**63)", n)
    return n


_MISSING = object()


def _not_reals(name: str, allowed: str, value: Any) -> ArgumentTypeError:
    """The error for an array-like ``value`` that does not hold real numbers: names the
    array's dtype, or the first item that is not a real number."""
    try:
        bad = next((v for v in np.asarray(value, dtype=object).flat if not is_real(v)), _MISSING)
    except (TypeError, ValueError):
        bad = _MISSING
    holding = "" if bad is _MISSING or bad is value else f" holding {type(bad).__name__}"
    if isinstance(value, np.ndarray):
        got = f"an array of dtype {value.dtype}" + (holding if value.dtype.kind == "O" else "")
    else:
        got = f"a {type(value).__name__}{holding}" if holding else type(value).__name__
    return wrong_type(name, allowed, value, got)


def _numeric(name: str, value: Any, allowed: str) -> np.ndarray:
    """``value`` as a numpy array of real numbers, not yet converted: any real numeric dtype,
    layout or byte order, or an object array holding real numbers."""
    if isinstance(value, (str, bytes)):
        raise wrong_type(name, allowed, value)
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nesting, objects numpy cannot hold
        raise _not_reals(name, allowed, value) from exc
    kind = arr.dtype.kind
    if kind in "iuf":
        # numpy turns [True, 0.5] into floats: a bool among numbers is still no number.
        if isinstance(value, (list, tuple)) and arr.ndim == 1 and any(isinstance(v, (bool, np.bool_)) for v in value):
            raise _not_reals(name, allowed, value)
        return arr
    if kind == "O" and all(is_real(v) for v in arr.flat):
        return arr
    raise _not_reals(name, allowed, value)


def _float64(name: str, arr: np.ndarray) -> np.ndarray:
    """A checked array as a contiguous float64 array. An object array may hold an ``int``
    beyond the float range: in a 1-D array, the error names that item and holds it as
    given (``x0[1]``, as the core's ``args::reals``)."""
    try:
        return np.ascontiguousarray(arr, dtype=np.float64)
    except OverflowError:
        if arr.ndim == 1:
            for i, v in enumerate(arr):
                real(f"{name}[{i}]", v)
        raise out_of_range(name, "real numbers within the float range (magnitude below 1.8e308)", arr) from None


def _wrong_shape(name: str, allowed: str, value: Any, arr: np.ndarray) -> ParameterError:
    number = arr.ndim == 0 and not isinstance(value, np.ndarray)
    got = f"the number {shown(value)}" if number else f"an array of shape {arr.shape}"
    return ParameterError(f"{name} must be {allowed}, got {got}", name, allowed, arr.shape)


def reals(name: str, value: Any, allowed: str) -> np.ndarray:
    """``value`` (a number or an array of any shape) as a contiguous float64 array."""
    return _float64(name, _numeric(name, value, allowed))


def vector(name: str, value: Any, allowed: str = "a 1-D sequence of floats") -> np.ndarray:
    """``value`` as a contiguous float64 1-D array."""
    arr = _numeric(name, value, allowed)
    if arr.ndim != 1:
        raise _wrong_shape(name, allowed, value, arr)
    return _float64(name, arr)


def array(name: str, value: Any, allowed: str, shapes: Sequence[tuple[int, ...]]) -> np.ndarray:
    """``value`` as a contiguous float64 array of one of ``shapes``."""
    arr = _numeric(name, value, allowed)
    if arr.shape not in shapes:
        raise _wrong_shape(name, allowed, value, arr)
    return _float64(name, arr)


def signal(name: str, value: Any, allowed: str = "a float or a 1-D array of floats") -> Union[float, np.ndarray]:
    """A float (constant over the steps; a 0-d array is one) or a 1-D array of floats (one per step)."""
    if is_real(value):
        return real(name, value)
    arr = _numeric(name, value, allowed)
    if arr.ndim == 0:
        return real(name, arr.item())
    if arr.ndim != 1:
        raise _wrong_shape(name, allowed, value, arr)
    return _float64(name, arr)


def string(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise wrong_type(name, "a string", value)
    return value


def strings(name: str, value: Any, allowed: str = "a sequence of strings") -> list[str]:
    """A sequence of strings (a single string is not one)."""
    if isinstance(value, str) or not isinstance(value, Sequence) or not all(isinstance(v, str) for v in value):
        raise wrong_type(name, allowed, value)
    return list(value)


def function(name: str, value: Any, allowed: str = "callable") -> Callable[..., Any]:
    if not callable(value):
        raise wrong_type(name, allowed, value)
    return value


def mapping(name: str, value: Any, allowed: str) -> Mapping[Any, Any]:
    if not isinstance(value, Mapping):
        raise wrong_type(name, allowed, value)
    return value


def named(name: str, value: Any, allowed: str) -> dict[str, Any]:
    """A mapping keyed by names (strings), or a sequence of ``(name, value)`` pairs, as a dict:
    a key that is not a string is an error, not ``str(key)`` (``{1: a, "1": b}`` would keep one value)."""
    if not isinstance(value, (Mapping, list, tuple)):
        raise wrong_type(name, allowed, value)
    try:
        pairs = dict(value)
    except (TypeError, ValueError) as exc:
        raise wrong_type(name, allowed, value) from exc
    for key in pairs:
        if not isinstance(key, str):
            raise wrong_type(name, allowed, value, f"a key of type {type(key).__name__} ({shown(key)})")
    return pairs


def is_collection(value: Any) -> bool:
    """``value`` holds items to go through: an iterable that is not a string, a mapping or a
    0-d array (whose iteration fails)."""
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
        return False
    return not (isinstance(value, np.ndarray) and value.ndim == 0)


def indices(name: str, value: Any) -> list[int]:
    """Run indices (``record``): an iterable of integers in ``[0, 2**64)``, sorted, without repeats."""
    if not is_collection(value):
        raise wrong_type(name, "an iterable of run indices (integers)", value)
    return sorted({u64(f"{name}[{j}]", i) for j, i in enumerate(value)})
