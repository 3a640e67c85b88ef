"""The horizon law's closed loop for an instruction count: ``CALLS`` 300-step ``simulate``
calls of the ``N = 20`` law under box and rate limits, on one plant ``KIND``:

* ``ship``: ``ShipCourse`` (26), a 10 deg course step;
* ``ode``: the ship's ODE (25) as a ``StateSpace`` (Euler), the same step;
* ``bike``: a kinematic heading ``psi' = v/L tan(u)`` (not affine in ``u``: the rollout
  evaluates the model at each planned input, docs/theory.md 12.6), a 90 deg turn;
* ``bike_affine``: the same heading written ``psi' = v/L u``.

Run under callgrind with the real interpreter (a pyenv shim hides it from valgrind), twice
with different ``CALLS``; the difference of the two counts of ``_core``'s lines
(``callgrind_annotate --threshold=100``), over the extra calls' steps, is the law's
instructions per step without start-up:

    valgrind --tool=callgrind --callgrind-out-file=one.out python benchmarks/horizon_instructions.py bike 1
    valgrind --tool=callgrind --callgrind-out-file=four.out python benchmarks/horizon_instructions.py bike 4
"""

from __future__ import annotations

import argparse

import numpy as np

import smpc_rs as sr
from smpc_rs.models import StateSpace

STEPS = 300


def loop(kind: str) -> tuple[object, sr.SMPC, np.ndarray]:
    """The plant, the law and the reference of ``kind``."""
    limits = dict(horizon=20, u_min=-0.6, u_max=0.6, du_max=0.04)
    course = np.radians(10.0) * (np.arange(STEPS + 100) > 20)
    if kind == "ship":
        return sr.models.ShipCourse(ts=0.1), sr.SMPC(lam=[-0.9], **limits), course
    if kind == "ode":
        rhs = ("r", "(K*(u - d) - r - alpha*r^3)/T")
        params = {"K": 0.063, "T": 114.64, "alpha": 30.0}
        ode = StateSpace(("psi", "r"), "psi", rhs=rhs, ts=0.1, params=params, method="euler")
        return ode, sr.SMPC(lam=[-0.9], **limits), course
    rhs = "v/L*u" if kind == "bike_affine" else "v/L*tan(u)"
    bike = StateSpace(("psi",), "psi", rhs=(rhs,), ts=0.1, params={"v": 5.0, "L": 2.5})
    steering = sr.SMPC(lam=[], gamma=0.0, sigma=0.5, horizon=20, u_min=-0.52, u_max=0.52, du_max=0.05)
    return bike, steering, np.full(STEPS + 100, np.radians(90.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kind", choices=["ship", "ode", "bike", "bike_affine"])
    parser.add_argument("calls", type=int)
    args = parser.parse_args()
    plant, ctrl, reference = loop(args.kind)
    for _ in range(args.calls):
        sr.simulate(plant, ctrl, STEPS, reference=reference)


if __name__ == "__main__":
    main()
