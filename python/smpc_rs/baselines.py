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
from ._core import ReachingLawSMC

__all__ = ["ReachingLawSMC", "BoundaryLayerSMC"]


class BoundaryLayerSMC(ReachingLawSMC):
    """Gao's reaching law with ``sgn(s)`` replaced by ``sat(s / phi)`` (a boundary layer of width ``phi``)."""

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
