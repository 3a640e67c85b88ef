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
* ``closed_loop(plant, controller, model=None, measure=None)``: the two interconnected,
  with external inputs ``yd[0..r]``, ``d`` and outputs ``xi[0..r-1]``, ``eta[0..m-1]``,
  ``u``. The plant may be a python-control system instead (the case this module exists
  for): its outputs give the law's ``xi``/``eta`` in order, by name or by a map ``measure``.
  A ``StateSpace`` model's law takes the state ``x[0..n-1]`` in place of ``xi``/``eta``.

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
from ..exceptions import MismatchError, ParameterError
from ..statespace import StateSpace

__all__ = ["closed_loop", "law_system", "plant_system"]


def _names(prefix: str, n: int) -> list[str]:
    return [f"{prefix}[{i}]" for i in range(n)]


def _inplist(inputs: list[str]) -> list[str]:
    """The closed loop's input signals: the references go to the law, ``d`` to the plant."""
    return [f"law.{name}" if name != "d" else "plant.d" for name in inputs]


def _dt(plant: Any, dt: Any) -> Any:
    """``dt`` as given (``True``: discrete with an unspecified period, or a period > 0), or
    for ``None`` the plant's sampling period when it has one (``ts``), else ``True``."""
    if dt is None:
        ts = plant.ts if isinstance(plant, StateSpace) else plant.params.get("ts")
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
    The inputs are the measured ``xi``, ``eta`` and the preview ``yd``; for a ``StateSpace``
    model its state ``x[0..n-1]`` in place of ``xi`` and ``eta`` (the law's step takes it).
    """
    _controllers.controller_argument(controller)
    plant_argument("model", model)
    name, dt = _args.string("name", name), _dt(model, dt)
    law = _controllers.bind_unwarned(controller, model)
    _controllers.warn_at_model_origin(model, 3)  # (this, the keyword check, the caller)
    if isinstance(model, StateSpace):  # its law steps with the state alone
        measured, m = _names("x", model.n), 0
    else:
        measured, m = _names("xi", law.r) + _names("eta", law.eta_dim), law.eta_dim
    r = len(measured) - m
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
        if isinstance(model, StateSpace):
            return law.step(u[:r], reference=u[r:])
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
        inputs=measured + _names("yd", law.r + 1),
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
    if isinstance(plant, StateSpace):
        raise _args.wrong_type(
            "plant",
            "a normal-form smpc_rs.models plant (a StateSpace plant is integrated in the core: write it as a "
            "control.NonlinearIOSystem for closed_loop, with the StateSpace as the model)",
            plant,
        )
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


def _measure(plant: Any, names: list[str], measure: Any) -> Any:
    """``measure`` (``None``: the outputs in order; output labels; or a callable of the
    output vector) as a function from the plant's outputs to the law's measured inputs
    ``names`` (``xi`` and ``eta``, or a ``StateSpace`` model's ``x``), checked."""
    labels, want = list(plant.output_labels), len(names)
    law_inputs = f"the law's {want} inputs ({', '.join(names)})"
    if measure is None:
        if plant.noutputs != want:
            allowed = f"a system with {want} outputs, {law_inputs}, or a measure= map"
            raise ParameterError(
                f"plant must be {allowed}, got {plant.noutputs} outputs {labels}", "plant", allowed, plant.noutputs
            )
        measure = list(range(want))
    elif isinstance(measure, (list, tuple)):
        if len(measure) != want:
            allowed = f"{want} of the plant's outputs, {law_inputs}"
            raise ParameterError(f"measure must be {allowed}, got {len(measure)}", "measure", allowed, len(measure))
        for name in measure:
            if _args.string("measure", name) not in labels:
                raise _args.out_of_range("measure", f"names of the plant's outputs ({', '.join(labels)})", name, labels)
        measure = [labels.index(name) for name in measure]
    elif not callable(measure):
        raise _args.wrong_type(
            "measure", "None, a list of the plant's output names or a callable y -> [xi, eta]", measure
        )
    if isinstance(measure, list):
        picked = np.array(measure)
        return lambda y: y[picked]

    def mapped(y: np.ndarray) -> np.ndarray:
        out = np.asarray(measure(y), dtype=float).reshape(-1)
        if out.size != want:
            allowed = f"{want} values, {law_inputs}"
            raise ParameterError(f"measure(y) must return {allowed}, got {out.size}", "measure", allowed, out.size)
        return out

    return mapped


def _foreign_plant(plant: Any, controller: Any, model: Any, measure: Any, dt: Any) -> tuple[Any, Any, Any, list[str]]:
    """A python-control plant (inputs ``u`` or ``u, d``) as ``(plant, measure, law)``
    systems for ``closed_loop``, and the loop's external inputs."""
    if model is None:
        raise _args.wrong_type("model", "an smpc_rs.models plant (the law's model of the python-control plant)", model)
    plant_argument("model", model)
    check_monte_carlo(model, controller, 1, 1)
    if not ct.isdtime(plant, strict=True):
        allowed = "a discrete-time system (dt > 0 or True): the law acts once a sample"
        raise ParameterError(f"plant must be {allowed}, got dt = {plant.dt}", "plant", allowed, plant.dt)
    if plant.ninputs not in (1, 2):
        allowed = "a system with the inputs (u) or (u, d)"
        raise ParameterError(
            f"plant must be {allowed}, got {plant.ninputs} inputs {plant.input_labels}", "plant", allowed, plant.ninputs
        )
    period = _dt(model, dt)
    if period is not True and plant.dt is not True and not math.isclose(period, plant.dt, rel_tol=1e-12):
        raise MismatchError(f"the plant's dt = {plant.dt} differs from the law's sampling period {period}")
    law = law_system(controller, model, dt=plant.dt)
    names = [name for name in law.input_labels if not name.startswith("yd[")]
    measured = _measure(plant, names, measure)
    ny = plant.noutputs
    # The plant under fixed names (its own may be anything, its own name "law"), stepped by
    # its public dynamics and output functions with its parameters.
    # (control.StateSpace takes no params: none are passed where there are none.)
    own = ct.nlsys(
        lambda t, x, u, params: plant.dynamics(t, x, u, params or None),
        lambda t, x, u, params: plant.output(t, x, u, params or None),
        inputs=["u", "d"][: plant.ninputs],
        outputs=_names("y", ny),
        states=list(plant.state_labels),
        params=dict(plant.params),
        dt=plant.dt,
        name="plant",
    )
    sensors = ct.nlsys(
        None,
        lambda t, x, u, params: measured(np.asarray(u, dtype=float)),
        inputs=_names("y", ny),
        outputs=names,
        dt=plant.dt,
        name="measure",
    )
    return own, sensors, law, ["d"] if plant.ninputs == 2 else []


@keywords_checked
def closed_loop(plant: Any, controller: Any, model: Optional[Any] = None, dt: Any = None, measure: Any = None) -> Any:
    """``plant`` under ``controller`` (built on ``model``), composed with ``control.interconnect``.

    Parameters
    ----------
    plant : smpc_rs.models plant or control.NonlinearIOSystem
        The true plant: one of this package's (run in the normal form (1), as ``plant_system``),
        or a discrete-time python-control system (``NonlinearIOSystem``, or ``StateSpace``)
        with the inputs ``(u,)`` or ``(u, d)`` (``d`` the physical disturbance), stepped by its
        own ``dynamics`` and ``output`` with its ``params``.
    controller : SMPC, ReachingLawSMC or BoundaryLayerSMC
        The law.
    model : smpc_rs.models plant, optional
        The law's model (default ``plant``; required for a python-control plant).
    dt : float or True, optional
        The sampling period (default: the model's ``ts``, or the python-control plant's ``dt``).
    measure : None, list of str or callable, optional
        For a python-control plant, how its outputs ``y`` give the law's ``[xi, eta]``
        (``r + eta_dim`` values; for a ``StateSpace`` model its state ``x``): ``None``, its
        outputs are those in order; a list of its output names, those outputs in that order;
        a callable ``measure(y) -> [xi, eta]`` (e.g. the ship's ``[psi, psi + ts r]`` from a
        compass and a rate gyro).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``yd[0..r]`` (the reference preview) and ``d`` (for a python-control plant only
        if it takes one); outputs ``xi``, ``eta`` (what the law sees; ``x`` for a ``StateSpace``
        model) and ``u``. The state is the
        plant's (``[xi(0), eta(0)]``, or the python-control plant's own) followed by the law's
        (start it at zeros).

    Raises
    ------
    ArgumentTypeError
        A plant, controller or model of the wrong type (a python-control plant without a
        model; a ``StateSpace`` plant, whose truth the core integrates: give it as a
        python-control system, the ``StateSpace`` as the model), or a ``measure`` that is
        none of the three.
    ParameterError
        A python-control plant that is continuous-time, takes other inputs, or has not
        ``r + eta_dim`` outputs without a ``measure``; a ``measure`` naming other outputs or
        another count, or returning another count (when the loop runs).
    MismatchError
        A model of another shape than the plant (or controller), as ``simulate`` refuses it;
        a python-control plant whose ``dt`` is not the model's ``ts``.

    Examples
    --------
    The ship (26) as a python-control system from its heading and yaw rate, under the law
    on the package's own model: the loop ``sr.simulate`` runs with ``ShipCourse``.

    >>> import numpy as np, control as ct, smpc_rs as sr
    >>> from smpc_rs.interop.control import closed_loop
    >>> ship, ts = sr.models.ShipCourse(ts=0.1), 0.1
    >>> def euler(t, x, u, params):  # Nomoto (25) by forward Euler: x = (psi, r)
    ...     psi, r = x
    ...     return [psi + ts * r, r + ts * (0.063 * (u[0] - u[1]) - r - 30.0 * r**3) / 114.64]
    >>> nomoto = ct.nlsys(euler, None, inputs=["u", "d"], states=["psi", "r"], outputs=["psi", "r"], dt=ts)
    >>> ctrl = sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5, u_min=-0.6, u_max=0.6)
    >>> loop = closed_loop(nomoto, ctrl, model=ship, measure=lambda y: [y[0], y[0] + ts * y[1]])
    >>> loop.input_labels, loop.output_labels
    (['yd[0]', 'yd[1]', 'yd[2]', 'd'], ['xi[0]', 'xi[1]', 'u'])
    >>> inputs = np.vstack([np.full((3, 600), 0.1), np.zeros(600)])  # yd = 0.1 rad, d = 0
    >>> out = ct.input_output_response(loop, np.arange(600) * ts, inputs, X0=np.zeros(loop.nstates))
    >>> res = sr.simulate(ship, ctrl, 600, reference=0.1)
    >>> float(np.max(np.abs(out.outputs[0] - res.y))) < 1e-12
    True
    """
    if isinstance(plant, ct.InputOutputSystem) and not isinstance(plant, models.Plant):
        if not isinstance(plant, ct.NonlinearIOSystem):
            raise _args.wrong_type(
                "plant", "an smpc_rs.models plant or a control.NonlinearIOSystem (control.ss(...) for an LTI)", plant
            )
        p, sensors, c, disturbance = _foreign_plant(plant, controller, model, measure, dt)
        inputs = [name for name in c.input_labels if name.startswith("yd[")] + disturbance
        outputs = sensors.output_labels + ["u"]
        return ct.interconnect(
            [p, sensors, c],
            connections=[["plant.u", "law.u"]]
            + [[f"measure.{y}", f"plant.{y}"] for y in p.output_labels]
            + [[f"law.{x}", f"measure.{x}"] for x in sensors.output_labels],
            inplist=_inplist(inputs),
            outlist=[f"measure.{name}" for name in outputs[:-1]] + ["law.u"],
            inputs=inputs,
            outputs=outputs,
            dt=p.dt,
            name="closed_loop",
        )
    if measure is not None:
        allowed = "None for an smpc_rs.models plant (its state is [xi, eta])"
        raise ParameterError(f"measure must be {allowed}, got {_args.shown(measure)}", "measure", allowed, measure)
    check_monte_carlo(plant, controller, 1, 1, model=model)
    p = plant_system(plant, dt=dt)
    c = law_system(controller, plant if model is None else model, dt=p.dt)
    r, m = plant.r, plant.eta_dim
    inputs, outputs = _names("yd", r + 1) + ["d"], _names("xi", r) + _names("eta", m) + ["u"]
    return ct.interconnect(
        [p, c],
        inplist=_inplist(inputs),
        outlist=[f"plant.{name}" for name in outputs[:-1]] + ["law.u"],
        inputs=inputs,
        outputs=outputs,
        dt=p.dt,
        name="closed_loop",
    )
