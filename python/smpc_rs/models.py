"""Built-in plants in the paper's normal form (1).

Each model is a thin Python handle on a Rust plant: parameters are validated in
Rust once, at construction, and are readable by name (``plant.params``) so
studies can perturb them (``plant.with_params(K=0.07)``). The built-in models'
constructors and the ``Parameters`` sections of their docstrings come from the core's
list of them (``_builtin.BuiltinModel``): each parameter's name, default and meaning
are written once, in its Rust model (``src/plant/``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Callable, Optional, Union

from . import _args, _core
from ._builtin import BuiltinModel
from ._expression import Expression
from ._keywords import keywords_checked
from ._plant import Plant, _named
from .statespace import StateSpace

__all__ = [
    "Plant",
    "ShipCourse",
    "Manipulator",
    "InternalBenchmark",
    "NonMinimumPhase",
    "Expression",
    "PythonPlant",
    "StateSpace",
]


class ShipCourse(BuiltinModel):
    """The paper's Example 1, eq. (26): the Nomoto-Norrbin ship's course dynamics.

    ``T psi'' + psi' + alpha psi'^3 + d = K delta`` discretized by forward differences
    (``x1 = psi(k)``, ``x2 = psi(k+1)``, ``r = 2``, no ``eta``):
    ``f = (ts/T - 1) x1 + (2 - ts/T) x2 - alpha/(T ts) (x2 - x1)^3``, ``g = ts^2 K / T``. The
    disturbance enters as in the paper's ``f``, with gain ``-ts^2 K / T``, so ``d`` is in
    rudder-angle units (a ``d`` of 2 degrees is a yaw moment the rudder holds at 2 degrees).

    Raises
    ------
    ParameterError
        If a parameter is not finite, or out of the model's range (a time constant or a
        sampling period that is not positive, ...).
    ArgumentTypeError
        If a parameter is not a real number.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> ship = sr.models.ShipCourse(ts=0.1)
    >>> ship.r, ship.eta_dim, ship.params
    (2, 0, {'ts': 0.1, 'T': 114.64, 'K': 0.063, 'alpha': 30.0})
    >>> ship.with_params(K=0.07).params["K"]  # the same ship with another gain (a model mismatch)
    0.07
    """

    if TYPE_CHECKING:  # what type checkers and editors see (the names tested equal to the core's)

        def __init__(self, ts: float = ..., T: float = ..., K: float = ..., alpha: float = ...) -> None: ...

    def xi_from_heading(self, psi: float, yaw_rate: float) -> list[float]:
        """The normal-form state from what a compass and a rate gyro give.

        Parameters
        ----------
        psi : float
            Heading (rad).
        yaw_rate : float
            Yaw rate ``r = psi'`` (rad/s).

        Returns
        -------
        list of float
            ``xi = [psi(k), psi(k+1)] = [psi, psi + ts r]``, by the forward difference that turns
            (25) into (26).

        Examples
        --------
        >>> import smpc_rs as sr
        >>> sr.models.ShipCourse(ts=0.1).xi_from_heading(psi=0.1, yaw_rate=0.01)
        [0.1, 0.101]
        """
        psi, yaw_rate = _args.real("psi", psi), _args.real("yaw_rate", yaw_rate)
        return [psi, psi + self.params["ts"] * yaw_rate]


class Manipulator(BuiltinModel):
    """The one-joint rigid arm of Remark 1, ``J th'' + b th' + m grav l sin(th) = tau + d``, ``J = m l^2``.

    Discretized by forward differences (``x1 = th(k)``, ``x2 = th(k+1)``, ``r = 2``, no
    ``eta``): ``x2(k+1) = 2 x2 - x1 - (b ts/J)(x2 - x1) - (ts^2 m grav l/J) sin x1 + (ts^2/J)(u + d)``;
    torque and disturbance gain ``ts^2 / J``.

    Raises
    ------
    ParameterError
        If a parameter is not finite, or out of the model's range (a time constant or a
        sampling period that is not positive, ...).
    ArgumentTypeError
        If a parameter is not a real number.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> arm = sr.models.Manipulator()
    >>> arm.r, arm.disturbance_gain  # ts^2 / (m l^2)
    (2, 0.0001)
    """

    if TYPE_CHECKING:  # what type checkers and editors see (the names tested equal to the core's)

        def __init__(
            self, ts: float = ..., m: float = ..., l: float = ..., b: float = ..., grav: float = ...
        ) -> None: ...

    def xi_from_angle(self, theta: float, rate: float) -> list[float]:
        """The normal-form state from the joint angle and its rate.

        Parameters
        ----------
        theta : float
            Joint angle (rad).
        rate : float
            Its rate (rad/s).

        Returns
        -------
        list of float
            ``xi = [theta, theta + ts rate]``, the forward difference of the discretization.

        Examples
        --------
        >>> import smpc_rs as sr
        >>> sr.models.Manipulator(ts=0.01).xi_from_angle(0.5, 1.0)
        [0.5, 0.51]
        """
        theta, rate = _args.real("theta", theta), _args.real("rate", rate)
        return [theta, theta + self.params["ts"] * rate]


class InternalBenchmark(BuiltinModel):
    """A plant with ``r = 2`` and two internal states: the case of the paper's Section 3.4.

    ``f = a1 sin(x1) + a2 x2 + a3 tanh(eta1)``, ``g = b0 + b1/(1 + x1^2)``, ``d`` additive,
    ``eta1(k+1) = c1 eta1 + c2 sin(x2)``, ``eta2(k+1) = c3 eta2 + c4 eta1 x1/(1 + x1^2)``
    (stable internal dynamics for ``|c1|, |c3| < 1``).

    Raises
    ------
    ParameterError
        If a parameter is not finite, or out of the model's range (a time constant or a
        sampling period that is not positive, ...).
    ArgumentTypeError
        If a parameter is not a real number.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> plant = sr.models.InternalBenchmark()
    >>> plant.r, plant.eta_dim
    (2, 2)
    """

    if TYPE_CHECKING:  # what type checkers and editors see (the names tested equal to the core's)

        def __init__(
            self,
            a1: float = ...,
            a2: float = ...,
            a3: float = ...,
            b0: float = ...,
            b1: float = ...,
            c1: float = ...,
            c2: float = ...,
            c3: float = ...,
            c4: float = ...,
        ) -> None: ...


class NonMinimumPhase(BuiltinModel):
    """A plant with unstable internal dynamics: the case the paper's ISS assumption excludes.

    ``r = 2``, one internal state, ``d`` additive: ``f = a tanh(eta1) + 0.5 x2``, ``g = 1``,
    ``eta1(k+1) = c eta1 + b x1``. With ``|c| > 1`` the law still drives ``s -> 0`` and tracks
    exactly while ``eta`` grows like ``c^k`` (Assumption 1, Theorem 2;
    ``analysis.internal_dynamics_bounded`` tells the cases apart).

    Raises
    ------
    ParameterError
        If a parameter is not finite, or out of the model's range (a time constant or a
        sampling period that is not positive, ...).
    ArgumentTypeError
        If a parameter is not a real number.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> plant = sr.models.NonMinimumPhase()
    >>> res = sr.simulate(plant, sr.SMPC(lam=[-0.5], gamma=0.0, sigma=0.0), 100, reference=0.1, eta0=[0.01])
    >>> bool(abs(res.y[-1] - 0.1) < 1e-12), bool(abs(res.eta[-1, 0]) > 1e3)  # exact tracking, eta unbounded
    (True, True)
    """

    if TYPE_CHECKING:  # what type checkers and editors see (the names tested equal to the core's)

        def __init__(self, a: float = ..., b: float = ..., c: float = ...) -> None: ...


class PythonPlant(Plant):
    """A plant in normal form (1) whose equations are Python callables, for prototyping.

    It runs in ``simulate``, ``monte_carlo`` and ``sweep``, but every evaluation calls
    Python with the GIL held: it runs on one thread and is orders of magnitude slower
    than a built-in or ``Expression`` plant (use ``Expression`` once the model settles).

    Parameters
    ----------
    r : int
        Relative degree.
    eta_dim : int
        Dimension of the internal state.
    f, g : callable
        ``f(x, eta, params) -> float`` and ``g(x, eta, params) -> float``: the ``x_r``
        equation. ``x`` and ``eta`` are lists of floats, ``params`` a dict name -> float.
    p : callable, optional
        ``p(x, eta, params) -> sequence of eta_dim floats``, the internal dynamics (omit for
        ``eta_dim = 0``).
    dgain : float or callable, default 1.0
        The disturbance gain: a finite float, or a callable of ``params``.
    params : mapping of str to float, optional
        Named parameters (uncertain in studies like a built-in plant's).

    Raises
    ------
    ParameterError
        If a count is wrong, a parameter not finite, or ``dgain`` not finite at ``params``.
    ArgumentTypeError
        If ``f``, ``g`` or ``p`` is not callable.

    Notes
    -----
    The callables are called for live runs only, at states that passed the divergence
    checks: once a run stops (a state or input beyond ``divergence_threshold``, a
    non-finite value), they are not called for it again, so a run that stops at step 7
    reports ``diverged_at = 7`` as the same ``Expression`` plant does, whatever ``f``
    would do beyond the threshold; the spare lanes of a partial batch are never
    evaluated (``runs=1`` costs one evaluation per step of ``f`` and ``g`` for the plant
    and one for the controller's model). An exception raised by a callable for a live run
    stops the whole call and propagates to the caller with its traceback (that call only:
    not to other calls on this plant or its copies); a callable returning NaN flags the
    run as diverged; a ``dgain`` that is not finite stops a run at ``k = 0`` at drawn
    parameters. A callable may itself run ``simulate`` or ``monte_carlo`` on a
    ``PythonPlant``; nested more than 32 deep, that raises ``RecursionError``.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> proto = sr.models.PythonPlant(
    ...     r=2,
    ...     eta_dim=0,
    ...     f=lambda x, eta, p: 0.5 * x[1] - p["a"] * x[0] ** 3,
    ...     g=lambda x, eta, p: 1.0,
    ...     params={"a": 0.1},
    ... )
    >>> proto.drift_gain([0.5, 0.2])
    (0.08750000000000001, 1.0)
    >>> sr.simulate(proto, sr.SMPC(lam=[-0.5]), steps=200, reference=0.1).diverged
    False
    """

    _kind = "PythonPlant"

    @keywords_checked
    def __init__(
        self,
        r: int,
        eta_dim: int,
        f: Callable[..., float],
        g: Callable[..., float],
        p: Optional[Callable[..., Sequence[float]]] = None,
        dgain: Union[float, Callable[..., float]] = 1.0,
        params: Optional[Mapping[str, float]] = None,
    ) -> None:
        r = _args.size("PythonPlant.r", r, min=0)
        eta_dim = _args.size("PythonPlant.eta_dim", eta_dim, min=0)
        _args.function("PythonPlant.f", f)
        _args.function("PythonPlant.g", g)
        if eta_dim > 0:
            _args.function("PythonPlant.p", p, f"callable when eta_dim = {eta_dim} > 0")
        elif p is not None:
            _args.function("PythonPlant.p", p, "callable or None")
        if not callable(dgain):
            dgain = _args.finite("PythonPlant.dgain", dgain)
        self._callables = (f, g, p, dgain)
        self._core = _core.Plant.python(r, eta_dim, f, g, p, dgain, list(_named("PythonPlant", params or {}).items()))

    # Each use of the core plant (a simulate or monte_carlo call, a drift_gain) gets a copy
    # of its own (`with_params({})`), whose callables keep the exceptions they raise for
    # that use alone and know how deeply PythonPlant calls nest on this thread.
    @property
    def _core(self) -> _core.Plant:
        return self._plant.with_params({})

    @_core.setter
    def _core(self, plant: _core.Plant) -> None:
        self._plant = plant

    def _identity(self) -> tuple:
        return (self._kind, tuple(id(c) for c in self._callables), tuple(self.params.items()))

    def _init_args(self) -> dict:
        f, g, p, dgain = self._callables
        return dict(r=self.r, eta_dim=self.eta_dim, f=f, g=g, p=p, dgain=dgain, params=self.params)

    def __repr__(self) -> str:
        f, g, p, _ = self._callables
        name = lambda c: getattr(c, "__name__", repr(c))  # noqa: E731
        return f"PythonPlant(r={self.r}, eta_dim={self.eta_dim}, f={name(f)}, g={name(g)}, params={self.params!r})"
