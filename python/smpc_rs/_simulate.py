"""``simulate``: one closed-loop run, argument coercion in Python, the loop in Rust."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np

from . import _args, _core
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
        transient = self.steps // 2 if transient is None else _args.integer("transient", transient, min=0)
        out = _core.trajectory_metrics(
            self.y,
            self.y_ref,
            self.s,
            self.u,
            np.ascontiguousarray(self.eta).ravel(),
            self.eta.shape[1],
            transient,
            _args.real("hf_cutoff", hf_cutoff),
        )
        return {name: float(v[0]) for name, v in out.items()}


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
    _args.plant_and_controller(plant, controller, model)
    steps = _args.integer("steps", steps)
    x0_arr = np.zeros(plant.r) if x0 is None else _args.vector("x0", x0)
    eta0_arr = None if eta0 is None else _args.vector("eta0", eta0)
    out = _core.simulate(
        plant._core,
        controller,
        steps,
        _args.signal("reference", reference),
        _args.signal("disturbance", disturbance),
        x0_arr,
        eta0_arr,
        None if model is None else model._core,
        _args.real("divergence_threshold", divergence_threshold),
    )
    return SimulationResult(**out)  # type: ignore[arg-type]
