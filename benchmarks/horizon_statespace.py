"""The horizon law's cost with a ``StateSpace`` model (docs/theory.md, Section 11.5) beside
``ShipCourse``, per closed-loop step of scenario S2's 30 deg course change (ts = 1 s, the
rudder's stops and rate, ``horizon = 30``), in one sitting:

* ``ShipCourse`` (26): the rollout shifts the chain, no internal state;
* the ODE (25) as a ``StateSpace`` with ``method="euler"`` (the same plan to 1e-9) and with
  ``method="rk4"`` (4 substeps): the rollout advances the model's state by its own map and
  differentiates it, ``2 (n + 1) N`` model samples per linearisation.

    python benchmarks/horizon_statespace.py [--steps 600] [--calls 5]

Prints the median us per step and the ratio to ``ShipCourse``. Needs a release build.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import smpc_rs as sr

RHS = ("r", "(K*(u - d) - r - alpha*r^3)/T")
PARAMS = {"T": 114.64, "K": 0.063, "alpha": 30.0}


def plants() -> dict[str, sr.models.Plant]:
    return {
        "ShipCourse (26)": sr.models.ShipCourse(ts=1.0, **PARAMS),
        "StateSpace (25), euler": sr.models.StateSpace(
            ("psi", "r"), "psi", rhs=RHS, ts=1.0, params=PARAMS, method="euler"
        ),
        "StateSpace (25), rk4": sr.models.StateSpace(("psi", "r"), "psi", rhs=RHS, ts=1.0, params=PARAMS),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--calls", type=int, default=5)
    args = parser.parse_args()
    rudder, rate = math.radians(35.0), math.radians(2.32)
    ctrl = sr.SMPC(lam=[-0.9], gamma=0.0, sigma=0.0, u_min=-rudder, u_max=rudder, du_max=rate, horizon=30)
    times: dict[str, list[float]] = {name: [] for name in plants()}
    for _ in range(args.calls):  # interleaved: the plants share the machine's state
        for name, plant in plants().items():
            start = time.perf_counter()
            sr.simulate(plant, ctrl, args.steps, reference=math.radians(30.0), x0=[0.0, 0.0])
            times[name].append((time.perf_counter() - start) / args.steps * 1e6)
    base = statistics.median(times["ShipCourse (26)"])
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:24s} {median:8.1f} us/step  {median / base:5.2f}x")


if __name__ == "__main__":
    main()
