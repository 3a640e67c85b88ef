"""python-control interop: a bound law and a plant as discrete-time
``control.NonlinearIOSystem`` objects, for ``control.interconnect`` and
``control.input_output_response``.

Requires the ``control`` package (``pip install 'smpc_rs[control]'``).

Signals (``r`` = relative degree, ``m = eta_dim``):

* ``law_system(controller, model)``: inputs ``xi[0..r-1]``, ``eta[0..m-1]`` (the
  measured state) and ``yd[0..r]`` (the reference preview ``y_d(k) .. y_d(k+r)``);
  output ``u``; states ``k`` and ``memory[i]``, the law's memory (what
  ``BoundLaw.state`` holds), so the system is a function of its state like any
  python-control system. Its output is the step API's ``law.step`` bit for bit.
* ``plant_system(plant)``: inputs ``u`` and ``d`` (the physical disturbance);
  states and outputs ``xi[0..r-1]``, ``eta[0..m-1]``; the normal form (1).
* ``closed_loop(plant, controller, model=None)``: the two interconnected, with
  external inputs ``yd[0..r]``, ``d`` and outputs ``xi[0..r-1]``, ``eta[0..m-1]``, ``u``.

Arguments are checked as ``simulate`` checks them: a plant or controller of the wrong
type is an ``ArgumentTypeError`` naming it, a model whose shape differs from the plant's a
``MismatchError``; a law state whose ``k`` is not a finite count ``>= 0`` a
``ParameterError`` naming ``k``.
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np

try:
    import control as ct
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        "smpc_rs.interop.control needs the python-control package: pip install 'smpc_rs[control]'"
    ) from exc

from .. import _args, _controllers, models
from .._keywords import keywords_checked
from .._montecarlo import check_monte_carlo
from .._plant import plant_argument
from ..exceptions import ParameterError

__all__ = ["closed_loop", "law_system", "plant_system"]


def _names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}[{i}]" for i in range(n)]


def _dt(plant: Any, dt: Any) -> Any:
    """``dt`` as given (``True``: discrete with an unspecified period, or a period > 0), or
    for ``None`` the plant's sampling period when it has one (``ts``), else ``True``."""
    if dt is None:
        ts = plant.params.get("ts")
        return float(ts) if ts is not None else True
    if dt is True:
        return True
    period = _args.finite("dt", dt)
    if period <= 0.0:
        raise _args.out_of_range("dt", "None, True or a sampling period > 0", period)
    return period


def _memory_size(controller: Any) -> tuple[int, list[float]]:
    """The length of the law's memory once it has stepped, and its value at ``k = 0``
    (probed on a trivial plant with ``f = 0``, ``g = 1``)."""
    probe = controller.bind(models.Expression(controller.r, 0, f="0", g="1"))
    initial = list(probe.state["memory"][0])
    probe.step([0.0] * controller.r)
    return len(probe.state["memory"][0]), initial


@keywords_checked
def law_system(controller: Any, model: Any, name: str = "law", dt: Any = None) -> Any:
    """``controller`` bound to ``model`` as a discrete-time ``NonlinearIOSystem``.

    The state vector is ``[k, memory...]``: start it at zeros (``k = 0`` is a fresh law).
    """
    _controllers.controller_argument(controller)
    plant_argument("model", model)
    name, dt = _args.string("name", name), _dt(model, dt)
    law = controller.bind(model)
    r, m = law.r, law.eta_dim
    size, initial = _memory_size(controller)

    def state_of(x: np.ndarray) -> dict:
        if not (math.isfinite(x[0]) and x[0] >= 0):
            allowed = "a finite step count >= 0 (the state vector's first entry; start the law at zeros)"
            raise ParameterError(f"the law's state k must be {allowed}, got {x[0]}", "k", allowed, float(x[0]))
        k = int(round(float(x[0])))
        memory = initial if k == 0 else [float(v) for v in x[1 : 1 + size]]
        return {"k": k, "memory": [memory], "last": []}

    def step(x: np.ndarray, u: np.ndarray) -> float:
        law.set_state(state_of(x))
        return law.step(u[:r], u[r : r + m], reference=u[r + m :])

    def update(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        step(x, u)
        memory = law.state["memory"][0]
        return np.array([x[0] + 1.0, *memory, *([0.0] * (size - len(memory)))])

    def output(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return np.array([step(x, u)])

    return ct.nlsys(
        update,
        output,
        inputs=_names("xi", r) + _names("eta", m) + _names("yd", r + 1),
        outputs=["u"],
        states=["k"] + _names("memory", size),
        dt=dt,
        name=name,
    )


@keywords_checked
def plant_system(plant: Any, name: str = "plant", dt: Any = None) -> Any:
    """``plant`` (any ``smpc_rs.models`` plant) as a discrete-time ``NonlinearIOSystem``
    in the normal form (1): ``x_r(k+1) = f + g u + dgain d``, the chain shifted,
    ``eta(k+1) = p(xi, eta)``; outputs the state."""
    plant_argument("plant", plant)
    name, dt = _args.string("name", name), _dt(plant, dt)
    r, m = plant.r, plant.eta_dim
    dgain = plant.disturbance_gain

    def update(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        xi, eta = x[:r], x[r:]
        f, g = plant.drift_gain(xi, eta)
        nxt = np.empty(r + m)
        nxt[: r - 1] = xi[1:]
        nxt[r - 1] = f + g * u[0] + dgain * u[1]
        nxt[r:] = plant.internal(xi, eta) if m else []
        return nxt

    def output(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(x, dtype=float)

    states = _names("xi", r) + _names("eta", m)
    return ct.nlsys(update, output, inputs=["u", "d"], outputs=states, states=states, dt=dt, name=name)


@keywords_checked
def closed_loop(plant: Any, controller: Any, model: Optional[Any] = None, dt: Any = None) -> Any:
    """``plant`` under ``controller`` (built on ``model``, default ``plant``), composed with
    ``control.interconnect``: inputs ``yd[0..r]`` and ``d``; outputs ``xi``, ``eta``, ``u``.
    Initial state: ``[xi(0), eta(0), 0, 0...]`` (plant first, then the law). The plant,
    controller and model are checked as ``simulate`` checks them (a model of another shape
    than the plant's is a ``MismatchError``)."""
    check_monte_carlo(plant, controller, 1, 1, model=model)
    p = plant_system(plant, dt=dt)
    c = law_system(controller, plant if model is None else model, dt=p.dt)
    r, m = plant.r, plant.eta_dim
    inputs, outputs = _names("yd", r + 1) + ["d"], _names("xi", r) + _names("eta", m) + ["u"]
    return ct.interconnect(
        [p, c],
        inplist=[f"law.{name}" if name != "d" else "plant.d" for name in inputs],
        outlist=[f"plant.{name}" for name in outputs[:-1]] + ["law.u"],
        inputs=inputs,
        outputs=outputs,
        dt=p.dt,
        name="closed_loop",
    )
