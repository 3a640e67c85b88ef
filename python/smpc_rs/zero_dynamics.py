"""Zero dynamics at an operating point (``docs/theory.md``, section 12.4): the motion the
law leaves free when it holds the output, which Theorem 2 assumes stable.

For a ``StateSpace`` plant they are the invariant zeros of its linearisation
``(A, b, c)`` at an equilibrium (exact Jacobians from the equations, by SymPy); for a
normal-form plant the eigenvalues of ``dp/deta`` at ``(xi_eq, eta_eq)``.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import _args, derivation
from ._keywords import keywords_checked
from ._plant import Plant, plant_argument
from .exceptions import ParameterError, SmpcWarning
from .statespace import StateSpace

__all__ = ["ZeroDynamics", "ZeroDynamicsWarning", "zero_dynamics", "warn_if_unstable_at_start"]


class ZeroDynamicsWarning(SmpcWarning):
    """The run starts at an equilibrium whose zero dynamics are unstable: the law can hold
    the output on the reference while internal states diverge (Theorem 2's assumption fails)."""


@dataclass(frozen=True)
class ZeroDynamics:
    """The linearised zero dynamics at an operating point.

    ``eigenvalues`` are the zeros (``n - r`` of them; continuous-time for a continuous
    ``StateSpace`` plant, stable if ``Re < 0``; discrete-time otherwise, stable if
    ``|z| < 1``). For a continuous plant ``discrete`` holds the zeros of the Euler model the
    law predicts with, ``1 + ts z``.
    """

    eigenvalues: np.ndarray
    stable: bool
    continuous: bool
    u_eq: float
    discrete: Optional[np.ndarray] = None


def _jacobians(plant: StateSpace, x: np.ndarray, u: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A = dF/dx``, ``b = dF/du``, ``c = dh/dx`` at ``(x, u, d = 0)``, exact (by the chain
    rule through the model's named values, docs/theory.md 12.5)."""
    sp = derivation._sympy()
    d = plant._derived
    tape = d.tape
    states = [d.symbols[s] for s in plant.states]
    at = {**dict(zip(states, x.tolist())), d.symbols["u"]: u, d.symbols["d"]: 0.0}
    at.update({d.symbols[p]: v for p, v in plant.params.items()})
    A = [[tape.diff(fi, s) for s in states] for fi in d.dynamics]
    b = [tape.diff(fi, d.symbols["u"]) for fi in d.dynamics]
    c = [tape.diff(d.output, s) for s in states]
    every = [*(a for row in A for a in row), *b, *c]
    at = tape.at(at, every)

    def value(m: Any) -> np.ndarray:
        return np.array(sp.Matrix(m).xreplace(at).evalf(), dtype=float)

    return value(A), value(b).ravel(), value(c).ravel()


def invariant_zeros(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The invariant zeros of a SISO ``(A, b, c)``: the eigenvalues of the output-zeroing
    closed loop ``(I - b (c A^(r-1) b)^-1 c A^(r-1)) A`` on ``ker [c; cA; ..; cA^(r-1)]``,
    the subspace it keeps (``r`` the smallest with ``c A^(r-1) b != 0``)."""
    n = A.shape[0]
    rows, row = [], c.copy()
    for _ in range(n):
        rows.append(row)
        if abs(row @ b) > 1e-12 * (np.linalg.norm(row) * np.linalg.norm(b) + 1e-300):
            break
        row = row @ A
    else:
        raise ParameterError("the input does not reach the output at this point (c A^j b = 0 for all j)")
    O = np.array(rows)
    zeroing = np.eye(n) - np.outer(b, rows[-1]) / (rows[-1] @ b)
    closed = zeroing @ A
    vt = np.linalg.svd(O)[2]
    V = vt[len(rows) :].T  # orthonormal basis of the kernel, dimension n - r
    if V.shape[1] == 0:
        return np.zeros(0)
    return np.linalg.eigvals(V.T @ closed @ V)


def _equilibrium_input(plant: StateSpace, x: np.ndarray, u_eq: Optional[float]) -> float:
    """``u_eq`` given, or the input that makes ``x`` an equilibrium: the least-squares
    input of ``F``'s secant between ``u = 0`` and ``1`` (exact where ``F`` is affine in
    ``u``), then, for a model not affine in ``u`` (12.6), Gauss-Newton steps on ``F``'s
    slope at the estimate."""
    target = x if plant.discrete else np.zeros_like(x)
    scale = 1.0 + np.max(np.abs(x))

    def residual(u: float) -> np.ndarray:
        return np.asarray(plant.dynamics(x.tolist(), u), dtype=float) - target

    if u_eq is None:
        f0 = residual(0.0)
        b = residual(1.0) - f0
        u_eq = 0.0 if not np.any(b) else float(-(b @ f0) / (b @ b))
        for _ in range(30 if plant.linearised else 0):
            r = residual(u_eq)
            if np.all(np.abs(r) <= 1e-13 * scale):
                break
            h = 1e-6 * (1.0 + abs(u_eq))
            slope = (residual(u_eq + h) - residual(u_eq - h)) / (2 * h)
            if not np.any(slope):
                break
            u_eq = float(u_eq - (slope @ r) / (slope @ slope))
    left = residual(u_eq)
    if not np.all(np.abs(left) <= 1e-9 * scale):
        raise ParameterError(
            f"x_eq is not an equilibrium at u_eq = {u_eq:g}: "
            + ("x(k+1) - x" if plant.discrete else "dx/dt")
            + f" = {np.array2string(left, precision=3)}",
            "x_eq",
            "an equilibrium of the plant",
            x.tolist(),
        )
    return u_eq


@keywords_checked
def zero_dynamics(plant: Plant, x_eq: Sequence[float], u_eq: Optional[float] = None) -> ZeroDynamics:
    """The linearised zero dynamics of ``plant`` at an equilibrium: what Theorem 2 assumes stable.

    The zero dynamics are the motion the law leaves free when it holds the output. For a
    ``StateSpace`` plant they are the invariant zeros of its linearisation ``(A, b, c)`` at
    the equilibrium (exact Jacobians, by SymPy); for a normal-form plant the eigenvalues of
    ``dp/deta`` at ``(xi_eq, eta_eq)``.

    Parameters
    ----------
    plant : smpc_rs.models.Plant
        The plant.
    x_eq : sequence of float
        The equilibrium: a ``StateSpace`` plant's state, or a normal-form plant's
        ``[xi, eta]`` (``xi`` all equal, the output held at ``y_eq``; ``eta = p(xi, eta)``).
    u_eq : float, optional
        The equilibrium's input (found if not given).

    Returns
    -------
    ZeroDynamics
        ``eigenvalues`` (the ``n - r`` zeros: continuous-time for a continuous ``StateSpace``
        plant, stable if ``Re < 0``; discrete-time otherwise, stable if ``|z| < 1``), ``stable``,
        and for a continuous plant ``discrete``, the zeros ``1 + ts z`` of the Euler model the
        law predicts with.

    Raises
    ------
    ParameterError
        If ``x_eq`` is not an equilibrium (of the given or any input), or has the wrong length.

    Examples
    --------
    A plant ``(s - 1) / ((s + 1)(s + 2))`` has the zero ``+1``: unstable.

    >>> import smpc_rs as sr
    >>> plant = sr.models.StateSpace(("x1", "x2"), "x2 - x1", rhs=("x2", "-2*x1 - 3*x2 + u"), ts=0.01)
    >>> zd = sr.analysis.zero_dynamics(plant, [0.0, 0.0])
    >>> zd.eigenvalues.round(9).tolist(), zd.stable
    ([1.0], False)
    >>> sr.analysis.zero_dynamics(sr.models.NonMinimumPhase(c=1.1), [0.0, 0.0, 0.0]).eigenvalues.tolist()
    [1.1]
    """
    if isinstance(plant, StateSpace):
        x = np.array(plant._state("x_eq", x_eq))
        u = _equilibrium_input(plant, x, None if u_eq is None else _args.real("u_eq", u_eq))
        z = invariant_zeros(*_jacobians(plant, x, u))
        if plant.discrete:
            return ZeroDynamics(z, bool(np.all(np.abs(z) < 1.0)), False, u)
        return ZeroDynamics(z, bool(np.all(z.real < 0.0)), True, u, discrete=1.0 + plant.ts * z)
    plant_argument("plant", plant)
    r, m = plant.r, plant.eta_dim
    state = _args.vector("x_eq", x_eq)
    if state.size != r + m:
        raise ParameterError(
            f"x_eq must be [xi, eta] of the plant ({r} + {m} values), got {state.size}",
            "x_eq",
            f"{r + m} values",
            state.size,
        )
    xi, eta = state[:r], state[r:]
    if not np.all(xi == xi[0]) or not np.allclose(
        plant.internal(xi.tolist(), eta.tolist()), eta, rtol=0, atol=1e-9 * (1 + np.max(np.abs(state)))
    ):
        raise ParameterError(
            "x_eq is not an equilibrium of the zero dynamics: xi must be y_eq (1 .. 1) and eta = p(xi, eta)",
            "x_eq",
            "an equilibrium",
            state.tolist(),
        )
    f, g = plant.drift_gain(xi.tolist(), eta.tolist())
    u = (xi[0] - f) / g if u_eq is None else _args.real("u_eq", u_eq)
    if m == 0:
        return ZeroDynamics(np.zeros(0), True, False, float(u))
    J = np.empty((m, m))
    for j in range(m):
        h = 1e-6 * (1.0 + abs(eta[j]))
        up, down = eta.copy(), eta.copy()
        up[j] += h
        down[j] -= h
        ahead = np.asarray(plant.internal(xi.tolist(), up.tolist()), dtype=float)
        behind = np.asarray(plant.internal(xi.tolist(), down.tolist()), dtype=float)
        J[:, j] = (ahead - behind) / (2 * h)
    z = np.linalg.eigvals(J)
    return ZeroDynamics(z, bool(np.all(np.abs(z) < 1.0)), False, float(u))


def warn_if_unstable_at_start(
    plant: Plant,
    xi0: Sequence[float],
    eta0: Sequence[float],
    stacklevel: int = 4,
    start: str = "the run starts at",
) -> None:
    """Warns (:class:`ZeroDynamicsWarning`) if a run starts at an equilibrium whose zero
    dynamics are unstable; ``(xi0, eta0)`` the engine's start (``statespace.engine_state``:
    a ``StateSpace`` plant's state is its ``eta0``). Starts that are not equilibria are not
    judged. ``stacklevel`` 4 points at ``simulate``'s caller (this, ``simulate``, its
    keyword check, the caller); ``start`` says where the message's equilibrium is."""
    state = list(eta0) if isinstance(plant, StateSpace) else [*xi0, *eta0]
    if isinstance(plant, StateSpace) and plant.n == plant.r:
        return
    if not isinstance(plant, StateSpace) and plant.eta_dim == 0:
        return
    try:
        zd = zero_dynamics(plant, state)
    except Exception:  # not an equilibrium, a singular linearisation, a PythonPlant callable
        return  # failing there: not judged (the run, or the bound law's steps, report their own)
    if not zd.stable:
        worst = zd.eigenvalues[np.argmax(np.abs(zd.eigenvalues) if not zd.continuous else zd.eigenvalues.real)]
        warnings.warn(
            f"{start} an equilibrium whose zero dynamics are unstable (zero {complex(worst):.4g}; "
            + ("Re z >= 0" if zd.continuous else "|z| >= 1")
            + ", not asymptotically stable): "
            "the law can hold the output on the reference while the internal states diverge "
            "(Theorem 2 assumes stable zero dynamics); see smpc_rs.analysis.zero_dynamics",
            ZeroDynamicsWarning,
            stacklevel=stacklevel,
        )
