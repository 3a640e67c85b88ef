"""``simulate``: one closed-loop run, argument coercion in Python, the loop in Rust."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np

from . import _core
from ._controllers import CONTROLLERS, describe_controllers
from .models import Plant

__all__ = ["SimulationResult", "simulate"]

ArrayLike = Any
Signal = Union[float, ArrayLike]
Controller = Union[_core.SMPC, _core.ReachingLawSMC]


@dataclass(frozen=True)
class SimulationResult:
    """One run. Entry ``k`` of each series is its value at step ``k``.

    If the run diverged (state or input non-finite, or the model's ``g`` zero or
    non-finite), ``diverged_at`` is that step and every state, input and sliding
    entry from it on is NaN; ``y_ref`` and ``d`` still hold what was applied.
    """

    y: np.ndarray
    """Output ``y(k) = x_1(k)``, shape ``(steps,)``."""
    u: np.ndarray
    """Input ``u(k)``, shape ``(steps,)``."""
    s: np.ndarray
    """Sliding variable ``s(k)``, eq. (6), shape ``(steps,)``."""
    s_bar: np.ndarray
    """Feedback-correction term ``s(k) - s_m(k)``, eq. (9) (0 at ``k = 0``)."""
    y_ref: np.ndarray
    """Reference ``y_d(k)``, shape ``(steps,)``."""
    d: np.ndarray
    """Physical disturbance ``d(k)`` applied, shape ``(steps,)``."""
    x: np.ndarray
    """State ``xi(k)``, shape ``(steps, r)``."""
    eta: np.ndarray
    """Internal state ``eta(k)``, shape ``(steps, eta_dim)``."""
    diverged: bool
    diverged_at: Optional[int]
    diverged_reason: Optional[str]

    @property
    def steps(self) -> int:
        return int(self.y.shape[0])

    def metrics(self, transient: Optional[int] = None, hf_cutoff: float = 0.25) -> dict[str, float]:
        """This run's metrics, computed exactly as ``monte_carlo`` computes them.

        Window metrics cover ``k in [transient, steps)`` (default ``steps // 2``):
        ``rms_error``, ``max_abs_error``, ``max_abs_s``, ``effort`` (mean ``u^2``) and the
        chattering metrics ``tv_u`` (sum of ``|du|``), ``du_sign_changes`` (sign changes of
        ``du(k) = u(k) - u(k-1)``), ``rms_du`` and ``hf_share`` (the share of ``u``'s energy
        passed by a second-order Butterworth high-pass at ``hf_cutoff`` cycles per step);
        ``max_abs_u`` and ``max_abs_eta`` cover the whole run. A diverged run gives NaN.
        """
        transient = self.steps // 2 if transient is None else transient
        if isinstance(transient, bool) or not isinstance(transient, numbers.Integral):
            raise TypeError(f"transient must be an integer, got {type(transient).__name__}")
        out = _core.trajectory_metrics(
            self.y,
            self.y_ref,
            self.s,
            self.u,
            np.ascontiguousarray(self.eta).ravel(),
            self.eta.shape[1],
            int(transient),
            float(hf_cutoff),
        )
        return {name: float(v[0]) for name, v in out.items()}


def _vector(name: str, value: ArrayLike, allowed: str = "a 1-D sequence of floats") -> np.ndarray:
    """``value`` as a contiguous float64 1-D array; errors name the argument and what is allowed."""
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be {allowed}, got {type(value).__name__}") from exc
    if arr.ndim != 1:
        raise ValueError(f"{name} must be {allowed}, got an array of shape {arr.shape}")
    return arr


def _signal(name: str, value: Signal) -> Union[float, np.ndarray]:
    """A float stays a constant; anything else must be a 1-D array of floats."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        return float(value)
    return _vector(name, value, "a float or a 1-D array of floats")


def _check_types(plant: Any, controller: Any, model: Any, **integers: Any) -> None:
    """TypeErrors for the arguments every entry point shares."""
    if not isinstance(plant, Plant):
        raise TypeError(f"plant must be an smpc_rs.models plant, got {type(plant).__name__}")
    if model is not None and not isinstance(model, Plant):
        raise TypeError(f"model must be an smpc_rs.models plant or None, got {type(model).__name__}")
    if not isinstance(controller, CONTROLLERS):
        raise TypeError(f"controller must be an {describe_controllers()}, got {type(controller).__name__}")
    for name, value in integers.items():
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise TypeError(f"{name} must be an integer, got {type(value).__name__}")


def simulate(
    plant: Plant,
    controller: Controller,
    steps: int,
    reference: Signal = 0.0,
    x0: Optional[ArrayLike] = None,
    eta0: Optional[ArrayLike] = None,
    disturbance: Signal = 0.0,
    model: Optional[Plant] = None,
    divergence_threshold: float = math.inf,
) -> SimulationResult:
    """Run ``plant`` under ``controller`` for ``steps`` steps.

    Parameters
    ----------
    plant : the true plant (an ``smpc_rs.models`` plant).
    controller : an ``smpc_rs.SMPC`` (or a baseline); ``len(lam)`` must be ``plant.r - 1``.
    steps : number of steps ``k = 0 .. steps - 1`` (``>= 1``).
    reference : ``y_d``: a float (constant) or a 1-D array of length ``>= steps + r``
        holding ``y_d(0) .. y_d(steps + r - 1)`` (the law needs ``y_d(k + r)``).
    x0 : ``xi(0) = [y(0) .. y(r-1)]``; default zeros.
    eta0 : ``eta(0)``; default zeros.
    disturbance : the physical ``d(k)``: a float or a 1-D array of length ``>= steps``.
    model : the plant the controller believes (its ``f`` and ``g``); default ``plant``.
    divergence_threshold : stop when ``|xi|``, ``|eta|`` or ``|u|`` exceeds it (default: only
        on non-finite values; ``monte_carlo`` defaults to 1e6).
    """
    _check_types(plant, controller, model, steps=steps)
    x0_arr = np.zeros(plant.r) if x0 is None else _vector("x0", x0)
    eta0_arr = None if eta0 is None else _vector("eta0", eta0)
    out = _core.simulate(
        plant._core,
        controller,
        int(steps),
        _signal("reference", reference),
        _signal("disturbance", disturbance),
        x0_arr,
        eta0_arr,
        None if model is None else model._core,
        float(divergence_threshold),
    )
    return SimulationResult(**out)  # type: ignore[arg-type]
