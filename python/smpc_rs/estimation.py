"""State estimation from the measured output (``docs/theory.md``, section 15).

``EKF`` is the extended Kalman filter on a plant's discrete map in the plant's own
coordinates (a normal-form plant's ``(xi, eta)``, a ``StateSpace`` plant's physical
state), with an optional constant-plus-random-walk disturbance state, exact Jacobians
(automatic differentiation of the plant's own equations in the core) and the covariance
updated in Joseph form.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Optional

import numpy as np

from . import _args, _core
from ._keywords import keywords_checked
from ._plant import Plant, plant_argument
from .exceptions import ParameterError
from .statespace import StateSpace

__all__ = ["EKF"]


def _matrix(name: str, value: Any, dim: int, what: str) -> np.ndarray:
    """A covariance from a float (every component alike: ``value * I``), a vector (the
    diagonal) or a ``dim x dim`` matrix; the core checks symmetry and definiteness."""
    allowed = f"a float, a vector of {dim} (the diagonal) or a {dim} x {dim} matrix over {what}"
    if _args.is_real(value):
        return _args.real(name, value) * np.eye(dim)
    arr = _args.array(name, value, allowed, [(dim,), (dim, dim)])
    return np.diag(arr) if arr.ndim == 1 else arr


class EKF:
    """The extended Kalman filter of ``docs/theory.md``, section 15.

    ``model`` is the plant the filter predicts with (any ``smpc_rs.models`` plant but a
    ``PythonPlant``, whose callables cannot be differentiated). Its state is the model's
    own: ``(xi, eta)`` of a normal-form plant (``r + eta_dim`` values), the physical state
    of a ``StateSpace`` plant (``n`` values). With ``disturbance=True`` the estimate also
    holds the plant's physical disturbance ``d`` (the ship's rudder offset), a constant
    plus a random walk, after the state.

    ``process_noise`` (``Q``, over the estimate: state then ``d``) and
    ``measurement_noise`` (``R``, over the measurement) are each a float (every component
    alike), a vector (a diagonal) or a matrix; ``Q`` symmetric positive semi-definite,
    ``R`` positive definite. ``x0``, ``d0``, ``p0`` are the prior at the first measurement
    (zeros and the identity by default). The measurement is the output ``y = x1`` (a
    ``StateSpace`` plant's ``output``) and then the states listed in ``measured``
    (0-based indices into the state, or a ``StateSpace`` plant's state names).

    ``step(y, u)`` predicts with ``u``, the input applied at the previous step, then
    updates with ``y``; the first step (after construction or ``reset()``) takes no ``u``.
    Afterwards ``state`` is the estimate given every ``y`` so far: what a law reads.
    """

    @keywords_checked
    def __init__(
        self,
        model: Plant,
        process_noise: Any,
        measurement_noise: Any,
        x0: Optional[Sequence[float]] = None,
        p0: Any = None,
        disturbance: bool = True,
        measured: Optional[Sequence[Any]] = None,
        d0: float = 0.0,
    ) -> None:
        plant_argument("model", model)
        disturbance = _args.flag("disturbance", disturbance)
        if isinstance(model, StateSpace):
            n, names = model.n, list(model.states)
        else:
            n = model.r + model.eta_dim
            names = [f"x{i + 1}" for i in range(model.r)] + [f"eta{i + 1}" for i in range(model.eta_dim)]
        self._measured = self._indices(model, measured)
        dim = n + int(disturbance)
        shown = f"({', '.join([*names, *(['d'] if disturbance else [])])})"
        seen = "".join(f", {names[j] if j < n else j}" for j in self._measured)
        q = _matrix("process_noise", process_noise, dim, f"the estimate {shown}")
        r = _matrix("measurement_noise", measurement_noise, 1 + len(self._measured), f"the measurement (y{seen})")
        p = None if p0 is None else _matrix("p0", p0, dim, f"the estimate {shown}")
        # x0 and d0 as given: the core checks them.
        self._core = _core.EKF(
            model._core,
            q.ravel().tolist(),
            r.ravel().tolist(),
            x0,
            d0,
            None if p is None else p.ravel().tolist(),
            disturbance,
            self._measured,
        )
        self.model = model
        # The checked prior, for pickling (a filter travels to workers as its prior),
        # converted once the core has accepted it.
        x = None if x0 is None else np.asarray(x0, dtype=np.float64).tolist()
        self._prior = (model, q, r, x, p, disturbance, list(self._measured), float(d0))

    @staticmethod
    def _indices(model: Plant, measured: Any) -> list[int]:
        """``measured`` as state indices (names allowed for a ``StateSpace`` plant's states)."""
        if measured is None:
            return []
        if isinstance(measured, (str, bytes)) or not isinstance(measured, Sequence):
            raise _args.wrong_type("measured", "a sequence of state indices (int) or state names", measured)
        out = []
        for j, item in enumerate(measured):
            if isinstance(item, str):
                states = list(model.states) if isinstance(model, StateSpace) else []
                if item not in states:
                    allowed = f"a state name ({', '.join(states)})" if states else "a state index (int)"
                    raise ParameterError(
                        f"measured[{j}] must be {allowed}, got {item!r}", f"measured[{j}]", allowed, item
                    )
                out.append(states.index(item))
            else:
                # bounded here: an index beyond 64 bits was pyo3's bare OverflowError
                n = model.n if isinstance(model, StateSpace) else model.r + model.eta_dim
                out.append(_args.integer(f"measured[{j}]", item, min=0, max=n - 1))
        return out

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        """Pickles as the filter at its prior (what a study's runs start from), not its
        current estimate."""
        return (EKF, self._prior)

    def step(self, y: Any, u: Optional[float] = None) -> np.ndarray:
        """Predicts with ``u`` (the input applied at the previous step; ``None`` at the first
        step), then updates with the measurement ``y`` (the output, then the ``measured``
        states: a float when only the output is measured). Returns ``state``."""
        self._core.step(y, u)
        return self.state

    def reset(self) -> None:
        """Back to the prior (``x0``, ``d0``, ``p0``); the next step takes no input."""
        self._core.reset()

    @property
    def state(self) -> np.ndarray:
        """The estimate of the model's state (a copy): ``(xi, eta)`` or a ``StateSpace`` plant's state."""
        return np.array(self._core.state)

    @property
    def disturbance(self) -> Optional[float]:
        """The estimate of the physical disturbance ``d`` (``None`` with ``disturbance=False``)."""
        return self._core.disturbance

    @property
    def covariance(self) -> np.ndarray:
        """The covariance of the estimate (state then ``d``), a copy."""
        return np.array(self._core.covariance)

    @property
    def gain(self) -> np.ndarray:
        """The Kalman gain ``K`` of the last update (estimate x measurement; zeros before the first)."""
        return np.array(self._core.gain)

    @property
    def measured(self) -> list[int]:
        """The indices of the states measured besides the output."""
        return list(self._measured)

    def transition(self, state: Sequence[float], u: float, d: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """The model's map at ``(state, d)`` under ``u``: the next estimate (state then ``d``)
        and its exact Jacobian ``A`` (section 15.3)."""
        nxt, a = self._core.transition_at(state, d, u)
        return np.array(nxt), np.array(a)

    def measurement(self, state: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """The measurement at ``state`` and its exact Jacobian ``H`` (section 15.4)."""
        y, h = self._core.measurement_at(state)
        return np.array(y), np.array(h)

    def __repr__(self) -> str:
        return f"EKF({self.model!r}, state={self.state.tolist()!r}, disturbance={self.disturbance!r})"
