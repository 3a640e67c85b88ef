"""``simulate``: one closed-loop run, argument coercion in Python, the loop in Rust."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np

from . import _args, _controllers, _core
from ._keyed import Keyed
from ._keywords import keywords_checked
from .estimation import EKF
from .models import Plant
from .statespace import StateSpace, engine_state
from .zero_dynamics import warn_if_unstable_at_start

__all__ = ["SimulationResult", "simulate"]

ArrayLike = Any
Signal = Union[float, ArrayLike]
Controller = Union[_core.SMPC, _core.ReachingLawSMC]


@dataclass(frozen=True, repr=False)
class SimulationResult:
    """One closed-loop run, as ``simulate`` returns it. Entry ``k`` of each series is its value at step ``k``.

    If the run diverged (state or input non-finite, beyond ``divergence_threshold``, or the
    model's ``g`` zero or non-finite), ``diverged_at`` is that step and every state, input
    and sliding entry from it on is NaN; ``y_ref`` and ``d`` still hold what was applied.
    ``ts``, ``u_min`` and ``u_max`` describe the run for pictures and summaries.
    ``print(res)`` (and a notebook) shows a one-line summary.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> ship = sr.models.ShipCourse(ts=0.1)
    >>> res = sr.simulate(ship, sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5), 500, reference=0.1)
    >>> res.y.shape, res.x.shape, res.eta.shape
    ((500,), (500, 2), (500, 0))
    >>> res
    SimulationResult(steps: 500, ts = 0.1 s (50 s), max |y - y_d|: 0.1, final |y - y_d|: 0, max |u|: 9098)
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
    """State ``xi(k)``, shape ``(steps, r)`` (for a ``StateSpace`` plant its normal-form
    coordinates ``xi(x(k))``)."""
    eta: np.ndarray
    """Internal state ``eta(k)``, shape ``(steps, eta_dim)`` (for a ``StateSpace`` plant its
    state ``x(k)``, also ``state``)."""
    diverged: bool
    diverged_at: Optional[int]
    diverged_reason: Optional[str]
    state_names: Optional[tuple[str, ...]] = None
    """A ``StateSpace`` plant's state names (``None`` for a normal-form plant)."""
    ts: Optional[float] = None
    """Sampling period [s]: the plant's ``ts`` if it has one (time axes in seconds)."""
    u_min: Optional[float] = None
    """The controller's lower input bound, if any."""
    u_max: Optional[float] = None
    """The controller's upper input bound, if any."""
    y_hat: Optional[np.ndarray] = None
    """With an ``estimator``, its estimate ``y^(k|k)`` of the output after ``y(k)`` was
    measured, shape ``(steps,)`` (NaN without one)."""
    d_hat: Optional[np.ndarray] = None
    """With an ``estimator``'s disturbance state, ``d^(k|k)``, shape ``(steps,)`` (NaN
    otherwise)."""

    @property
    def state(self) -> np.ndarray:
        """The plant's state as its model writes it, shape ``(steps, n)``: a ``StateSpace``
        plant's ``x(k)`` (columns in the order of ``state_names``), else ``[xi, eta]``."""
        if self.state_names is not None:
            return self.eta
        return np.hstack([self.x, self.eta])

    @property
    def steps(self) -> int:
        """The number of steps of the run (the length of each series)."""
        return int(self.y.shape[0])

    def settling_step(self, band: float) -> Optional[int]:
        """The first step from which ``|y - y_d| < band`` holds to the end of the run.

        Parameters
        ----------
        band : float
            Half-width of the band, ``> 0``, in the output's units.

        Returns
        -------
        int or None
            The step (0 if the band holds throughout); ``None`` if it does not hold at the last
            step (the run never settles, or it diverged). Times: multiply by ``res.ts``.

        Raises
        ------
        ParameterError
            If ``band`` is not a positive number.

        Examples
        --------
        >>> import smpc_rs as sr
        >>> ship, ctrl = sr.models.ShipCourse(ts=0.1), sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
        >>> res = sr.simulate(ship, ctrl, 500, reference=0.1)
        >>> res.settling_step(0.001)
        8
        """
        band = _args.real("band", band)
        if not band > 0:
            raise _args.out_of_range("band", "a positive number", band)
        outside = np.flatnonzero(~(np.abs(self.y - self.y_ref) < band))
        if outside.size == 0:
            return 0
        return None if outside[-1] == self.steps - 1 else int(outside[-1]) + 1

    @keywords_checked
    def plot(
        self,
        units: Any = None,
        y_label: str = "output y",
        u_label: str = "input u",
        label: Optional[str] = None,
        ts: Optional[float] = None,
        axes: Any = None,
        title: Optional[str] = None,
    ) -> Any:
        """Draw output and reference, input with its bounds, and the sliding variable over time.

        Parameters
        ----------
        units : str or dict, optional
            ``"deg"`` (or ``"degree"``, ``"degrees"``, ``"°"``) draws a run computed in rad in
            degrees (both sides; ``"rad"`` as computed); or ``{"y": "deg", "u": ("N m",
            "label")}`` per side (``"y"``: output, reference and ``s``; ``"u"``: input). A unit
            the package cannot convert to is a ``ParameterError`` unless given as
            ``(text, "label")``: a label only, the values drawn as computed.
        y_label, u_label : str
            The signals' names (``"course ψ"``).
        label : str, optional
            This run's name in the legends.
        ts : float, optional
            Sampling period for the time axis (default ``self.ts``); time is in steps without one.
        axes : sequence of three matplotlib axes, optional
            Axes to draw into (to overlay runs: ``p = a.plot(); b.plot(axes=p.axes, label="b")``).
        title : str, optional
            The figure's title.

        Returns
        -------
        Plot
            ``Plot(figure, axes)`` (``fig, axes = res.plot()``), for restyling and saving.

        Raises
        ------
        ImportError
            Without matplotlib (the ``[plot]`` extra), saying so.

        Examples
        --------
        >>> import matplotlib
        >>> matplotlib.use("Agg")
        >>> import numpy as np
        >>> import smpc_rs as sr
        >>> ship, ctrl = sr.models.ShipCourse(ts=0.1), sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.5)
        >>> res = sr.simulate(ship, ctrl, 500, reference=0.1)
        >>> fig, axes = res.plot(units="deg", y_label="course ψ", u_label="rudder δ")
        >>> [ax.get_ylabel() for ax in axes]
        ['course ψ [deg]', 'rudder δ [deg]', 'sliding variable s [deg]']
        """
        from .plotting import plot_simulation

        return plot_simulation(self, units, y_label, u_label, label, ts, axes, title)

    def _overview(self) -> list[tuple[str, str]]:
        """(name, value) rows for ``repr`` and notebooks: length, bounds, and what happened."""
        e = np.abs(self.y - self.y_ref)
        duration = f", ts = {self.ts:g} s ({self.steps * self.ts:g} s)" if self.ts else ""
        rows = [("steps", f"{self.steps}{duration}")]
        if self.u_min is not None or self.u_max is not None:
            rows.append(("input bounds", f"[{_fmt(self.u_min)}, {_fmt(self.u_max)}]"))
        if self.diverged:
            rows.append(("diverged", f"at step {self.diverged_at}: {self.diverged_reason}"))
        rows += [
            ("max |y - y_d|", _fmt(float(np.nanmax(e)) if np.isfinite(e).any() else math.nan)),
            ("final |y - y_d|", _fmt(float(e[-1]))),
            ("max |u|", _fmt(float(np.nanmax(np.abs(self.u))) if np.isfinite(self.u).any() else math.nan)),
        ]
        bounded = [b for b in (self.u_min, self.u_max) if b is not None]
        if bounded:
            at_bound = np.isin(self.u, bounded)
            rows.append(("steps at a bound", f"{int(at_bound.sum())}"))
        return rows

    def __repr__(self) -> str:
        return "SimulationResult(" + ", ".join(f"{k}: {v}" for k, v in self._overview()) + ")"

    def _repr_html_(self) -> str:
        cells = "".join(f"<tr><th style='text-align:left'>{k}</th><td>{v}</td></tr>" for k, v in self._overview())
        return f"<table><caption>SimulationResult</caption>{cells}</table>"

    @keywords_checked
    def metrics(
        self,
        transient: Optional[int] = None,
        hf_cutoff: float = 0.25,
        settling_band: Optional[float] = None,
        settling_band_abs: Optional[float] = None,
    ) -> dict[str, float]:
        """This run's metrics, computed exactly as ``monte_carlo`` computes them.

        Window metrics cover ``k in [transient, steps)`` (default ``steps // 2``):
        ``rms_error``, ``max_abs_error``, ``max_abs_s``, ``effort`` (mean ``u^2``) and the
        chattering metrics ``tv_u`` (sum of ``|du|``), ``du_sign_changes`` (sign changes of
        ``du(k) = u(k) - u(k-1)``), ``rms_du`` and ``hf_share`` (the share of ``u``'s energy
        passed by a second-order Butterworth high-pass at ``hf_cutoff`` cycles per step);
        ``max_abs_u`` and ``max_abs_eta`` cover the whole run. A diverged run gives NaN.

        The step-response metrics cover the whole run, with ``e(k) = y(k) - y_d(k)`` and the
        run's reference step ``step = y_d(steps - 1) - y(0)``, times in units of ``ts`` (the
        plant's parameter ``ts``; in steps for a plant without one):

        * ``settling_time``: ``k_s ts``, where ``k_s`` is the first step from which
          ``|e(k)| < band`` holds to the end of the run (0 if it holds throughout). ``inf`` if
          the last step is outside the band (the run never settles); NaN if the band is
          relative and the step is zero (there is no band). ``band`` is ``settling_band``
          times ``|step|`` (default 0.02: 2 % of the step) or ``settling_band_abs`` (in the
          output's units; give at most one of the two).
        * ``overshoot``: ``max(0, max_k sign(step) e(k)) / |step|``, how far the output goes
          past the reference as a fraction of the step (0.1 is 10 %); NaN for a zero step.
        * ``iae``: ``ts sum_k |e(k)|``, the integral of the absolute error.

        A run with an ``estimator`` also reports, over the window, ``estimation_rms_y`` (RMS
        of ``y - y_hat``) and ``estimation_rms_d`` (RMS of ``d - d_hat``, with the filter's
        disturbance state); both are NaN for a run without one.

        Parameters
        ----------
        transient : int, optional
            First step of the window metrics; default ``steps // 2``.
        hf_cutoff : float
            Cutoff of ``hf_share`` in cycles per step, in (0, 0.5).
        settling_band : float, optional
            The settling band as a fraction of the step, in (0, 1]; default 0.02.
        settling_band_abs : float, optional
            The settling band's half-width in the output's units (instead of ``settling_band``).

        Returns
        -------
        dict of str to float
            Every metric by name (``rms_error`` .. ``estimation_rms_d``, the columns of ``monte_carlo``), as it reports
            it for this run.

        Raises
        ------
        ParameterError
            If an argument is out of its range, or both settling bands are given.

        Examples
        --------
        >>> import smpc_rs as sr
        >>> res = sr.simulate(sr.models.ShipCourse(ts=1.0), sr.SMPC(lam=[-0.9]), 400, reference=0.2)
        >>> m = res.metrics(settling_band_abs=0.01)
        >>> m["settling_time"], m["settling_time"] == res.settling_step(0.01) * res.ts
        (30.0, True)
        """
        transient = self.steps // 2 if transient is None else _args.size("transient", transient, min=0)
        out = _core.trajectory_metrics(
            self.y,
            self.y_ref,
            self.s,
            self.u,
            np.ascontiguousarray(self.eta).ravel(),
            self.eta.shape[1],
            transient,
            _args.real("hf_cutoff", hf_cutoff),
            _args.optional_real("settling_band", settling_band),
            _args.optional_real("settling_band_abs", settling_band_abs),
            1.0 if self.ts is None else self.ts,
            self.d,
            self.y_hat,
            self.d_hat,
        )
        return Keyed({name: float(v[0]) for name, v in out.items()}, "metrics", "metric", "metrics")


@keywords_checked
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
    estimator: Optional[EKF] = None,
    measurement_noise: float = 0.0,
    seed: int = 0,
) -> SimulationResult:
    """Run ``plant`` under ``controller`` for ``steps`` steps: one closed loop, in Rust.

    At each step the controller measures ``xi(k)`` and ``eta(k)``, evaluates its model (``model``,
    default the plant itself) there, and applies ``u(k)``; the plant advances under
    ``u(k) + d(k)``. The same run as run ``i`` of a ``monte_carlo`` study with the same draws,
    bit for bit.

    Parameters
    ----------
    plant : smpc_rs.models.Plant
        The true plant (a built-in model, ``Expression``, ``PythonPlant`` or ``StateSpace``).
    controller : SMPC, ReachingLawSMC or BoundaryLayerSMC
        The law; ``len(lam)`` must be ``plant.r - 1``.
    steps : int
        Number of steps ``k = 0 .. steps - 1``, in ``[1, 2**31]``.
    reference : float or array_like, default 0.0
        ``y_d``: a constant, or a 1-D array of ``>= steps + r`` samples
        ``y_d(0) .. y_d(steps + r - 1)`` (the law needs ``y_d(k + r)``).
    x0 : array_like, optional
        ``xi(0) = [y(0) .. y(r-1)]`` (default zeros); for a ``StateSpace`` plant its state
        ``x(0)`` (the law starts from ``xi(x(0))``).
    eta0 : array_like, optional
        ``eta(0)`` (default zeros); not for a ``StateSpace`` plant.
    disturbance : float or array_like, default 0.0
        The physical ``d(k)``: a constant or a 1-D array of ``>= steps`` samples (in the
        plant's input units for the built-in plants; the ship's ``d`` is in rudder radians).
    model : smpc_rs.models.Plant, optional
        The plant the controller believes (its ``f`` and ``g``): model mismatch. Default
        ``plant``; it must have the plant's ``r`` and ``eta_dim``.
    divergence_threshold : float, default inf
        Stop the run when ``|xi|``, ``|eta|`` or ``|u|`` exceeds it (default: only on
        non-finite values; ``monte_carlo`` defaults to ``1e6``).
    estimator : smpc_rs.estimation.EKF, optional
        The law sees the plant only through this filter (a copy, from its prior), fed the
        measured output (and the filter's ``measured`` states) with noise of std
        ``measurement_noise``; the disturbance estimate enters the law's prediction
        (``docs/theory.md``, section 16). ``metrics()`` then reports ``estimation_rms_y`` and
        ``estimation_rms_d``. The same run as run 0 of ``monte_carlo`` with the same ``seed``.
    measurement_noise : float, default 0.0
        Std of white Gaussian noise on each measured value (with an ``estimator``), or on each
        ``xi_i`` the law reads (without one).
    seed : int, default 0
        The key of the measurement noise's draws.

    Returns
    -------
    SimulationResult
        The recorded series (``y, u, s, s_bar, y_ref, d`` of shape ``(steps,)``, ``x`` of shape
        ``(steps, r)``, ``eta`` of shape ``(steps, eta_dim)``), whether and where the run
        diverged, and ``metrics()``, ``settling_step()``, ``plot()``.

    Raises
    ------
    ParameterError
        If a value is out of its range (named with the allowed range), e.g. ``steps < 1`` or a
        ``reference`` shorter than ``steps + r``.
    MismatchError
        If the controller, plant and model disagree (``lam`` and ``r``, shapes).
    ArgumentTypeError
        If an argument has the wrong type.
    MemoryError
        If the results cannot be allocated (before anything runs).
    KeyboardInterrupt
        On Ctrl-C, within about 50 ms.

    Warns
    -----
    ZeroDynamicsWarning
        If the run starts at an equilibrium whose zero dynamics are unstable.

    See Also
    --------
    monte_carlo : many runs with drawn disturbances and parameters.
    SMPC.bind : the same law stepped from your own loop.

    Examples
    --------
    >>> import numpy as np
    >>> import smpc_rs as sr
    >>> ship = sr.models.ShipCourse(ts=0.1)
    >>> rudder = np.radians(35.0)
    >>> lam = sr.surface_from_poles([np.exp(-0.1 / 20.0)])  # a 20 s error time constant
    >>> ctrl = sr.SMPC(lam=lam, gamma=0.0, sigma=0.5, u_min=-rudder, u_max=rudder)
    >>> res = sr.simulate(ship, ctrl, 2000, reference=np.radians(10.0), disturbance=np.radians(2.0))
    >>> round(float(np.degrees(res.y[-1])), 2), res.settling_step(np.radians(0.5)) * res.ts
    (10.0, 71.7)

    Model mismatch, and a run that diverges (Theorem 1's counterexample ``gamma = 0.8, sigma = 0.5``):

    >>> sr.simulate(ship, ctrl, 2000, reference=0.1, model=ship.with_params(K=0.07)).diverged
    False
    >>> unstable = sr.SMPC(lam=[-0.5], gamma=0.8, sigma=0.5)
    >>> bad = sr.simulate(ship, unstable, 3000, x0=[0.001, 0.0], divergence_threshold=10.0)
    >>> bad.diverged, bad.diverged_reason
    (True, '|u| above threshold')
    """
    _controllers.plant_and_controller(plant, controller, model)
    xi0, eta0_list = engine_state(plant, x0, eta0)
    warn_if_unstable_at_start(plant, xi0, eta0_list)
    x0_arr, eta0_arr = np.array(xi0), np.array(eta0_list)
    out = _core.simulate(
        plant._core,
        controller,
        steps,
        _args.signal("reference", reference),
        _args.signal("disturbance", disturbance),
        x0_arr,
        eta0_arr,
        None if model is None else model._core,
        divergence_threshold,
        estimator_core(estimator),
        measurement_noise,
        seed,
    )
    return SimulationResult(**out, **run_description(plant, controller))  # type: ignore[arg-type]


def estimator_core(estimator: Any) -> Any:
    """The core filter of ``estimator`` (an ``smpc_rs.estimation.EKF`` or ``None``)."""
    if estimator is None:
        return None
    if not isinstance(estimator, EKF):
        raise _args.wrong_type("estimator", "an smpc_rs.estimation.EKF or None", estimator)
    return estimator._core


def run_description(plant: Plant, controller: Controller) -> dict[str, Any]:
    """The ``ts``, ``u_min``, ``u_max`` a result carries for its pictures, and a
    ``StateSpace`` plant's state names."""
    ts = plant.ts if isinstance(plant, StateSpace) else plant.params.get("ts")
    return {
        "state_names": plant.states if isinstance(plant, StateSpace) else None,
        "ts": None if ts is None else float(ts),
        "u_min": getattr(controller, "u_min", None),
        "u_max": getattr(controller, "u_max", None),
    }


def _fmt(v: Optional[float]) -> str:
    return "none" if v is None else f"{v:.4g}"
