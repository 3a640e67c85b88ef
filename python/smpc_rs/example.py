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

import numpy as np

from ._core import SMPC
from ._simulate import SimulationResult, simulate
from .models import ShipCourse

__all__ = ["Example1Run", "RUDDER_LIMIT", "example1_runs", "reference_course"]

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


def reference_course(steps: int, ts: float = TS) -> np.ndarray:
    """``psi_d(k) = A sin(2 pi k ts / P)`` for ``k = 0 .. steps + 1`` (the law needs ``y_d(k + 2)``)."""
    k = np.arange(steps + 2)
    return REF_AMPLITUDE * np.sin(2.0 * np.pi * k * ts / REF_PERIOD)


@dataclass(frozen=True)
class Example1Run:
    """One configured run of Example 1 and its description for captions."""

    name: str
    title: str
    controller: SMPC
    steps: int

    @property
    def plant(self) -> ShipCourse:
        return ShipCourse(ts=TS)

    def caption(self) -> str:
        bounds = (
            "unbounded rudder"
            if self.controller.u_max is None
            else f"rudder bounded to +-{math.degrees(self.controller.u_max):.0f} deg"
        )
        return (
            f"ts={TS} s, Lambda={list(LAM)}, gamma={GAMMA}, sigma={SIGMA}, lambda={WEIGHT}, {bounds}; "
            f"d={DISTURBANCE}, x0={list(X0)}, psi_d={REF_AMPLITUDE} sin(2 pi t/{REF_PERIOD:g} s)"
        )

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
        Example1Run("paper_exact", "Paper-exact law (14)", exact, steps_exact),
        Example1Run("rudder_bounded", "Same law, rudder bounded to +-35 deg", bounded, steps_bounded),
    ]
