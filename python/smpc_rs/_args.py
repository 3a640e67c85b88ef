"""The Python layer's argument checks, in one place.

Each function checks one argument: it returns it converted (``int``, ``float``, a
contiguous float64 array) or raises ``ArgumentTypeError`` for a wrong type and
``ParameterError`` for a value out of range, with the message
``"{name} must be {allowed}, got {value}"``. Checks that need the plant or the run
length (``lam`` against ``r``, ``transient < steps``) are the core's; the ones here
give early errors and guard the conversions into it (an ``int`` into a ``u64``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Callable, Optional, Union

import numpy as np

from ._controllers import CONTROLLERS, describe_controllers
from .exceptions import ArgumentTypeError, ParameterError

if TYPE_CHECKING:  # only for the annotations (typing.TypeGuard needs Python 3.10)
    from typing_extensions import TypeGuard

__all__ = [
    "U64_MAX",
    "controller",
    "function",
    "integer",
    "is_integer",
    "is_real",
    "mapping",
    "out_of_range",
    "plant",
    "plant_and_controller",
    "real",
    "signal",
    "string",
    "strings",
    "u64",
    "vector",
    "wrong_type",
]

#: The largest seed, run index or ``first_run`` (they are ``u64`` in the core).
U64_MAX = 2**64 - 1


def out_of_range(name: str, allowed: str, value: Any) -> ParameterError:
    """The error for ``value`` of ``name`` outside ``allowed``."""
    return ParameterError(f"{name} must be {allowed}, got {value!r}", name, allowed, value)


def wrong_type(name: str, allowed: str, value: Any) -> ArgumentTypeError:
    """The error for ``value`` of ``name`` not being of the ``allowed`` kind."""
    return ArgumentTypeError(f"{name} must be {allowed}, got {type(value).__name__}", name, allowed, value)


def is_real(value: Any) -> TypeGuard[numbers.Real]:
    """``value`` is a real number (a ``bool`` is not one)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def is_integer(value: Any) -> TypeGuard[numbers.Integral]:
    """``value`` is an integer, Python's or numpy's (a ``bool`` is not one)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def real(name: str, value: Any) -> float:
    """``value`` as a float; any real number is accepted (the core checks ranges and finiteness)."""
    if not is_real(value):
        raise wrong_type(name, "a real number", value)
    return float(value)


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


def vector(name: str, value: Any, allowed: str = "a 1-D sequence of floats") -> np.ndarray:
    """``value`` as a contiguous float64 1-D array."""
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise wrong_type(name, allowed, value) from exc
    if arr.ndim != 1:
        raise ParameterError(f"{name} must be {allowed}, got an array of shape {arr.shape}", name, allowed, arr.shape)
    return arr


def signal(name: str, value: Any) -> Union[float, np.ndarray]:
    """A float (constant over the steps) or a 1-D array of floats (one per step)."""
    if is_real(value):
        return float(value)
    return vector(name, value, "a float or a 1-D array of floats")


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


def plant(name: str, value: Any, *, optional: bool = False) -> None:
    """``value`` is an ``smpc_rs.models`` plant (or ``None`` if ``optional``)."""
    from .models import Plant  # imported here: models itself uses these checks

    if not (isinstance(value, Plant) or (optional and value is None)):
        raise wrong_type(name, "an smpc_rs.models plant" + (" or None" if optional else ""), value)


def controller(value: Any) -> None:
    """``value`` is one of the controllers every entry point accepts."""
    if not isinstance(value, CONTROLLERS):
        raise wrong_type("controller", "an " + describe_controllers(), value)


def plant_and_controller(plant_: Any, controller_: Any, model: Any = None) -> None:
    """The arguments every entry point shares: a plant, a controller and an optional model."""
    plant("plant", plant_)
    plant("model", model, optional=True)
    controller(controller_)
