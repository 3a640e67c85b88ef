"""Closed-loop theory of the SMPC law with an exact model (pure Python/NumPy).

Equation numbers refer to the seed paper; the derivation is in ``docs/theory.md``.

With the exact model, ``weight = 0`` (law (14)) and no input bounds, any plant in
normal form (1) under the law gives

* eq. (16): ``s(k+1) = -gamma s(k) - sigma s_bar(k) + w(k)``,
* eq. (18): ``s_bar(k) = w(k-1) - gamma s(k-1)`` for ``k >= 1`` (``s_bar(0) = 0``),

where ``w(k) = plant.disturbance_gain * d(k)`` is the matched disturbance entering
``x_r(k+1)`` (the paper's ``d(k)``). Substituting (18) into (16):

    s(k+1) + gamma s(k) - gamma sigma s(k-1) = v(k),   v(k) = w(k) - sigma w(k-1),

for ``k >= 0`` with ``s(-1) = 0, w(-1) = 0``. Its characteristic polynomial is
``z^2 + gamma z - gamma sigma`` (not the paper's ``z = sigma``, proof of Theorem 1),
stable for ``gamma`` in (-1, 1), ``sigma`` in [0, 1) exactly when
``gamma (1 + sigma) < 1``. Under the paper's assumption (20), ``|v(k)| <= mu``, the
tight bound on ``|s|`` is ``mu * ||h||_1`` (``h`` the impulse response from ``v`` to
``s``), which exceeds the paper's ``eps + mu`` whenever ``gamma != 0``.

With ``integral_gain = kappa > 0`` (offset-free tracking, ``docs/theory.md`` Section 14)
the disturbance estimate adds the pole ``1 - kappa``: the polynomial is
``(z^2 + gamma z - gamma sigma)(z - 1 + kappa)``, stable when also ``0 < kappa < 2``,
and the recursion's ``w`` becomes the estimation error ``w - d^``. The functions of
poles, region and response take ``integral_gain=`` (default 0: the paper's law).

Section 3.4 / Theorem 2: :func:`internal_dynamics_bounded` drives ``eta(k+1) = p(xi, eta)``
with bounded ``xi`` to tell an ISS internal dynamics from an unstable one.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Optional, Union

import numpy as np

from . import _args, _core
from ._keywords import keywords_checked
from ._plant import plant_argument
from .exceptions import ParameterError, SmpcWarning
from .zero_dynamics import ZeroDynamics, ZeroDynamicsWarning, zero_dynamics

#: A 1-D sequence of floats or a numpy array.
FloatArray = Union[Sequence[float], np.ndarray]

__all__ = [
    "characteristic_polynomial",
    "sliding_poles",
    "spectral_radius",
    "is_stable",
    "UnstableDesignWarning",
    "unstable_poles",
    "unstable_design",
    "warn_if_unstable_design",
    "quiet_design_warnings",
    "stability_boundary",
    "stability_region",
    "boundary_distance",
    "impulse_response",
    "impulse_l1_norm",
    "ultimate_bound",
    "paper_bound",
    "sliding_response",
    "worst_case_disturbance",
    "physical_disturbance",
    "InternalDynamicsResult",
    "internal_dynamics_bounded",
    "ZeroDynamics",
    "ZeroDynamicsWarning",
    "zero_dynamics",
]


# ---------------------------------------------------------------- validation


def _smpc_range(name: str, value: Any) -> float:
    """``value`` checked against the interval the SMPC constructor allows for ``name``."""
    x = _args.finite(name, value)
    lo, hi, lo_closed, hi_closed, text = _core.SMPC_RANGES[name]
    if not ((x >= lo if lo_closed else x > lo) and (x <= hi if hi_closed else x < hi)):
        raise _args.out_of_range(name, f"in {text}", x)
    return x


def _gamma(value: Any) -> float:
    return _smpc_range("gamma", value)


def _sigma(value: Any) -> float:
    return _smpc_range("sigma", value)


def _kappa(value: Any) -> float:
    return _smpc_range("integral_gain", value)


def _nonneg(name: str, value: Any) -> float:
    x = _args.finite(name, value)
    if x < 0.0:
        raise _args.out_of_range(name, "a finite number >= 0", x)
    return x


def _count(name: str, value: Any, minimum: int = 1) -> int:
    return _args.integer(name, value, min=minimum)


def _grid(name: str, values: Any, check: Any) -> np.ndarray:
    """A non-empty 1-D float array; every element passes ``check`` (which names the scalar)."""
    shape = np.shape(values)
    if len(shape) != 1 or shape[0] == 0:
        raise ParameterError(
            f"{name} must be a non-empty 1-D sequence, got shape {shape}", name, "a non-empty 1-D sequence", shape
        )
    return np.array([check(v) for v in values], dtype=np.float64)


# ---------------------------------------------------------------- poles and region


@keywords_checked
def characteristic_polynomial(gamma: float, sigma: float, integral_gain: float = 0.0) -> np.ndarray:
    """Coefficients of the sliding dynamics' characteristic polynomial ``z^2 + gamma z - gamma sigma``.

    With the exact model, ``weight = 0`` and no bounds, ``s`` obeys
    ``s(k+1) + gamma s(k) - gamma sigma s(k-1) = v(k)`` (docs/theory.md, Section 3).

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    integral_gain : float, optional
        ``kappa`` of the offset-free law, in [0, 2) (docs/theory.md, Section 14); default 0,
        the paper's law.

    Returns
    -------
    numpy.ndarray
        ``[1, gamma, -gamma sigma]``, highest power first (as ``numpy.roots`` takes them);
        four coefficients for ``kappa > 0``.

    Raises
    ------
    ParameterError
        If ``gamma`` is outside (-1, 1) or ``sigma`` outside [0, 1).
    ArgumentTypeError
        If either is not a real number.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> print(analysis.characteristic_polynomial(0.5, 0.5))
    [ 1.    0.5  -0.25]
    >>> print(analysis.characteristic_polynomial(0.5, 0.5, integral_gain=1.0))
    [ 1.    0.5  -0.25  0.  ]
    """
    g, s, kappa = _gamma(gamma), _sigma(sigma), _kappa(integral_gain)
    paper = np.array([1.0, g, -g * s])
    return paper if kappa == 0.0 else np.polymul(paper, [1.0, kappa - 1.0])


def _estimate_pole(poles: np.ndarray, integral_gain: float) -> np.ndarray:
    """``poles`` with the offset-free law's pole ``1 - kappa`` (for ``kappa > 0``) in its
    place by modulus, dominant first."""
    kappa = _kappa(integral_gain)
    if kappa == 0.0:
        return poles
    pole = 1.0 - kappa
    at = int(np.searchsorted(-np.abs(poles), -abs(pole), side="right"))
    return np.insert(poles, at, pole)


@keywords_checked
def sliding_poles(gamma: float, sigma: float, integral_gain: float = 0.0) -> np.ndarray:
    """The two roots of ``z^2 + gamma z - gamma sigma``: the poles of the sliding dynamics.

    For ``gamma > 0, sigma > 0`` the roots are real with opposite signs and the negative
    one dominates (alternating reaching); for ``gamma < 0`` they are real and positive if
    ``sigma <= -gamma / 4`` (monotone reaching) and a complex pair of modulus
    ``sqrt(-gamma sigma)`` otherwise; ``gamma = 0`` gives a double root at 0 (dead-beat).

    With ``integral_gain = kappa > 0`` the third pole ``1 - kappa`` of the disturbance
    estimate is inserted by modulus (three poles, dominant first).

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    integral_gain : float, optional
        ``kappa`` of the offset-free law, in [0, 2) (docs/theory.md, Section 14); default 0,
        the paper's law.

    Returns
    -------
    numpy.ndarray
        Shape ``(2,)`` (``(3,)`` for ``kappa > 0``): ``float64`` when the discriminant ``gamma (gamma + 4 sigma)`` is
        ``>= 0`` (real roots), else a ``complex128`` conjugate pair. The dominant root
        (largest modulus) first; for a complex pair the one with positive imaginary part first.

    Raises
    ------
    ParameterError
        If ``gamma`` is outside (-1, 1) or ``sigma`` outside [0, 1).
    ArgumentTypeError
        If either is not a real number.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> print(analysis.sliding_poles(0.8, 0.5).round(3))  # Theorem 1's counterexample: a pole outside
    [-1.148  0.348]
    >>> print(analysis.sliding_poles(-0.5, 0.5).round(3))
    [0.25+0.433j 0.25-0.433j]
    """
    g, s = _gamma(gamma), _sigma(sigma)
    c = -g * s
    disc = g * g + 4.0 * g * s
    if g == 0.0:
        return _estimate_pole(np.zeros(2), integral_gain)
    if disc >= 0.0:
        # Cancellation-free quadratic formula: q has the larger modulus, c / q the smaller.
        q = -0.5 * (g + math.copysign(math.sqrt(disc), g))
        if q == 0.0:  # a subnormal gamma: -gamma / 2 underflows; the roots are -gamma and ~0
            return _estimate_pole(np.array([-g, 0.0]), integral_gain)
        return _estimate_pole(np.array([q, c / q]), integral_gain)
    re, im = -0.5 * g, 0.5 * math.sqrt(-disc)
    return _estimate_pole(np.array([complex(re, im), complex(re, -im)]), integral_gain)


@keywords_checked
def spectral_radius(gamma: float, sigma: float, integral_gain: float = 0.0) -> float:
    """The largest pole modulus: the asymptotic per-step growth (``> 1``) or decay factor of ``|s|``.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    integral_gain : float, optional
        ``kappa`` of the offset-free law, in [0, 2) (docs/theory.md, Section 14); default 0,
        the paper's law.

    Returns
    -------
    float
        ``max |z|`` over the :func:`sliding_poles`.

    Raises
    ------
    ParameterError
        If ``gamma`` is outside (-1, 1) or ``sigma`` outside [0, 1).
    ArgumentTypeError
        If either is not a real number.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> round(analysis.spectral_radius(0.8, 0.5), 4)
    1.1483
    """
    return float(np.max(np.abs(sliding_poles(gamma, sigma, integral_gain))))


@keywords_checked
def is_stable(gamma: float, sigma: float, integral_gain: float = 0.0) -> bool:
    """Whether every sliding pole lie strictly inside the unit circle (Jury test, no root finding).

    For ``z^2 + a1 z + a0`` (``a1 = gamma, a0 = -gamma sigma``) Jury's conditions are
    ``|a0| < 1``, ``1 + a1 + a0 > 0`` and ``1 - a1 + a0 > 0``. In the allowed ranges the
    first two always hold, so this is ``gamma (1 + sigma) < 1``: about 31 % of the paper's
    square ``0 < gamma, sigma < 1`` is unstable (Theorem 1 claims all of it is stable).
    With ``integral_gain = kappa > 0`` also ``|1 - kappa| < 1``, which every ``kappa`` in
    ``(0, 2)`` satisfies.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    integral_gain : float, optional
        ``kappa`` of the offset-free law, in [0, 2) (docs/theory.md, Section 14); default 0,
        the paper's law.

    Returns
    -------
    bool
        ``True`` if the sliding dynamics with the exact model are asymptotically stable.

    Raises
    ------
    ParameterError
        If ``gamma`` is outside (-1, 1) or ``sigma`` outside [0, 1).
    ArgumentTypeError
        If either is not a real number.

    See Also
    --------
    stability_region : the same on a grid.
    stability_boundary : the curve ``gamma (1 + sigma) = 1``.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> analysis.is_stable(0.5, 0.5), analysis.is_stable(0.8, 0.5)
    (True, False)
    """
    g, s, kappa = _gamma(gamma), _sigma(sigma), _kappa(integral_gain)
    a1, a0 = g, -g * s
    paper = abs(a0) < 1.0 and 1.0 + a1 + a0 > 0.0 and 1.0 - a1 + a0 > 0.0
    return bool(paper and (kappa == 0.0 or abs(1.0 - kappa) < 1.0))


class UnstableDesignWarning(SmpcWarning):
    """An SMPC design whose closed loop with the exact model is unstable (``unstable_design``):
    warned when such a controller is built, and once per sweep for its unstable grid points."""


#: The parameters that decide whether the analysis applies to an SMPC law (see ``unstable_design``).
DESIGN_PARAMETERS = ("gamma", "sigma", "horizon", "weight", "rate_weight", "u_min", "u_max", "du_min", "du_max")


@keywords_checked
def unstable_poles(params: Any) -> Optional[np.ndarray]:
    """The poles of ``z^2 + gamma z - gamma sigma`` (``sliding_poles``) when SMPC's law with
    these parameters (``controller.params``) makes the closed loop with the exact model
    unstable; ``None`` where it does not or the analysis proves nothing.

    The analysis applies to the one-step law (``horizon = 1``) with ``weight = 0``,
    ``rate_weight = 0`` and no input or rate limits: with the exact model the sliding variable
    obeys ``s(k+1) + gamma s(k) - gamma sigma s(k-1) = v(k)`` (docs/theory.md, sections 3-4),
    unstable when a root lies outside the unit circle (on it, ``|z| = 1``, the response may
    stay bounded: not proven). Values out of the law's ranges give ``None`` (the controller
    refuses them)."""
    limits = ("u_min", "u_max", "du_min", "du_max")
    if params.get("horizon", 1) != 1 or params.get("weight", 0.0) != 0.0 or params.get("rate_weight", 0.0) != 0.0:
        return None
    if any(params.get(k) is not None for k in limits):
        return None
    try:
        poles = sliding_poles(params["gamma"], params["sigma"])
    except (KeyError, TypeError, ValueError):
        return None
    return poles if float(np.max(np.abs(poles))) > 1.0 else None


#: What the poles of ``unstable_poles`` mean, for the messages.
UNSTABLE_REGION = "outside the unit circle; the stable region is gamma (1 + sigma) < 1"


@keywords_checked
def unstable_design(params: Any) -> Optional[str]:
    """``unstable_poles`` in words, or ``None``.

    Examples
    --------
    >>> from smpc_rs.analysis import unstable_design
    >>> print(unstable_design(dict(gamma=0.8, sigma=0.5, horizon=1, weight=0.0, rate_weight=0.0))[68:])
    are -1.148 and 0.3483, outside the unit circle; the stable region is gamma (1 + sigma) < 1
    """
    poles = unstable_poles(params)
    if poles is None:
        return None
    poly = f"z^2 + gamma z - gamma sigma (gamma = {params['gamma']}, sigma = {params['sigma']})"
    return f"the poles of {poly} are {poles[0]:.4g} and {poles[1]:.4g}, {UNSTABLE_REGION}"


#: Set while controllers are built by code that reports their stability itself (a sweep, tuning).
_QUIET = contextvars.ContextVar("smpc_rs_quiet_design_warnings", default=False)


@contextlib.contextmanager
def quiet_design_warnings() -> Iterator[None]:
    """Builds SMPC controllers without ``UnstableDesignWarning`` inside the block (in this
    thread or task only): for code that says itself what is unstable (a sweep warns once
    listing its grid points; tuning prunes such points)."""
    token = _QUIET.set(True)
    try:
        yield
    finally:
        _QUIET.reset(token)


def warn_if_unstable_design(controller: Any, stacklevel: int = 2) -> None:
    """Warns (``UnstableDesignWarning``) when ``unstable_design`` proves ``controller``'s
    closed loop with the exact model unstable; ``stacklevel`` as in ``warnings.warn``."""
    if _QUIET.get():
        return
    why = unstable_design(controller.params)
    if why is not None:
        message = f"{type(controller).__name__}: the closed loop with the exact model is unstable: {why}"
        warnings.warn(UnstableDesignWarning(message), stacklevel=stacklevel + 1)


@keywords_checked
def stability_boundary(sigma: Any) -> Any:
    """The boundary ``gamma = 1 / (1 + sigma)`` of the stable region.

    On it the pole ``z = -1`` is on the unit circle; ``gamma`` below it is stable.

    Parameters
    ----------
    sigma : float or array_like
        Feedback-correction rate(s), each in [0, 1).

    Returns
    -------
    float or numpy.ndarray
        ``1 / (1 + sigma)``, a float for a float, an array of the same length for an array.

    Raises
    ------
    ParameterError
        If a ``sigma`` is outside [0, 1), or an array is empty or not 1-D.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> round(analysis.stability_boundary(0.5), 4)
    0.6667
    >>> print(analysis.stability_boundary([0.0, 0.5]).round(4))
    [1.     0.6667]
    """
    if np.ndim(sigma) == 0:
        return 1.0 / (1.0 + _sigma(sigma))
    arr = _grid("sigma", sigma, _sigma)
    return 1.0 / (1.0 + arr)


@keywords_checked
def stability_region(gammas: FloatArray, sigmas: FloatArray, integral_gain: float = 0.0) -> np.ndarray:
    """:func:`is_stable` on a ``gamma x sigma`` grid.

    Parameters
    ----------
    gammas : array_like
        1-D grid of reaching rates, each in (-1, 1).
    sigmas : array_like
        1-D grid of correction rates, each in [0, 1).
    integral_gain : float, optional
        ``kappa`` of the offset-free law, in [0, 2) (docs/theory.md, Section 14); default 0,
        the paper's law.

    Returns
    -------
    numpy.ndarray
        Bool array of shape ``(len(gammas), len(sigmas))``; entry ``[i, j]`` is
        ``is_stable(gammas[i], sigmas[j], integral_gain)``.

    Raises
    ------
    ParameterError
        If a value is out of its range, or a grid is empty or not 1-D.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> print(analysis.stability_region([0.5, 0.8], [0.0, 0.5]))
    [[ True  True]
     [ True False]]
    """
    g = _grid("gammas", gammas, _gamma)
    s = _grid("sigmas", sigmas, _sigma)
    kappa = _kappa(integral_gain)
    return np.array([[is_stable(gi, sj, kappa) for sj in s] for gi in g], dtype=bool)


@keywords_checked
def boundary_distance(gamma: float, sigma: float) -> float:
    """Euclidean distance in the ``(gamma, sigma)`` plane to the stability boundary.

    The boundary is the curve ``{(1 / (1 + t), t) : 0 <= t <= 1}`` (its closure in the allowed
    ranges). Stationary points of ``(gamma - 1/u)^2 + (sigma + 1 - u)^2`` with ``u = 1 + t``
    solve ``u^4 - (1 + sigma) u^3 + gamma u - 1 = 0``; the minimum is taken over those in
    ``[1, 2]`` and the two end points.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).

    Returns
    -------
    float
        The distance (the same on either side of the boundary).

    Raises
    ------
    ParameterError
        If ``gamma`` is outside (-1, 1) or ``sigma`` outside [0, 1).
    ArgumentTypeError
        If either is not a real number.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> round(analysis.boundary_distance(0.5, 0.5), 4)
    0.1532
    """
    g, s = _gamma(gamma), _sigma(sigma)
    candidates = [1.0, 2.0]
    for root in np.roots([1.0, -(1.0 + s), 0.0, g, -1.0]):
        if abs(root.imag) < 1e-9 and 1.0 <= root.real <= 2.0:
            candidates.append(float(root.real))
    return float(min(math.hypot(g - 1.0 / u, s - (u - 1.0)) for u in candidates))


# ---------------------------------------------------------------- impulse response and bounds


@keywords_checked
def impulse_response(gamma: float, sigma: float, n: int) -> np.ndarray:
    """The impulse response ``h(0) .. h(n-1)`` from ``v`` to ``s`` of the sliding dynamics.

    ``h(j) = s(j+1)`` for ``v = delta`` from rest, under
    ``s(k+1) = -gamma s(k) + gamma sigma s(k-1) + v(k)``, so that from ``s(0) = 0``
    ``s(k) = sum_{j=0}^{k-1} h(k-1-j) v(j)``. ``h = 1, -gamma, gamma^2 + gamma sigma, ...``;
    its generating function is ``1 / (1 + gamma x - gamma sigma x^2)``.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    n : int
        Number of samples, ``>= 1``.

    Returns
    -------
    numpy.ndarray
        ``h``, shape ``(n,)``.

    Raises
    ------
    ParameterError
        If ``gamma`` or ``sigma`` is out of range or ``n < 1``.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> print(analysis.impulse_response(0.5, 0.5, 4))
    [ 1.    -0.5    0.5   -0.375]
    """
    g, s = _gamma(gamma), _sigma(sigma)
    n = _count("n", n)
    h = np.empty(n)
    prev, cur = 0.0, 1.0
    for j in range(n):
        h[j] = cur
        prev, cur = cur, -g * cur + g * s * prev
    return h


@keywords_checked
def impulse_l1_norm(gamma: float, sigma: float, rtol: float = 1e-12, max_terms: int = 1 << 26) -> float:
    """``||h||_1 = sum_j |h(j)|`` of the :func:`impulse_response`; ``inf`` if the loop is unstable.

    Sums ``h`` block-wise (``h(j) = e1' A^j e1`` for the companion matrix ``A``) until the
    rigorous tail bound ``sum_{j >= N} |h(j)| <= sum_{j >= N} (j + 1) rho^j`` (from
    ``h(j) = sum_{i=0}^{j} z1^i z2^(j-i)``, ``rho`` the spectral radius) is below ``rtol``
    times the partial sum, and returns partial sum plus tail bound.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    rtol : float, default 1e-12
        Relative accuracy, ``> 0``.
    max_terms : int, default 2**26
        Most terms summed (reached only for ``1 - rho < ~4e-7``; the result is then looser).

    Returns
    -------
    float
        An upper bound on ``||h||_1`` within relative ``rtol`` of it, or ``inf``.

    Raises
    ------
    ParameterError
        If an argument is out of its range.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> round(analysis.impulse_l1_norm(0.5, 0.5), 9)
    4.0
    """
    g, s = _gamma(gamma), _sigma(sigma)
    rtol = _args.finite("rtol", rtol)
    if not rtol > 0.0:
        raise _args.out_of_range("rtol", "a finite number > 0", rtol)
    max_terms = _count("max_terms", max_terms)
    if not is_stable(g, s):
        return math.inf
    if g == 0.0:
        return 1.0
    rho = spectral_radius(g, s)
    rho = min(rho * (1.0 + 1e-12) + 1e-300, math.nextafter(1.0, 0.0))  # guard against rounding in rho
    A = np.array([[-g, g * s], [1.0, 0.0]])
    block = 1024
    rows = np.empty((block, 2))  # rows[i] = e1' A^i
    rows[0] = (1.0, 0.0)
    for i in range(1, block):
        rows[i] = rows[i - 1] @ A
    A_block = np.linalg.matrix_power(A, block)
    state = np.array([1.0, 0.0])  # (h(j), h(j-1)) at j = 0
    total, n = 0.0, 0
    while True:
        total += float(np.sum(np.abs(rows @ state)))
        n += block
        state = A_block @ state
        tail = _tail_bound(rho, n)
        if tail <= rtol * total or n >= max_terms:
            return total + tail


def _tail_bound(rho: float, n: int) -> float:
    """``sum_{j >= n} (j + 1) rho^j = rho^n ((n + 1) / (1 - rho) + rho / (1 - rho)^2)``."""
    log_pow = n * math.log(rho) if rho > 0.0 else -math.inf
    if log_pow < -745.0:
        return 0.0
    return math.exp(log_pow) * ((n + 1) / (1.0 - rho) + rho / (1.0 - rho) ** 2)


@keywords_checked
def ultimate_bound(gamma: float, sigma: float, mu: float) -> float:
    """The tight bound ``mu ||h||_1`` on ``|s(k)|`` under ``|w(k) - sigma w(k-1)| <= mu`` (eq. (20)).

    From ``s(0) = 0`` it holds at every step; from any ``s(0)`` it bounds ``limsup |s|``.
    It is tight: :func:`worst_case_disturbance` attains it in the limit. It exceeds the
    paper's ``eps + mu`` (:func:`paper_bound`) whenever ``gamma != 0``.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    mu : float
        Bound on ``|v(k)| = |w(k) - sigma w(k-1)|``, ``>= 0`` (``w`` the matched disturbance).

    Returns
    -------
    float
        ``mu ||h||_1``; ``inf`` if the loop is unstable (whatever ``mu``).

    Raises
    ------
    ParameterError
        If an argument is out of its range.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> round(analysis.ultimate_bound(0.5, 0.5, 0.01), 9)  # four times the paper's bound
    0.04
    """
    g, s, m = _gamma(gamma), _sigma(sigma), _nonneg("mu", mu)
    norm = impulse_l1_norm(g, s)
    if math.isinf(norm):
        return math.inf
    return m * norm


@keywords_checked
def paper_bound(mu: float, eps: float = 0.0) -> float:
    """The paper's bound (proof of Theorem 1): ``|s(k+1)| <= eps + mu`` eventually, for any ``eps > 0``.

    Shown beside :func:`ultimate_bound`, the tight bound, which exceeds it for ``gamma != 0``.

    Parameters
    ----------
    mu : float
        Bound on ``|w(k) - sigma w(k-1)|``, ``>= 0``.
    eps : float, default 0.0
        The proof's ``eps``, ``>= 0``.

    Returns
    -------
    float
        ``eps + mu``.

    Raises
    ------
    ParameterError
        If ``mu`` or ``eps`` is negative or not finite.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> analysis.paper_bound(0.01)
    0.01
    """
    return _nonneg("eps", eps) + _nonneg("mu", mu)


@keywords_checked
def sliding_response(
    gamma: float, sigma: float, w: FloatArray, s0: float = 0.0, integral_gain: float = 0.0
) -> np.ndarray:
    """``s(0) .. s(n)`` as eqs. (16) and (18) predict it for a matched disturbance ``w(0) .. w(n-1)``.

    ``s(k+1) = -gamma s(k) - sigma s_bar(k) + w(k)``, ``s_bar(k+1) = w(k) - gamma s(k)``,
    ``s_bar(0) = 0``: what ``simulate`` gives with the exact model, ``weight = 0`` and no
    bounds (tested on every plant). With ``integral_gain = kappa > 0``, ``w(k)`` in both is
    the estimation error ``w(k) - d^(k)``, ``d^(k+1) = (1 - kappa) d^(k) + kappa w(k)``,
    ``d^(0) = 0`` (eqs. (14.2)-(14.3) of docs/theory.md).

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    w : array_like
        The matched disturbance ``w(k) = plant.disturbance_gain * d(k)``, 1-D, finite.
    s0 : float, default 0.0
        ``s(0)``.
    integral_gain : float, optional
        ``kappa`` of the offset-free law, in [0, 2); default 0, the paper's law.

    Returns
    -------
    numpy.ndarray
        ``s``, shape ``(len(w) + 1,)``.

    Raises
    ------
    ParameterError
        If ``gamma``, ``sigma`` or ``s0`` is out of range, or ``w`` is not 1-D or not finite.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> print(analysis.sliding_response(0.5, 0.5, [0.01, 0.01, 0.01]))
    [0.     0.01   0.     0.0075]
    """
    g, sg, kappa = _gamma(gamma), _sigma(sigma), _kappa(integral_gain)
    w_arr = _args.vector("w", w)
    if not np.all(np.isfinite(w_arr)):
        bad = int(np.flatnonzero(~np.isfinite(w_arr))[0])
        raise _args.out_of_range(f"w[{bad}]", "a finite number", float(w_arr[bad]))
    s = np.empty(w_arr.size + 1)
    s[0] = _args.finite("s0", s0)
    s_bar = d_hat = 0.0
    for k, wk in enumerate(w_arr):
        e = wk - d_hat
        s[k + 1] = -g * s[k] - sg * s_bar + e
        s_bar = e - g * s[k]
        d_hat = (1.0 - kappa) * d_hat + kappa * wk
    return s


@keywords_checked
def worst_case_disturbance(gamma: float, sigma: float, mu: float, steps: int) -> np.ndarray:
    """The matched disturbance that drives ``|s|`` to :func:`ultimate_bound`.

    ``w(0) .. w(steps-1)`` with ``|w(k) - sigma w(k-1)| <= mu`` (``w(-1) = 0``) maximising
    ``s(steps - 1)`` from ``s(0) = 0``, the last sample of
    ``simulate(plant, ctrl, steps, disturbance=physical_disturbance(plant, w))``. It sets
    ``v(k) = w(k) - sigma w(k-1) = mu sign(h(steps - 2 - k))`` for ``k <= steps - 2``
    (``v(steps-1) = 0``), giving ``s(steps-1) = mu sum_{j=0}^{steps-2} |h(j)|``. For
    ``gamma > 0`` this is an alternating disturbance of amplitude ``-> mu / (1 + sigma)``; for
    real positive poles a constant one.

    Parameters
    ----------
    gamma : float
        Reaching rate of the prediction model (7), in (-1, 1).
    sigma : float
        Feedback-correction rate of (8), in [0, 1).
    mu : float
        The bound of eq. (20), ``>= 0``.
    steps : int
        Length, ``>= 1``.

    Returns
    -------
    numpy.ndarray
        ``w``, shape ``(steps,)``.

    Raises
    ------
    ParameterError
        If an argument is out of its range.

    Examples
    --------
    >>> from smpc_rs import analysis
    >>> w = analysis.worst_case_disturbance(0.5, 0.5, 0.01, 200)
    >>> s = analysis.sliding_response(0.5, 0.5, w)
    >>> round(float(abs(s[199]) / analysis.ultimate_bound(0.5, 0.5, 0.01)), 6)
    1.0
    """
    g, s, m = _gamma(gamma), _sigma(sigma), _nonneg("mu", mu)
    steps = _count("steps", steps)
    v = np.zeros(steps)
    if steps > 1:
        h = impulse_response(g, s, steps - 1)
        v[: steps - 1] = m * np.where(h[::-1] >= 0.0, 1.0, -1.0)
    w = np.empty(steps)
    prev = 0.0
    for k in range(steps):
        prev = v[k] + s * prev
        w[k] = prev
    return w


@keywords_checked
def physical_disturbance(plant: Any, w: FloatArray) -> np.ndarray:
    """The physical disturbance ``d(k) = w(k) / plant.disturbance_gain`` for ``simulate``.

    Parameters
    ----------
    plant : smpc_rs.models.Plant
        The plant whose ``disturbance_gain`` maps ``d`` to the matched ``w``.
    w : array_like
        The matched disturbance, 1-D.

    Returns
    -------
    numpy.ndarray
        ``d``, the same shape as ``w``.

    Raises
    ------
    ParameterError
        If the plant's disturbance gain is zero or not finite.

    Examples
    --------
    >>> import smpc_rs as sr
    >>> from smpc_rs import analysis
    >>> print(analysis.physical_disturbance(sr.models.ShipCourse(ts=0.1), [1e-6]).round(4))
    [-0.182]
    """
    plant_argument("plant", plant)
    w_arr = _args.reals("w", w, "a float or an array of floats")
    gain = float(plant.disturbance_gain)
    if gain == 0.0 or not math.isfinite(gain):
        raise _args.out_of_range("plant.disturbance_gain", "finite and non-zero", gain)
    return w_arr / gain


# ---------------------------------------------------------------- internal dynamics (Section 3.4)


@dataclass(frozen=True)
class InternalDynamicsResult:
    """Outcome of :func:`internal_dynamics_bounded`.

    Attributes
    ----------
    bounded : bool
        The verdict: for every drive ``eta`` stayed finite and below ``blowup``, and its
        second-half max is at most ``growth_tol`` times its first-half max (plus ``1e-12``).
    max_abs_eta : float
        Largest ``|eta|`` over all drives (``inf`` if one blew up).
    first_half_max, second_half_max : float
        Largest ``|eta|`` over the first and the second half of the runs, over all drives.
    xi_bound : float
        The bound the drives kept ``|xi - reference|`` within.
    steps : int
        Length of each drive.
    drives : dict of str to (float, float)
        ``drives[name] = (max |eta| over the first half, max |eta| over the second half)``
        (``inf`` if ``|eta|`` passed ``blowup``).
    """

    bounded: bool
    max_abs_eta: float
    first_half_max: float
    second_half_max: float
    xi_bound: float
    steps: int
    drives: dict[str, tuple[float, float]] = field(repr=False)


def _drives(xi_bound: float, steps: int, r: int, seed: int, random_drives: int) -> dict[str, np.ndarray]:
    """Tracking-error sequences ``y_tilde(0 .. steps + r - 2)`` with ``|y_tilde| <= xi_bound``;
    ``xi_tilde(k) = [y_tilde(k) .. y_tilde(k + r - 1)]`` respects the chain structure of (1)."""
    n = steps + r - 1
    b = xi_bound
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    out = {
        "constant +bound": np.full(n, b),
        "constant -bound": np.full(n, -b),
        "alternating": b * np.where(k % 2 == 0, 1.0, -1.0),
    }
    for i in range(random_drives):
        out[f"random signs #{i}"] = b * rng.choice((-1.0, 1.0), size=n)
    return out


@keywords_checked
def internal_dynamics_bounded(
    plant: Any,
    xi_bound: float,
    steps: int = 2000,
    seed: int = 0,
    reference: float = 0.0,
    eta0: Optional[Sequence[float]] = None,
    random_drives: int = 4,
    growth_tol: float = 1.25,
    blowup: float = 1e12,
) -> InternalDynamicsResult:
    """Whether the internal dynamics stay bounded under bounded ``xi``: Theorem 2's assumption.

    Drives ``eta(k+1) = p(xi(k), eta(k))`` (``plant.internal``) with
    ``xi(k) = reference + xi_tilde(k)``, ``|xi_tilde_i(k)| <= xi_bound``, built from tracking
    errors ``y_tilde`` (constant ``+-xi_bound``, alternating, and ``random_drives`` random sign
    sequences from ``seed``) so that ``xi`` keeps the chain structure of (1). An ISS internal
    dynamics gives bounded ``eta`` for all of them; one with unstable zero dynamics
    (``NonMinimumPhase``) grows without bound while the law keeps ``s = 0``. A numerical
    test, not a proof (Section 3.4).

    Parameters
    ----------
    plant : smpc_rs.models.Plant
        The plant (its ``r``, ``eta_dim`` and ``internal``).
    xi_bound : float
        Bound on the drives' deviation from ``reference``, ``>= 0``.
    steps : int, default 2000
        Length of each drive, ``>= 2``.
    seed : int, default 0
        Seed of the random drives, ``>= 0``.
    reference : float, default 0.0
        The constant reference the drives deviate from.
    eta0 : sequence of float, optional
        ``eta(0)``, ``plant.eta_dim`` finite values (default zeros).
    random_drives : int, default 4
        Number of random sign drives, ``>= 0``.
    growth_tol : float, default 1.25
        Allowed growth of the second half's max over the first half's, ``>= 1``.
    blowup : float, default 1e12
        ``|eta|`` beyond which a drive counts as unbounded, ``> 0``.

    Returns
    -------
    InternalDynamicsResult
        The verdict ``bounded`` and the maxima per drive.

    Raises
    ------
    ParameterError
        If an argument is out of its range (``growth_tol < 1``, ``blowup <= 0``, ``eta0`` of
        the wrong length).

    Examples
    --------
    >>> import smpc_rs as sr
    >>> from smpc_rs import analysis
    >>> analysis.internal_dynamics_bounded(sr.models.NonMinimumPhase(c=0.5), xi_bound=0.1).bounded
    True
    >>> analysis.internal_dynamics_bounded(sr.models.NonMinimumPhase(c=1.1), xi_bound=0.1).bounded
    False
    """
    plant_argument("plant", plant)
    b = _nonneg("xi_bound", xi_bound)
    steps = _count("steps", steps, 2)
    seed = _count("seed", seed, 0)
    ref = _args.finite("reference", reference)
    random_drives = _count("random_drives", random_drives, 0)
    growth_tol = _args.finite("growth_tol", growth_tol)
    if growth_tol < 1.0:
        raise _args.out_of_range("growth_tol", "a finite number >= 1", growth_tol)
    blowup = _args.finite("blowup", blowup)
    if blowup <= 0.0:
        raise _args.out_of_range("blowup", "a finite number > 0", blowup)
    r, dim = int(plant.r), int(plant.eta_dim)
    if eta0 is None:
        eta_start = [0.0] * dim
    else:
        eta_start = _args.vector("eta0", eta0).tolist()
        if len(eta_start) != dim or not all(math.isfinite(v) for v in eta_start):
            allowed = f"{dim} finite values (plant.eta_dim)"
            raise ParameterError(f"eta0 must hold {allowed}, got {list(eta_start)}", "eta0", allowed, list(eta_start))
    half = steps // 2
    drives: dict[str, tuple[float, float]] = {}
    for name, y_tilde in _drives(b, steps, r, seed, random_drives).items():
        y = (ref + y_tilde).tolist()
        eta = list(eta_start)
        first = max((abs(v) for v in eta), default=0.0)
        second = 0.0
        for k in range(1, steps):
            eta = plant.internal(y[k - 1 : k - 1 + r], eta)
            size = max((abs(v) for v in eta), default=0.0)
            if not size <= blowup:  # also catches NaN
                if k < half:
                    first = math.inf
                second = math.inf
                break
            if k < half:
                first = max(first, size)
            else:
                second = max(second, size)
        drives[name] = (first, second)
    firsts = [f for f, _ in drives.values()]
    seconds = [s for _, s in drives.values()]
    bounded = all(math.isfinite(f) and math.isfinite(s) and s <= growth_tol * f + 1e-12 for f, s in drives.values())
    return InternalDynamicsResult(
        bounded=bounded,
        max_abs_eta=max(max(firsts), max(seconds)),
        first_half_max=max(firsts),
        second_half_max=max(seconds),
        xi_bound=b,
        steps=steps,
        drives=drives,
    )
