"""The base class of every plant: a thin Python handle on a Rust plant, its parameters
validated in Rust once, at construction, and readable by name."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any, ClassVar

from . import _args, _core
from ._keywords import refuse_unknown

__all__ = ["Plant", "plant_argument"]


def _named(owner: str, params: Any) -> dict[str, Any]:
    """Parameter values by name (a mapping or ``(name, value)`` pairs) as a dict, the values
    as given: the core checks each as a real number (``src/python/plant.rs``), named
    ``{owner}.{name}``."""
    return _args.named(f"{owner}.params", params, "a dict of parameter name (str) -> real number")


def _params(owner: str, params: Any) -> dict[str, float]:
    """As ``_named``, each value checked as a real number here: for the values the Python
    layer computes with (``StateSpace`` derives its normal form from them)."""
    return {name: _args.real(f"{owner}.{name}", v) for name, v in _named(owner, params).items()}


class Plant:
    """A discrete-time SISO plant in normal form (1):

    ``x_i(k+1) = x_{i+1}(k)`` for ``i < r``,
    ``x_r(k+1) = f(xi, eta) + g(xi, eta) u(k) + disturbance_gain * d(k)``,
    ``eta(k+1) = p(xi, eta)``, ``y = x_1``.
    """

    _kind: ClassVar[str]

    def __init__(self, **params: float) -> None:
        self._core = _core.Plant(self._kind, _named(self._kind, params))

    @property
    def r(self) -> int:
        """Relative degree (length of ``xi``)."""
        return self._core.r

    @property
    def eta_dim(self) -> int:
        """Dimension ``n - r`` of the internal state ``eta``."""
        return self._core.eta_dim

    @property
    def params(self) -> dict[str, float]:
        """Parameters by name, in declaration order (a copy)."""
        return self._core.params

    @property
    def disturbance_gain(self) -> float:
        """Gain with which the physical disturbance ``d(k)`` enters ``x_r(k+1)``."""
        return self._core.disturbance_gain

    def with_params(self, **changes: float) -> Plant:
        """A new plant of the same kind with the named parameters changed."""
        refuse_unknown(self._kind, self.params, changes)
        new = copy.copy(self)
        new._core = self._core.with_params(_named(self._kind, changes))
        return new

    def drift_gain(self, xi: Sequence[float], eta: Sequence[float] = ()) -> tuple[float, float]:
        """``(f, g)`` of the ``x_r`` equation at ``(xi, eta)``."""
        return self._core.drift_gain(xi, eta)

    def internal(self, xi: Sequence[float], eta: Sequence[float] = ()) -> list[float]:
        """``p(xi, eta)``: the next internal state."""
        return self._core.internal(xi, eta)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{self._kind}({args})"

    def _identity(self) -> tuple:
        return (self._kind, tuple(self._core.sources), tuple(self.params.items()))

    def _init_args(self) -> dict:
        """The constructor's arguments (built-in models: their parameters)."""
        return self.params

    def __reduce__(self) -> tuple:
        return (_rebuild, (type(self), self._init_args()))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Plant) and self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(self._identity())


def _rebuild(cls: type, kwargs: dict) -> Plant:
    """``cls(**kwargs)``: how plants come back from a pickle."""
    return cls(**kwargs)


def plant_argument(name: str, value: Any, *, optional: bool = False) -> None:
    """``value`` is an ``smpc_rs.models`` plant (or ``None`` if ``optional``)."""
    if not (isinstance(value, Plant) or (optional and value is None)):
        raise _args.wrong_type(name, "an smpc_rs.models plant" + (" or None" if optional else ""), value)
