"""The paper's Example 1 (ship course control, eq. 26), with every choice the paper
leaves open stated here, once.

The paper gives the vessel (``T = 114.64 s``, ``K = 0.063 1/s``, ``alpha = 30 s^2``),
the disturbance ``d(k) = 0.05`` and the initial state ``x1(0) = -0.05``, ``x2(0) = 0``.
It gives neither the sampling period, nor ``Lambda``, ``gamma``, ``sigma``, ``lambda``,
nor the reference course; the values below are ours.

Two runs of the same design: the paper-exact law (14), and the same law with the
rudder bounded to +-35 degrees, as real rudders are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._core import SMPC
from .._simulate import SimulationResult, simulate
from ..models import ShipCourse

__all__ = ["Example1Run", "RUDDER_LIMIT", "SETTLE_BAND", "example1_runs", "reference_course", "settings"]

#: Sampling period [s] (our choice; the paper gives none).
TS = 0.1
#: Sliding surface ``s = y~(k+1) + lambda_1 y~(k)``: the error halves every step on ``s = 0`` (ours).
LAM = (-0.5,)
#: Reaching rate ``gamma`` of (7) and feedback-correction rate ``sigma`` of (8) (ours, inside the paper's (0, 1)).
GAMMA = 0.5
SIGMA = 0.5
#: Input weight ``lambda`` of (11): 0, i.e. law (14), the law the paper simulates.
WEIGHT = 0.0
#: Reference course: amplitude [rad] and period [s] of a slow sinusoidal course change (ours).
REF_AMPLITUDE = 0.1
REF_PERIOD = 300.0
#: The paper's disturbance and initial state.
DISTURBANCE = 0.05
X0 = (-0.05, 0.0)
#: Rudder stops at +-35 degrees.
RUDDER_LIMIT = math.radians(35.0)
#: Tracking-error band [rad] used to report when a run has settled.
SETTLE_BAND = 0.01


def settings() -> list[str]:
    """The settings both runs share, one item per setting, for captions (in the paper's symbols)."""
    yaw_rate = (X0[1] - X0[0]) / TS
    vessel = ShipCourse(ts=TS).params
    return [
        f"ts = {TS} s",
        f"Λ = {list(LAM)}",
        f"γ = {GAMMA}",
        f"σ = {SIGMA}",
        f"λ = {WEIGHT:g} (law (14))",
        f"d = {DISTURBANCE} rad ({math.degrees(DISTURBANCE):.2f}°, rudder-angle units)",
        f"x1(0) = {X0[0]} rad, x2(0) = {X0[1]:g} (an initial yaw rate of {yaw_rate:g} rad/s)",
        f"ψ_d = {REF_AMPLITUDE} rad · sin(2π t / {REF_PERIOD:g} s)",
        f"T = {vessel['T']:g} s, K = {vessel['K']:g} 1/s, α = {vessel['alpha']:g} s² (the paper's vessel)",
    ]


def reference_course(steps: int, ts: float = TS) -> np.ndarray:
    """``psi_d(k) = A sin(2 pi k ts / P)`` for ``k = 0 .. steps + 1`` (the law needs ``y_d(k + 2)``)."""
    k = np.arange(steps + 2)
    return REF_AMPLITUDE * np.sin(2.0 * np.pi * k * ts / REF_PERIOD)


@dataclass(frozen=True)
class Example1Run:
    """One configured run of Example 1, its title for the figures and what they enlarge."""

    name: str
    title: str
    controller: SMPC
    steps: int
    zoom: Optional[float] = None
    """Length [s] of the start shown enlarged in the figures; ``None``: enlarge the settling instead."""

    @property
    def plant(self) -> ShipCourse:
        return ShipCourse(ts=TS)

    def run(self) -> SimulationResult:
        return simulate(
            self.plant,
            self.controller,
            steps=self.steps,
            reference=reference_course(self.steps),
            x0=X0,
            disturbance=DISTURBANCE,
        )


def example1_runs(steps_exact: int = 3000, steps_bounded: int = 25000) -> list[Example1Run]:
    """The paper-exact run and the rudder-bounded run. The bounded run is longer because
    the paper's ``x2(0) = 0`` means an initial yaw rate of ``0.05 / ts = 0.5 rad/s``, which a
    bounded rudder needs minutes to take out."""
    exact = SMPC(lam=list(LAM), gamma=GAMMA, sigma=SIGMA, weight=WEIGHT)
    bounded = SMPC(lam=list(LAM), gamma=GAMMA, sigma=SIGMA, weight=WEIGHT, u_min=-RUDDER_LIMIT, u_max=RUDDER_LIMIT)
    return [
        Example1Run("paper_exact", "Paper-exact law (14), unbounded rudder", exact, steps_exact, zoom=3.0),
        Example1Run(
            "rudder_bounded", f"Same law, rudder bounded to ±{math.degrees(RUDDER_LIMIT):.0f}°", bounded, steps_bounded
        ),
    ]
