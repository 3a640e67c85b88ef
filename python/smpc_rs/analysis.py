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
from .exceptions import SmpcWarning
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
        raise ValueError(f"{name} must be a non-empty 1-D sequence, got shape {shape}")
    return np.array([check(v) for v in values], dtype=np.float64)


# ---------------------------------------------------------------- poles and region


def characteristic_polynomial(gamma: float, sigma: float) -> np.ndarray:
    """Coefficients ``[1, gamma, -gamma sigma]`` of ``z^2 + gamma z - gamma sigma`` (highest first)."""
    g, s = _gamma(gamma), _sigma(sigma)
    return np.array([1.0, g, -g * s])


def sliding_poles(gamma: float, sigma: float) -> np.ndarray:
    """The two roots of ``z^2 + gamma z - gamma sigma``, the poles of the sliding dynamics.

    Returns a ``float64`` array when the discriminant ``gamma (gamma + 4 sigma)`` is
    ``>= 0`` (real roots) and a ``complex128`` conjugate pair otherwise. Order: the
    dominant root (largest modulus) first; for a complex pair (equal moduli) the one
    with positive imaginary part first.

    For ``gamma > 0, sigma > 0`` the roots are real with opposite signs and the negative
    one dominates (alternating reaching); for ``gamma < 0`` they are real and positive if
    ``sigma <= -gamma / 4`` (monotone reaching) and a complex pair of modulus
    ``sqrt(-gamma sigma)`` otherwise; ``gamma = 0`` gives a double root at 0 (dead-beat).
    """
    g, s = _gamma(gamma), _sigma(sigma)
    c = -g * s
    disc = g * g + 4.0 * g * s
    if g == 0.0:
        return np.zeros(2)
    if disc >= 0.0:
        # Cancellation-free quadratic formula: q has the larger modulus, c / q the smaller.
        q = -0.5 * (g + math.copysign(math.sqrt(disc), g))
        if q == 0.0:  # a subnormal gamma: -gamma / 2 underflows; the roots are -gamma and ~0
            return np.array([-g, 0.0])
        return np.array([q, c / q])
    re, im = -0.5 * g, 0.5 * math.sqrt(-disc)
    return np.array([complex(re, im), complex(re, -im)])


def spectral_radius(gamma: float, sigma: float) -> float:
    """``max |z|`` over the two poles: the asymptotic per-step growth or decay factor of ``|s|``."""
    return float(np.max(np.abs(sliding_poles(gamma, sigma))))


def is_stable(gamma: float, sigma: float) -> bool:
    """Whether both poles lie strictly inside the unit circle (Jury test, no root finding).

    For ``z^2 + a1 z + a0`` (``a1 = gamma, a0 = -gamma sigma``) Jury's conditions are
    ``|a0| < 1``, ``1 + a1 + a0 > 0`` and ``1 - a1 + a0 > 0``. In the allowed ranges the
    first two always hold, so this is ``gamma (1 + sigma) < 1``.
    """
    g, s = _gamma(gamma), _sigma(sigma)
    a1, a0 = g, -g * s
    return bool(abs(a0) < 1.0 and 1.0 + a1 + a0 > 0.0 and 1.0 - a1 + a0 > 0.0)


class UnstableDesignWarning(SmpcWarning):
    """An SMPC design whose closed loop with the exact model is unstable (``unstable_design``):
    warned when such a controller is built, and once per sweep for its unstable grid points."""


#: The parameters that decide whether the analysis applies to an SMPC law (see ``unstable_design``).
DESIGN_PARAMETERS = ("gamma", "sigma", "horizon", "weight", "rate_weight", "u_min", "u_max", "du_min", "du_max")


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


def stability_boundary(sigma: Any) -> Any:
    """``gamma = 1 / (1 + sigma)``: the boundary ``gamma (1 + sigma) = 1`` of the stable region,
    where the pole ``z = -1`` is on the unit circle. Accepts a float or an array of sigmas in [0, 1)."""
    if np.ndim(sigma) == 0:
        return 1.0 / (1.0 + _sigma(sigma))
    arr = _grid("sigma", sigma, _sigma)
    return 1.0 / (1.0 + arr)


def stability_region(gammas: FloatArray, sigmas: FloatArray) -> np.ndarray:
    """``is_stable`` on a grid: bool array of shape ``(len(gammas), len(sigmas))``,
    entry ``[i, j]`` for ``(gammas[i], sigmas[j])``."""
    g = _grid("gammas", gammas, _gamma)
    s = _grid("sigmas", sigmas, _sigma)
    return np.array([[is_stable(gi, sj) for sj in s] for gi in g], dtype=bool)


def boundary_distance(gamma: float, sigma: float) -> float:
    """Euclidean distance in the ``(gamma, sigma)`` plane from the point to the boundary
    curve ``{(1 / (1 + t), t) : 0 <= t <= 1}`` (its closure in the allowed ranges).

    Stationary points of ``(gamma - 1/u)^2 + (sigma + 1 - u)^2`` with ``u = 1 + t`` solve
    ``u^4 - (1 + sigma) u^3 + gamma u - 1 = 0``; the minimum is over those in ``[1, 2]``
    and the two end points.
    """
    g, s = _gamma(gamma), _sigma(sigma)
    candidates = [1.0, 2.0]
    for root in np.roots([1.0, -(1.0 + s), 0.0, g, -1.0]):
        if abs(root.imag) < 1e-9 and 1.0 <= root.real <= 2.0:
            candidates.append(float(root.real))
    return float(min(math.hypot(g - 1.0 / u, s - (u - 1.0)) for u in candidates))


# ---------------------------------------------------------------- impulse response and bounds


def impulse_response(gamma: float, sigma: float, n: int) -> np.ndarray:
    """``h(0) .. h(n-1)``: the response ``s(j+1)`` to ``v = delta`` from rest of
    ``s(k+1) = -gamma s(k) + gamma sigma s(k-1) + v(k)``, so that from ``s(0) = 0``

        s(k) = sum_{j=0}^{k-1} h(k-1-j) v(j).

    ``h = 1, -gamma, gamma^2 + gamma sigma, ...``; its generating function is
    ``1 / (1 + gamma x - gamma sigma x^2)``.
    """
    g, s = _gamma(gamma), _sigma(sigma)
    n = _count("n", n)
    h = np.empty(n)
    prev, cur = 0.0, 1.0
    for j in range(n):
        h[j] = cur
        prev, cur = cur, -g * cur + g * s * prev
    return h


def impulse_l1_norm(gamma: float, sigma: float, rtol: float = 1e-12, max_terms: int = 1 << 26) -> float:
    """``||h||_1 = sum_j |h(j)|``; ``inf`` if the loop is unstable.

    Sums ``h`` block-wise (``h(j) = e1' A^j e1`` for the companion matrix ``A``) until the
    rigorous tail bound ``sum_{j >= N} |h(j)| <= sum_{j >= N} (j + 1) rho^j`` (from
    ``h(j) = sum_{i=0}^{j} z1^i z2^(j-i)``, ``rho`` the spectral radius) is below
    ``rtol`` times the partial sum, and returns partial sum plus tail bound: an upper
    bound on ``||h||_1`` within relative ``rtol`` of it (looser only if ``max_terms``
    is reached, which takes ``1 - rho < ~4e-7``).
    """
    g, s = _gamma(gamma), _sigma(sigma)
    rtol = _args.finite("rtol", rtol)
    if not rtol > 0.0:
        raise ValueError(f"rtol must be > 0, got {rtol}")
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


def ultimate_bound(gamma: float, sigma: float, mu: float) -> float:
    """Tight bound ``mu * ||h||_1`` on ``|s(k)|`` under ``|w(k) - sigma w(k-1)| <= mu`` (eq. (20)).

    From ``s(0) = 0`` it holds at every step; from any ``s(0)`` it bounds ``limsup |s|``.
    It is tight: :func:`worst_case_disturbance` attains it in the limit. ``inf`` if the
    loop is unstable (whatever ``mu``). Compare :func:`paper_bound`.
    """
    g, s, m = _gamma(gamma), _sigma(sigma), _nonneg("mu", mu)
    norm = impulse_l1_norm(g, s)
    if math.isinf(norm):
        return math.inf
    return m * norm


def paper_bound(mu: float, eps: float = 0.0) -> float:
    """The paper's claim (proof of Theorem 1): ``|s(k+1)| <= eps + mu`` eventually, for any ``eps > 0``."""
    return _nonneg("eps", eps) + _nonneg("mu", mu)


def sliding_response(gamma: float, sigma: float, w: FloatArray, s0: float = 0.0) -> np.ndarray:
    """``s(0) .. s(n)`` predicted by eqs. (16) and (18) for the matched disturbance
    ``w(0) .. w(n-1)``: ``s(k+1) = -gamma s(k) - sigma s_bar(k) + w(k)``,
    ``s_bar(k+1) = w(k) - gamma s(k)``, ``s_bar(0) = 0``. Shape ``(n + 1,)``."""
    g, sg = _gamma(gamma), _sigma(sigma)
    w_arr = np.asarray(w, dtype=np.float64)
    if w_arr.ndim != 1:
        raise ValueError(f"w must be a 1-D sequence of floats, got shape {w_arr.shape}")
    if not np.all(np.isfinite(w_arr)):
        raise ValueError("w must be finite")
    s = np.empty(w_arr.size + 1)
    s[0] = _args.finite("s0", s0)
    s_bar = 0.0
    for k, wk in enumerate(w_arr):
        s[k + 1] = -g * s[k] - sg * s_bar + wk
        s_bar = wk - g * s[k]
    return s


def worst_case_disturbance(gamma: float, sigma: float, mu: float, steps: int) -> np.ndarray:
    """``w(0) .. w(steps-1)`` with ``|w(k) - sigma w(k-1)| <= mu`` (``w(-1) = 0``) that
    maximises ``s(steps - 1)`` from ``s(0) = 0``: the last sample of
    ``simulate(plant, ctrl, steps, disturbance=physical_disturbance(plant, w))``.

    It sets ``v(k) = w(k) - sigma w(k-1) = mu sign(h(steps - 2 - k))`` for
    ``k <= steps - 2`` (``v(steps-1) = 0``; it cannot reach ``s(steps-1)``), giving
    ``s(steps-1) = mu sum_{j=0}^{steps-2} |h(j)|``, which tends to
    :func:`ultimate_bound`. For ``gamma > 0`` this is an alternating disturbance of
    amplitude ``-> mu / (1 + sigma)``; for real positive poles a constant one.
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


def physical_disturbance(plant: Any, w: FloatArray) -> np.ndarray:
    """The physical ``d(k) = w(k) / plant.disturbance_gain`` for ``simulate``'s ``disturbance``."""
    gain = float(plant.disturbance_gain)
    if gain == 0.0 or not math.isfinite(gain):
        raise ValueError(f"plant.disturbance_gain must be finite and non-zero, got {gain}")
    return np.asarray(w, dtype=np.float64) / gain


# ---------------------------------------------------------------- internal dynamics (Section 3.4)


@dataclass(frozen=True)
class InternalDynamicsResult:
    """Outcome of :func:`internal_dynamics_bounded`.

    ``drives[name] = (max |eta| over the first half, max |eta| over the second half)``
    (``inf`` if ``|eta|`` passed ``blowup``). ``bounded`` is the verdict: for every drive
    ``eta`` stayed finite and below ``blowup`` and the second-half max is at most
    ``growth_tol`` times the first-half max (plus ``1e-12``).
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
    """Drive ``eta(k+1) = p(xi(k), eta(k))`` (``plant.internal``) with bounded ``xi`` and
    report whether ``eta`` stays bounded: the property Theorem 2 needs from Section 3.4.

    ``xi(k) = reference + xi_tilde(k)`` with ``|xi_tilde_i(k)| <= xi_bound`` built from
    ``y_tilde`` sequences (constant ``+-xi_bound``, alternating, ``random_drives`` random
    sign sequences from ``seed``), ``eta(0) = eta0`` (default zeros). An ISS internal
    dynamics gives bounded ``eta`` for all of them; one with an unstable zero dynamics
    (``NonMinimumPhase``) grows without bound. This is a numerical test, not a proof.
    """
    b = _nonneg("xi_bound", xi_bound)
    steps = _count("steps", steps, 2)
    seed = _count("seed", seed, 0)
    ref = _args.finite("reference", reference)
    random_drives = _count("random_drives", random_drives, 0)
    growth_tol = _args.finite("growth_tol", growth_tol)
    if growth_tol < 1.0:
        raise ValueError(f"growth_tol must be >= 1, got {growth_tol}")
    blowup = _args.finite("blowup", blowup)
    if blowup <= 0.0:
        raise ValueError(f"blowup must be > 0, got {blowup}")
    r, dim = int(plant.r), int(plant.eta_dim)
    if eta0 is None:
        eta_start = [0.0] * dim
    else:
        eta_start = [float(v) for v in np.asarray(eta0, dtype=np.float64).ravel()]
        if len(eta_start) != dim or not all(math.isfinite(v) for v in eta_start):
            raise ValueError(f"eta0 must hold {dim} finite values (plant.eta_dim), got {list(eta_start)}")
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
