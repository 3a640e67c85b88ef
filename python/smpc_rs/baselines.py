"""Classical discrete sliding-mode baselines, on the same surface, plant model and
reference preview as SMPC, so comparisons are fair.

``ReachingLawSMC`` realises Gao's reaching law (Gao, Wang and Homaifa 1995)
``s(k+1) = (1 - q ts) s(k) - eps ts sgn(s(k))`` by equivalent control;
``BoundaryLayerSMC`` replaces ``sgn(s)`` by ``sat(s / phi)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Optional

from . import _args
from ._controllers import ReachingLawSMC
from ._keywords import keywords_checked

__all__ = ["ReachingLawSMC", "BoundaryLayerSMC"]


class BoundaryLayerSMC(ReachingLawSMC):
    """Gao's reaching law with ``sgn(s)`` replaced by ``sat(s / phi)``: a boundary layer of width ``phi``.

    ``ReachingLawSMC`` with ``phi`` required: inside the layer the switching term is linear in
    ``s``, which removes the chattering of the pure ``sgn`` law (Remark 2's comparison).

    Parameters
    ----------
    lam : sequence of float
        ``Lambda`` of the sliding surface (6), as for ``SMPC``.
    q : float
        Exponential reaching rate ``q > 0`` (with ``1 - q ts > 0``).
    eps : float
        Switching gain ``eps >= 0``.
    ts : float
        Sampling period ``ts > 0`` of the reaching law.
    phi : float
        Boundary-layer width ``> 0``.
    u_min, u_max : float, optional
        Input bounds (``None``: open).
    du_max, du_min : float, optional
        Rate limits per sample (``du_min`` defaults to ``-du_max``).
    u_prev0 : float, default 0.0
        The input ``u(-1)`` before the first sample, for the rate limits.

    Raises
    ------
    ParameterError
        If an argument is out of its range.
    ArgumentTypeError
        If ``phi`` is ``None`` or an argument has the wrong type.

    Examples
    --------
    The ship of Example 1 under a load of 0.05 (up to 0.1 with a wave), with the reaching
    rate ``q ts = 0.5``, a switching gain twice the load's largest effect on ``s`` per step
    and a layer ten switching steps wide:

    >>> import smpc_rs as sr
    >>> ship = sr.models.ShipCourse(ts=0.1)
    >>> eps = 2 * abs(ship.disturbance_gain) * 0.1 / 0.1
    >>> law = sr.BoundaryLayerSMC(lam=[-0.5], q=0.5 / 0.1, eps=eps, ts=0.1, phi=10 * eps * 0.1)
    >>> res = sr.simulate(ship, law, 3000, reference=0.0, disturbance=0.05)
    >>> res.metrics()["du_sign_changes"]  # over the second half: smooth, no chattering
    0.0
    """

    __slots__ = ()  # (as ReachingLawSMC: no instance __dict__)

    @keywords_checked
    def __new__(
        cls,
        lam: Sequence[float],
        q: float,
        eps: float,
        ts: float,
        phi: float,
        u_min: Optional[float] = None,
        u_max: Optional[float] = None,
        du_max: Optional[float] = None,
        du_min: Optional[float] = None,
        u_prev0: float = 0.0,
    ) -> BoundaryLayerSMC:
        """A new BoundaryLayerSMC (``phi`` required), refusing a misspelt keyword with the names there are."""
        if phi is None:  # None would be ReachingLawSMC's pure sgn law, not a boundary layer
            raise _args.wrong_type("phi", "a real number > 0 (the boundary-layer width)", phi)
        return super().__new__(
            cls,
            lam,
            q,
            eps,
            ts,
            u_min=u_min,
            u_max=u_max,
            phi=phi,
            du_max=du_max,
            du_min=du_min,
            u_prev0=u_prev0,
        )
